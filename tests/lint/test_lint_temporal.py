"""Temporal lint on tracking sequence 0001 frames 31–50: each defect planted into the ground
truth (label_02, read through the sequence reader) is found by its rule on the frame planted,
and the untouched ground truth raises no alarm.

The defects, each in its own copy, planted at frame 000041 into every track seen in frames
000040–000042 (9 of the 11, 6 to 61 m away): the box 30 % longer (``size-changes``), turned by
π (``heading-flip``), of another class (``class-flip``), removed (``track-gap``), moved 10 m
(``speed``) or 3 m (``acceleration``); and a parked car's box slid 3 m along its track, its
points untouched (``box-drift``).
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from fusion_core.cli import main
from fusion_core.kitti import SequenceBoxes, write_tracking_file
from fusion_core.lint import LintRule, Severity
from fusion_core.lint.temporal import TrackedBoxes, label_tracks, lint_tracks

#: a parked car of 0001, 6 m away at frame 000041, in 15 of the 20 frames (its points stay put)
TRACK = 5
PLANTED_AT = 10  # the frame position planted (frame 000041)


@pytest.fixture(scope="module")
def truth(tracking_dataset) -> TrackedBoxes:
    return label_tracks(tracking_dataset, tracking_dataset.frame_ids)


def _planted_tracks(tracked: TrackedBoxes) -> list[int]:
    """The tracks with a box in the frame planted and in the frames either side of it."""
    around = [set(tracked.track_ids[t].tolist()) for t in range(PLANTED_AT - 1, PLANTED_AT + 2)]
    return sorted(set.intersection(*around) - {-1})


def _plant(tracked: TrackedBoxes, defect: str, planted=(TRACK,)) -> TrackedBoxes:
    boxes = list(tracked.boxes)
    track_ids = list(tracked.track_ids)
    for t, frame_boxes in enumerate(boxes):
        rows = np.flatnonzero(np.isin(track_ids[t], planted))
        if defect == "slid 3 m":  # every frame, growing along the track
            location = frame_boxes.location.copy()
            location[rows, 0] += 3.0 * t / (len(boxes) - 1)
            boxes[t] = replace(frame_boxes, location=location)
            continue
        if t != PLANTED_AT:
            continue
        names = frame_boxes.class_name.astype("<U16")
        location, dimensions = frame_boxes.location.copy(), frame_boxes.dimensions.copy()
        rotation_y = frame_boxes.rotation_y.copy()
        if defect == "30 % longer":
            dimensions[rows, 2] *= 1.3
        elif defect == "turned by π":
            rotation_y[rows] = (rotation_y[rows] + 2 * np.pi) % (2 * np.pi) - np.pi
        elif defect == "another class":
            names[rows] = "Pedestrian"
        elif defect == "moved 10 m":
            location[rows, 2] += 10.0
        elif defect == "moved 3 m":
            location[rows, 2] += 3.0
        elif defect == "removed":
            track_ids[t] = np.where(np.isin(track_ids[t], planted), -1, track_ids[t])
        boxes[t] = replace(
            frame_boxes,
            class_name=names,
            location=location,
            dimensions=dimensions,
            rotation_y=rotation_y,
        )
    return replace(tracked, boxes=tuple(boxes), track_ids=tuple(track_ids))


PLANTED = {
    "30 % longer": LintRule.SIZE_CHANGES,
    "turned by π": LintRule.HEADING_FLIP,
    "another class": LintRule.CLASS_FLIP,
    "removed": LintRule.TRACK_GAP,
    "moved 10 m": LintRule.SPEED,
    "moved 3 m": LintRule.ACCELERATION,
}


def test_untouched_ground_truth_raises_no_alarm(truth):
    assert len(truth.tracks()) == 11
    assert lint_tracks(truth) == []


@pytest.mark.parametrize("defect", PLANTED)
def test_a_planted_defect_is_found_on_its_frame(truth, defect):
    planted = _planted_tracks(truth)
    assert len(planted) == 9
    findings = lint_tracks(_plant(truth, defect, planted))
    frame = truth.frame_ids[PLANTED_AT + (defect == "removed")]
    t = truth.frame_ids.index(frame)
    found = {int(truth.track_ids[t][f.object_id]): f for f in findings if f.rule is PLANTED[defect]}
    assert sorted(found) == planted, findings
    assert all(f.frame_id == frame and f.severity is not Severity.INFO for f in found.values())
    # nothing alarms elsewhere but what the defect implies of the same boxes
    assert {f.frame_id for f in findings} == {frame}


def test_a_static_cars_drifting_box_is_found(truth):
    findings = lint_tracks(_plant(truth, "slid 3 m"))
    drift = [f for f in findings if f.rule is LintRule.BOX_DRIFT]
    assert len(drift) == 1 and drift[0].severity is Severity.ERROR
    assert dict(drift[0].values)["points_moved_m"] < 1.0
    assert dict(drift[0].values)["box_moved_m"] > 2.5


def test_lint_of_a_sequences_label_file_finds_a_planted_class_flip(
    tracking_dataset, tmp_path, capsys
):
    """``fusion-review lint DATASET --labels label_02/SSSS.txt``: the temporal rules run beside
    the per-frame ones, on the label file given."""
    labels = tracking_dataset.sequence_labels
    rows = np.flatnonzero((labels.track_id == TRACK) & (labels.frame_index == 41))
    names = labels.boxes.class_name.astype("<U16")
    names[rows] = "Pedestrian"
    planted = SequenceBoxes(
        labels.frame_index, labels.track_id, replace(labels.boxes, class_name=names)
    )
    path = write_tracking_file(tmp_path / "0001.txt", planted, with_score=False)
    args = ["lint", str(tracking_dataset.root), "--labels", str(path)]
    assert main([*args, "--json", str(tmp_path / "lint.json")]) == 1  # the flip is an error
    out = capsys.readouterr().out
    assert "class-flip" in out and "000041" in out
    report = json.loads((tmp_path / "lint.json").read_text())
    flips = [f for f in report["findings"] if f["rule"] == "class-flip"]
    assert [(f["frame_id"], f["class_name"]) for f in flips] == [("000041", "Pedestrian")]
    assert report["motion_limits"]["Car"]["speed_mps"] == 70
