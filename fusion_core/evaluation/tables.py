"""Markdown tables of evaluation results: the paper's Table 1 layout, the KITTI AP table and
the tracking metrics.

Each function takes ``{method name: results}``, one row group per method in that order.
"""

from __future__ import annotations

from fusion_core.evaluation.paper_metrics import CRITERIA
from fusion_core.evaluation.results import AP_METRICS, Evaluation
from fusion_core.evaluation.tracking import TrackingScores

AP_TITLES = {"2d": "2D", "bev": "BEV", "3d": "3D", "aos": "AOS"}


def paper_table(evaluations: dict[str, Evaluation], criterion: str) -> str:
    """Table 1: method × class rows, precision / recall / F1 / mean IoU (and the counts)."""
    header = ["Method", "Class", "P", "R", "F1", "mIoU", "TP", "FP", "FN"]
    rows = []
    for method, evaluation in evaluations.items():
        for class_name, m in evaluation.paper_metrics.per_class(criterion):
            rows.append(
                [method, class_name]
                + [f"{value:.3f}" for value in (m.precision, m.recall, m.f1, m.miou)]
                + [str(count) for count in (m.tp, m.fp, m.fn)]
            )
    return _markdown(header, rows)


def ap_table(evaluations: dict[str, Evaluation], grid: str) -> str:
    """KITTI AP (%) on the recall grid ``grid`` "R11" or "R40": method × class rows,
    easy / moderate / hard per metric."""
    header = ["Method", "Class"] + [f"{AP_TITLES[metric]} E / M / H" for metric in AP_METRICS]
    rows = []
    for method, evaluation in evaluations.items():
        for per_class in evaluation.kitti_ap.classes:
            cells = [
                "n/a" if ap is None else " / ".join(f"{v:.2f}" for v in ap.on_grid(grid))
                for _, ap in per_class.by_metric()
            ]
            rows.append([method, per_class.class_name, *cells])
    return _markdown(header, rows)


def evaluation_markdown(
    evaluations: dict[str, Evaluation], ap_evaluations: dict[str, Evaluation] | None = None
) -> str:
    """All tables: Table 1 under each matching criterion, then the AP at 11 and 40 points (of
    ``ap_evaluations`` where given: a fusion's ranked output rather than its decisions)."""
    sections = []
    evaluated = next(iter(evaluations.values())).paper_metrics.criteria
    for criterion in CRITERIA:
        if criterion.name in evaluated:
            sections.append(
                f"### Paper metrics, `{criterion.name}` ({criterion.description})\n\n"
                + paper_table(evaluations, criterion.name)
            )
    for grid, words in (("R11", "11 recall points"), ("R40", "40 recall points")):
        sections.append(
            f"### KITTI AP (%), {words}\n\n" + ap_table(ap_evaluations or evaluations, grid)
        )
    return "\n\n".join(sections) + "\n"


def _markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * len(header)) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def tracking_table(scores: dict[str, dict[str, TrackingScores]]) -> str:
    """Tracking metrics (%, counts as they are) of each method (name → class → scores), a row
    per method and class."""
    header = ["Method", "Class", "HOTA", "DetA", "AssA", "LocA", "MOTA", "MOTP", "IDSW", "Frag"]
    header += ["IDF1", "GT boxes / tracks"]
    rows = []
    for method, by_class in scores.items():
        for name, s in by_class.items():
            percents = (s.hota, s.deta, s.assa, s.loca, s.mota, s.motp)
            rows.append(
                [method, name, *(f"{100 * v:.1f}" for v in percents)]
                + [str(s.id_switches), str(s.fragmentations), f"{100 * s.idf1:.1f}"]
                + [f"{s.gt_boxes} / {s.gt_tracks}"]
            )
    return _markdown(header, rows)
