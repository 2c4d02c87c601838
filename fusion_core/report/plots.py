"""The report's plots as PNG files (matplotlib's object API on the Agg canvas, no pyplot)."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fusion_core.evaluation.calibration import Reliability
from fusion_core.evaluation.rules import EVALUATED_CLASSES
from fusion_core.io_utils import atomic_write_bytes
from fusion_core.report.metrics import RANGE_BANDS_M, F1ByRange, PrecisionRecall

METHOD_COLOURS = {
    "baseline": "#7f7f7f",
    "fused": "#1f77b4",
    "ranked": "#17becf",
    "reviewed": "#2ca02c",
}
RULE_COLOURS = {
    "matched": "#2ca02c",
    "rescued": "#ff7f0e",
    "override-cluster": "#d62728",
    "override-prior": "#9467bd",
}


def plot_precision_recall(
    curves: Mapping[str, Mapping[str, PrecisionRecall]], title: str, path: Path
) -> Path:
    """``curves``: ``{method: metrics.precision_recall(...)}``; one panel per class."""
    figure, axes = _figure(len(EVALUATED_CLASSES))
    for ax, class_name in zip(axes, EVALUATED_CLASSES, strict=True):
        for method, per_class in curves.items():
            curve = per_class.get(class_name)
            if curve and curve.recall:
                ax.plot(
                    curve.recall,
                    curve.precision,
                    marker=".",
                    label=method,
                    color=METHOD_COLOURS.get(method),
                )
        ax.set(
            title=class_name, xlabel="recall", ylabel="precision", xlim=(0, 1.02), ylim=(0, 1.02)
        )
        ax.grid(alpha=0.3)
        _legend(ax, "lower left", 8)
    figure.suptitle(title)
    return _save(figure, path)


def plot_reliability(reliabilities: Mapping[str, Reliability], path: Path) -> Path:
    """The reliability diagram: the fraction of right detections against the mean score in each
    score bin, one line per method (``{method: Reliability}``), the diagonal a calibrated
    score; the legend gives each method's expected calibration error."""
    figure, (ax,) = _figure(1)
    ax.plot([0, 1], [0, 1], color="#cccccc", linestyle="--", label="calibrated")
    for method, r in reliabilities.items():
        ax.plot(
            r.mean_score,
            r.fraction_right,
            marker="o",
            color=METHOD_COLOURS.get(method),
            label=f"{method} (ECE {r.ece:.3f}, {r.count} detections)",
        )
    ax.set(xlabel="score", ylabel="fraction right", xlim=(0, 1), ylim=(0, 1.02))
    ax.set_title("Reliability (3D IoU ≥ 0.5 / 0.25 / 0.25)")
    ax.grid(alpha=0.3)
    _legend(ax, "upper left", 6)
    return _save(figure, path)


def plot_score_histograms(
    scores: Mapping[str, Mapping[str, Sequence[float]]],
    rule_scores: Mapping[str, Sequence[float]],
    path: Path,
) -> Path:
    """``scores``: ``{method: {class: scores}}``, one panel per class; a last panel stacks the
    fused scores by rule (``rule_scores``: ``{rule: scores}``)."""
    figure, axes = _figure(len(EVALUATED_CLASSES) + 1)
    bins = [i / 20 for i in range(21)]
    for ax, class_name in zip(axes, EVALUATED_CLASSES, strict=False):
        for method, per_class in scores.items():
            values = per_class.get(class_name, [])
            if values:
                ax.hist(
                    values,
                    bins=bins,
                    histtype="step",
                    linewidth=1.5,
                    label=method,
                    color=METHOD_COLOURS.get(method),
                )
        ax.set(title=class_name, xlabel="score", ylabel="detections")
        _legend(ax, "upper left", 8)
    ax = axes[-1]
    rules = [r for r, v in rule_scores.items() if v]
    if rules:
        ax.hist(
            [rule_scores[r] for r in rules],
            bins=bins,
            stacked=True,
            label=rules,
            color=[RULE_COLOURS.get(r, "#17becf") for r in rules],
        )
        _legend(ax, "upper left", 8)
    ax.set(title="fused, by rule", xlabel="score", ylabel="objects")
    return _save(figure, path)


def plot_f1_by_range(
    results: Mapping[str, Mapping[str, F1ByRange]], title: str, path: Path
) -> Path:
    """``results``: ``{method: metrics.f1_by_range(...)}``; one panel per class."""
    figure, axes = _figure(len(EVALUATED_CLASSES))
    centres = [(near + far) / 2 for near, far in RANGE_BANDS_M]
    names = [f"{near:g}–{far:g}" for near, far in RANGE_BANDS_M]
    for ax, class_name in zip(axes, EVALUATED_CLASSES, strict=True):
        labels = None
        for method, per_class in results.items():
            if class_name in per_class:
                ax.plot(
                    centres,
                    per_class[class_name].f1,
                    marker="o",
                    label=method,
                    color=METHOD_COLOURS.get(method),
                )
                labels = per_class[class_name].labels
        if labels is not None:
            for x, n in zip(centres, labels, strict=True):
                ax.annotate(f"n={n}", (x, 0.02), ha="center", fontsize=7, color="#555555")
        ax.set(title=class_name, xlabel="distance from the camera, m", ylabel="F1", ylim=(0, 1.05))
        ax.set_xticks(centres, names, fontsize=7)
        ax.grid(alpha=0.3)
        _legend(ax, "upper right", 8)
    figure.suptitle(title)
    return _save(figure, path)


def _legend(ax, loc: str, fontsize: int) -> None:
    """The panel's legend; "nothing to show" in its middle where it has no labelled line."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc=loc, fontsize=fontsize)
    else:
        ax.text(0.5, 0.5, "nothing to show", ha="center", va="center", transform=ax.transAxes)


def _figure(panels: int):
    figure = Figure(figsize=(3.6 * panels, 3.2), dpi=100, layout="constrained")
    FigureCanvasAgg(figure)
    return figure, list(figure.subplots(1, panels, squeeze=False)[0])


def _save(figure: Figure, path: Path) -> Path:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return atomic_write_bytes(path, buffer.getvalue())
