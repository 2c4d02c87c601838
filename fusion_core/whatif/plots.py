"""The what-if's pictures as PNG files (matplotlib's object API on the Agg canvas, no pyplot).

:func:`plot_heat_map`: F1 over two swept keys, one panel per criterion and class; where more
keys were swept, a cell shows the best F1 over their values. :func:`plot_surface`: F1 along one
swept key, one panel per criterion, a line per class.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fusion_core.io_utils import atomic_write_bytes
from fusion_core.whatif.sweep import WhatIf


def heat_map_name(key_x: str, key_y: str) -> str:
    """The file name of the heat map of two swept keys."""
    return f"heatmap_{key_x}__{key_y}.png"


def plot_heat_map(what_if: WhatIf, key_x: str, key_y: str, path: Path) -> Path:
    """F1 of each (value of ``key_x``, value of ``key_y``) cell, best over the other keys."""
    xs = _distinct(what_if, key_x)
    ys = _distinct(what_if, key_y)
    first = what_if.metrics[0]
    rows, columns = len(first.criteria), len(first.classes)
    figure = Figure(
        figsize=(1.2 + 0.55 * len(xs) * columns, 1.0 + 0.45 * len(ys) * rows + 0.4 * rows),
        dpi=100,
        layout="constrained",
    )
    FigureCanvasAgg(figure)
    axes = np.array(figure.subplots(rows, columns, squeeze=False))
    for r, criterion in enumerate(first.criteria):
        for c, class_name in enumerate(first.classes):
            f1 = np.full((len(ys), len(xs)), np.nan)
            for setting, metrics in zip(what_if.settings, what_if.metrics, strict=True):
                i = ys.index(setting.values[key_y])
                j = xs.index(setting.values[key_x])
                value = metrics.of(criterion, class_name).f1
                f1[i, j] = value if np.isnan(f1[i, j]) else max(f1[i, j], value)
            ax = axes[r, c]
            ax.imshow(f1, vmin=0, vmax=1, cmap="viridis", origin="lower", aspect="auto")
            for (i, j), value in np.ndenumerate(f1):
                ax.text(j, i, f"{value:.2f}", ha="center", va="center", fontsize=6, color="w")
            ax.set_xticks(range(len(xs)), [_label(v) for v in xs], fontsize=6, rotation=90)
            ax.set_yticks(range(len(ys)), [_label(v) for v in ys], fontsize=6)
            ax.set_title(f"F1 {class_name}, {criterion}", fontsize=8)
            ax.set_xlabel(key_x, fontsize=7)
            ax.set_ylabel(key_y, fontsize=7)
    return _save(figure, path)


def plot_surface(what_if: WhatIf, key: str, path: Path) -> Path:
    """F1 along ``key`` (best over the other keys), a panel per criterion, a line per class;
    the run's own value marked."""
    values = _distinct(what_if, key)
    first = what_if.metrics[0]
    width_in = 3.4 * len(first.criteria)
    figure = Figure(figsize=(width_in, 2.8), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.subplots(1, len(first.criteria), squeeze=False)[0]
    # fixed margins (inches for the F1 axis's ticks and label): a report draws a dozen of these,
    # and a constrained layout would draw each twice
    figure.subplots_adjust(left=0.55 / width_in, right=1 - 0.12 / width_in, bottom=0.17, top=0.9)
    positions = range(len(values))
    own = None if what_if.own is None else what_if.settings[what_if.own].values[key]
    for ax, criterion in zip(axes, first.criteria, strict=True):
        for class_name in first.classes:
            best = [
                max(
                    m.of(criterion, class_name).f1
                    for s, m in zip(what_if.settings, what_if.metrics, strict=True)
                    if s.values[key] == value
                )
                for value in values
            ]
            ax.plot(positions, best, marker="o", label=class_name)
        if own is not None:
            ax.axvline(values.index(own), color="#555555", linestyle=":", label="run")
        ax.set_xticks(positions, [_label(v) for v in values], fontsize=7)
        ax.set(title=criterion, xlabel=key, ylabel="F1", ylim=(0, 1.05))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return _save(figure, path)


def _distinct(what_if: WhatIf, key: str) -> list:
    """The values ``key`` takes in the grid, in grid order."""
    values: list = []
    for setting in what_if.settings:
        if setting.values[key] not in values:
            values.append(setting.values[key])
    return values


def _label(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _save(figure: Figure, path: Path) -> Path:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return atomic_write_bytes(path, buffer.getvalue())
