"""The typed evaluation results: lookups, and the JSON they write (docs/formats.md)."""

from __future__ import annotations

import pytest

from fusion_core.evaluation import Comparison, evaluate_frames, frame_overlaps
from fusion_core.model import Boxes3D


def _car(x: float, score: float = 0.9) -> Boxes3D:
    """A 1.5 × 1.8 × 4.0 m car 20 m ahead, observation angle unknown (alpha −10)."""
    return Boxes3D.create(
        ["Car"],
        [[x, 1.6, 20.0]],
        [[1.5, 1.8, 4.0]],
        [0.0],
        score=[score],
        box2d=[[500, 160, 620, 240]],
        occluded=[0],
        alpha=[-10.0],
    )


@pytest.fixture(scope="module")
def evaluation():
    labels = Boxes3D.concatenate([_car(0.0), _car(10.0)])
    detections = Boxes3D.concatenate([_car(0.0), _car(-10.0, score=0.3)])
    return evaluate_frames([frame_overlaps("000000", labels, detections)], min_score=0.1)


def test_json_keeps_the_documented_layout(evaluation):
    document = Comparison(evaluation, evaluation).to_json()
    assert list(document) == ["baseline", "fused"]
    written = document["fused"]
    assert list(written) == ["kitti_ap", "paper_metrics", "paper_metrics_min_score"]
    assert list(written["kitti_ap"]) == ["Car", "Pedestrian", "Cyclist"]
    car_ap = written["kitti_ap"]["Car"]
    assert list(car_ap) == ["2d", "bev", "3d", "aos"] and car_ap["aos"] is None  # alpha −10
    assert list(car_ap["3d"]) == ["R11", "R40"]
    assert car_ap["3d"]["R40"] == list(evaluation.kitti_ap.of("Car").ap_3d.r40)
    assert list(written["paper_metrics"]) == ["iou_strict", "iou_loose", "center_2m"]
    car = written["paper_metrics"]["iou_strict"]["Car"]
    assert list(car) == ["precision", "recall", "f1", "miou", "tp", "fp", "fn"]
    assert (car["tp"], car["fp"], car["fn"]) == (1, 1, 1)
    assert car["f1"] == evaluation.paper_metrics.of("iou_strict", "Car").f1 == 0.5
    assert written["paper_metrics_min_score"] == 0.1


def test_lookups_name_what_was_not_evaluated(evaluation):
    assert [c for c, _ in evaluation.paper_metrics.per_class("center_2m")] == [
        "Car",
        "Pedestrian",
        "Cyclist",
    ]
    with pytest.raises(KeyError, match="Truck"):
        evaluation.paper_metrics.of("iou_strict", "Truck")
    with pytest.raises(KeyError, match="iou_tight"):
        evaluation.paper_metrics.per_class("iou_tight")
    with pytest.raises(KeyError, match="Truck"):
        evaluation.kitti_ap.of("Truck")
    with pytest.raises(ValueError, match="R20"):
        evaluation.kitti_ap.of("Car").ap_2d.on_grid("R20")
