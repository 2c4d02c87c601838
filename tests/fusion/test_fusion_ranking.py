"""The ranking of every candidate by fused probability, on real frames: 000134 (YOLOv8n-seg-640
live + the real PointPillars outputs) and val frame 000006 (+ Point-GNN, calibrated)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from fusion_core.config import FusionConfig, load_config
from fusion_core.errors import ConfigError
from fusion_core.fusion import FrameFusion, decisions, fuse
from fusion_core.fusion.engine import decide
from fusion_core.fusion.probability import load_rates, posterior, unconfirmed_probability
from fusion_core.fusion.recorded import capture
from fusion_core.model import Boxes3D, FusionResult, Rule
from fusion_core.runs import FrameRecord
from fusion_core.sources import camera_source, lidar_source

PROJECT = __import__("pathlib").Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def yolo(models_dir):
    return camera_source(f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}")


@pytest.fixture(scope="module")
def inputs_134(frame134, kitti_root, yolo):
    boxes = lidar_source(
        f"file3d:zhulf0804={kitti_root / 'detections' / 'pointpillars_zhulf0804'}"
    )(frame134)
    return frame134, yolo(frame134), boxes


@pytest.fixture(scope="module")
def inputs_pointgnn(kitti_dataset, kitti_root, yolo):
    frame = kitti_dataset.frame("000006")
    boxes = lidar_source(f"file3d:{kitti_root / 'detections' / 'pointgnn_car_val'}")(frame)
    return frame, yolo(frame), boxes, load_config(PROJECT / "resources/configs/pointgnn.toml")


@pytest.fixture(scope="module")
def results(inputs_134, inputs_pointgnn):
    frame, detections, boxes = inputs_134
    g_frame, g_detections, g_boxes, g_config = inputs_pointgnn
    return {
        "000134": fuse(frame, detections, boxes),
        "000006": fuse(g_frame, g_detections, g_boxes, g_config),
    }


def _same_box(a: Boxes3D, b: Boxes3D) -> None:
    for f in fields(Boxes3D):
        if f.name != "score":
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), f.name)


@pytest.mark.parametrize("frame_id", ["000134", "000006"])
def test_ranking_holds_every_decision_with_its_box(results, frame_id):
    result = results[frame_id]
    kept = {r.object_id: r for r in result.ranked if r.object_id is not None}
    assert sorted(kept) == [o.object_id for o in result.objects]
    for obj in result.objects:
        _same_box(kept[obj.object_id].box, obj.box)
    assert len(result.ranked) > len(result.objects)  # the dropped candidates too
    probabilities = [r.probability for r in result.ranked]
    assert probabilities == sorted(probabilities, reverse=True)
    assert all(0 <= p <= 1 for p in probabilities)


def test_every_fused_lidar_box_is_ranked_once(results, inputs_134):
    lidar = [r.lidar_index for r in results["000134"].ranked if r.lidar_index is not None]
    assert sorted(lidar) == list(range(len(inputs_134[2])))


def test_a_matched_pair_outranks_its_lidar_box_left_unmatched_where_the_camera_could_see_it(
    results, inputs_134
):
    frame, detections, boxes = inputs_134
    pair = max(
        (o for o in results["000134"].objects if o.provenance.rule == Rule.MATCHED),
        key=lambda o: o.box.box2d[0, 3] - o.box.box2d[0, 1],  # the tallest: plainly in view
    )
    p = pair.provenance
    others = np.array([i for i in range(len(detections)) if i != p.camera_index])
    alone = fuse(frame, detections[others], boxes)
    (entry,) = [r for r in alone.ranked if r.lidar_index == p.lidar_index]
    assert entry.camera_index is None and entry.camera_view
    matched = next(r for r in results["000134"].ranked if r.object_id == pair.object_id)
    assert matched.probability > p.lidar_score > entry.probability


def test_a_lidar_box_the_camera_could_not_see_keeps_its_lidar_probability(results, inputs_134):
    boxes = inputs_134[2]
    unseen = [r for r in results["000134"].ranked if r.camera_view is False]
    assert unseen  # the pedestrian behind the near car, among others
    for entry in unseen:
        assert entry.camera_index is None
        assert entry.probability == pytest.approx(float(boxes.score[entry.lidar_index]))


def test_a_seen_but_unconfirmed_lidar_box_loses_probability_by_the_camera_rates(
    results, inputs_pointgnn
):
    config = inputs_pointgnn[3]
    rates = load_rates(config.camera_rates)["Car"]
    seen = [
        r
        for r in results["000006"].ranked
        if r.camera_view and r.camera_index is None and r.lidar_index is not None
    ]
    assert seen
    calibrated = np.interp(
        inputs_pointgnn[2].score,
        *np.array(config.decisions.lidar_score_calibration).T,
    )
    for entry in seen:
        expected = posterior(float(calibrated[entry.lidar_index]), rates.silence_likelihood_ratio)
        assert entry.probability == pytest.approx(expected)
        assert entry.probability < calibrated[entry.lidar_index]


def test_the_ranking_survives_the_frame_record(results, inputs_134):
    record = FrameRecord(results["000134"], inputs_134[2])
    again = FrameRecord.from_dict(record.to_dict())
    assert len(again.result.ranked) == len(record.result.ranked)
    for a, b in zip(again.result.ranked, record.result.ranked, strict=True):
        _same_box(a.box, b.box)
        assert (a.probability, a.object_id, a.camera_view, a.lidar_view) == pytest.approx(
            (b.probability, b.object_id, b.camera_view, b.lidar_view)
        )


def test_a_version_2_record_ranks_its_decisions(results, inputs_134):
    data = FrameRecord(results["000134"], inputs_134[2]).to_dict()
    data["format_version"] = 2
    del data["ranked"]
    old = FrameRecord.from_dict(data).result
    assert old.ranked == ()
    _same_box(old.ranked_boxes(), old.boxes())
    np.testing.assert_array_equal(old.ranked_boxes().score, old.boxes().score)


def test_posterior_multiplies_the_odds():
    assert posterior(0.5, 0.25) == pytest.approx(0.2)  # odds 1 -> 0.25
    assert posterior(0.8, 1.0) == pytest.approx(0.8)
    assert posterior(1.0, 0.1) == 1.0 and posterior(0.0, 10.0) == 0.0


def test_silence_counts_only_where_the_other_sensor_could_see(tmp_path):
    path = tmp_path / "rates.toml"
    path.write_text("[Car]\ndetection_rate = 0.8\nfalse_alarm_rate = 0.2\n")
    rates = load_rates(str(path))
    assert rates["Car"].silence_likelihood_ratio == pytest.approx(0.25)
    assert unconfirmed_probability(0.5, "Car", True, rates) == pytest.approx(0.2)
    assert unconfirmed_probability(0.5, "Car", False, rates) == 0.5
    assert unconfirmed_probability(0.5, "Cyclist", True, rates) == 0.5  # no rates: no evidence


def test_a_rate_of_one_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[Car]\ndetection_rate = 1.0\nfalse_alarm_rate = 0.1\n")
    with pytest.raises(ConfigError, match="bad.toml.*Car.detection_rate"):
        load_rates(str(path))


def test_a_result_without_ranking_ranks_its_decisions():
    empty = FusionResult("000000", (), ())
    assert len(empty.ranked_boxes()) == 0


def test_each_override_box_is_made_once_per_frame(inputs_134, monkeypatch):
    """The decisions, the ranking and the recorded decision inputs share each camera object's
    override box: each lifted cluster is grown in the whole scan once per frame."""
    grown = []
    grow = decisions.grow_cluster
    monkeypatch.setattr(
        decisions, "grow_cluster", lambda seed, *rest: grown.append(len(seed)) or grow(seed, *rest)
    )
    fusion = FrameFusion(*inputs_134, FusionConfig())
    decide(fusion)
    recorded = capture(fusion)
    lifted = [i for i, object_ in fusion.lifted.items() if object_.supported]
    assert len(grown) == len(lifted) > 0
    assert set(recorded.overrides) == set(fusion.lifted)
