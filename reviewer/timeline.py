"""The timeline strip under the views (frames × tracks of a sequence run), the track panel and
the selected track's trail in the bird's-eye view: each shows what :mod:`reviewer.track_view`
computed and emits what the user asked.

The strip: one column a frame, one row a track; a filled cell where the track has a label, a
hollow one in a gap, a red one at a flicker, a diamond on a keyframe; the current frame's column
and the selected track's row marked. A click on a cell asks for that frame and that track; Left
/ Right step a frame, Up / Down the track (Home / End: the track's first / last frame).
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRect, QRectF, QSize, Qt, Signal
from PySide6.QtGui import QColor, QPainter, QPen, QPixmap, QPolygonF
from PySide6.QtWidgets import QGraphicsItem, QLabel, QSizePolicy, QWidget

from reviewer.track_view import FLICKER, GAP, HELD, TrackTimeline

ROW_PX, MIN_ROW_PX, HEADER_PX, NAME_PX = 12, 4, 14, 44  # rows shrink to fit, to MIN_ROW_PX
TRAIL_COLOUR = "#ffd966"
COLOURS = {
    HELD: QColor("#4a90d9"),
    GAP: QColor("#e0a030"),
    FLICKER: QColor("#d9534f"),
    "current": QColor(255, 255, 255, 60),
    "selected": QColor(255, 217, 102, 120),
    "background": QColor("#202020"),
    "text": QColor("#d0d0d0"),
    "keyframe": QColor("white"),
}


def _draw_keyframe(painter: QPainter, cell: QRect) -> None:
    """A keyframe's mark: a diamond in the middle of its cell."""
    radius = max(1.5, min(cell.width(), cell.height()) / 2 - 1)
    centre = QRectF(cell).center()
    diamond = QPolygonF(
        [
            centre + QPointF(dx, dy)
            for dx, dy in ((0, -radius), (radius, 0), (0, radius), (-radius, 0))
        ]
    )
    painter.setPen(Qt.PenStyle.NoPen)
    painter.setBrush(COLOURS["keyframe"])
    painter.drawPolygon(diamond)


