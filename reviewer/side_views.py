"""The side and front views of the selected box: the points in and around it in its own frame
(:mod:`reviewer.box_sides`), the box with handles on its top, bottom, ends and sides. A drag
of a handle (or of the body) asks for the box it makes, once, on release; keys move the box
along the view's axis (its heading in the side view, across it in the front view), raise or
lower it, and turn it. The views change nothing themselves: they emit what was asked for.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QKeyEvent, QMouseEvent, QPainter, QPen
from PySide6.QtWidgets import QHBoxLayout, QLabel, QVBoxLayout, QWidget

from fusion_core.render.style import BACKGROUND_COLOUR, ROLE_COLOURS
from reviewer import box_edit, box_sides
from reviewer.box_sides import BODY, BOTTOM, FRONT, MARGIN_M, MINUS, PLUS, SIDE, TOP

HANDLE_PX = 7  # a click this near an edge takes it
NO_BOX = "select a box"  # what a view says with no box to show
NUDGE_M, NUDGE_DEG, COARSE = 0.1, 1.0, 5.0
_CURSORS = {
    TOP: Qt.CursorShape.SizeVerCursor,
    BOTTOM: Qt.CursorShape.SizeVerCursor,
    PLUS: Qt.CursorShape.SizeHorCursor,
    MINUS: Qt.CursorShape.SizeHorCursor,
    BODY: Qt.CursorShape.SizeAllCursor,
}


def _qcolour(bgr: tuple[int, int, int]) -> QColor:
    b, g, r = bgr
    return QColor(r, g, b)


class BoxSideView(QWidget):
    """One view (``view``: :data:`~reviewer.box_sides.SIDE` or ``FRONT``) of one box."""

    edited = Signal(object)  # (7,) rect box a drag asks for
    nudged = Signal(object)  # (7,) rect box a key press asks for

    def __init__(self, view: str, parent: QWidget | None = None):
        super().__init__(parent)
        self.view = view
        self.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
        self.setMouseTracking(True)
        self.setMinimumSize(160, 120)
        self._box: np.ndarray | None = None
        self._points = np.empty((0, 2))
        self._inside = np.empty(0, bool)
        self._editable = False
        self._drag: tuple[str, QPointF] | None = None  # handle, where it started
        self._preview: np.ndarray | None = None
        self._hint = NO_BOX  # what the view says while it shows no box
        #: the box as the review holds it now (a key press may come before the view is told)
        self.current_box: Callable[[], np.ndarray | None] = lambda: None

    def show_box(self, box7: np.ndarray | None, points_rect: np.ndarray | None, editable: bool):
        """Show ``box7`` (None: nothing selected) with the points of (N, 3) ``points_rect``
        near it; drags and keys are taken when ``editable``."""
        self._box = None if box7 is None else np.array(box7, np.float64)
        self._editable, self._hint = editable, NO_BOX
        self._drag, self._preview = None, None
        if self._box is None or points_rect is None:
            self._points, self._inside = np.empty((0, 2)), np.empty(0, bool)
        else:
            self._points, self._inside = box_sides.project(points_rect, self._box, self.view)
        self.update()

    def show_hint(self, text: str) -> None:
        """Show no box, ``text`` instead."""
        self.show_box(None, None, False)
        self._hint = text

    def shown_box(self) -> np.ndarray | None:
        """(7,) the box drawn now (during a drag, the one it would make)."""
        return self._box if self._preview is None else self._preview

    # -- the view's scale: metres (across, up) ↔ pixels ---------------------------------------

    def _frame(self) -> tuple[float, float, float]:
        """(pixels per metre, across at the widget's left, up at its top)."""
        shown = box_sides.extent(self._box, self.view)
        width_m = shown.right - shown.left + 2 * MARGIN_M
        height_m = shown.top - shown.bottom + 2 * MARGIN_M
        scale = min(self.width() / width_m, self.height() / height_m)
        left = (shown.left + shown.right) / 2 - self.width() / scale / 2
        top = (shown.bottom + shown.top) / 2 + self.height() / scale / 2
        return scale, left, top

    def to_widget(self, across_m: float, up_m: float) -> QPointF:
        scale, left, top = self._frame()
        return QPointF((across_m - left) * scale, (top - up_m) * scale)

    def to_metres(self, point: QPointF) -> tuple[float, float]:
        scale, left, top = self._frame()
        return left + point.x() / scale, top - point.y() / scale

    # -- drawing --------------------------------------------------------------------------------

    def paintEvent(self, event) -> None:
        painter = QPainter(self)
        painter.fillRect(self.rect(), _qcolour(BACKGROUND_COLOUR))
        if self._box is None:
            painter.setPen(QColor("#c0c0c0"))
            painter.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, self._hint)
            return
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        scale, left, top = self._frame()
        pixels = np.empty_like(self._points)
        pixels[:, 0] = (self._points[:, 0] - left) * scale
        pixels[:, 1] = (top - self._points[:, 1]) * scale
        for inside, colour in ((False, QColor("#8a8a8a")), (True, QColor("#ffd24a"))):
            painter.setPen(QPen(colour, 2.5))
            painter.drawPoints([QPointF(x, y) for x, y in pixels[self._inside == inside]])
        if self._preview is not None:  # the box as it was, faint, under the one dragged
            self._draw_box(painter, self._box, QColor(255, 255, 255, 70), handles=False)
        colour = _qcolour(ROLE_COLOURS["selected"])
        self._draw_box(painter, self.shown_box(), colour, handles=self._editable)
        painter.setPen(QColor("#c0c0c0"))
        label = "side (front →)" if self.view == SIDE else "front (its left →)"
        painter.drawText(6, 16, label)
        box = self.shown_box()
        size = f"l {box[5]:.2f}" if self.view == SIDE else f"w {box[4]:.2f}"
        painter.drawText(6, self.height() - 6, f"{size}  h {box[3]:.2f}  bottom y {box[1]:.2f} m")

    def _draw_box(self, painter: QPainter, box7: np.ndarray, colour: QColor, handles: bool):
        shown = self._extent_of(box7)
        corner_a = self.to_widget(shown.left, shown.top)
        corner_b = self.to_widget(shown.right, shown.bottom)
        painter.setPen(QPen(colour, 2))
        painter.setBrush(Qt.BrushStyle.NoBrush)
        painter.drawRect(QRectF(corner_a, corner_b))
        if not handles:
            return
        middle_across, middle_up = (shown.left + shown.right) / 2, (shown.bottom + shown.top) / 2
        painter.setBrush(colour)
        for across, up in (
            (middle_across, shown.top),
            (middle_across, shown.bottom),
            (shown.left, middle_up),
            (shown.right, middle_up),
        ):
            centre = self.to_widget(across, up)
            painter.drawRect(QRectF(centre.x() - 4, centre.y() - 4, 8, 8))

    def _extent_of(self, box7: np.ndarray) -> box_sides.Extent:
        """``box7``'s rectangle in the frame of the box shown (a drag keeps the heading)."""
        own = box_sides.extent(box7, self.view)
        across_axis, _ = box_sides.view_axes(self._box, self.view)
        shift = float((box7[[0, 2]] - self._box[[0, 2]]) @ across_axis)
        return box_sides.Extent(own.left + shift, own.right + shift, own.bottom, own.top)

    # -- gestures -------------------------------------------------------------------------------

    def _handle_at(self, point: QPointF) -> str | None:
        if self._box is None or not self._editable:
            return None
        scale, _, _ = self._frame()
        return box_sides.handle_at(self._box, self.view, self.to_metres(point), HANDLE_PX / scale)

    def mousePressEvent(self, event: QMouseEvent) -> None:
        handle = self._handle_at(event.position())
        if event.button() == Qt.MouseButton.LeftButton and handle is not None:
            self._drag = (handle, event.position())
        super().mousePressEvent(event)

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        if self._drag is None:
            handle = self._handle_at(event.position())
            self.setCursor(_CURSORS.get(handle, Qt.CursorShape.ArrowCursor))
            return
        handle, start = self._drag
        (a0, u0), (a1, u1) = self.to_metres(start), self.to_metres(event.position())
        self._preview = box_sides.dragged(self._box, self.view, handle, a1 - a0, u1 - u0)
        self.update()

    def mouseReleaseEvent(self, event: QMouseEvent) -> None:
        if self._drag is None:
            return
        self.mouseMoveEvent(event)
        asked, self._drag, self._preview = self._preview, None, None
        self.update()
        if asked is not None and not np.allclose(asked, self._box):
            self.edited.emit(asked)

    def keyPressEvent(self, event: QKeyEvent) -> None:
        box = self.current_box()
        box = self._box if box is None else box
        asked = None if box is None or not self._editable else _nudged(box, self.view, event)
        if asked is None:
            super().keyPressEvent(event)
            return
        self.nudged.emit(asked)


