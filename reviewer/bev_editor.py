"""The bird's-eye editor: the :func:`fusion_core.render.render_bev` image in a zoomable view,
with the selected box's handles drawn over it.

Drag inside the selected box to move it, a corner to resize it (the opposite corner held), the
round handle in front of it to rotate it; the keyboard nudges it along the view's axes (arrows)
or the box's own (W / S along its heading, Q / E across it). The editor changes nothing
itself: it emits :attr:`BevEditor.geometry_edited` with the box the gesture asks for, and the
window passes that request on to the review session. Scene coordinates are bird's-eye image
pixels + ½ (a pixmap's pixel (c, r) covers [c, c + 1] × [r, r + 1]); :class:`BevView` maps
them to rect (x, z) metres.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import (
    QBrush,
    QColor,
    QKeyEvent,
    QMouseEvent,
    QPainter,
    QPen,
    QPixmap,
    QPolygonF,
    QWheelEvent,
)
from PySide6.QtWidgets import QGraphicsItem, QGraphicsScene, QGraphicsView, QWidget

from fusion_core.render import BevView
from fusion_core.render.style import BACKGROUND_COLOUR
from reviewer import box_edit, zoom
from reviewer.frame_source import LoadedFrame
from reviewer.image_view import bgr_of, pixmap_of
from reviewer.picking import footprint_distance_m, pick_in_bev

HANDLE_PX = 5  # half the side of a corner handle, screen pixels
KNOB_OFFSET_PX = 22  # the rotation handle's distance in front of the box, screen pixels
NUDGE_M, NUDGE_DEG, COARSE = 0.1, 1.0, 5.0  # keyboard steps; Shift multiplies by COARSE
ZOOM_STEP, MIN_SCALE, MAX_SCALE = 1.25, 0.2, 40.0
# the region a new frame is shown at: its boxes within FIT_MAX_RANGE_M, a margin, a least side
FIT_MAX_RANGE_M, FIT_MARGIN_M, FIT_MIN_SIDE_M = 45.0, 4.0, 30.0
HANDLE_COLOUR = QColor(255, 255, 255)
LIVE_COLOUR = QColor(255, 220, 0)


@dataclass(frozen=True, slots=True)
class _Gesture:
    """A drag in progress: ``kind`` move / rotate / resize (``corner``), the box it started
    from and where (rect x, z)."""

    kind: str
    start_box: np.ndarray
    start_xz: np.ndarray
    corner: int = -1


class _Handles(QGraphicsItem):
    """Draws the selected (or dragged) box's outline, corner handles and rotation knob."""

    def __init__(self, editor: BevEditor):
        super().__init__()
        self._editor = editor
        self.setZValue(1)

    def boundingRect(self) -> QRectF:
        return self._editor.sceneRect()

    def paint(self, painter: QPainter, option, widget=None) -> None:
        box = self._editor.shown_box()
        if box is None:
            return
        scale = painter.worldTransform().m11()
        editor = self._editor
        corners = editor.to_scene(box_edit.corners(box))
        live = editor.dragging()
        pen = QPen(LIVE_COLOUR if live else HANDLE_COLOUR, 0)
        pen.setCosmetic(True)
        pen.setWidthF(2.0 if live else 1.0)
        if live:
            pen.setStyle(Qt.PenStyle.DashLine)
        painter.setPen(pen)
        painter.setBrush(Qt.BrushStyle.NoBrush)
        painter.drawPolygon(QPolygonF([QPointF(*c) for c in corners]))
        if not editor.editable:
            return
        half = HANDLE_PX / scale
        painter.setBrush(QBrush(HANDLE_COLOUR))
        solid = QPen(QColor(0, 0, 0), 0)
        solid.setCosmetic(True)
        painter.setPen(solid)
        for x, y in corners:
            painter.drawRect(QRectF(x - half, y - half, 2 * half, 2 * half))
        front, knob = editor.knob(box, scale)
        painter.setPen(pen)
        painter.drawLine(QPointF(*front), QPointF(*knob))
        painter.setPen(solid)
        painter.drawEllipse(QPointF(*knob), 1.3 * half, 1.3 * half)


