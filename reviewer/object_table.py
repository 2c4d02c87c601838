"""The object table: one row per label of the frame, sortable, filtered by class, rule, score
and review state (a :class:`QSortFilterProxyModel` over an item model of
:class:`~reviewer.frame_source.ObjectRow`)."""

from __future__ import annotations

from PySide6.QtCore import (
    QItemSelectionModel,
    QModelIndex,
    QSortFilterProxyModel,
    Qt,
    Signal,
)
from PySide6.QtGui import QBrush, QColor, QStandardItem, QStandardItemModel
from PySide6.QtWidgets import (
    QAbstractItemView,
    QComboBox,
    QDoubleSpinBox,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QTableView,
    QVBoxLayout,
    QWidget,
)

from fusion_core.lint import Severity
from reviewer.frame_source import ObjectRow

ANY = "any"
SORT_ROLE = Qt.ItemDataRole.UserRole
ID_ROLE = Qt.ItemDataRole.UserRole + 1
HEADERS = ("id", "class", "score", "rule", "match m", "lifted", "in box", "review", "lint")
HEADER_TIPS = {
    "match m": "camera–LiDAR centre distance / match_distance_m ({} m)",
    "lifted": "LiDAR points inside the camera mask",
    "in box": "scan points inside the box as it stands",
    "lint": "what `fusion-review lint` finds wrong with the box as it stands (select the row: "
    "the details panel lists it)",
}
#: the columns of words (left-aligned; the others are numbers)
TEXT_COLUMNS = ("class", "rule", "review", "lint")
#: the colour of a lint flag by its worst severity
LINT_COLOURS = {Severity.ERROR: QColor(200, 30, 30), Severity.WARNING: QColor(200, 120, 0)}
NEAR_THRESHOLD = 0.8  # a match distance above this fraction of the threshold is shown amber
LINT_SORT_OFFSET = 100  # makes the lint column's sort key, minus a severity's rank, positive


class ObjectTableModel(QStandardItemModel):
    """The rows of one frame, each cell's text, sort key, object id, alignment, colour and tip
    held by Qt, so that painting and sizing the table calls no Python (a drive played repaints
    it every frame); the match distance column reads ``distance / threshold``."""

    def __init__(self, parent=None):
        super().__init__(0, len(HEADERS), parent)
        self.setHorizontalHeaderLabels(HEADERS)
        self._rows: tuple[ObjectRow, ...] = ()

    def set_rows(self, rows: tuple[ObjectRow, ...], match_threshold_m: float) -> None:
        """Show ``rows``: one reset of the model (its views and proxies told once, not of
        each row)."""
        self.beginResetModel()
        self.blockSignals(True)
        self.setRowCount(0)
        for row in rows:
            self.appendRow([_cell(row, column, match_threshold_m) for column in HEADERS])
        for section, column in enumerate(HEADERS):
            if column in HEADER_TIPS:
                tip = HEADER_TIPS[column].format(match_threshold_m)
                self.setHeaderData(
                    section, Qt.Orientation.Horizontal, tip, Qt.ItemDataRole.ToolTipRole
                )
        self.blockSignals(False)
        self._rows = rows
        self.endResetModel()

    def row_data(self, row: int) -> ObjectRow:
        return self._rows[row]


def _cell(row: ObjectRow, column: str, threshold_m: float) -> QStandardItem:
    """The table's cell of ``row`` in ``column``."""
    item = QStandardItem(_text(row, column, threshold_m))
    item.setData(_sort_key(row, column), SORT_ROLE)
    item.setData(row.object_id, ID_ROLE)
    if column not in TEXT_COLUMNS:
        item.setTextAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
    if column == "lint":
        if row.lint_detail:
            item.setToolTip(row.lint_detail)
        if row.lint_severity:
            item.setForeground(QBrush(LINT_COLOURS[row.lint_severity]))
    distance = row.match_distance_m
    if column == "match m" and distance is not None and distance > NEAR_THRESHOLD * threshold_m:
        item.setForeground(QBrush(QColor(200, 120, 0)))
    return item


