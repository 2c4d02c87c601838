"""Growing a lifted cluster into the whole scan, and override of objects cut by the image border."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scene import (
    CAMERA_HEIGHT_M,
    detections,
    frame_of,
    grid,
    ground,
    hull_mask,
    kitti_calib,
    solid_box,
)

from fusion_core.config import FusionConfig, with_overrides
from fusion_core.fusion import fuse
from fusion_core.fusion.growth import WholeScan, grow_cluster
from fusion_core.fusion.priors import ClassPrior
from fusion_core.geometry import rect_to_image, rect_to_velo
from fusion_core.model import Boxes3D, Rule
from fusion_core.pointcloud import GroundPlane

CAR_HWL = (1.5, 1.6, 3.9)
CAR_PRIOR = ClassPrior(CAR_HWL, (0.1, 0.1, 0.4))


@pytest.fixture(scope="module")
def calib(kitti_root):
    return kitti_calib(kitti_root)


def _grow(calib, seed, scan_rect):
    ground = GroundPlane.level(CAMERA_HEIGHT_M)
    scan = WholeScan(rect_to_velo(scan_rect, calib), calib, ground, 0.25)
    return grow_cluster(seed, scan, CAR_PRIOR, 0.5, 3)


def test_growth_recovers_the_rest_of_the_object_and_nothing_else(calib):
    car = solid_box((-5.0, 0.9, 6.0), CAR_HWL, np.pi / 2, step=0.2)
    wall = grid((-12.0, 0.0, 2.0), (-11.0, 1.5, 12.0), 0.2)  # 5 m beyond the car's side
    seed = car[car[:, 2] > 7.0]  # the front metre, all the image showed
    grown = _grow(calib, seed, np.vstack([ground(step=0.5), car, wall]))
    above_ground = car[:, 1] < CAMERA_HEIGHT_M - 0.25
    assert grown.added == int((above_ground & (car[:, 2] <= 7.0)).sum())
    assert len(grown.points_rect) == len(seed) + grown.added
    assert grown.note == f"grown by {grown.added} scan points"
    assert grown.largest_side_m == pytest.approx(np.ptp(car[:, 2]), abs=0.01)  # its length


def test_growth_into_a_neighbour_larger_than_the_class_is_rejected(calib):
    car = solid_box((-5.0, 0.9, 6.0), CAR_HWL, np.pi / 2, step=0.2)
    hedge = grid((-6.0, 0.0, 8.0), (-4.0, 1.5, 14.0), 0.2)  # touching the car's front
    seed = car[car[:, 2] > 7.0]
    grown = _grow(calib, seed, np.vstack([car, hedge]))
    assert grown.added == 0 and len(grown.points_rect) == len(seed)
    assert grown.note.startswith("growth rejected:")


def _cut_car_scene(calib, center):
    """A frame with a whole car in the scan of which the image shows only the part in view."""
    car = solid_box(center, CAR_HWL, np.pi / 2)
    uv, _ = rect_to_image(car, calib.P2)
    visible = car[uv[:, 0] >= 0]
    frame = frame_of(calib, np.vstack([ground(), car]))
    camera = detections(["Car"], [0.9], [hull_mask(calib, visible)])
    return frame, camera


def test_an_override_cut_by_the_image_border_lands_on_the_whole_car(calib):
    # a car along the camera axis at 6 m, its centre on the image's left border ray
    z = 6.0
    center = (-calib.P2[0, 2] * z / calib.P2[0, 0], 0.9, z)
    frame, camera = _cut_car_scene(calib, center)
    assert camera.xyxy[0, 0] <= 1  # the detection is cut by the border
    errors = {}
    for grow in (True, False):
        config = with_overrides(FusionConfig(), decisions={"override_grow": grow})
        (obj,) = fuse(frame, camera, Boxes3D.empty(), config).objects
        assert obj.provenance.rule == Rule.OVERRIDE_CLUSTER
        assert ("grown by" in obj.provenance.detail) == grow
        errors[grow] = float(np.hypot(*(obj.box.center[0] - center)[[0, 2]]))
    assert errors[True] < 0.3
    assert errors[False] > errors[True] + 0.3


def test_a_cut_object_smaller_than_its_class_can_show_is_skipped(calib):
    # a 0.3 m post at the left border that the camera calls a car
    z = 6.0
    post = solid_box((-calib.P2[0, 2] * z / calib.P2[0, 0] + 0.1, 0.9, z), (1.5, 0.2, 0.3), 0.0)
    uv, _ = rect_to_image(post, calib.P2)
    frame = frame_of(calib, np.vstack([ground(), post]))
    camera = detections(["Car"], [0.9], [hull_mask(calib, post[uv[:, 0] >= 0])])
    result = fuse(frame, camera, Boxes3D.empty(), FusionConfig())
    assert result.objects == ()
    (dropped,) = result.dropped
    assert dropped.stream == "camera"
    assert "cut by the image border and poorly observed: cluster side 0.30 m <" in dropped.reason
