"""The point-cloud layer on small synthetic point sets (rect frame): ground fit, axes, boxes."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.pointcloud import (
    GroundFit,
    GroundPlane,
    complete_extents,
    extents_along,
    fit_axes_pca,
    fit_ground_plane,
    fit_rectangle_least_squares,
    fit_rectangle_lshape,
)

CAMERA_HEIGHT_M = 1.65
FIT = GroundFit(seed_band_m=0.6, inlier_m=0.15, sample_points=4000)


def tilted_road(rng: np.random.Generator, normal: np.ndarray, n: int = 20000) -> np.ndarray:
    """(n, 3) rect points of a road through (0, 1.65, 0) with the unit up ``normal``, 2 cm noise
    along it, over x in [-20, 20], z in [2, 45]."""
    x = rng.uniform(-20, 20, n)
    z = rng.uniform(2, 45, n)
    offset = -CAMERA_HEIGHT_M * normal[1]
    y = -(normal[0] * x + normal[2] * z + offset) / normal[1]
    return np.column_stack([x, y, z]) + np.outer(rng.normal(0, 0.02, n), normal)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two 3D vectors, degrees (by atan2, exact for small angles too)."""
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)))


def test_ground_fit_recovers_a_tilted_plane_under_clutter():
    rng = np.random.default_rng(0)
    pitch, roll = np.radians(3.0), np.radians(2.0)  # the road climbs ahead and banks left
    normal = np.array([np.sin(roll), -np.cos(roll) * np.cos(pitch), np.sin(pitch)])
    road = tilted_road(rng, normal)
    # a fifth as many points on objects standing on the road, 0.3-1.5 m above it
    objects = road[rng.choice(len(road), 4000, replace=False)] + np.outer(
        rng.uniform(0.3, 1.5, 4000), normal
    )
    plane = fit_ground_plane(np.vstack([road, objects]), FIT)
    # The least-squares refit on the seed band's inliers lands within ~0.02° of the normal over
    # seeds (2 cm noise); 0.1° leaves room for other draws and is a twentieth of the roll.
    # The clutter would pull a plain least-squares plane 0.15 m up: the offset tells.
    assert angle_deg(plane.normal, normal) < 0.1
    assert plane.normal[1] < 0  # points up
    assert plane.offset == pytest.approx(-CAMERA_HEIGHT_M * normal[1], abs=0.01)
    assert np.abs(plane.height(road)).mean() < 0.03  # noise: 2 cm, mean |.| 1.6 cm


def test_ground_fit_falls_back_to_level_when_no_plane_is_upright():
    rng = np.random.default_rng(1)
    wall = np.column_stack(
        [np.full(3000, 4.0), rng.uniform(1.2, 2.1, 3000), rng.uniform(5, 30, 3000)]
    )
    plane = fit_ground_plane(wall, FIT)
    assert np.array_equal(plane.normal, GroundPlane.level(CAMERA_HEIGHT_M).normal)
    assert plane.offset == CAMERA_HEIGHT_M


def test_ground_y_lies_on_the_plane():
    normal = np.array([0.05, -0.99, 0.1])
    plane = GroundPlane(normal / np.linalg.norm(normal), 1.6)
    x, z = np.array([-3.0, 0.0, 12.0]), np.array([4.0, 20.0, 40.0])
    on_ground = np.column_stack([x, plane.ground_y(x, z), z])
    np.testing.assert_allclose(plane.height(on_ground), 0.0, atol=1e-12)
    assert plane.height(on_ground - [0, 1.0, 0]).min() > 0  # rect -y is up


def test_pca_major_axis_follows_an_elongated_cloud():
    rng = np.random.default_rng(2)
    yaw = np.radians(25.0)
    major, minor = np.array([np.cos(yaw), np.sin(yaw)]), np.array([-np.sin(yaw), np.cos(yaw)])
    points = (
        np.outer(rng.normal(0, 2.0, 2000), major)
        + np.outer(rng.normal(0, 0.3, 2000), minor)
        + [4.0, 12.0]
    )
    axes, extent = fit_axes_pca(points)
    # the axis angle's sampling error is ~0.2° at 2000 points and a 2.0 / 0.3 m spread
    assert abs(axes[0] @ major) > np.cos(np.radians(1.0))  # an axis has no sign
    np.testing.assert_allclose(axes @ axes.T, np.eye(2), atol=1e-12)
    coords = points @ axes.T
    np.testing.assert_array_equal(extent, np.stack([coords.min(0), coords.max(0)], axis=1))