def _text(row: ObjectRow, column: str, threshold_m: float) -> str:
    if column == "match m":
        if row.match_distance_m is None:
            return "—"
        return f"{row.match_distance_m:.2f} / {threshold_m:.1f}"
    if column == "score":
        return f"{row.score:.2f}"
    if column == "lint":
        return row.lint_flag
    return str(_sort_key(row, column))


def _sort_key(row: ObjectRow, column: str):
    """The value ``column`` sorts ``row`` by: a number or a string, which Qt compares (it
    cannot compare tuples); lint, the most severe first, then by its flag."""
    if column == "lint":
        severity = -row.lint_severity.rank if row.lint_severity else 1
        return f"{severity + LINT_SORT_OFFSET:03d} {row.lint_flag}"
    return {
        "id": row.object_id,
        "class": row.class_name,
        "score": row.score,
        "rule": row.rule,
        "match m": float("inf") if row.match_distance_m is None else row.match_distance_m,
        "lifted": row.lifted_points,
        "in box": row.points_in_box,
        "review": row.state,
    }[column]


class ObjectFilter(QSortFilterProxyModel):
    """Rows of the chosen class, rule and review state (:data:`ANY`: all) scored at least
    ``min_score``."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.class_name = self.rule = self.state = ANY
        self.min_score = 0.0
        self.setSortRole(SORT_ROLE)

    def set_filter(self, class_name: str, rule: str, state: str, min_score: float) -> None:
        self.beginFilterChange()
        self.class_name, self.rule, self.state, self.min_score = class_name, rule, state, min_score
        self.endFilterChange(QSortFilterProxyModel.Direction.Rows)

    def filterAcceptsRow(self, source_row: int, source_parent: QModelIndex) -> bool:
        row = self.sourceModel().row_data(source_row)
        return (
            self.class_name in (ANY, row.class_name)
            and self.rule in (ANY, row.rule)
            and self.state in (ANY, row.state)
            and row.score >= self.min_score
        )


class ObjectTable(QWidget):
    """The filter bar over the sortable table; emits :attr:`picked` with the object id."""

    picked = Signal(object)  # object id | None
    chosen = Signal(object)  # frozenset of the object ids selected together (Ctrl-, Shift-click)

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.model = ObjectTableModel(self)
        self.proxy = ObjectFilter(self)
        self.proxy.setSourceModel(self.model)
        self.view = QTableView()
        self.view.setModel(self.proxy)
        self.view.setSortingEnabled(True)
        self.view.sortByColumn(0, Qt.SortOrder.AscendingOrder)
        self.view.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.view.setSelectionMode(QAbstractItemView.SelectionMode.ExtendedSelection)
        self.view.setEditTriggers(QAbstractItemView.EditTrigger.NoEditTriggers)
        self.view.verticalHeader().hide()
        self.view.verticalHeader().setDefaultSectionSize(20)
        header = self.view.horizontalHeader()
        header.setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)
        # the lint flag takes what is left, elided: the table is never wider than its panel
        header.setSectionResizeMode(HEADERS.index("lint"), QHeaderView.ResizeMode.Stretch)
        header.setMinimumSectionSize(24)
        self.view.setTextElideMode(Qt.TextElideMode.ElideRight)
        self.view.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.class_box, self.rule_box, self.state_box = QComboBox(), QComboBox(), QComboBox()
        self.min_score = QDoubleSpinBox()
        self.min_score.setRange(0.0, 1.0)
        self.min_score.setSingleStep(0.05)
        self.min_score.setPrefix("score ≥ ")
        bar = QHBoxLayout()
        bar.setContentsMargins(0, 0, 0, 0)
        bar.addWidget(QLabel("Filter:"))
        for box in (self.class_box, self.rule_box, self.state_box):
            box.setSizeAdjustPolicy(QComboBox.SizeAdjustPolicy.AdjustToContents)
            bar.addWidget(box)
            box.currentTextChanged.connect(self._filter_changed)
        bar.addWidget(self.min_score)
        bar.addStretch(1)
        self.min_score.valueChanged.connect(self._filter_changed)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addLayout(bar)
        layout.addWidget(self.view, 1)
        self.view.selectionModel().selectionChanged.connect(self._selection_changed)
        self.view.selectionModel().currentRowChanged.connect(self._current_changed)
        self._set_choices(())

    def set_rows(self, rows: tuple[ObjectRow, ...], match_threshold_m: float) -> None:
        self.view.selectionModel().blockSignals(True)
        self.model.set_rows(rows, match_threshold_m)
        self.view.selectionModel().blockSignals(False)
        self._set_choices(rows)

    def current_filter(self) -> tuple[str, str, str, float]:
        """(class, rule, review state, least score) the table shows (:data:`ANY`: all)."""
        proxy = self.proxy
        return proxy.class_name, proxy.rule, proxy.state, proxy.min_score

    def select(self, object_id: int | None, together: frozenset[int] = frozenset()) -> None:
        """Show ``object_id`` selected, with the objects ``together`` (no signal back)."""
        selection = self.view.selectionModel()
        index = self._proxy_index(object_id)
        shown = {i.data(ID_ROLE) for i in selection.selectedRows()}
        current = selection.currentIndex()
        if (
            index is not None
            and current.isValid()
            and index.row() == current.row()
            and together <= shown
        ):
            return  # as the table shows it already (a click in it, still going on)
        selection.blockSignals(True)
        rows = QItemSelectionModel.SelectionFlag.Rows
        if index is None:
            selection.clearSelection()
            selection.setCurrentIndex(QModelIndex(), QItemSelectionModel.SelectionFlag.Clear)
        else:
            selection.setCurrentIndex(
                index, QItemSelectionModel.SelectionFlag.ClearAndSelect | rows
            )
            for other in together - {object_id}:
                other_index = self._proxy_index(other)
                if other_index is not None:
                    selection.select(other_index, QItemSelectionModel.SelectionFlag.Select | rows)
            self.view.scrollTo(index)
        selection.blockSignals(False)
        self.view.viewport().update()

    def selected_id(self) -> int | None:
        index = self.view.selectionModel().currentIndex()
        return index.data(ID_ROLE) if index.isValid() else None

    def _proxy_index(self, object_id: int | None) -> QModelIndex | None:
        for row in range(self.proxy.rowCount()):
            index = self.proxy.index(row, 0)
            if index.data(ID_ROLE) == object_id:
                return index
        return None

    def _set_choices(self, rows: tuple[ObjectRow, ...]) -> None:
        choices = (
            (self.class_box, "class", sorted({r.class_name for r in rows})),
            (self.rule_box, "rule", sorted({r.rule for r in rows})),
            (self.state_box, "review", sorted({r.state for r in rows})),
        )
        for box, name, values in choices:
            current = box.currentData()
            box.blockSignals(True)
            box.clear()
            box.addItem(f"{name}: {ANY}", ANY)
            for value in values:
                box.addItem(value, value)
            position = box.findData(current)
            box.setCurrentIndex(max(position, 0))
            box.blockSignals(False)
        self._filter_changed()

    def _filter_changed(self, *_args) -> None:
        self.proxy.set_filter(
            self.class_box.currentData() or ANY,
            self.rule_box.currentData() or ANY,
            self.state_box.currentData() or ANY,
            self.min_score.value(),
        )

    def _selection_changed(self, *_args) -> None:
        rows = self.view.selectionModel().selectedRows()
        self.chosen.emit(frozenset(index.data(ID_ROLE) for index in rows))

    def _current_changed(self, current: QModelIndex, _previous: QModelIndex) -> None:
        self.picked.emit(current.data(ID_ROLE) if current.isValid() else None)
