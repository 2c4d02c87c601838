"""Refinement: PCA yaw, the 180° ambiguity, the visible-face re-fit, and its skip reasons."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scene import solid_box

from fusion_core.config import RefinementConfig
from fusion_core.fusion.refine import fit_center_bev, principal_yaw, refine_box, resolve_heading
from fusion_core.geometry import wrap_angle

CAR_HWL = (1.5, 1.6, 3.9)


def _side_face(center, yaw, length=3.9, step=0.05):
    """(N, 3) points on one long side of a car: a thin slab along its length axis."""
    return solid_box(center, (1.2, 0.05, length), yaw, step)


@pytest.mark.parametrize("yaw_deg", [-150, -80, -20, 0, 35, 100, 170])
def test_pca_recovers_a_known_yaw_within_2_degrees(yaw_deg):
    rng = np.random.default_rng(yaw_deg + 200)
    yaw = np.radians(yaw_deg)
    points = solid_box((4.0, 0.8, 18.0), (1.2, 1.6, 3.9), yaw, 0.1)
    points = points + rng.normal(0, 0.03, points.shape)  # LiDAR range noise
    found, elongation = principal_yaw(points[:, [0, 2]], 1.6)
    found = resolve_heading(found, yaw + np.radians(30))  # a heading hint 30° off
    assert abs(np.degrees(wrap_angle(found - yaw))) < 2.0
    assert elongation > 2


def test_rear_face_gives_the_width_axis_and_the_length_across_it():
    # only the rear (1.6 m wide) is seen: its principal axis is the car's width
    yaw = np.radians(-80)
    rear = solid_box((0.5, 0.8, 20.0), (1.2, 1.6, 0.05), yaw, 0.05)
    found, _ = principal_yaw(rear[:, [0, 2]], 1.6)
    assert abs(np.degrees(wrap_angle(resolve_heading(found, yaw) - yaw))) < 2.0


def test_reference_heading_decides_length_or_width_axis():
    # a 2.2 m stretch of a car's side: without a reference it could be a wide rear; the box's
    # own heading says it is the side
    yaw = np.radians(30)
    part = _side_face((3.0, 0.8, 14.0), yaw, length=1.5)
    found, _ = principal_yaw(part[:, [0, 2]], 1.6, reference=yaw + np.radians(10))
    assert abs(np.degrees(wrap_angle(resolve_heading(found, yaw) - yaw))) < 2.0
    alone, _ = principal_yaw(part[:, [0, 2]], 1.6)
    assert abs(np.degrees(wrap_angle(resolve_heading(alone, yaw) - yaw))) == pytest.approx(
        90, abs=2
    )


def test_heading_ambiguity_follows_the_reference():
    assert resolve_heading(0.1, 3.0) == pytest.approx(0.1 + np.pi - 2 * np.pi)
    assert resolve_heading(0.1, -0.3) == pytest.approx(0.1)


def test_box_is_placed_behind_the_faces_the_sensor_sees():
    # a car straight ahead, its rear face at z = 20: the box centre is half a length behind
    rear = solid_box((0.0, 0.8, 20.0), (1.2, 1.6, 0.02), np.pi / 2, 0.05)
    center = fit_center_bev(rear[:, [0, 2]], np.pi / 2, 1.6, 3.9)
    np.testing.assert_allclose(center, [0.0, 20.0 + 3.9 / 2], atol=0.03)


def test_refinement_corrects_a_rotated_and_shifted_box():
    yaw = np.radians(20)
    truth = np.array([5.0, 1.65, 15.0, *CAR_HWL, yaw])
    # the LiDAR sees the car's left side (the face towards the sensor at the origin)
    side = np.array([np.sin(yaw), np.cos(yaw)]) * -0.8  # width axis, towards the sensor
    points = _side_face((5.0 + side[0], 0.9, 15.0 + side[1]), yaw)
    start = truth.copy()
    start[[0, 2]] -= side / 2  # 0.4 m off, across the side the sensor sees
    start[6] += np.radians(12)
    refined, info = refine_box(start, points, RefinementConfig())
    # the tilted, shifted box holds only part of the side; that part is enough
    assert info.applied and info.points_kept == info.points_in > 0.3 * len(points)
    assert abs(np.degrees(wrap_angle(refined[6] - yaw))) < 2.0
    np.testing.assert_allclose(refined[[0, 2]], truth[[0, 2]], atol=0.1)
    np.testing.assert_allclose(refined[[1, 3, 4, 5]], start[[1, 3, 4, 5]])  # y and size kept
    assert info.yaw_change_rad == pytest.approx(refined[6] - start[6])


def test_a_partly_seen_side_does_not_move_the_box_along_it():
    # a side whose rear half is hidden: where along the side the car ends is not observed,
    # so the box keeps its position along the length (moved only enough to hold the points)
    yaw = 0.0
    points = solid_box((5.0, 0.9, 15.0 - 0.8), (1.2, 0.05, 2.0), yaw, 0.05)
    points[:, 0] += 0.95  # the visible part: x from 4.95 to 6.95 of a car spanning 3.05..6.95
    start = np.array([5.0, 1.65, 15.0, *CAR_HWL, yaw])
    refined, info = refine_box(start, points, RefinementConfig())
    np.testing.assert_allclose(refined[[0, 2]], [5.0, 15.0], atol=0.03)  # the slab is 5 cm thick


def test_untrusted_yaw_is_kept_with_the_reason():
    yaw = np.radians(20)
    points = _side_face((5.0, 0.9, 15.0), yaw)
    start = np.array([5.0, 1.65, 15.0, *CAR_HWL, yaw + np.radians(40)])
    refined, info = refine_box(start, points, RefinementConfig(max_yaw_change_deg=25))
    assert refined[6] == start[6]
    assert "yaw kept: PCA yaw differs by 40 deg > max_yaw_change_deg 25" in info.reason


def test_refinement_is_skipped_with_too_few_points():
    points = solid_box((5.0, 0.9, 15.0), CAR_HWL, 0.0, 0.6)[:7]
    box = np.array([5.0, 1.65, 15.0, *CAR_HWL, 0.0])
    refined, info = refine_box(box, points, RefinementConfig(min_points=10))
    assert not info.applied and np.array_equal(refined, box)
    assert info.reason == "too few points: 7 < refinement min_points 10"
    assert info.points_in == 7 and info.yaw_change_rad == 0 and info.center_shift_m == 0