class BevEditor(QGraphicsView):
    picked = Signal(object)  # object id | None
    geometry_edited = Signal(int, object)  # object id, (7,) rect box asked for by a drag
    nudged = Signal(int, object)  # object id, (7,) rect box asked for by a key press
    point_chosen = Signal(float, float)  # rect x, z of a click in seed mode

    def __init__(self, view: BevView, parent: QWidget | None = None):
        super().__init__(parent)
        self.bev_view = view
        self.editable = False
        self.setScene(QGraphicsScene(self))
        self.image_rect = QRectF(0, 0, view.width_px, view.height_px)
        # room around the image, so that a zoom or pan near its edge is not held back
        self.setSceneRect(
            self.image_rect.adjusted(-view.width_px, -view.height_px, view.width_px, view.height_px)
        )
        self._pixmap = self.scene().addPixmap(QPixmap())
        self._handles = _Handles(self)
        self.scene().addItem(self._handles)
        self.setBackgroundBrush(QBrush(QColor(*BACKGROUND_COLOUR[::-1])))
        self.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform)
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setMinimumSize(160, 160)
        self._frame: LoadedFrame | None = None
        self._selected: int | None = None
        self._gesture: _Gesture | None = None
        self._live: np.ndarray | None = None
        self._pan_from: QPointF | None = None
        self._user_moved = False  # zoomed or panned: new frames keep the user's view
        self._seed_mode = False  # the next click chooses a point, not an object
        #: the (7,) box of an object as the review holds it now (None: as the frame shows
        #: it): a nudge starts from it, not from a view that may not be redrawn yet
        self.box_of: Callable[[int], np.ndarray | None] = lambda object_id: None

    # -- what it shows ------------------------------------------------------------------------

    def show_frame(self, frame: LoadedFrame | None) -> None:
        self._frame, self._gesture, self._live = frame, None, None
        if frame is None:
            self._pixmap.setPixmap(QPixmap())
        elif not self._user_moved:
            self.fit()
        self._handles.update()

    def show_image(self, bgr: np.ndarray) -> None:
        self._pixmap.setPixmap(pixmap_of(bgr))

    def has_image(self) -> bool:
        return not self._pixmap.pixmap().isNull()

    def shown_image(self) -> np.ndarray | None:
        """The (H, W, 3) uint8 BGR bird's-eye image shown, None when there is none."""
        return bgr_of(self._pixmap.pixmap()) if self.has_image() else None

    def scene_to_widget(self, xz_m: tuple[float, float]) -> QPointF:
        """Where rect (x, z) metres are in the widget (its viewport), pixels."""
        return QPointF(self.mapFromScene(QPointF(*self.to_scene(np.array([xz_m]))[0])))

    def set_selected(self, object_id: int | None) -> None:
        self._selected, self._gesture, self._live = object_id, None, None
        box = self.selected_box()
        if box is not None:
            xs, ys = self.to_scene(box_edit.corners(box)).T
            margin = 40 / self.transform().m11()
            self.ensureVisible(QRectF(xs.min(), ys.min(), np.ptp(xs), np.ptp(ys)), margin, margin)
        self._handles.update()

    def set_editable(self, editable: bool) -> None:
        self.editable = editable
        self._handles.update()

    def set_seed_mode(self, on: bool) -> None:
        """Take the next left click as a point of the scan (a cross cursor says so)."""
        self._seed_mode = on
        shape = Qt.CursorShape.CrossCursor if on else Qt.CursorShape.ArrowCursor
        self.viewport().setCursor(shape)

    def view_centre_m(self) -> tuple[float, float]:
        """Rect (x, z) metres at the centre of what the view shows."""
        centre = self.mapToScene(self.viewport().rect().center())
        x, z = self.to_metres(centre)
        return float(x), float(z)

    def fit(self) -> None:
        """Show the region of the frame's boxes (fused and labelled) nearer than
        :data:`FIT_MAX_RANGE_M` and the camera, with a margin, at least :data:`FIT_MIN_SIDE_M`
        across; forget the user's zoom and pan."""
        self._user_moved = False
        xz = [np.zeros((1, 2))]
        if self._frame is not None:
            data = self._frame.data
            xz += [boxes.location[:, [0, 2]] for boxes in (data.fused, data.labels)]
        xz = np.concatenate(xz)
        xz = xz[np.hypot(xz[:, 0], xz[:, 1]) <= FIT_MAX_RANGE_M]
        low, high = xz.min(axis=0) - FIT_MARGIN_M, xz.max(axis=0) + FIT_MARGIN_M
        grow = np.maximum(FIT_MIN_SIDE_M - (high - low), 0) / 2
        (c0, r0), (c1, r1) = self.to_scene(np.array([low - grow, high + grow]))
        region = QRectF(min(c0, c1), min(r0, r1), abs(c1 - c0), abs(r1 - r0))
        self.fitInView(region.intersected(self.image_rect), Qt.AspectRatioMode.KeepAspectRatio)

    def zoom_to(self, box7: np.ndarray) -> None:
        """Show the square about the (7,) rect box (:func:`reviewer.zoom.bev_region`); new
        frames keep it, as a zoom by hand."""
        self._user_moved = True
        (c0, r0), (c1, r1) = self.to_scene(np.array(zoom.bev_region(box7)))
        region = QRectF(min(c0, c1), min(r0, r1), abs(c1 - c0), abs(r1 - r0))
        self.fitInView(region, Qt.AspectRatioMode.KeepAspectRatio)

    def center_on_metres(self, xz_m: tuple[float, float]) -> None:
        self.centerOn(QPointF(*self.to_scene(np.array([xz_m]))[0]))

    def selected_box(self) -> np.ndarray | None:
        """(7,) rect box of the selected object as it stands."""
        if self._frame is None:
            return None
        row = self._frame.data.row_of(self._selected)
        return None if row is None else self._frame.data.fused.array7[row]

    def shown_box(self) -> np.ndarray | None:
        """The box being dragged, else the selected one."""
        return self._live if self._live is not None else self.selected_box()

    def dragging(self) -> bool:
        return self._live is not None

    # -- mapping ------------------------------------------------------------------------------

    def to_scene(self, xz_m: np.ndarray) -> np.ndarray:
        return self.bev_view.to_pixel(xz_m) + 0.5

    def to_metres(self, point: QPointF) -> np.ndarray:
        return self.bev_view.to_metres(np.array([[point.x() - 0.5, point.y() - 0.5]]))[0]

    def knob(self, box: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
        """Scene points of the middle of the box's front edge and of its rotation knob."""
        length_axis, _ = box_edit.axes(box[6])
        front_m = box[[0, 2]] + box[5] / 2 * length_axis
        front, ahead = self.to_scene(np.array([front_m, front_m + length_axis]))
        direction = (ahead - front) / np.linalg.norm(ahead - front)
        return front, front + direction * KNOB_OFFSET_PX / scale

    # -- mouse --------------------------------------------------------------------------------

    def mousePressEvent(self, event: QMouseEvent) -> None:
        if event.button() in (Qt.MouseButton.RightButton, Qt.MouseButton.MiddleButton):
            self._pan_from = event.position()
            return
        if event.button() != Qt.MouseButton.LeftButton or self._frame is None:
            return
        self.setFocus()
        point = self.mapToScene(event.position().toPoint())
        xz = self.to_metres(point)
        if self._seed_mode:
            self.set_seed_mode(False)
            self.point_chosen.emit(float(xz[0]), float(xz[1]))
            return
        gesture = self._gesture_at(point, xz) if self.editable else None
        if gesture is None:
            self.picked.emit(pick_in_bev(self._frame.data, tuple(xz)))
        self._gesture = gesture

    def mouseDoubleClickEvent(self, event: QMouseEvent) -> None:
        self.fit()

    def resizeEvent(self, event) -> None:
        super().resizeEvent(event)
        if not self._user_moved:
            self.fit()

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        if self._pan_from is not None:
            delta = event.position() - self._pan_from
            self._pan_from = event.position()
            self._user_moved = True
            bars = self.horizontalScrollBar(), self.verticalScrollBar()
            bars[0].setValue(bars[0].value() - round(delta.x()))
            bars[1].setValue(bars[1].value() - round(delta.y()))
            return
        if self._gesture is None:
            return
        xz = self.to_metres(self.mapToScene(event.position().toPoint()))
        g = self._gesture
        if g.kind == "move":
            dx, dz = xz - g.start_xz
            self._live = box_edit.moved(g.start_box, dx, dz)
        elif g.kind == "rotate":
            self._live = box_edit.rotated_towards(g.start_box, xz)
        else:
            self._live = box_edit.resized(g.start_box, g.corner, xz)
        self._handles.update()

    def mouseReleaseEvent(self, event: QMouseEvent) -> None:
        if self._pan_from is not None:
            self._pan_from = None
            return
        live, self._gesture, self._live = self._live, None, None
        if live is not None and self._selected is not None:
            self.geometry_edited.emit(self._selected, live)
        self._handles.update()

    def wheelEvent(self, event: QWheelEvent) -> None:
        """Zoom about the point under the cursor: it stays where it is."""
        factor = ZOOM_STEP ** (event.angleDelta().y() / 120)
        scale = self.transform().m11() * factor
        if not MIN_SCALE <= scale <= MAX_SCALE:
            return
        cursor = event.position()
        under = self.mapToScene(cursor.toPoint())
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.NoAnchor)
        self.scale(factor, factor)
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
        centre = self.mapToScene(self.viewport().rect().center())
        self.centerOn(centre + under - self.mapToScene(cursor.toPoint()))
        self._user_moved = True

    def _gesture_at(self, point: QPointF, xz: np.ndarray) -> _Gesture | None:
        """The drag that a press at ``point`` (scene) starts on the selected box, if any."""
        box = self.selected_box()
        if box is None:
            return None
        scale = self.transform().m11()
        here = np.array([point.x(), point.y()])
        reach = 1.8 * HANDLE_PX / scale
        _, knob = self.knob(box, scale)
        if np.linalg.norm(here - knob) <= reach:
            return _Gesture("rotate", box, xz)
        corner_distance = np.linalg.norm(self.to_scene(box_edit.corners(box)) - here, axis=1)
        if corner_distance.min() <= reach:
            return _Gesture("resize", box, xz, int(np.argmin(corner_distance)))
        if footprint_distance_m(box[None], xz)[0] == 0.0:
            return _Gesture("move", box, xz)
        return None

    # -- keyboard -----------------------------------------------------------------------------

    def keyPressEvent(self, event: QKeyEvent) -> None:
        box = None if self._selected is None else self.box_of(self._selected)
        box = self.selected_box() if box is None else box
        edited = None if box is None or not self.editable else _nudged(box, event)
        if edited is None:
            super().keyPressEvent(event)
            return
        self.nudged.emit(self._selected, edited)


