"""The camera view: image_2 with the masks tinted per object, the projected points and boxes
(drawn by :func:`fusion_core.render.render_camera` on a worker); a click picks an object, the
wheel zooms about the cursor, a right- or middle-drag pans, a double-click shows it all."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QLabel, QVBoxLayout, QWidget

from reviewer import zoom
from reviewer.frame_source import LoadedFrame
from reviewer.image_view import ImageView
from reviewer.picking import pick_in_camera

ZOOM_STEP = 1.25  # magnification of one wheel step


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
        self.view.wheeled.connect(self._wheeled)
        self.view.dragged.connect(self._dragged)
        self.view.double_clicked.connect(lambda: self.view.set_region(None))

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

    def _wheeled(self, steps: float, col: float, row: float) -> None:
        about = (col + 0.5, row + 0.5)  # a region's corners are pixel edges, not centres
        shape = self.view.image_shape()
        region = zoom.zoomed_about(self.view.region(), shape, about, ZOOM_STEP**steps)
        self.view.set_region(region)

    def _dragged(self, buttons, d_col: float, d_row: float) -> None:
        if buttons & (Qt.MouseButton.RightButton | Qt.MouseButton.MiddleButton):
            shape = self.view.image_shape()
            self.view.set_region(zoom.panned(self.view.region(), shape, -d_col, -d_row))

    def _clicked(self, col: float, row: float) -> None:
        if self._frame is not None:
            self.picked.emit(pick_in_camera(self._frame.data, (col, row)))