def _nudged(box7: np.ndarray, view: str, event: QKeyEvent) -> np.ndarray | None:
    """The box a key asks for: arrows along ``view``'s axis and up, [ ] a turn."""
    step = COARSE if event.modifiers() & Qt.KeyboardModifier.ShiftModifier else 1.0
    moves = {
        Qt.Key.Key_Right: (1.0, 0.0),
        Qt.Key.Key_Left: (-1.0, 0.0),
        Qt.Key.Key_Up: (0.0, 1.0),
        Qt.Key.Key_Down: (0.0, -1.0),
    }
    if event.key() in moves:
        d_across, d_up = (step * NUDGE_M * v for v in moves[event.key()])
        return box_sides.dragged(box7, view, BODY, d_across, d_up)
    turns = {Qt.Key.Key_BracketRight: 1.0, Qt.Key.Key_BracketLeft: -1.0}
    turns |= {Qt.Key.Key_BraceRight: 1.0, Qt.Key.Key_BraceLeft: -1.0}  # Shift+[ gives {
    if event.key() in turns:
        return box_edit.rotated(box7, np.radians(turns[event.key()] * step * NUDGE_DEG))
    return None


class BoxSidePanel(QWidget):
    """The side and front views side by side, on one box."""

    edited = Signal(object)  # (7,) rect box a drag asks for
    nudged = Signal(object)  # (7,) rect box a key press asks for

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.side, self.front = BoxSideView(SIDE), BoxSideView(FRONT)
        views = QHBoxLayout()
        views.setContentsMargins(0, 0, 0, 0)
        for view in (self.side, self.front):
            view.edited.connect(self.edited)
            view.nudged.connect(self.nudged)
            views.addWidget(view, 1)
        title = QLabel("Side and front of the selected box — drag an edge or the box")
        title.setToolTip(
            "drag the top, the bottom, an end or a side (the opposite one held), or the box; "
            "with the view focused, arrows move it along the view's axis and up, [ ] turn it"
        )
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        layout.addWidget(title)
        layout.addLayout(views, 1)

    def show_box(self, box7: np.ndarray | None, points_rect: np.ndarray | None, editable: bool):
        for view in (self.side, self.front):
            view.show_box(box7, points_rect, editable)

    def show_hint(self, text: str) -> None:
        """Both views without a box, saying ``text``."""
        for view in (self.side, self.front):
            view.show_hint(text)

    def set_current_box(self, current_box: Callable[[], np.ndarray | None]) -> None:
        """Where the views read the box as the review holds it now (for key presses)."""
        self.side.current_box = self.front.current_box = current_box
