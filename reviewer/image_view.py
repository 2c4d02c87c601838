"""A widget that shows one BGR image scaled to fit, and maps the mouse back to image pixels."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QImage, QMouseEvent, QPainter, QPaintEvent, QPixmap, QWheelEvent
from PySide6.QtWidgets import QSizePolicy, QWidget


def pixmap_of(bgr: np.ndarray) -> QPixmap:
    """A QPixmap of an (H, W, 3) uint8 BGR image (copied once: converted to the format the
    screen draws, which the pixmap then shares)."""
    bgr = np.ascontiguousarray(bgr)
    height, width = bgr.shape[:2]
    image = QImage(bgr.data, width, height, 3 * width, QImage.Format.Format_BGR888)
    return QPixmap.fromImage(image.convertToFormat(QImage.Format.Format_RGB32))


def bgr_of(pixmap: QPixmap) -> np.ndarray:
    """The (H, W, 3) uint8 BGR pixels of a pixmap (the inverse of :func:`pixmap_of`)."""
    image = pixmap.toImage().convertToFormat(QImage.Format.Format_BGR888)
    height, width = image.height(), image.width()
    rows = np.frombuffer(image.constBits(), np.uint8).reshape(height, image.bytesPerLine())
    return rows[:, : 3 * width].reshape(height, width, 3).copy()


class ImageView(QWidget):
    """Paints its pixmap as large as fits, centred, keeping the aspect; says ``placeholder``
    while there is none. Mouse events are reported in image pixel coordinates (col, row)."""

    clicked = Signal(float, float)  # col, row of a click that did not drag
    dragged = Signal(object, float, float)  # buttons, d col, d row since the last move
    released = Signal()
    wheeled = Signal(float, float, float)  # wheel steps (+ away from the user), col, row
    double_clicked = Signal()

    def __init__(self, placeholder: str = "", parent: QWidget | None = None):
        super().__init__(parent)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Expanding)
        self.setMinimumSize(160, 100)
        self._pixmap: QPixmap | None = None
        self._region: QRectF | None = None  # the part of the image shown (None: all of it)
        self._placeholder = placeholder
        self._press: QPointF | None = None
        self._last: QPointF | None = None
        self._moved = False

    def set_image(self, bgr: np.ndarray | None, placeholder: str = "") -> None:
        self._pixmap = None if bgr is None else pixmap_of(bgr)
        self._placeholder = placeholder
        self.update()

    def has_image(self) -> bool:
        return self._pixmap is not None

    def shown_image(self) -> np.ndarray | None:
        """The (H, W, 3) uint8 BGR image shown, None when there is none."""
        return None if self._pixmap is None else bgr_of(self._pixmap)

    def set_region(self, region: tuple[float, float, float, float] | None) -> None:
        """Show only (c0, r0, c1, r1) pixels of the image (None: all of it)."""
        corners = None if region is None else (QPointF(*region[:2]), QPointF(*region[2:]))
        self._region = None if corners is None else QRectF(*corners)
        self.update()

    def region(self) -> tuple[float, float, float, float] | None:
        """The (c0, r0, c1, r1) pixels of the image shown, None: all of it."""
        return None if self._region is None else self._region.getCoords()

    def image_shape(self) -> tuple[int, int] | None:
        """(H, W) of the image shown, None when there is none."""
        return None if self._pixmap is None else (self._pixmap.height(), self._pixmap.width())

    def _source(self) -> QRectF:
        """The part of the image painted, image pixels."""
        return QRectF(self._pixmap.rect()) if self._region is None else self._region

    def image_rect(self) -> QRectF:
        """Where the image (its :meth:`set_region` part) is painted, widget coordinates."""
        if self._pixmap is None:
            return QRectF()
        size = self._source().size().scaled(self.size(), Qt.AspectRatioMode.KeepAspectRatio)
        left = (self.width() - size.width()) / 2
        top = (self.height() - size.height()) / 2
        return QRectF(left, top, size.width(), size.height())

    def to_image(self, point: QPointF) -> tuple[float, float]:
        """Widget point → image pixel (col, row), pixel centres at integers."""
        rect, source = self.image_rect(), self._source()
        scale = source.width() / rect.width()
        col = source.left() + (point.x() - rect.left()) * scale - 0.5
        return col, source.top() + (point.y() - rect.top()) * scale - 0.5

    def paintEvent(self, event: QPaintEvent) -> None:
        painter = QPainter(self)
        painter.fillRect(self.rect(), self.palette().window())
        if self._pixmap is None:
            painter.drawText(
                self.rect(),
                Qt.AlignmentFlag.AlignCenter | Qt.TextFlag.TextWordWrap,
                self._placeholder,
            )
            return
        painter.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform)
        painter.drawPixmap(self.image_rect(), self._pixmap, self._source())

    def mousePressEvent(self, event: QMouseEvent) -> None:
        self._press = self._last = event.position()
        self._moved = False

    def mouseMoveEvent(self, event: QMouseEvent) -> None:
        if self._last is None or self._pixmap is None:
            return
        delta = event.position() - self._last
        self._last = event.position()
        if (event.position() - self._press).manhattanLength() > 3:
            self._moved = True
        if self._moved:
            scale = self._source().width() / self.image_rect().width()
            self.dragged.emit(event.buttons(), delta.x() * scale, delta.y() * scale)

    def mouseReleaseEvent(self, event: QMouseEvent) -> None:
        if self._press is None:
            return
        if (
            not self._moved
            and self._pixmap is not None
            and self.image_rect().contains(event.position())
        ):
            self.clicked.emit(*self.to_image(event.position()))
        elif self._moved:
            self.released.emit()
        self._press = self._last = None

    def mouseDoubleClickEvent(self, event: QMouseEvent) -> None:
        self.double_clicked.emit()

    def wheelEvent(self, event: QWheelEvent) -> None:
        if self._pixmap is not None:
            self.wheeled.emit(event.angleDelta().y() / 120, *self.to_image(event.position()))