#: keys that move the box along its own axes: (forward, left) steps; no window command has them
AXIS_NUDGES = {
    Qt.Key.Key_W: (1.0, 0.0),
    Qt.Key.Key_S: (-1.0, 0.0),
    Qt.Key.Key_Q: (0.0, 1.0),
    Qt.Key.Key_E: (0.0, -1.0),
}


def _nudged(box: np.ndarray, event: QKeyEvent) -> np.ndarray | None:
    """The box a nudge key asks for (see :data:`reviewer.commands.BEV_EDITOR_KEYS`)."""
    modifiers = event.modifiers()
    step = COARSE if modifiers & Qt.KeyboardModifier.ShiftModifier else 1.0
    key = event.key()
    if key in AXIS_NUDGES and not modifiers & ~Qt.KeyboardModifier.ShiftModifier:
        forward, left = (step * NUDGE_M * v for v in AXIS_NUDGES[key])
        return box_edit.moved_along(box, forward, left)
    arrows = {
        Qt.Key.Key_Up: (0.0, 1.0),
        Qt.Key.Key_Down: (0.0, -1.0),
        Qt.Key.Key_Right: (1.0, 0.0),
        Qt.Key.Key_Left: (-1.0, 0.0),
    }
    if key in arrows:
        dx, dz = (step * NUDGE_M * v for v in arrows[key])
        control = modifiers & Qt.KeyboardModifier.ControlModifier
        if modifiers & Qt.KeyboardModifier.AltModifier:  # up / down: elevation, or height
            return box_edit.heightened(box, dz) if control else box_edit.lifted(box, dz)
        if control:
            return box_edit.resized_by(box, dz, dx)  # up / down: length, right / left: width
        return box_edit.moved(box, dx, dz)
    turns = {
        Qt.Key.Key_BracketRight: 1.0,
        Qt.Key.Key_BracketLeft: -1.0,
        Qt.Key.Key_BraceRight: 1.0,
        Qt.Key.Key_BraceLeft: -1.0,
    }  # Shift+[ gives {
    if key in turns:
        return box_edit.rotated(box, np.radians(turns[key] * step * NUDGE_DEG))
    return None
