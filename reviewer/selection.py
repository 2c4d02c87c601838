"""The one selection every panel shares: the ``object_id`` of the selected label, or None."""

from __future__ import annotations

from PySide6.QtCore import QObject, Signal


class Selection(QObject):
    """Panels call :meth:`select` when the user picks an object and listen to :attr:`changed`;
    selecting what is already selected emits nothing, so panels may echo it back."""

    changed = Signal(object)  # int | None

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self._object_id: int | None = None

    @property
    def object_id(self) -> int | None:
        return self._object_id

    def select(self, object_id: int | None) -> None:
        if object_id != self._object_id:
            self._object_id = object_id
            self.changed.emit(object_id)
