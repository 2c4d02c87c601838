"""Markdown tables of evaluation results: the paper's Table 1 layout and the KITTI AP table.

Each function takes ``{method name: <eval json>}`` (see docs/formats.md, "Evaluation JSON").
"""

from __future__ import annotations

from fusion_core.evaluation.kitti_ap import METRICS
from fusion_core.evaluation.paper_metrics import CRITERIA

AP_COLUMNS = (*METRICS, "aos")
AP_TITLES = {"2d": "2D", "bev": "BEV", "3d": "3D", "aos": "AOS"}


def paper_table(evaluations: dict[str, dict], criterion: str) -> str:
    """Table 1: method × class rows, precision / recall / F1 / mean IoU (and the counts)."""
    header = ["Method", "Class", "P", "R", "F1", "mIoU", "TP", "FP", "FN"]
    rows = []
    for method, evaluation in evaluations.items():
        for class_name, m in evaluation["paper_metrics"][criterion].items():
            rows.append(
                [method, class_name]
                + [f"{m[key]:.3f}" for key in ("precision", "recall", "f1", "miou")]
                + [str(m[key]) for key in ("tp", "fp", "fn")]
            )
    return _markdown(header, rows)


def ap_table(evaluations: dict[str, dict], recall_points: str) -> str:
    """KITTI AP (%) at ``recall_points`` "R11" or "R40": method × class rows, easy / moderate /
    hard per metric."""
    header = ["Method", "Class"] + [f"{AP_TITLES[m]} E / M / H" for m in AP_COLUMNS]
    rows = []
    for method, evaluation in evaluations.items():
        for class_name, per_metric in evaluation["kitti_ap"].items():
            cells = []
            for metric in AP_COLUMNS:
                values = per_metric[metric]
                cells.append(
                    "n/a"
                    if values is None
                    else " / ".join(f"{v:.2f}" for v in values[recall_points])
                )
            rows.append([method, class_name, *cells])
    return _markdown(header, rows)


def evaluation_markdown(evaluations: dict[str, dict]) -> str:
    """All tables: Table 1 under each matching criterion, then the AP at 11 and 40 points."""
    sections = []
    for criterion in CRITERIA:
        if criterion.name in next(iter(evaluations.values()))["paper_metrics"]:
            sections.append(
                f"### Paper metrics, `{criterion.name}` ({criterion.description})\n\n"
                + paper_table(evaluations, criterion.name)
            )
    for points, words in (("R11", "11 recall points"), ("R40", "40 recall points")):
        sections.append(f"### KITTI AP (%), {words}\n\n" + ap_table(evaluations, points))
    return "\n\n".join(sections) + "\n"


def _markdown(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] * len(header)) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)
