"""The 3D view: an Open3D offscreen render of the frame (:func:`fusion_core.render.build_scene3d`,
on the loader's 3D thread) shown as an image; the mouse orbits, pans and zooms it.

While the mouse moves, the view is re-rendered with the decimated cloud at half the size, scaled
up (the loader's preview process), one render at a time (the newest camera waits while one is
in flight); on release, with the full cloud at the full size. A new scene
(a frame, a selection, a layer) is shown with the decimated cloud first, then the full one (while
a drive plays, decimated only: :attr:`Scene3DPanel.previews_only`). A button
opens the frame in Open3D's own viewer where there is a display.
"""

from __future__ import annotations

import os
import time

import numpy as np
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtGui import QGuiApplication
from PySide6.QtWidgets import QHBoxLayout, QLabel, QPushButton, QVBoxLayout, QWidget

from fusion_core.render import Layers, SceneOptions, Viewpoint
from reviewer.frame_source import LoadedFrame
from reviewer.image_view import ImageView
from reviewer.loader import FrameLoader
from reviewer.orbit import OrbitCamera, camera_for_frame
from reviewer.picking import pick_in_scene

MAX_RENDER_PIXELS = 400_000  # the render follows the panel's size up to this many pixels
RESIZE_SETTLE_MS = 300  # a new render size (a new Open3D renderer) once resizing pauses
ORBIT_RAD_PER_PX = 0.01
ZOOM_PER_STEP = 0.85
SETTLE_MS = 250  # after the last wheel step, the full cloud
ALL_LAYERS = Layers()


