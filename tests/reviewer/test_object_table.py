"""The object table's sorting, as a click on a column's header sorts it: by lint the most severe
first, by match distance the unmatched last."""

from __future__ import annotations

from PySide6.QtCore import Qt

from fusion_core.lint.findings import LintFinding, LintRule, Severity
from reviewer.frame_source import ObjectRow
from reviewer.object_table import HEADERS, ID_ROLE, ObjectFilter, ObjectTableModel


def _finding(severity: Severity, rule: LintRule) -> LintFinding:
    return LintFinding("000008", "object", 0, "Car", rule, severity, "a finding", ())


def _sorted_ids(rows: tuple[ObjectRow, ...], column: str, order: Qt.SortOrder) -> list[int]:
    model = ObjectTableModel()
    model.set_rows(rows, 2.5)
    shown = ObjectFilter()
    shown.setSourceModel(model)
    shown.sort(HEADERS.index(column), order)
    return [shown.index(k, 0).data(ID_ROLE) for k in range(shown.rowCount())]


def test_sorting_by_lint_puts_errors_first_then_warnings_then_the_clean(qtbot):
    rules = list(LintRule)
    rows = tuple(
        ObjectRow(object_id, "Car", 0.9, "matched", distance, 10, 20, "unreviewed", lint)
        for object_id, distance, lint in (
            (0, 1.0, ()),
            (1, 1.0, (_finding(Severity.WARNING, rules[1]),)),
            (2, None, (_finding(Severity.ERROR, rules[0]),)),
            (3, 2.0, ()),
            (4, 0.5, (_finding(Severity.ERROR, rules[2]),)),
            (5, 1.5, (_finding(Severity.WARNING, rules[0]),)),
        )
    )
    ascending = _sorted_ids(rows, "lint", Qt.SortOrder.AscendingOrder)
    assert set(ascending[:2]) == {2, 4} and set(ascending[2:4]) == {1, 5}
    assert set(ascending[4:]) == {0, 3}
    assert _sorted_ids(rows, "lint", Qt.SortOrder.DescendingOrder)[:2] in ([0, 3], [3, 0])
    by_distance = _sorted_ids(rows, "match m", Qt.SortOrder.AscendingOrder)
    assert by_distance[0] == 4 and by_distance[-1] == 2  # the unmatched one last
