"""The reviewer's Qt-free geometry: the bird's-eye gestures on a box, the orbit camera (and as
the frame changes), picking by footprint."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.geometry import bev_corners
from fusion_core.render import Viewpoint
from fusion_core.tracking import world_from_rect
from reviewer import box_edit
from reviewer.orbit import OrbitCamera, camera_for_frame
from reviewer.picking import footprint_distance_m

BOX = np.array([2.0, 1.6, 15.0, 1.5, 1.6, 4.0, 0.6])  # rect bottom centre, h, w, l, ry


def test_corners_are_the_box_footprint():
    assert {tuple(np.round(c, 9)) for c in box_edit.corners(BOX)} == {
        tuple(np.round(c, 9)) for c in bev_corners(BOX[None])[0]
    }


@pytest.mark.parametrize("corner", range(4))
def test_a_dragged_corner_resizes_about_the_opposite_one(corner):
    corners = box_edit.corners(BOX)
    target = corners[corner] + np.array([0.7, -0.4])
    resized = box_edit.resized(BOX, corner, target)
    after = box_edit.corners(resized)
    assert after[(corner + 2) % 4] == pytest.approx(corners[(corner + 2) % 4])
    assert resized[6] == BOX[6] and resized[1] == BOX[1] and resized[3] == BOX[3]
    # the dragged corner lands on the target's projection onto the box's own axes
    length_axis, width_axis = box_edit.axes(BOX[6])
    offset = target - corners[(corner + 2) % 4]
    signs = box_edit.CORNER_SIGNS[corner]
    assert resized[5] == pytest.approx(signs[0] * offset @ length_axis)
    assert resized[4] == pytest.approx(signs[1] * offset @ width_axis)


def test_a_corner_dragged_past_the_opposite_one_leaves_the_least_side():
    resized = box_edit.resized(BOX, 0, box_edit.corners(BOX)[2] - 1.0)
    assert resized[4] == box_edit.MIN_SIDE_M and resized[5] == box_edit.MIN_SIDE_M


def test_rotating_towards_a_point_faces_the_box_front_to_it():
    target = BOX[[0, 2]] + np.array([-3.0, 4.0])
    turned = box_edit.rotated_towards(BOX, target)
    length_axis, _ = box_edit.axes(turned[6])
    assert length_axis == pytest.approx(np.array([-3.0, 4.0]) / 5.0)
    assert box_edit.rotated(BOX, 2 * np.pi)[6] == pytest.approx(BOX[6])
    assert box_edit.moved(BOX, 1.0, -2.0)[[0, 2]] == pytest.approx(BOX[[0, 2]] + [1.0, -2.0])


@pytest.mark.parametrize("rotation_y", [0.0, 0.6, -2.3])
def test_a_nudge_along_the_box_s_axes_moves_it_forward_and_to_its_left(rotation_y):
    box = BOX.copy()
    box[6] = rotation_y
    forward = np.array([np.cos(rotation_y), 0.0, -np.sin(rotation_y)])  # KITTI's heading, rect
    left = np.cross([0.0, -1.0, 0.0], forward)  # up × forward; rect y points down
    moved = box_edit.moved_along(box, 0.5, -0.2)
    assert moved[[0, 2]] - box[[0, 2]] == pytest.approx(0.5 * forward[[0, 2]] - 0.2 * left[[0, 2]])
    assert np.array_equal(moved[[1, 3, 4, 5, 6]], box[[1, 3, 4, 5, 6]])
    # a box length forward, its back corners stand where its front ones were
    ahead = box_edit.corners(box_edit.moved_along(box, box[5], 0.0))
    assert ahead[[3, 2]] == pytest.approx(box_edit.corners(box)[[0, 1]])


def test_the_orbit_camera_starts_where_the_viewpoint_is_and_keeps_its_distance():
    viewpoint = Viewpoint()
    camera = OrbitCamera.from_viewpoint(viewpoint)
    assert camera.viewpoint().eye_m == pytest.approx(viewpoint.eye_m)
    turned = camera.orbited(0.8, 0.3).viewpoint()
    assert np.linalg.norm(np.subtract(turned.eye_m, turned.target_m)) == pytest.approx(
        camera.distance_m
    )
    assert camera.orbited(0.0, 10.0).elevation_rad < np.pi / 2  # never over the top
    panned = camera.panned(0.5, 0.0)
    assert np.linalg.norm(np.subtract(panned.target_m, camera.target_m)) > 0
    assert camera.zoomed(0.5).distance_m == pytest.approx(camera.distance_m / 2)


def test_footprint_distance_is_zero_inside_and_to_the_nearest_edge_outside():
    centre = BOX[[0, 2]]
    length_axis, width_axis = box_edit.axes(BOX[6])
    inside = centre + 1.5 * length_axis
    outside = centre + (BOX[4] / 2 + 0.3) * width_axis
    distance = footprint_distance_m(np.stack([BOX, BOX]), inside)
    assert distance == pytest.approx([0.0, 0.0])
    assert footprint_distance_m(BOX[None], outside)[0] == pytest.approx(0.3)


def test_a_camera_fixed_in_the_world_keeps_the_scene_still_and_one_following_keeps_the_ego(
    tracking_dataset,
):
    """0001 frames 31 → 50 (the ego vehicle drives on): points fixed in the world stay on the
    same pixels under a camera not following the ego; under one following it, points fixed to
    the ego vehicle do."""
    old, new = world_from_rect(tracking_dataset, ["000031", "000050"])
    camera = OrbitCamera.from_viewpoint(Viewpoint()).orbited(0.7, 0.2)
    still = camera_for_frame(camera, old, new, follow_ego=False)
    ahead = np.array([[x, 1.7, z] for x in (-6.0, 0.0, 6.0) for z in (8.0, 20.0, 35.0)])
    seen = np.hstack([ahead, np.ones((len(ahead), 1))]) @ np.linalg.solve(new, old).T
    assert np.linalg.norm(seen[:, :3] - ahead, axis=1).min() > 5.0  # it has driven on
    pixels = camera.viewpoint().project(ahead, 640, 400)
    # within 2 px: the view's up stays the new frame's −y, the ego's pitch and roll not followed
    assert still.viewpoint().project(seen[:, :3], 640, 400) == pytest.approx(pixels, abs=2.0)
    jumped = camera.viewpoint().project(seen[:, :3], 640, 400) - pixels  # had it not moved
    assert np.nanmax(np.abs(jumped)) > 50.0
    assert camera_for_frame(camera, old, new, follow_ego=True) == camera
    assert camera_for_frame(camera, None, new, follow_ego=False) == camera  # no ego poses
