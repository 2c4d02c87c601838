"""The camera view: image_2 with the masks tinted per object, the projected points and boxes
(drawn by :func:`fusion_core.render.render_camera` on a worker); a click picks an object."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Signal
from PySide6.QtWidgets import QLabel, QVBoxLayout, QWidget

from reviewer import zoom
from reviewer.frame_source import LoadedFrame
from reviewer.image_view import ImageView
from reviewer.picking import pick_in_camera


class CameraPanel(QWidget):
    picked = Signal(object)  # object id | None

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.title = QLabel("Camera")
        self.view = ImageView("no frame")
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        layout.addWidget(self.title)
        layout.addWidget(self.view, 1)
        self._frame: LoadedFrame | None = None
        self.view.clicked.connect(self._clicked)

    def show_frame(self, frame: LoadedFrame | None, message: str = "") -> None:
        """A new frame (its image follows from the worker), or None with why there is none."""
        if frame is None or self._frame is None or frame.frame_id != self._frame.frame_id:
            self.view.set_region(None)  # another frame: all of it
        self._frame = frame
        if frame is None:
            self.view.set_image(None, message)
        self.title.setText("Camera" if frame is None else f"Camera — frame {frame.frame_id}")

    def zoom_to(self, box7: np.ndarray | None) -> None:
        """Show the part of the image about the (7,) rect box (None, or not in view: all)."""
        frame = None if self._frame is None else self._frame.data.frame
        region = None
        if frame is not None and box7 is not None:
            region = zoom.camera_region(box7, frame.calib.P2, frame.image.shape[:2])
        self.view.set_region(region)

    def show_image(self, bgr: np.ndarray) -> None:
        self.view.set_image(bgr)

    def _clicked(self, col: float, row: float) -> None:
        if self._frame is not None:
            self.picked.emit(pick_in_camera(self._frame.data, (col, row)))
