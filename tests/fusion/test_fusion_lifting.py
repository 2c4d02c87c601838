"""Sync and lifting on constructed frames: a mask over known points lifts to their centre."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from fusion_scene import detections, frame_of, ground, hull_mask, kitti_calib, solid_box

from fusion_core.config import LiftingConfig
from fusion_core.fusion.lifting import lift
from fusion_core.fusion.points_in_view import points_in_view
from fusion_core.fusion.priors import ClassPrior

CAR = ClassPrior((1.5, 1.63, 3.88), (0.1, 0.09, 0.45))
PED = ClassPrior((1.77, 0.65, 0.88), (0.1, 0.15, 0.22))


@pytest.fixture(scope="module")
def calib(kitti_root):
    return kitti_calib(kitti_root)


def test_ground_plane_is_fitted_and_road_points_are_not_object_points(calib):
    road = ground()
    car = solid_box((2.0, 0.8, 15.0), (1.5, 1.6, 3.9), 0.3)
    in_view = points_in_view(frame_of(calib, np.vstack([road, car])), LiftingConfig())
    assert in_view.ground_fitted
    assert in_view.ground.offset == pytest.approx(1.65, abs=0.02)
    assert -in_view.ground.normal[1] == pytest.approx(1.0, abs=1e-3)
    # every kept point is a car point: the road is all removed, the car (0.05..1.55 m up) stays
    # but for its lowest layer (within ground_clearance_m 0.25 of the road)
    assert np.all(in_view.object_points[:, 1] < 1.65 - 0.25)
    assert len(in_view.object_points) == np.sum(car[:, 1] < 1.65 - 0.25)


def test_mask_over_a_box_of_points_lifts_to_its_centre(calib):
    center = np.array([2.0, 0.8, 15.0])
    car = solid_box(center, (1.5, 1.6, 3.9), np.pi / 2)  # its length along the viewing ray
    points = np.vstack([ground(), car])
    in_view = points_in_view(frame_of(calib, points), LiftingConfig())
    dets = detections(["Car"], [0.9], [hull_mask(calib, car)])
    lifted = lift(in_view, dets, 0, CAR, LiftingConfig(mask_erosion_px=0))
    kept = car[car[:, 1] < 1.65 - 0.25]
    assert lifted.supported
    assert lifted.point_count == len(kept)
    np.testing.assert_allclose(lifted.centroid, kept.mean(axis=0), atol=1e-9)
    # the box spans more than the class's mean depth along the ray: nothing to correct
    np.testing.assert_allclose(lifted.center[[0, 2]], center[[0, 2]], atol=0.05)
    assert lifted.depth_range_m == pytest.approx((center[2] - 1.95, center[2] + 1.95), abs=0.06)


def test_background_behind_the_mask_and_stray_points_stay_out(calib):
    person = solid_box((-1.0, 0.75, 12.0), (1.7, 0.5, 0.5), 0.0, step=0.08)
    mask = hull_mask(calib, person)
    # a wall 10 m behind seen through the same pixels, and a lone stray point
    wall = solid_box((-1.8, 0.4, 22.0), (2.4, 0.2, 3.0), 0.0, step=0.15)
    stray = np.array([[-1.0, 0.75, 12.0]]) * 17 / 12
    in_view = points_in_view(
        frame_of(calib, np.vstack([ground(), person, wall, stray])), LiftingConfig()
    )
    lifted = lift(
        in_view, detections(["Pedestrian"], [0.8], [mask]), 0, PED, LiftingConfig(mask_erosion_px=0)
    )
    # the wall (about 60 points through the mask) and the stray were in the mask
    assert lifted.mask_points - lifted.point_count > 20
    assert lifted.depth_range_m[1] < 12.5
    assert lifted.centroid[2] == pytest.approx(12.0, abs=0.05)


def test_nearest_cluster_wins_a_tie(calib):
    # two equal clusters in one mask: the nearer one (the occluder) is the object
    near = solid_box((0.0, 0.8, 10.0), (1.2, 0.6, 0.6), 0.0)
    far = solid_box((0.0, 0.8, 16.0), (1.2, 0.6, 0.6), 0.0)
    far = far[: len(near)]
    mask = hull_mask(calib, near) | hull_mask(calib, far)
    in_view = points_in_view(frame_of(calib, np.vstack([ground(), near, far])), LiftingConfig())
    lifted = lift(
        in_view,
        detections(["Pedestrian"], [0.8], [mask]),
        0,
        PED,
        LiftingConfig(mask_erosion_px=0, center_correction=False),
    )
    assert lifted.center[2] == pytest.approx(10.0, abs=0.05)


def test_visible_face_centre_is_pushed_back_along_the_ray(calib):
    # only a car's rear face is seen: the box centre lies behind it by about half the car's
    # depth along the ray, which the class prior supplies
    rear = solid_box((0.0, 0.8, 20.0), (1.2, 1.6, 0.0), np.pi / 2, step=0.08)
    in_view = points_in_view(frame_of(calib, np.vstack([ground(), rear])), LiftingConfig())
    dets = detections(["Car"], [0.9], [hull_mask(calib, rear)])
    lifted = lift(in_view, dets, 0, CAR, LiftingConfig(mask_erosion_px=0))
    assert lifted.correction_m == pytest.approx(CAR.mean_ray_depth_m / 2, abs=0.05)
    assert lifted.center[2] - lifted.centroid[2] == pytest.approx(lifted.correction_m, abs=0.01)
    off = lift(in_view, dets, 0, CAR, LiftingConfig(mask_erosion_px=0, center_correction=False))
    assert off.correction_m == 0 and np.allclose(off.center, off.centroid)


def test_too_few_points_is_no_3d_support_with_the_reason(calib):
    person = solid_box((3.0, 0.75, 30.0), (1.5, 0.3, 0.3), 0.0, step=0.3)[:4]
    mask = hull_mask(calib, solid_box((3.0, 0.75, 30.0), (1.5, 0.4, 0.4), 0.0))
    in_view = points_in_view(frame_of(calib, np.vstack([ground(), person])), LiftingConfig())
    lifted = lift(in_view, detections(["Pedestrian"], [0.5], [mask]), 0, PED, LiftingConfig())
    assert not lifted.supported and lifted.center is None
    assert lifted.reason.startswith("no 3D support: ")
    assert "< lifting_min_points 5" in lifted.reason


def test_erosion_keeps_edge_bleed_out(calib):
    # a background post right at the mask's edge: the eroded mask leaves it out
    person = solid_box((0.0, 0.75, 12.0), (1.7, 0.5, 0.5), 0.0, step=0.06)
    mask = hull_mask(calib, person, grow_px=0)
    cols = np.flatnonzero(mask.any(0))
    edge_u = cols[-1]
    # a vertical line of points 8 m behind, projecting onto the mask's last column
    from fusion_core.geometry import image_to_rect

    rows = np.arange(np.flatnonzero(mask[:, edge_u])[0], np.flatnonzero(mask[:, edge_u])[-1])
    post = image_to_rect(
        np.column_stack([np.full(len(rows), edge_u + 0.5), rows + 0.5]),
        np.full(len(rows), 20.0),
        calib.P2,
    )
    in_view = points_in_view(frame_of(calib, np.vstack([ground(), person, post])), LiftingConfig())
    dets = detections(["Pedestrian"], [0.8], [mask])
    raw = lift(in_view, dets, 0, PED, LiftingConfig(mask_erosion_px=0))
    eroded = lift(in_view, dets, 0, PED, replace(LiftingConfig(), mask_erosion_px=2))
    assert raw.mask_points - eroded.mask_points >= len(post) * 0.9