class TimelineStrip(QWidget):
    """Frames × tracks; ``cell_chosen(frame_id, track_id)`` on a click or a key."""

    cell_chosen = Signal(str, int)
    frame_chosen = Signal(str)  # a click on the header: the frame, no track

    def __init__(self):
        super().__init__()
        self.timeline = TrackTimeline((), ())
        self.current: str | None = None
        self.track_id: int | None = None
        self._cells: QPixmap | None = None  # the strip but the current frame's column, drawn
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Preferred)
        self.setToolTip(
            "Tracks × frames: click a cell to go to that frame and select that track's object; "
            "Left / Right a frame, Up / Down a track, Home / End the track's ends. "
            "Blue: a label; amber: a gap; red: a flicker; a white diamond: a keyframe (a box "
            "accepted, corrected or drawn)."
        )

    def show_timeline(self, timeline: TrackTimeline) -> None:
        self.timeline, self._cells = timeline, None
        self.updateGeometry()
        self.update()

    def set_current(self, frame_id: str | None, track_id: int | None) -> None:
        """Mark ``frame_id``'s column and ``track_id``'s row (a frame shown, the same track:
        only the column's mark moves)."""
        if track_id != self.track_id:
            self._cells = None
        self.current, self.track_id = frame_id, track_id
        self.update()

    def resizeEvent(self, event) -> None:
        self._cells = None
        super().resizeEvent(event)

    def sizeHint(self) -> QSize:
        return QSize(600, HEADER_PX + ROW_PX * max(1, len(self.timeline.rows)) + 2)

    def minimumSizeHint(self) -> QSize:
        return QSize(200, HEADER_PX + ROW_PX * min(3, max(1, len(self.timeline.rows))))

    # -- geometry -----------------------------------------------------------------------------

    def _row_px(self) -> int:
        rows = max(1, len(self.timeline.rows))
        return max(MIN_ROW_PX, min(ROW_PX, (self.height() - HEADER_PX) // rows))

    def _column_px(self) -> float:
        return (self.width() - NAME_PX) / max(1, len(self.timeline.frame_ids))

    def cell_rect(self, frame_id: str, track_id: int) -> QRect:
        """Where the cell of ``frame_id`` and ``track_id`` is drawn (widget pixels)."""
        column = self.timeline.frame_ids.index(frame_id)
        row = [r.track_id for r in self.timeline.rows].index(track_id)
        width = self._column_px()
        left = NAME_PX + round(column * width)
        row_px = self._row_px()
        return QRect(left, HEADER_PX + row * row_px, max(1, round(width)), row_px)

    def _at(self, x: float, y: float) -> tuple[str | None, int | None]:
        frame_ids, rows = self.timeline.frame_ids, self.timeline.rows
        column = int((x - NAME_PX) // self._column_px()) if x >= NAME_PX else -1
        row = int((y - HEADER_PX) // self._row_px()) if y >= HEADER_PX else -1
        frame_id = frame_ids[column] if 0 <= column < len(frame_ids) else None
        track_id = rows[row].track_id if 0 <= row < len(rows) else None
        return frame_id, track_id

    # -- painting -----------------------------------------------------------------------------

    def paintEvent(self, _event) -> None:
        if self._cells is None:  # the cells, drawn once for every frame marked
            ratio = self.devicePixelRatioF()
            self._cells = QPixmap(self.size() * ratio)
            self._cells.setDevicePixelRatio(ratio)
            cells = QPainter(self._cells)
            cells.setFont(self.font())
            self._draw_cells(cells)
            cells.end()
        painter = QPainter(self)
        painter.drawPixmap(0, 0, self._cells)
        frame_ids = self.timeline.frame_ids
        if self.timeline.rows and self.current in frame_ids:
            width = self._column_px()
            left = NAME_PX + round(frame_ids.index(self.current) * width)
            painter.fillRect(left, 0, max(2, round(width)), self.height(), COLOURS["current"])
            painter.setPen(QPen(QColor("white"), 1))
            painter.drawRect(left, 0, max(2, round(width)) - 1, self.height() - 1)

    def _draw_cells(self, painter: QPainter) -> None:
        """The frame numbers, the tracks' names and cells, the selected track's row."""
        painter.fillRect(self.rect(), COLOURS["background"])
        frame_ids, rows = self.timeline.frame_ids, self.timeline.rows
        if not rows:
            painter.setPen(COLOURS["text"])
            painter.drawText(self.rect(), Qt.AlignmentFlag.AlignCenter, "no tracks in this run")
            return
        width = self._column_px()
        painter.setPen(COLOURS["text"])
        font = painter.font()
        font.setPixelSize(10)
        painter.setFont(font)
        step = max(1, round(30 / width))  # a frame number every ~30 px
        for column, frame_id in enumerate(frame_ids):
            if column % step == 0:
                left = NAME_PX + round(column * width)
                painter.drawText(left + 1, HEADER_PX - 3, str(int(frame_id)))
        row_px = self._row_px()
        font.setPixelSize(min(10, row_px))
        painter.setFont(font)
        for index, row in enumerate(rows):
            top = HEADER_PX + index * row_px
            if row.track_id == self.track_id:
                painter.fillRect(0, top, self.width(), row_px, COLOURS["selected"])
            painter.setPen(COLOURS["text"])
            painter.drawText(2, top + row_px - 1, f"{row.track_id} {row.classes[0][:3]}")
            for frame_id in frame_ids:
                kind = row.cell(frame_id)
                if kind is None:
                    continue
                cell = self.cell_rect(frame_id, row.track_id).adjusted(1, 1, -1, -1)
                if kind == GAP:
                    painter.setPen(QPen(COLOURS[GAP], 1))
                    painter.setBrush(Qt.BrushStyle.NoBrush)
                    painter.drawRect(cell.adjusted(0, 0, -1, -1))
                else:
                    painter.fillRect(cell, COLOURS[kind])
                if frame_id in row.keyframes:
                    _draw_keyframe(painter, cell)

    # -- input --------------------------------------------------------------------------------

    def mousePressEvent(self, event) -> None:
        self.setFocus()
        frame_id, track_id = self._at(event.position().x(), event.position().y())
        if frame_id is None:
            return
        if track_id is None:
            self.frame_chosen.emit(frame_id)
        else:
            self.cell_chosen.emit(frame_id, track_id)

    def mouseMoveEvent(self, event) -> None:  # scrubbing: a drag along the selected row
        if event.buttons() & Qt.MouseButton.LeftButton:
            frame_id, _ = self._at(event.position().x(), HEADER_PX - 1)
            if frame_id is not None and frame_id != self.current:
                self._go(frame_id, self.track_id)

    def keyPressEvent(self, event) -> None:
        frame_ids, rows = self.timeline.frame_ids, self.timeline.rows
        if not frame_ids or self.current not in frame_ids:
            return super().keyPressEvent(event)
        key, column = event.key(), frame_ids.index(self.current)
        track_ids = [r.track_id for r in rows]
        row = self.timeline.row(self.track_id)
        if key in (Qt.Key.Key_Left, Qt.Key.Key_Right):
            column += -1 if key == Qt.Key.Key_Left else 1
            if 0 <= column < len(frame_ids):
                self._go(frame_ids[column], self.track_id)
        elif key in (Qt.Key.Key_Up, Qt.Key.Key_Down) and track_ids:
            at = track_ids.index(self.track_id) if self.track_id in track_ids else -1
            at = max(0, min(len(track_ids) - 1, at + (-1 if key == Qt.Key.Key_Up else 1)))
            self._go(self.current, track_ids[at])
        elif key in (Qt.Key.Key_Home, Qt.Key.Key_End) and row is not None:
            self._go(row.frames[0 if key == Qt.Key.Key_Home else -1], row.track_id)
        else:
            super().keyPressEvent(event)

    def _go(self, frame_id: str, track_id: int | None) -> None:
        if track_id is None:
            self.frame_chosen.emit(frame_id)
        else:
            self.cell_chosen.emit(frame_id, track_id)


class TrackPanel(QLabel):
    """The selected object's track: id, class, frames, size, rules."""

    def __init__(self):
        super().__init__("Select an object that has a track to see it here.")
        self.setWordWrap(True)
        self.setAlignment(Qt.AlignmentFlag.AlignTop | Qt.AlignmentFlag.AlignLeft)
        self.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)

    def show_track(self, text: str | None) -> None:
        self.setText(text or "The selected object has no track (or nothing is selected).")


class TrailItem(QGraphicsItem):
    """The selected track's trail over the bird's-eye editor: the footprints of its boxes in
    the other frames, past solid, future dashed, fainter the farther in time."""

    def __init__(self, editor):
        super().__init__()
        self._editor = editor
        self.footprints: list[tuple[int, np.ndarray]] = []  # (frame offset, (4, 2) rect x, z)
        self._drawn: list[tuple[QPen, QPolygonF]] = []  # each footprint's pen and polygon
        self.setZValue(0.5)  # over the image, under the selected box's handles

    def show_trail(self, footprints: list[tuple[int, np.ndarray]]) -> None:
        self.footprints = footprints
        farthest = max((abs(offset) for offset, _ in footprints), default=1)
        self._drawn = []
        for offset, corners in footprints:
            colour = QColor(TRAIL_COLOUR)
            colour.setAlphaF(1.0 - 0.7 * (abs(offset) - 1) / max(1, farthest))
            pen = QPen(colour, 0)
            pen.setCosmetic(True)
            pen.setStyle(Qt.PenStyle.SolidLine if offset < 0 else Qt.PenStyle.DashLine)
            points = self._editor.to_scene(corners)
            self._drawn.append((pen, QPolygonF([QPointF(*p) for p in points])))
        self.update()

    def boundingRect(self) -> QRectF:
        return self._editor.sceneRect()

    def paint(self, painter: QPainter, option, widget=None) -> None:
        painter.setBrush(Qt.BrushStyle.NoBrush)
        for pen, polygon in self._drawn:
            painter.setPen(pen)
            painter.drawPolygon(polygon)
