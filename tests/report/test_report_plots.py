"""The report's plots: a panel with nothing to show says so, and no warning is printed."""

from __future__ import annotations

import warnings

import cv2

from fusion_core.report.plots import plot_score_histograms


def test_a_class_without_detections_gets_no_empty_legend_warning(tmp_path):
    path = tmp_path / "scores.png"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib's "No artists with labels found" included
        plot_score_histograms({"fused": {"Car": [0.4, 0.7, 0.9]}}, {"matched": [0.7]}, path)
    assert cv2.imread(str(path)) is not None
