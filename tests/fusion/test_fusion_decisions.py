"""Rescue and override through fuse() on constructed frames: they fire exactly at thresholds."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scene import (
    detections,
    frame_of,
    ground,
    hull_mask,
    kitti_calib,
    lidar_boxes,
    solid_box,
)

from fusion_core.config import FusionConfig, with_overrides
from fusion_core.fusion import fuse
from fusion_core.fusion.decisions import Draft, rescue
from fusion_core.fusion.visibility import Visibility
from fusion_core.model import Boxes3D, Detections2D, Rule

CAR_HWL = (1.5, 1.6, 3.9)


@pytest.fixture(scope="module")
def calib(kitti_root):
    return kitti_calib(kitti_root)


@pytest.fixture(scope="module")
def scene(calib):
    """A car with LiDAR points at (2, 0.9, 15) and an empty spot at (-4, 0.9, 25)."""
    car = solid_box((2.0, 0.9, 15.0), CAR_HWL, np.pi / 2)
    return frame_of(calib, np.vstack([ground(), car])), hull_mask(calib, car)


def _no_camera():
    return Detections2D.empty((375, 1242))


@pytest.mark.parametrize(("score", "kept"), [(0.5, True), (0.4999, False)])
def test_rescue_fires_at_rescue_min_score(scene, score, kept):
    frame, _ = scene
    boxes = lidar_boxes(["Car"], [[2.0, 0.9, 15.0]], [CAR_HWL], [np.pi / 2], [score])
    config = with_overrides(FusionConfig(), decisions={"rescue_min_score": 0.5})
    result = fuse(frame, _no_camera(), boxes, config)
    assert len(result.objects) == int(kept)
    if kept:
        assert result.objects[0].provenance.rule == Rule.RESCUED
        assert result.objects[0].provenance.lidar_index == 0
    else:
        (dropped,) = result.dropped
        assert dropped.stream == "lidar" and dropped.index == 0
        assert dropped.reason.startswith("unmatched: lidar score 0.50 < rescue_min_score 0.50; ")
        assert "seen by the camera: 0.00 of its image hidden" in dropped.reason


def test_rescue_disabled_drops_every_unmatched_box(scene):
    frame, _ = scene
    boxes = lidar_boxes(["Car"], [[2.0, 0.9, 15.0]], [CAR_HWL], [np.pi / 2], [0.99])
    result = fuse(
        frame, _no_camera(), boxes, with_overrides(FusionConfig(), decisions={"rescue": False})
    )
    assert result.objects == () and "rescue is disabled" in result.dropped[0].reason


@pytest.mark.parametrize(("score", "kept"), [(0.6, True), (0.5999, False)])
def test_override_with_3d_support_fires_at_override_min_score(scene, score, kept):
    frame, mask = scene
    dets = detections(["Car"], [score], [mask])
    config = with_overrides(FusionConfig(), decisions={"override_min_score": 0.6})
    result = fuse(frame, dets, Boxes3D.empty(), config)
    if kept:
        (obj,) = result.objects
        assert obj.provenance.rule == Rule.OVERRIDE_CLUSTER
        assert obj.provenance.camera_index == 0 and obj.provenance.lidar_index is None
        np.testing.assert_allclose(obj.box.dimensions[0], [1.5, 1.63, 3.88])  # the class prior
        np.testing.assert_allclose(obj.box.center[0][[0, 2]], [2.0, 15.0], atol=0.15)
        np.testing.assert_allclose(obj.box.box2d[0], dets.xyxy[0])  # keeps its 2D box
    else:
        (dropped,) = result.dropped
        assert dropped.stream == "camera"
        assert dropped.reason == (
            "unmatched: no LiDAR box of a compatible class; "
            "camera score 0.60 < override_min_score 0.60"
        )


def test_override_without_3d_support_is_a_pseudo_3d_box(calib, scene):
    frame, _ = scene
    # the mask of a car at (-4, 0.9, 25) where the scan has no points
    ghost = solid_box((-4.0, 0.9, 25.0), CAR_HWL, np.pi / 2)
    dets = detections(["Car"], [0.8], [hull_mask(calib, ghost)])
    (obj,) = fuse(frame, dets, Boxes3D.empty()).objects
    assert obj.provenance.rule == Rule.OVERRIDE_PRIOR
    assert obj.provenance.lifted_points == 0
    assert "no 3D support" in obj.provenance.detail and "ground contact" in obj.provenance.detail
    # the near face at z = 23.05 plus half the class's mean ray depth: about 2.5 m of slack
    assert obj.box.location[0, 2] == pytest.approx(25.0, abs=1.5)
    assert obj.box.location[0, 1] == pytest.approx(1.65, abs=0.05)  # on the road


def test_camera_object_below_override_without_support_says_so(calib, scene):
    frame, _ = scene
    ghost = solid_box((-4.0, 0.9, 25.0), CAR_HWL, np.pi / 2)
    dets = detections(["Car"], [0.3], [hull_mask(calib, ghost)])
    (dropped,) = fuse(frame, dets, Boxes3D.empty()).dropped
    assert dropped.reason.startswith("no 3D support: 0 points < lifting_min_points 5")
    assert dropped.reason.endswith("camera score 0.30 < override_min_score 0.60")


def test_matched_pair_keeps_lidar_geometry_and_combines_scores(scene):
    frame, mask = scene
    boxes = lidar_boxes(["Car"], [[2.1, 0.9, 15.3]], [CAR_HWL], [np.pi / 2], [0.3])
    dets = detections(["Car"], [0.4], [mask])
    config = with_overrides(FusionConfig(), refinement={"enabled": False})
    (obj,) = fuse(frame, dets, boxes, config).objects
    assert obj.provenance.rule == Rule.MATCHED
    assert obj.score == pytest.approx(1 - 0.6 * 0.7)
    np.testing.assert_allclose(obj.box.array7[0], boxes.array7[0])
    assert obj.provenance.match_distance_m < 0.5
    assert obj.provenance.refinement.reason == "refinement is disabled"


def test_override_that_overlaps_a_fused_box_is_dropped(calib, scene):
    frame, mask = scene
    # the LiDAR box is 3 m behind the lifted car: too far to match, but an override box there
    # would stand in the same place
    boxes = lidar_boxes(["Car"], [[2.0, 0.9, 17.8]], [CAR_HWL], [np.pi / 2], [0.9])
    dets = detections(["Car"], [0.9], [mask])
    result = fuse(frame, dets, boxes, with_overrides(FusionConfig(), refinement={"enabled": False}))
    assert [o.provenance.rule for o in result.objects] == [Rule.RESCUED]
    (dropped,) = result.dropped
    assert "overlaps the rescued Car" in dropped.reason


def test_every_input_is_accounted_for_once(scene, calib):
    frame, mask = scene
    ghost = solid_box((-4.0, 0.9, 25.0), CAR_HWL, np.pi / 2)
    dets = detections(
        ["Car", "Car", "Pedestrian"],
        [0.9, 0.2, 0.9],
        [mask, hull_mask(calib, ghost), hull_mask(calib, ghost)],
    )
    dets = Detections2D(np.array(["Car", "Car", "traffic light"]), dets.score, dets.xyxy, dets.mask)
    boxes = lidar_boxes(
        ["Car", "Car"],
        [[2.0, 0.9, 15.1], [8.0, 0.9, 30.0]],
        [CAR_HWL] * 2,
        [np.pi / 2] * 2,
        [0.8, 0.1],
    )
    result = fuse(frame, dets, boxes)
    cam = [
        o.provenance.camera_index for o in result.objects if o.provenance.camera_index is not None
    ]
    lid = [o.provenance.lidar_index for o in result.objects if o.provenance.lidar_index is not None]
    cam += [c.index for c in result.dropped if c.stream == "camera"]
    lid += [c.index for c in result.dropped if c.stream == "lidar"]
    assert sorted(cam) == [0, 1, 2] and sorted(lid) == [0, 1]
    assert any("is not fused" in c.reason for c in result.dropped)


@pytest.mark.parametrize(
    ("hidden", "height_px", "score", "kept"),
    [
        (0.5, 40.0, 0.35, True),  # hidden: the lower threshold, exactly
        (0.5, 40.0, 0.3499, False),
        (0.4999, 40.0, 0.4999, False),  # seen: rescue_min_score applies
        (0.0, 15.9, 0.35, True),  # too small for the camera to resolve
        (0.0, 16.0, 0.35, False),
    ],
)
def test_rescue_lowers_its_threshold_where_the_camera_could_not_see(hidden, height_px, score, kept):
    boxes = lidar_boxes(["Pedestrian"], [[2.0, 0.9, 15.0]], [(1.7, 0.6, 0.8)], [0.0], [score])
    config = FusionConfig().decisions
    decision = rescue(0, boxes, config, Visibility(hidden, 0.0, height_px))
    assert isinstance(decision, Draft) == kept
    text = decision.provenance.detail if kept else decision.reason
    unseen = hidden >= 0.5 or height_px < 16
    key = "rescue_occluded_min_score 0.35" if unseen else "rescue_min_score 0.50"
    assert key in text
    assert ("not seen by the camera" in text) == unseen
    assert f"{hidden:.2f} of its image hidden" in text


def test_a_lidar_box_behind_a_camera_object_is_rescued_at_the_lower_threshold(calib):
    """A car at 8 m, seen by both streams, hides a second LiDAR box 15 m away behind it (whose
    points the near car shadows)."""
    near = solid_box((2.0, 0.9, 8.0), CAR_HWL, np.pi / 2)
    frame = frame_of(calib, np.vstack([ground(), near]))
    camera = detections(["Car"], [0.9], [hull_mask(calib, near)])
    centers = [[2.0, 0.9, 8.0], [2.0, 0.9, 15.0]]
    for score, kept in [(0.4, True), (0.3, False)]:
        boxes = lidar_boxes(["Car"] * 2, centers, [CAR_HWL] * 2, [np.pi / 2] * 2, [0.9, score])
        result = fuse(frame, camera, boxes, FusionConfig())
        rules = {o.provenance.lidar_index: o.provenance for o in result.objects}
        assert rules[0].rule == Rule.MATCHED
        if kept:
            assert rules[1].rule == Rule.RESCUED
            # the far car's roof shows above the near one's: hidden, but not wholly
            assert "not seen by the camera: 0.6" in rules[1].detail
        else:
            (dropped,) = [d for d in result.dropped if d.stream == "lidar"]
            assert "< rescue_occluded_min_score 0.35" in dropped.reason
    # without the near car in the camera's view the far box is seen, and 0.4 is not enough
    boxes = lidar_boxes(["Car"], [[2.0, 0.9, 15.0]], [CAR_HWL], [np.pi / 2], [0.4])
    (dropped,) = fuse(frame, _no_camera(), boxes, FusionConfig()).dropped
    assert "< rescue_min_score 0.50; seen by the camera" in dropped.reason
