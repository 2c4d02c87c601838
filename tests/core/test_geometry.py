"""Geometry on synthetic data: frame round trips, box conventions, points in boxes, IoUs."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fusion_core import geometry
from fusion_core.model import Calibration, Frame

P2 = np.array([[721.5, 0.0, 609.6, 44.86], [0.0, 721.5, 172.9, 0.2164], [0.0, 0.0, 1.0, 0.0027]])
IMAGE_SHAPE = (375, 1242)

finite = {"allow_nan": False, "allow_infinity": False}
angles = st.floats(-np.pi, np.pi, **finite)
sizes = st.floats(0.3, 5.0, **finite)


def rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """(3, 3) rotation z(yaw) · y(pitch) · x(roll)."""
    cz, sz, cy, sy, cx, sx = (f(a) for a in (yaw, pitch, roll) for f in (np.cos, np.sin))
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ ry @ rx


# velo (x fwd, y left, z up) -> camera (x right, y down, z fwd), as on KITTI's rig.
VELO_AXES_TO_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def make_calib(tilt=(0.0, 0.0, 0.0), rect_tilt=(0.0, 0.0, 0.0), offset=(0.0, 0.0, 0.0)):
    """A KITTI-like calibration whose velo→camera rotation is the axis swap times small tilts."""
    tr = np.zeros((3, 4))
    tr[:, :3] = VELO_AXES_TO_CAMERA @ rotation(*tilt)
    tr[:, 3] = offset
    p = P2.copy()
    return Calibration(p, p, p, p, rotation(*rect_tilt), tr, np.eye(3, 4))


small_angles = st.tuples(*[st.floats(-0.05, 0.05, **finite)] * 3)
offsets = st.tuples(*[st.floats(-1.0, 1.0, **finite)] * 3)
calibs = st.builds(make_calib, small_angles, small_angles, offsets)


@st.composite
def rect_boxes(draw, count_range=(1, 6), near=(0.0, 1.5, 15.0), spread=3.0):
    """(N, 7) rect boxes around ``near``, so that pairs overlap often."""
    count = draw(st.integers(*count_range))
    coords = st.floats(-spread, spread, **finite)
    rows = []
    for _ in range(count):
        x, z = near[0] + draw(coords), near[2] + draw(coords)
        y = near[1] + draw(st.floats(-0.5, 0.5, **finite))
        rows.append([x, y, z, draw(sizes), draw(sizes), draw(sizes), draw(angles)])
    return np.array(rows)


def angle_difference(a, b):
    return np.abs(geometry.wrap_angle(np.asarray(a) - np.asarray(b)))


@settings(max_examples=40, deadline=None)
@given(calib=calibs, boxes=rect_boxes())
def test_camera_lidar_camera_round_trip_both_conventions(calib, boxes):
    for to_lidar, to_rect in [
        (geometry.boxes_rect_to_lidar_center, geometry.boxes_lidar_center_to_rect),
        (geometry.boxes_rect_to_lidar_bottom, geometry.boxes_lidar_bottom_to_rect),
    ]:
        back = to_rect(to_lidar(boxes, calib), calib)
        np.testing.assert_allclose(back[:, :6], boxes[:, :6], atol=1e-6)
        assert angle_difference(back[:, 6], boxes[:, 6]).max() < 1e-6


def test_lidar_conventions_on_an_untilted_rig():
    """On an ideal rig both LiDAR conventions describe the same physical box as the rect box."""
    calib = make_calib()
    # A car 10 m ahead, 2 m to the left, heading 30° left of forward (velo yaw +π/6).
    h, w, length, heading = 1.5, 1.8, 4.0, np.pi / 6
    centre = geometry.boxes_lidar_center_to_rect(
        [[10, 2, -1 + h / 2, length, w, h, heading]], calib
    )
    np.testing.assert_allclose(centre[0, :6], [-2, 1, 10, h, w, length], atol=1e-12)
    # Its length axis in velo (cos, sin) of the heading is rect (x, z) = (−sin, cos).
    direction = np.array([np.cos(centre[0, 6]), -np.sin(centre[0, 6])])
    np.testing.assert_allclose(direction, [-np.sin(heading), np.cos(heading)], atol=1e-12)
    bottom = geometry.boxes_lidar_bottom_to_rect([[10, 2, -1, w, length, h, centre[0, 6]]], calib)
    np.testing.assert_allclose(bottom, centre, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(calib=calibs, seed=st.integers(0, 2**16))
def test_point_frames_round_trip(calib, seed):
    points = np.random.default_rng(seed).uniform([-20, -20, -3], [60, 20, 3], (50, 3))
    back = geometry.rect_to_velo(geometry.velo_to_rect(points, calib), calib)
    np.testing.assert_allclose(back, points, atol=1e-9)


def test_image_to_rect_inverts_rect_to_image():
    points = np.random.default_rng(1).uniform([-10, -2, 1], [10, 3, 70], (100, 3))
    uv, depth = geometry.rect_to_image(points, P2)
    np.testing.assert_array_equal(depth, points[:, 2])
    np.testing.assert_allclose(geometry.image_to_rect(uv, depth, P2), points, atol=1e-9)
    # A point on the optical axis, beyond the baseline offset, lands near the principal point.
    ((u, v),) = geometry.rect_to_image([[0.0, 0.0, 1e6]], P2)[0]
    assert u == pytest.approx(P2[0, 2], abs=1e-3) and v == pytest.approx(P2[1, 2], abs=1e-3)


def test_project_velo_to_image_keeps_points_in_front_and_inside():
    calib = make_calib()
    points_velo = np.array(
        [
            [10.0, 0.0, 0.0],  # straight ahead: kept
            [-10.0, 0.0, 0.0],  # behind the camera
            [0.05, 0.0, 0.0],  # in front but nearer than min_depth
            [10.0, 30.0, 0.0],  # ahead, far left: outside the image
            [20.0, -3.0, 1.0],  # ahead, right and up: kept
        ],
        np.float32,
    )
    projected = geometry.project_velo_to_image(points_velo, calib, IMAGE_SHAPE)
    np.testing.assert_array_equal(projected.index, [0, 4])
    uv, _ = geometry.rect_to_image(geometry.velo_to_rect(points_velo[[0, 4]], calib), P2)
    np.testing.assert_allclose(projected.uv, uv)
    np.testing.assert_allclose(projected.depth, [10.0, 20.0])
    frame = Frame.from_arrays("000000", calib, np.zeros((*IMAGE_SHAPE, 3), np.uint8), points_velo)
    np.testing.assert_array_equal(frame.projected.index, [0, 4])


@settings(max_examples=20, deadline=None)
@given(calib=calibs, seed=st.integers(0, 2**16))
def test_project_velo_to_image_matches_the_plain_projection(calib, seed):
    """The chunked float32 prefilter loses no point, also at the image border and min_depth."""
    rng = np.random.default_rng(seed)
    height, width = IMAGE_SHAPE
    border_uv = np.array([[0, 10], [-1e-6, 10], [width - 1e-6, 10], [width, 10], [10, height]])
    uv = np.vstack([border_uv, rng.uniform([-50, -50], [width + 50, height + 50], (200, 2))])
    depth = np.concatenate([np.full(5, 30.0), rng.uniform(-5, 80, 200)])
    depth[-3:] = [0.1 - 1e-9, 0.1 + 1e-9, 0.1]
    points_velo = geometry.rect_to_velo(geometry.image_to_rect(uv, depth, P2), calib)
    points_velo = np.vstack([points_velo, rng.uniform([-80, -80, -3], [80, 80, 3], (70_000, 3))])
    projected = geometry.project_velo_to_image(points_velo, calib, IMAGE_SHAPE)
    plain_uv, plain_depth = geometry.rect_to_image(geometry.velo_to_rect(points_velo, calib), P2)
    u, v = plain_uv.T
    expected = (plain_depth > 0.1) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    np.testing.assert_array_equal(projected.index, np.flatnonzero(expected))
    np.testing.assert_allclose(projected.uv, plain_uv[expected])


@given(theta=angles)
def test_box_corner_conventions(theta):
    box = np.array([[1.0, 2.0, 10.0, 1.5, 1.0, 4.0, theta]])
    corners = geometry.box_corners_rect(box)[0]
    length_axis = np.array([np.cos(theta), -np.sin(theta)])
    width_axis = np.array([np.sin(theta), np.cos(theta)])
    expected = [
        [1, 10] + 2.0 * sl * length_axis + 0.5 * sw * width_axis
        for sl, sw in [(1, 1), (1, -1), (-1, -1), (-1, 1)]
    ]
    np.testing.assert_allclose(corners[:4][:, [0, 2]], expected, atol=1e-12)
    np.testing.assert_allclose(corners[4:][:, [0, 2]], corners[:4][:, [0, 2]])
    np.testing.assert_allclose(corners[:4, 1], 2.0)
    np.testing.assert_allclose(corners[4:, 1], 0.5)
    footprint = geometry.bev_corners(box)[0]
    x, z = footprint.T
    signed_area = 0.5 * np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z)
    assert signed_area == pytest.approx(4.0)
    assert {tuple(p) for p in np.round(footprint, 9)} == {tuple(p) for p in np.round(expected, 9)}


@given(theta=angles)
def test_points_in_boxes_constructed_cases(theta):
    box = np.array([[3.0, 1.0, 20.0, 2.0, 1.0, 4.0, theta]])  # spans y in [-1, 1]
    centre = np.array([3.0, 0.0, 20.0])
    length_axis = np.array([np.cos(theta), 0.0, -np.sin(theta)])
    width_axis = np.array([np.sin(theta), 0.0, np.cos(theta)])
    up = np.array([0.0, -1.0, 0.0])
    cases = {
        (0.0, 0.0, 0.0): True,
        (1.95, 0.0, 0.0): True,
        (2.05, 0.0, 0.0): False,
        (-2.05, 0.0, 0.0): False,
        (0.0, 0.45, 0.0): True,
        (0.0, -0.55, 0.0): False,
        (1.9, -0.45, 0.95): True,
        (0.0, 0.0, 1.05): False,  # above the top
        (0.0, 0.0, -1.05): False,  # below the bottom
        (0.45, 1.9, 0.0): False,  # the length and width axes swapped
    }
    offsets = np.array(list(cases))
    points = centre + offsets @ np.stack([length_axis, width_axis, up])
    inside = geometry.points_in_boxes_rect(points, box)
    assert inside.shape == (len(cases), 1)
    np.testing.assert_array_equal(inside[:, 0], list(cases.values()))
    far_box = box + [50, 0, 0, 0, 0, 0, 0]
    two_boxes = geometry.points_in_boxes_rect(points, np.vstack([box, far_box]))
    np.testing.assert_array_equal(two_boxes[:, 0], inside[:, 0])
    assert not two_boxes[:, 1].any()


@settings(max_examples=30, deadline=None)
@given(rotation_y=st.lists(angles, min_size=1, max_size=5), seed=st.integers(0, 2**16))
def test_alpha_round_trip(rotation_y, seed):
    rng = np.random.default_rng(seed)
    location = rng.uniform([-30, -1, 0.5], [30, 3, 70], (len(rotation_y), 3))
    alpha = geometry.alpha_from_rotation_y(np.array(rotation_y), location)
    assert np.all((alpha >= -np.pi) & (alpha < np.pi))
    back = geometry.rotation_y_from_alpha(alpha, location)
    assert angle_difference(back, rotation_y).max() < 1e-9


def test_alpha_values():
    location = np.array([[0.0, 1.0, 10.0], [10.0, 1.0, 10.0]])
    alpha = geometry.alpha_from_rotation_y(np.array([0.3, 0.3]), location)
    np.testing.assert_allclose(alpha, [0.3, 0.3 - np.pi / 4])


def test_iou_2d():
    a = np.array([[0, 0, 10, 10], [0, 0, 0, 0]], float)
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]], float)
    np.testing.assert_allclose(geometry.iou_2d(a, b), [[1, 50 / 150, 0], [0, 0, 0]])


def test_project_boxes_to_image():
    boxes = np.array(
        [
            [1.0, 1.5, 10.0, 1.5, 1.6, 4.0, 0.3],  # in front, inside the image
            [0.0, 1.5, 0.5, 1.5, 1.6, 4.0, 0.3],  # straddling the camera plane
            [0.0, 1.5, -5.0, 1.5, 1.6, 4.0, 0.3],  # wholly behind
        ]
    )
    result = geometry.project_boxes_to_image(boxes, P2, IMAGE_SHAPE)
    uv, _ = geometry.rect_to_image(geometry.box_corners_rect(boxes[:1]).reshape(-1, 3), P2)
    np.testing.assert_allclose(result[0], [*uv.min(axis=0), *uv.max(axis=0)])
    assert np.all(np.isfinite(result[1]))
    assert result[1, 0] == 0 and result[1, 2] == IMAGE_SHAPE[1] - 1  # spills over both sides
    assert np.all(np.isnan(result[2]))


def sample_iou(a: np.ndarray, b: np.ndarray, bev: bool, count: int = 400_000) -> float:
    """Monte-Carlo IoU of two boxes from points uniform in their joint bounding box."""
    corners = geometry.box_corners_rect(np.vstack([a, b])).reshape(-1, 3)
    low, high = corners.min(axis=0), corners.max(axis=0)
    points = np.random.default_rng(0).uniform(low, high, (count, 3))
    if bev:  # every point at mid-height of both boxes, so only the footprints matter
        a, b = a.copy(), b.copy()
        a[1] = b[1] = a[3] = b[3] = 1.0
        points[:, 1] = 0.5
    inside = geometry.points_in_boxes_rect(points, np.vstack([a, b]))
    both, either = np.sum(inside[:, 0] & inside[:, 1]), np.sum(inside[:, 0] | inside[:, 1])
    return both / either


@settings(max_examples=25, deadline=None)
@given(boxes=rect_boxes(count_range=(2, 2), spread=2.0))
def test_rotated_ious_agree_with_monte_carlo(boxes):
    a, b = boxes
    assert geometry.bev_iou(a, b)[0, 0] == pytest.approx(sample_iou(a, b, bev=True), abs=1e-2)
    assert geometry.iou_3d(a, b)[0, 0] == pytest.approx(sample_iou(a, b, bev=False), abs=1e-2)


def test_known_rotated_overlaps():
    box = np.array([[0.0, 1.0, 10.0, 1.0, 2.0, 4.0, 0.4]])
    crossed = box + [0, 0, 0, 0, 0, 0, np.pi / 2]  # 2×2 square common to two 2×4 rectangles
    assert geometry.bev_intersection_area(box, crossed)[0, 0] == pytest.approx(4.0)
    assert geometry.bev_iou(box, crossed)[0, 0] == pytest.approx(4 / 12)
    lowered = box + [0, 0.5, 0, 0, 0, 0, 0]  # half the height in common
    assert geometry.iou_3d(box, lowered)[0, 0] == pytest.approx(1 / 3)
    assert geometry.bev_iou(box, lowered)[0, 0] == pytest.approx(1.0)


@settings(max_examples=30, deadline=None)
@given(a=rect_boxes(), b=rect_boxes())
def test_ious_identical_symmetric_and_bounded(a, b):
    for iou in (geometry.bev_iou, geometry.iou_3d):
        np.testing.assert_allclose(np.diag(iou(a, a)), 1.0, atol=1e-9)
        ab = iou(a, b)
        assert ab.shape == (len(a), len(b))
        np.testing.assert_allclose(ab, iou(b, a).T, atol=1e-9)
        assert np.all((ab >= 0) & (ab <= 1 + 1e-9))
        pairwise = [[iou(a[i], b[j])[0, 0] for j in range(len(b))] for i in range(len(a))]
        np.testing.assert_allclose(ab, pairwise, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(a=rect_boxes(count_range=(1, 1)), gap=st.floats(0.01, 5.0, **finite), theta=angles)
def test_ious_zero_for_disjoint_boxes(a, gap, theta):
    # Shift a copy by more than the circumscribed diameter plus a gap, in any direction.
    diameter = np.hypot(a[0, 4], a[0, 5])
    shift = (diameter + gap) * np.array([np.cos(theta), 0, np.sin(theta)])
    b = a.copy()
    b[0, :3] += shift
    b[0, 6] = -theta
    assert geometry.bev_iou(a, b)[0, 0] == 0.0
    assert geometry.iou_3d(a, b)[0, 0] == 0.0
    above = a.copy()
    above[0, 1] -= a[0, 3] + gap  # stacked on top: same footprint, no common height
    assert geometry.iou_3d(a, above)[0, 0] == 0.0
    assert geometry.bev_iou(a, above)[0, 0] == pytest.approx(1.0)


def test_empty_inputs():
    empty = np.zeros((0, 7))
    one = np.array([[0.0, 1.0, 10.0, 1.0, 2.0, 4.0, 0.4]])
    assert geometry.iou_3d(empty, one).shape == (0, 1)
    assert geometry.bev_iou(one, empty).shape == (1, 0)
    assert geometry.points_in_boxes_rect(np.zeros((0, 3)), one).shape == (0, 1)
    assert geometry.project_boxes_to_image(empty, P2, IMAGE_SHAPE).shape == (0, 4)
    assert geometry.box_corners_rect(empty).shape == (0, 8, 3)


def test_greedy_nms_keeps_what_no_kept_box_suppresses():
    # 1 suppresses 0 and 0 would suppress 2: with 0 gone, 2 stays. 3 ties 2 and follows it.
    suppresses = np.zeros((4, 4), bool)
    suppresses[1, 0] = suppresses[0, 1] = True
    suppresses[0, 2] = suppresses[2, 0] = True
    keep = geometry.greedy_nms(suppresses, np.array([0.8, 0.9, 0.5, 0.5]))
    assert keep.tolist() == [1, 2, 3]
    assert geometry.greedy_nms(np.zeros((0, 0), bool), np.zeros(0)).shape == (0,)
