"""The paper's metrics (P, R, F1, mIoU) on constructed cases where the answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.evaluation.matching import greedy_match
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.evaluation.paper_metrics import CRITERIA, paper_metrics
from fusion_core.kitti import read_label
from fusion_core.model import Boxes3D


def _car(x=0.0, z=20.0, ry=0.0, score=0.9, box2d=(500, 160, 620, 240), name="Car", occluded=0):
    """A 1.5 × 1.8 × 4.0 m box (h, w, l) on the ground 20 m ahead; length along x for ry = 0."""
    return Boxes3D.create(
        [name],
        [[x, 1.6, z]],
        [[1.5, 1.8, 4.0]],
        [ry],
        score=[score],
        box2d=[box2d],
        occluded=[occluded],
        alpha=[ry],
    )


def _metrics(labels, detections, **kwargs):
    return paper_metrics([frame_overlaps("000000", labels, detections)], **kwargs)


def test_perfect_detections_give_one_everywhere(shared_root):
    labels_dir = shared_root / "kitti" / "training" / "label_2"
    frames = []
    for path in sorted(labels_dir.glob("*.txt")):
        labels = read_label(path)
        dets = labels[np.isin(labels.class_name, ["Car", "Pedestrian", "Cyclist"])]
        frames.append(frame_overlaps(path.stem, labels, dets))
    result = paper_metrics(frames)
    assert result.criteria == tuple(c.name for c in CRITERIA)
    for criterion in result.criteria:
        for class_name in ("Car", "Pedestrian", "Cyclist"):
            m = result.of(criterion, class_name)
            assert m.tp > 0 and m.fp == 0 and m.fn == 0, class_name
            assert m.precision == m.recall == m.f1 == 1.0
            assert m.miou == pytest.approx(1.0)


def test_a_box_shifted_below_the_iou_threshold_is_a_false_positive_and_a_miss():
    # Shifted 1 m along its 4 m length: BEV and 3D IoU = 3 / 5 = 0.6.
    result = _metrics(_car(), _car(x=1.0))
    strict, loose, centre = (
        result.of(name, "Car") for name in ("iou_strict", "iou_loose", "center_2m")
    )
    assert (strict.tp, strict.fp, strict.fn) == (0, 1, 1)
    assert strict.precision == strict.recall == strict.f1 == 0.0
    assert (loose.tp, loose.fp, loose.fn) == (1, 0, 0)
    assert loose.miou == pytest.approx(0.6)
    assert (centre.tp, centre.miou) == (1, pytest.approx(0.6))
    far = _metrics(_car(), _car(x=2.1)).of("center_2m", "Car")
    assert (far.tp, far.fp, far.fn) == (0, 1, 1)


def test_dontcare_and_neighbour_detections_are_not_counted():
    dontcare = Boxes3D.create(
        ["DontCare"], [[-1000, -1000, -1000]], [[-1, -1, -1]], [-10], box2d=[[100, 150, 300, 250]]
    )
    inside = _car(x=-8, box2d=(120, 160, 200, 230))  # all of its 2D box in the DontCare region
    outside = _car(x=8, box2d=(900, 160, 1000, 230))
    labels = Boxes3D.concatenate([_car(), dontcare])
    dets = Boxes3D.concatenate([_car(), inside, outside])
    for criterion in CRITERIA:
        m = _metrics(labels, dets).of(criterion.name, "Car")
        assert (m.tp, m.fp, m.fn) == (1, 1, 0)
    # A detection on a Van is neither a true nor a false positive; one on a truck is a false one.
    van = _metrics(_car(name="Van"), _car()).of("iou_strict", "Car")
    assert (van.tp, van.fp, van.fn) == (0, 0, 0)
    truck = _metrics(_car(name="Truck"), _car()).of("iou_strict", "Car")
    assert (truck.tp, truck.fp, truck.fn) == (0, 1, 0)
    # A heavily occluded car (beyond KITTI's hard limits) is not required, and not an FP if found.
    hidden = _metrics(_car(occluded=3), _car()).of("iou_strict", "Car")
    assert (hidden.tp, hidden.fp, hidden.fn) == (0, 0, 0)
    missed = _metrics(_car(occluded=3), Boxes3D.empty()).of("iou_strict", "Car")
    assert missed.fn == 0


def test_out_of_view_and_low_score_detections_take_no_part():
    behind = Boxes3D.create(["Car"], [[0, 1.6, -20]], [[1.5, 1.8, 4.0]], [0.0], score=[0.9])
    weak = _car(x=10, score=0.2, box2d=(700, 160, 800, 230))
    dets = Boxes3D.concatenate([_car(), behind, weak])
    all_scores = _metrics(_car(), dets).of("iou_strict", "Car")
    assert (all_scores.tp, all_scores.fp) == (1, 1)  # the weak one; not the one behind
    confident = _metrics(_car(), dets, min_score=0.5).of("iou_strict", "Car")
    assert (confident.tp, confident.fp) == (1, 0)


def test_duplicates_the_higher_score_takes_the_object():
    best = _car(x=0.3, score=0.5)  # IoU 3.7 / 4.3 = 0.86
    exact = _car(x=0.0, score=0.4)
    m = _metrics(_car(), Boxes3D.concatenate([exact, best])).of("iou_strict", "Car")
    assert (m.tp, m.fp, m.fn) == (1, 1, 0)
    assert m.miou == pytest.approx(3.7 / 4.3)
    assert m.precision == 0.5 and m.recall == 1.0 and m.f1 == pytest.approx(2 / 3)


def test_greedy_match_prefers_counted_ground_truth_and_best_affinity():
    affinity = np.array([[0.9, 0.8, 0.95], [0.7, 0.0, 0.0]])
    allowed = affinity > 0.5
    match = greedy_match(affinity, allowed, np.array([0.9, 0.8]), np.array([True, True, False]))
    assert match.tolist() == [0, -1]  # det 0 skips the ignored gt 2; det 1 finds gt 0 taken