def has_display() -> bool:
    """Whether Open3D's own viewer can open a window here."""
    on_screen = QGuiApplication.platformName() not in ("offscreen", "minimal")
    return on_screen and bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class Scene3DPanel(QWidget):
    picked = Signal(object)  # object id | None
    viewer_requested = Signal()
    image_shown = Signal(bool)  # a render of the scene shown: decimated?

    def __init__(self, loader: FrameLoader, parent: QWidget | None = None):
        super().__init__(parent)
        self._loader = loader
        self.title = QLabel("3D")
        self.view = ImageView("no frame")
        reset = QPushButton("Reset view")
        reset.clicked.connect(self.reset_view)
        self.viewer_button = QPushButton("Open in Open3D viewer")
        self.viewer_button.clicked.connect(self.viewer_requested)
        self.viewer_button.setEnabled(has_display())
        if not has_display():
            self.viewer_button.setToolTip("needs a display (DISPLAY is not set)")
        top = QHBoxLayout()
        top.setContentsMargins(0, 0, 0, 0)
        top.addWidget(self.title, 1)
        top.addWidget(reset)
        top.addWidget(self.viewer_button)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        layout.addLayout(top)
        layout.addWidget(self.view, 1)
        self.camera = OrbitCamera.from_viewpoint(Viewpoint())
        #: as frames change, the camera keeps its place relative to the ego vehicle (False: it
        #: stays where it was in the world, through the frames' ego poses)
        self.follow_ego = True
        #: each new scene rendered decimated only, the full render once this is False again
        #: (while a drive plays: a full render of every frame would take the cores it needs)
        self.previews_only = False
        #: False: the view is off (hidden; nothing is built or rendered, so its rendering
        #: processes are not started), the frames it is given kept for when it is shown again
        self.on = True
        self._placed_in: tuple[str, np.ndarray | None] | None = None  # the camera's frame, pose
        self.update_ms: list[float] = []  # time of each coarse update while dragging
        self._frame: LoadedFrame | None = None
        self._scene_id = 0
        self._in_flight: tuple | None = None  # (scene id, coarse, sent at)
        self._wanted: bool | None = None  # coarse? of the render to send next
        self.view.dragged.connect(self._dragged)
        self.view.released.connect(lambda: self._request(coarse=False))
        self.view.wheeled.connect(self._wheeled)
        self._settle = QTimer(self, singleShot=True, interval=SETTLE_MS)
        self._settle.timeout.connect(lambda: self._request(coarse=False))
        self._resized = QTimer(self, singleShot=True, interval=RESIZE_SETTLE_MS)
        self._resized.timeout.connect(self._fit_render_size)
        self.render_size_px = (640, 400)
        self._selected: int | None = None
        self._layers = ALL_LAYERS
        self.view.clicked.connect(self._clicked)
        loader.scene_rendered.connect(self._rendered)
        loader.scene_failed.connect(self._failed)

    def show_frame(
        self,
        frame: LoadedFrame | None,
        selected: int | None = None,
        layers: Layers = ALL_LAYERS,
        message: str = "",
    ) -> None:
        """Build the frame's scene (the box ``layers`` on, ``selected`` highlighted) and
        render it, decimated then in full; None: show ``message`` instead."""
        self._frame, self._selected, self._layers = frame, selected, layers
        self._scene_id += 1
        if frame is None:
            self.view.set_image(None, message)
            self.title.setText("3D")
            return
        self.title.setText(f"3D — frame {frame.frame_id}")
        if self._placed_in is not None and self._placed_in[0] != frame.frame_id:
            old = self._placed_in[1]
            self.camera = camera_for_frame(self.camera, old, frame.world_from_rect, self.follow_ego)
        self._placed_in = (frame.frame_id, frame.world_from_rect)
        if not self.on:
            return
        width, height = self.render_size_px
        options = layers.options(
            SceneOptions,
            selected=selected,
            dimmed=frame.rejected_ids,
            width_px=width,
            height_px=height,
        )
        self._loader.build_scene(frame, options, full=not self.previews_only)
        self._in_flight = self._wanted = None  # answers about the old scene are ignored
        self._request(coarse=True)  # the new scene soon, then in full
        if not self.previews_only:
            self._request(coarse=False)

    def set_previews_only(self, previews_only: bool) -> None:
        """Render new scenes decimated only (True), or in full again: the scene shown too."""
        was, self.previews_only = self.previews_only, previews_only
        if was and not previews_only:
            self._request(coarse=False)

    def reset_view(self) -> None:
        self.set_camera(OrbitCamera.from_viewpoint(Viewpoint()))

    def set_camera(self, camera: OrbitCamera) -> None:
        """Look through ``camera`` (e.g. one zoomed to the selected box)."""
        self.camera = camera
        self._request(coarse=False)

    def set_on(self, on: bool) -> None:
        """Show the view, its frame built and rendered anew, or turn it off."""
        if on == self.on:
            return
        self.on = on
        self.setVisible(on)
        self._in_flight = self._wanted = None  # an answer still to come is not shown
        if on and self._frame is not None:
            self.show_frame(self._frame, self._selected, self._layers)

    def has_image(self) -> bool:
        """Whether the frame's render is shown (always, while the view is off)."""
        return not self.on or self.view.has_image()

    def busy(self) -> bool:
        waiting = self._in_flight is not None or self._wanted is not None
        return self.on and (waiting or self._resized.isActive())

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        self._resized.start()

    def _fit_render_size(self) -> None:
        """Render at the panel's size (within :data:`MAX_RENDER_PIXELS`), rebuilding the scene
        when that changed."""
        size = render_size_for(self.view.width(), self.view.height())
        if size != self.render_size_px:
            self.render_size_px = size
            if self._frame is not None:
                self.show_frame(self._frame, self._selected, self._layers)

    def _request(self, coarse: bool) -> None:
        if self._frame is None or not self.on:
            return
        if self._in_flight is not None:
            self._wanted = coarse if self._wanted is None else (self._wanted and coarse)
            return
        self._wanted = None
        self._in_flight = (self._scene_id, coarse, time.perf_counter())
        self._loader.render_scene(self._in_flight, self.camera.viewpoint(), coarse)

    def _rendered(self, key: tuple, image: np.ndarray) -> None:
        if key != self._in_flight:
            return  # an answer about a scene since replaced
        scene_id, coarse, sent = key
        if coarse:
            self.update_ms.append(1e3 * (time.perf_counter() - sent))
        self.view.set_image(image)
        self._in_flight = None
        self.image_shown.emit(coarse)
        if self._wanted is not None:
            self._request(self._wanted)

    def _failed(self, message: str) -> None:
        self._in_flight = self._wanted = None
        self.view.set_image(None, f"3D view unavailable: {message}")

    def _dragged(self, buttons, d_col: float, d_row: float) -> None:
        if buttons & Qt.MouseButton.LeftButton:
            self.camera = self.camera.orbited(-ORBIT_RAD_PER_PX * d_col, ORBIT_RAD_PER_PX * d_row)
        else:
            height = self.render_size_px[1]
            self.camera = self.camera.panned(-d_col / height, d_row / height)
        self._request(coarse=True)

    def _wheeled(self, steps: float, _col: float, _row: float) -> None:
        self.camera = self.camera.zoomed(ZOOM_PER_STEP**steps)
        self._request(coarse=True)
        self._settle.start()

    def _clicked(self, col: float, row: float) -> None:
        if self._frame is not None:
            viewpoint = self.camera.viewpoint()
            hit = pick_in_scene(self._frame.data, viewpoint, self.render_size_px, (col, row))
            self.picked.emit(hit)


def render_size_for(width_px: int, height_px: int) -> tuple[int, int]:
    """The 3D render size for a panel of this size: as large, scaled down to at most
    :data:`MAX_RENDER_PIXELS`, sides multiples of 16 and at least 160."""
    scale = min(1.0, (MAX_RENDER_PIXELS / max(width_px * height_px, 1)) ** 0.5)
    return tuple(max(160, int(side * scale) // 16 * 16) for side in (width_px, height_px))