def test_extents_along_axes_span_a_rotated_rectangle():
    rng = np.random.default_rng(3)
    yaw = np.radians(-40.0)
    axes = np.array([[np.cos(yaw), np.sin(yaw)], [-np.sin(yaw), np.cos(yaw)]])
    local = np.column_stack([rng.uniform(1.0, 5.0, 5000), rng.uniform(-0.8, 0.8, 5000)])
    extent = extents_along(local @ axes, axes)
    np.testing.assert_allclose(extent, [[1.0, 5.0], [-0.8, 0.8]], atol=0.01)


def test_lshape_fit_recovers_an_l_shaped_outline():
    rng = np.random.default_rng(1)
    yaw = np.radians(33.0)
    length_dir, width_dir = (
        np.array([np.cos(yaw), np.sin(yaw)]),
        np.array([-np.sin(yaw), np.cos(yaw)]),
    )
    side = np.outer(rng.uniform(0, 4.4, 300), length_dir)
    back = np.outer(rng.uniform(0, 1.8, 150), width_dir)
    points = np.vstack([side, back]) + rng.normal(0, 0.02, (450, 2)) + [5.0, 12.0]
    axes, extent = fit_rectangle_lshape(
        points, coarse_step_deg=5.0, step_deg=1.0, coarse_floor_m=0.1, floor_m=0.01
    )
    angle = np.degrees(np.arctan2(axes[0, 1], axes[0, 0])) % 90
    assert angle == pytest.approx(33.0, abs=1.5)  # the fine search's step, plus the noise's tilt
    assert sorted(extent[:, 1] - extent[:, 0]) == pytest.approx([1.8, 4.4], abs=0.1)


def _noisy_l_shape(rng: np.random.Generator, yaw: float, count: int, noise_m: float) -> np.ndarray:
    """(count, 2) BEV points on a car's side (up to 4.4 m of it) and rear (1.7 m), ``noise_m``
    off their lines, the side's direction at ``yaw``."""
    length_dir = np.array([np.cos(yaw), np.sin(yaw)])
    width_dir = np.array([-np.sin(yaw), np.cos(yaw)])
    on_side = int(0.6 * count)
    side = np.outer(rng.uniform(0, rng.uniform(1.0, 4.4), on_side), length_dir)
    back = np.outer(rng.uniform(0, 1.7, count - on_side), width_dir)
    return np.vstack([side, back]) + rng.normal(0, noise_m, (count, 2)) + [5.0, 12.0]


def test_the_least_squares_rectangle_finds_a_noisy_l_shape_s_heading():
    # 60 points 5 cm off their sides (a car at 30 m): each side counts by its points, where the
    # closeness criterion (1 / distance) follows the few points nearest an edge
    errors = {"least squares": [], "closeness": []}
    for seed in range(40):
        rng = np.random.default_rng(seed)
        yaw = rng.uniform(0, np.pi / 2)
        points = _noisy_l_shape(rng, yaw, 60, 0.05)
        fits = {
            "least squares": fit_rectangle_least_squares(points, step_deg=0.5),
            "closeness": fit_rectangle_lshape(
                points, coarse_step_deg=5.0, step_deg=1.0, coarse_floor_m=0.1, floor_m=0.01
            ),
        }
        for name, (axes, _) in fits.items():
            angle = np.degrees(np.arctan2(axes[0, 1], axes[0, 0]) - yaw)
            errors[name].append(abs((angle + 45) % 90 - 45))
    assert np.median(errors["least squares"]) < 1.0
    assert np.median(errors["least squares"]) < np.median(errors["closeness"])


def test_complete_extents_grows_each_side_away_from_the_sensor():
    """The one box-completion rule of the clusters detector and of the fusion's box fits."""
    extent = np.array([[2.0, 3.0], [-1.0, -0.5]])  # far side in +, near side in -
    np.testing.assert_allclose(complete_extents(extent, (3.9, 1.6)), [[2.0, 5.9], [-2.1, -0.5]])
    straddling = np.array([[-0.2, 0.3], [1.0, 5.0]])  # seen edge-on; already longer than 1.6
    np.testing.assert_allclose(complete_extents(straddling, (1.5, 1.6)), [[-0.7, 0.8], [1.0, 5.0]])
