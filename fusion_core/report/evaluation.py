"""The report's evaluation: the compare JSON and the plots (score histograms, precision–recall
curves, reliability diagram, F1 by range), and the index's sections of metrics and
calibration."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping
from pathlib import Path

from fusion_core.evaluation import Criterion, FrameOverlaps, evaluate_frames
from fusion_core.evaluation.calibration import Reliability, reliability, scored_outcomes
from fusion_core.evaluation.results import Comparison, write_json
from fusion_core.evaluation.tables import evaluation_markdown
from fusion_core.report import layout
from fusion_core.report.html import link, markdown_to_html, table
from fusion_core.report.metrics import f1_by_range, precision_recall
from fusion_core.report.plots import (
    plot_f1_by_range,
    plot_precision_recall,
    plot_reliability,
    plot_score_histograms,
)
from fusion_core.report.totals import METHODS, REVIEWED, Totals
from fusion_core.runs.folder import RANKED


def write_evaluation(out: Path, totals: Totals, criterion: Criterion) -> Comparison | None:
    """The compare JSON and the plots in ``out``; None when no frame had labels (then only the
    score histograms)."""
    methods = totals.methods
    scores = {m: _scores_by_class(totals.overlaps[m]) for m in methods}
    plot_score_histograms(scores, totals.rule_scores, out / layout.plot("scores"))
    if not totals.overlaps["fused"]:
        return None
    comparison = Comparison(
        baseline=evaluate_frames(totals.overlaps["baseline"]),
        fused=evaluate_frames(totals.overlaps["fused"]),
        reviewed=evaluate_frames(totals.overlaps[REVIEWED]) if REVIEWED in methods else None,
        ranked=evaluate_frames(totals.overlaps[RANKED]),
    )
    write_json(out / layout.SUMMARY, comparison)
    title = f"{criterion.name}: {criterion.description}"
    ranking = ["baseline", RANKED, *methods[len(METHODS) :]]
    plot_precision_recall(
        {m: precision_recall(totals.overlaps[m], criterion) for m in ranking},
        title,
        out / layout.plot("precision_recall"),
    )
    plot_reliability(reliabilities(totals.overlaps), out / layout.plot("reliability"))
    plot_f1_by_range(
        {m: f1_by_range(totals.overlaps[m], criterion) for m in methods},
        title,
        out / layout.plot("f1_by_range"),
    )
    return comparison


def reliabilities(overlaps: Mapping[str, list[FrameOverlaps]]) -> dict[str, Reliability]:
    """The reliability of the LiDAR stream's scores (as the source gave them) and of the fused
    probabilities of the ranking, over every labelled frame (``overlaps`` by method)."""
    return {m: reliability(*scored_outcomes(overlaps[m])) for m in ("baseline", RANKED)}


def metrics_section(comparison: Comparison | None, has_reviews: bool) -> list[str]:
    """The index's metrics: the compare tables of the baseline, the fusion and, where the run
    has reviews, the reviewed labels; or why there are none."""
    if has_reviews:
        body = ["<h2>Baseline (LiDAR stream), fusion and reviewed labels</h2>"]
    else:
        body = ["<h2>Baseline (LiDAR stream) against fusion</h2>"]
    if comparison is None:
        return [*body, "<p>No frame has labels: no evaluation.</p>"]
    body.append(f"<p>Also as JSON: {link(layout.SUMMARY, layout.SUMMARY).markup}.</p>")
    methods = {"baseline": comparison.baseline, "fused": comparison.fused}
    if comparison.reviewed is not None:
        body.append(
            "<p>The reviewed labels are those <code>fusion-review export --format kitti"
            "</code> writes, evaluated over every frame: a frame without a review counts "
            "with its fused objects as they stand.</p>"
        )
        methods[REVIEWED] = comparison.reviewed
    body.append(
        "<p>The paper's metrics count the decisions (<code>fused/</code>); the KITTI AP, the "
        "precision–recall curves and the calibration rank every candidate by its fused "
        "probability (<code>ranked/</code>).</p>"
    )
    body.append(markdown_to_html(evaluation_markdown(methods, comparison.ap_methods())))
    return body


def calibration_section(reliabilities: Mapping[str, Reliability]) -> list[str]:
    """The index's calibration: each score's expected calibration error."""
    rows = [(method, r.count, f"{r.ece:.3f}") for method, r in reliabilities.items()]
    return [
        "<h3>Calibration</h3>",
        "<p>Scores read as probabilities against right (3D IoU ≥ 0.5 / 0.25 / 0.25) and "
        "wrong detections: the LiDAR stream's scores as its source gave them and the fused "
        "probabilities; the reliability diagram is under Plots.</p>",
        table(["scores of", "detections", "expected calibration error"], rows),
    ]


def _scores_by_class(frames: list[FrameOverlaps]) -> dict[str, list[float]]:
    scores: dict[str, list[float]] = defaultdict(list)
    for frame in frames:
        for class_name, score in zip(frame.det.class_name, frame.det.score, strict=True):
            scores[str(class_name)].append(float(score))
    return scores
