"""Label QA on the shared KITTI frames: defects planted into a copy of the ground truth are each
found, and the untouched ground truth raises few alarms.

Each defect is planted into every label it suits, one defect per copy of the label folder (the
copy holds only the frames planted in): a label moved up 1 m, its class swapped (Car ⇄
Pedestrian), its box rotated by 90° and its box shrunk to half. The labels planted are the
fully visible ones (occlusion 0, truncation at most 0.15) within the range where the sensor
returns reliably; the rotation only where the object is well observed (a long side seen: the
heading rule's own condition), since an object seen end-on cannot show which way it points.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fusion_core.config import FusionConfig
from fusion_core.fusion.priors import load_class_priors
from fusion_core.kitti import read_label, write_label
from fusion_core.lint import DEFAULT_THRESHOLDS, FrameScene, LintRule, Severity, lint_labels
from fusion_core.lint.heading import observed_axis
from fusion_core.model import Boxes3D

#: the rules that can see each defect
FINDS = {
    "moved up 1 m": {LintRule.OFF_GROUND},
    "class swapped": {LintRule.SIZE_PRIOR},
    "rotated 90°": {LintRule.HEADING, LintRule.FEW_POINTS},
    "shrunk to half": {LintRule.SIZE_PRIOR, LintRule.FEW_POINTS},
}


def _eligible(labels: Boxes3D) -> np.ndarray:
    """(N,) bool: fully visible Cars and Pedestrians within the sensor's reliable range."""
    in_range = np.hypot(labels.location[:, 0], labels.location[:, 2])
    return (
        np.isin(labels.class_name, ("Car", "Pedestrian"))
        & (labels.occluded == 0)
        & (labels.truncated <= 0.15)
        & (in_range <= DEFAULT_THRESHOLDS.return_range_m)
    )


def _planted(defect: str, labels: Boxes3D, rows: np.ndarray) -> Boxes3D:
    location, dimensions = labels.location.copy(), labels.dimensions.copy()
    rotation_y, names = labels.rotation_y.copy(), labels.class_name.astype("<U16")
    if defect == "moved up 1 m":
        location[rows, 1] -= 1.0  # rect y points down
    elif defect == "class swapped":
        names[rows] = np.where(names[rows] == "Car", "Pedestrian", "Car")
    elif defect == "rotated 90°":
        rotation_y[rows] = (rotation_y[rows] + np.pi / 2 + np.pi) % (2 * np.pi) - np.pi
    else:
        dimensions[rows] /= 2
    return replace(
        labels, class_name=names, location=location, dimensions=dimensions, rotation_y=rotation_y
    )


def _well_observed(kitti_dataset, frame_id: str, labels: Boxes3D, rows: np.ndarray) -> np.ndarray:
    config = FusionConfig()
    scene = FrameScene(
        kitti_dataset.frame(frame_id), None, config.lifting, load_class_priors(config.class_priors)
    )
    observed = [
        observed_axis(scene, labels.array7[r], str(labels.class_name[r]), DEFAULT_THRESHOLDS)
        for r in rows
    ]
    return rows[[o is not None for o in observed]]


def plant(defect: str, kitti_dataset, out: Path) -> list[tuple[str, int]]:
    """Write the labels with ``defect`` planted into ``out`` (only the frames planted in);
    the (frame id, row) of every planted label."""
    planted = []
    for frame_id in kitti_dataset.frame_ids:
        labels = read_label(kitti_dataset.label_path(frame_id))
        rows = np.flatnonzero(_eligible(labels))
        if defect == "rotated 90°":
            rows = rows[labels.class_name[rows] == "Car"]
            rows = _well_observed(kitti_dataset, frame_id, labels, rows)
        if len(rows):
            write_label(out / f"{frame_id}.txt", _planted(defect, labels, rows))
            planted += [(frame_id, int(r)) for r in rows]
    return planted


@pytest.mark.parametrize("defect", list(FINDS))
def test_lint_finds_every_planted_defect(defect, kitti_root, kitti_dataset, tmp_path):
    planted = plant(defect, kitti_dataset, tmp_path)
    assert len(planted) >= 3, "the shared frames hold labels to plant into"
    report = lint_labels(kitti_root, tmp_path)
    found = {
        (f.frame_id, f.object_id)
        for f in report.findings
        if f.severity.rank >= Severity.WARNING.rank and f.rule in FINDS[defect]
    }
    assert [label for label in planted if label not in found] == []


def test_untouched_ground_truth_raises_few_alarms(kitti_root):
    """Label QA on KITTI's own labels: at most one label in ten draws a warning or an error
    (they are not flawless: docs/lint.md lists what is found), and the report says what it
    linted."""
    report = lint_labels(kitti_root, kitti_root / "training" / "label_2")
    ((subject, count),) = report.linted
    assert subject == "label" and count > 100
    assert len(report.frame_ids) == 33
    alarmed = {(f.frame_id, f.object_id) for f in report.findings if f.severity.rank >= 1}
    assert len(alarmed) <= count / 10
    assert report.count() == sum(f.severity.rank >= 1 for f in report.findings)
