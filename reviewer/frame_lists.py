"""A frame's findings against the labels and the candidates fusion dropped, as lists; picking
one shows it in the decision panel (and selects its object, for a finding that has one)."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QListWidget, QListWidgetItem, QWidget

from fusion_core.evaluation.findings import Finding
from fusion_core.model import Candidate


class _ItemList(QListWidget):
    chosen = Signal(object)

    def __init__(self, empty: str, parent: QWidget | None = None):
        super().__init__(parent)
        self._empty = empty
        self.currentItemChanged.connect(self._current_changed)

    def set_items(self, entries: list[tuple[str, object]]) -> None:
        self.blockSignals(True)
        self.clear()
        for text, value in entries:
            item = QListWidgetItem(text)
            item.setData(Qt.ItemDataRole.UserRole, value)
            self.addItem(item)
        if not entries:
            item = QListWidgetItem(self._empty)
            item.setFlags(Qt.ItemFlag.NoItemFlags)
            self.addItem(item)
        self.blockSignals(False)

    def step(self, delta: int) -> None:
        """Choose the entry ``delta`` after (before) the current one, wrapping around."""
        count = sum(
            1 for k in range(self.count()) if self.item(k).flags() != Qt.ItemFlag.NoItemFlags
        )
        if count:
            self.setCurrentRow((self.currentRow() + delta) % count)

    def _current_changed(self, item: QListWidgetItem | None, _previous) -> None:
        if item is not None and item.data(Qt.ItemDataRole.UserRole) is not None:
            self.chosen.emit(item.data(Qt.ItemDataRole.UserRole))


class FindingsList(_ItemList):
    """The frame's findings, most severe first."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__("no findings", parent)

    def set_findings(self, findings: tuple[Finding, ...], has_labels: bool) -> None:
        self._empty = "no findings" if has_labels else "no labels: only rescued / overridden"
        entries = []
        for f in findings:
            target = "label" if f.object_id is None else f"object {f.object_id}"
            entries.append((f"{f.kind.value} · {f.class_name} {f.range_m:.0f} m · {target}", f))
        self.set_items(entries)


class DroppedList(_ItemList):
    """The candidates fusion dropped, with their reasons."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__("nothing dropped", parent)

    def current_candidate(self) -> Candidate | None:
        """The candidate chosen in the list, None when none is."""
        item = self.currentItem()
        return None if item is None else item.data(Qt.ItemDataRole.UserRole)

    def set_candidates(self, candidates: tuple[Candidate, ...]) -> None:
        self.set_items(
            [
                (f"{c.stream} #{c.index} · {c.class_name} {c.score:.2f} · {c.reason}", c)
                for c in candidates
            ]
        )
