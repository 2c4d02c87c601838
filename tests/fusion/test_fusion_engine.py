"""End to end on real frame 000134: YOLOv8n-seg-640 live + the real PointPillars outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fusion_core.config import FusionConfig, with_overrides
from fusion_core.errors import InputFileError
from fusion_core.fusion import fuse
from fusion_core.geometry import project_boxes_to_image
from fusion_core.kitti import KittiDataset
from fusion_core.model import Rule
from fusion_core.runs import FrameRecord
from fusion_core.sources import camera_source, lidar_source


@pytest.fixture(scope="module")
def frame_134(kitti_root, models_dir):
    dataset = KittiDataset(kitti_root / "reduced" / "training")
    frame = dataset.frame("000134")
    detections = camera_source(f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}")(frame)
    boxes = lidar_source(
        f"file3d:zhulf0804={kitti_root / 'detections' / 'pointpillars_zhulf0804'}"
    )(frame)
    return frame, detections, boxes, dataset.labels("000134")


@pytest.fixture(scope="module")
def result(frame_134):
    frame, detections, boxes, _ = frame_134
    return fuse(frame, detections, boxes)


def test_near_car_is_matched_and_sits_on_its_ground_truth(frame_134, result):
    _, detections, boxes, labels = frame_134
    cars = [
        o for o in result.objects if o.class_name == "Car" and o.provenance.rule == Rule.MATCHED
    ]
    truth = labels[labels.class_name == "Car"]
    near = truth[np.argmin(truth.location[:, 2])]
    best = min(cars, key=lambda o: np.linalg.norm(o.box.location[0] - near.location[0]))
    p = best.provenance
    assert np.linalg.norm(best.box.location[0, [0, 2]] - near.location[0, [0, 2]]) < 0.5
    assert p.camera_class == "Car" and p.camera_score == pytest.approx(0.79, abs=0.03)
    assert p.match_distance_m < 2.5 and p.lifted_points > 100
    assert best.score == pytest.approx(1 - (1 - p.camera_score) * (1 - p.lidar_score))
    # a car's 2D box is its 3D box's (PointPillars gives none: the projection, clipped)
    frame = frame_134[0]
    projected = project_boxes_to_image(best.box.array7, frame.calib.P2, frame.image_shape)
    np.testing.assert_allclose(best.box.box2d, projected)


def test_a_class_fusion_leaves_out_is_named_as_written(frame_134):
    frame, detections, boxes, _ = frame_134
    cars_only = with_overrides(FusionConfig(), decisions={"classes": ("Car",)})
    result = fuse(frame, detections, boxes, cars_only)
    unfused = [c for c in result.dropped if "is not fused" in c.reason]
    assert {c.class_name for c in unfused} >= {"Pedestrian", "Cyclist"}
    for candidate in unfused:
        assert candidate.reason == f"class '{candidate.class_name}' is not fused (Car)"


def test_every_input_is_an_object_or_a_dropped_candidate_once(frame_134, result):
    _, detections, boxes, _ = frame_134
    for stream, count, key in (
        ("camera", len(detections), "camera_index"),
        ("lidar", len(boxes), "lidar_index"),
    ):
        used = [getattr(o.provenance, key) for o in result.objects]
        used = [i for i in used if i is not None]
        used += [c.index for c in result.dropped if c.stream == stream]
        assert sorted(used) == list(range(count)), stream
    assert all(c.reason for c in result.dropped)
    assert all(o.provenance.refinement is not None for o in result.objects)


def test_pedestrians_are_confirmed_by_both_sensors(result):
    rules = [o.provenance.rule for o in result.objects if o.class_name == "Pedestrian"]
    assert rules.count(Rule.MATCHED) >= 3


def test_record_round_trip_is_json_safe_and_exact(frame_134, result):
    lidar = frame_134[2]
    text = json.dumps(FrameRecord(result, lidar).to_dict(), allow_nan=False)
    back = FrameRecord.from_dict(json.loads(text))
    assert back.result.frame_id == result.frame_id and back.result.dropped == result.dropped
    assert [o.provenance for o in back.result.objects] == [o.provenance for o in result.objects]
    for boxes, original in ((back.result.boxes(), result.boxes()), (back.lidar, lidar)):
        np.testing.assert_array_equal(boxes.array7, original.array7)
        np.testing.assert_array_equal(boxes.box2d, original.box2d)
        np.testing.assert_array_equal(boxes.score, original.score)
        assert list(boxes.class_name) == list(original.class_name)
    assert back.to_dict() == FrameRecord(result, lidar).to_dict()


def test_a_version_1_record_reads_without_lidar_boxes(result):
    old = FrameRecord(result, None).to_dict()
    assert old["format_version"] == 1 and "lidar" not in old
    assert FrameRecord.from_dict(old).lidar is None


def test_bad_record_names_its_source():
    with pytest.raises(InputFileError, match="frames/000001.json: not a frame record"):
        FrameRecord.from_dict({"frame_id": "000001"}, "frames/000001.json")
    with pytest.raises(InputFileError, match=r"format_version 4, expected one of \(1, 2, 3\)"):
        FrameRecord.from_dict({"format_version": 4}, "frames/000001.json")
