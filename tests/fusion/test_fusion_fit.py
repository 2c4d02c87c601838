"""The fit of position, size and yaw: the sides the sensor sees, the class's sizes for the rest."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scene import (
    CAMERA_HEIGHT_M,
    IMAGE_SHAPE,
    frame_of,
    ground,
    kitti_calib,
    lidar_boxes,
    solid_box,
)

from fusion_core.config import FusionConfig, RefinementConfig, with_overrides
from fusion_core.fusion import fuse
from fusion_core.fusion.fit import Silhouette, fit_box
from fusion_core.fusion.priors import ClassPrior
from fusion_core.fusion.refine import refine_box
from fusion_core.fusion.sizes import load_class_sizes
from fusion_core.geometry import box_corners_rect, iou_3d, project_boxes_extent
from fusion_core.lint.beams import HDL64E, ray_box_intervals, ray_directions
from fusion_core.model import Detections2D
from fusion_core.pointcloud import GroundPlane

CAR = ClassPrior((1.5, 1.63, 3.88), (0.104, 0.089, 0.445))  # resources/class_priors.toml
GROUND = GroundPlane.level(CAMERA_HEIGHT_M)


def _visible_faces(box7, step=0.08):
    """(N, 3) rect points on the vertical faces of the (7,) box that face the origin, from
    0.3 m above the ground to the roof (what the LiDAR sees of it, the ground removed)."""
    x, y, z, h, w, length, yaw = box7
    length_axis = np.array([np.cos(yaw), -np.sin(yaw)])
    width_axis = np.array([np.sin(yaw), np.cos(yaw)])
    centre = np.array([x, z])
    faces = []
    sides = (
        (length_axis, length / 2, (h - 0.3, w, 0.05)),
        (width_axis, w / 2, (h - 0.3, 0.05, length)),
    )
    for axis, half, size in sides:
        for sign in (-1, 1):
            face_centre = centre + sign * half * axis
            if face_centre @ (sign * axis) < 0:  # the origin lies beyond this face
                mid = (face_centre[0], y - 0.3 - (h - 0.3) / 2, face_centre[1])
                faces.append(solid_box(mid, size, yaw, step))
    return np.vstack(faces)


#: rect position of the HDL-64E: above and behind the camera (KITTI's calibration, to 0.01 m)
LIDAR_RECT = np.array([0.0, -0.08, -0.27])


def _lidar_sees(box7, noise_m=0.02, seed=0):
    """(N, 3) rect points where the HDL-64E's shots (its 64 beams, every 0.18° within ±50° of
    straight ahead) first meet the (7,) box, ``noise_m`` of range noise, those within the
    ground's clearance (0.25 m) removed: the box as the LiDAR samples it."""
    shots = HDL64E.rays_in((-25.0, 2.5), (-50.0, 50.0))
    velo = ray_directions(shots[:, 0], shots[:, 1])
    rect = np.column_stack([-velo[:, 1], -velo[:, 2], velo[:, 0]])
    entry, exit_ = ray_box_intervals(LIDAR_RECT, rect, box7)
    hit = entry < exit_
    ranges = entry[hit] + np.random.default_rng(seed).normal(0, noise_m, hit.sum())
    points = LIDAR_RECT + ranges[:, None] * rect[hit]
    return points[points[:, 1] < box7[1] - 0.25]


def test_an_l_shaped_car_gets_its_size_position_and_yaw():
    truth = np.array([5.0, CAMERA_HEIGHT_M, 15.0, 1.45, 1.55, 3.1, -1.9])  # side and rear seen
    points = _visible_faces(truth)
    assert len(points) > 100 and np.ptp(box_corners_rect(truth[None])[0][:, 0]) > 1
    wrong = truth + np.array([0.2, 0.0, 0.3, 0.05, 0.05, 1.3, -0.1])  # 4.4 m long, 6° off
    fitted, refinement = fit_box(wrong, points, GROUND, CAR, RefinementConfig())
    assert refinement.applied
    assert iou_3d(fitted[None], truth[None])[0, 0] >= 0.7  # the strict criterion for a car
    assert abs(fitted[5] - truth[5]) < 0.25  # the length is measured from the side seen
    kept, _ = refine_box(wrong, points, RefinementConfig())  # the size-keeping refinement
    assert iou_3d(kept[None], truth[None])[0, 0] < 0.7


def test_a_car_seen_from_behind_takes_its_unseen_length_from_the_class():
    truth = np.array([0.2, CAMERA_HEIGHT_M, 20.0, 1.5, 1.7, 4.4, -np.pi / 2])
    points = _visible_faces(truth)
    assert np.ptp(points[:, 2]) < 0.1  # only the rear is seen
    wrong = truth + np.array([0.0, 0.0, 0.3, 0.0, 0.0, -1.4, 0.0])  # 3 m long: its rear 1 m off
    fitted, _ = fit_box(wrong, points, GROUND, CAR, RefinementConfig())
    assert abs(fitted[4] - truth[4]) < 0.1  # the width is seen
    assert abs(fitted[5] - CAR.hwl_m[2]) < 0.1  # the length is not: the class's typical one
    rear = truth[2] - truth[5] / 2
    assert abs(fitted[2] - fitted[5] / 2 - rear) < 0.1  # the rear stays where it was seen


def test_fusion_fits_the_size_with_refinement_fit_size(kitti_root):
    truth = np.array([5.0, CAMERA_HEIGHT_M, 15.0, 1.45, 1.55, 3.1, -1.9])
    points = np.vstack([ground(), _visible_faces(truth)])
    frame = frame_of(kitti_calib(kitti_root), points)
    wrong = truth + np.array([0.2, 0.0, 0.3, 0.05, 0.05, 1.3, -0.1])  # 4.4 m long
    centre = wrong[:3] - np.array([0.0, wrong[3] / 2, 0.0])
    boxes = lidar_boxes(["Car"], [centre], [wrong[3:6]], [wrong[6]], [0.9])
    lengths = {}
    for fit_size in (False, True):
        config = with_overrides(FusionConfig(), refinement={"fit_size": fit_size})
        [car] = fuse(frame, Detections2D.empty(IMAGE_SHAPE), boxes, config).objects
        lengths[fit_size] = float(car.box.dimensions[0, 2])
        assert iou_3d(car.box.array7, truth[None])[0, 0] >= (0.7 if fit_size else 0.0)
    assert lengths[False] == pytest.approx(4.4)  # refinement keeps the size
    assert abs(lengths[True] - truth[5]) < 0.3


def test_the_mask_s_top_edge_gives_the_height_the_lidar_misses(kitti_root):
    # a 1.7 m car at 32 m whose LiDAR points reach only 0.9 m (glass, a roof met at grazing
    # incidence): the top of its camera mask, where the box's projection ends, gives its top
    calib = kitti_calib(kitti_root)
    bottom = 1.55
    truth = np.array([6.0, bottom, 32.0, 1.7, 1.6, 4.0, -np.pi / 2])
    x1, y1, x2, y2 = project_boxes_extent(truth[None], calib.P2)[0]
    mask = np.zeros(IMAGE_SHAPE, bool)
    mask[int(round(y1)) : int(round(y2)), int(round(x1)) : int(round(x2))] = True
    silhouette = Silhouette.of_mask(mask, calib.P2, 2.0)
    assert silhouette.top_row == round(y1)
    cut = np.zeros(IMAGE_SHAPE, bool)
    cut[:50, 600:700] = True
    assert Silhouette.of_mask(cut, calib.P2, 2.0).top_row is None  # its top is outside the image
    assert Silhouette.of_mask(np.zeros(IMAGE_SHAPE, bool), calib.P2, 2.0) is None
    low = _visible_faces(truth)
    low = low[low[:, 1] > bottom - 0.9]  # the points up to 0.9 m
    ground_plane = GroundPlane.level(bottom)
    fitted, _ = fit_box(truth, low, ground_plane, CAR, RefinementConfig(), silhouette)
    alone, _ = fit_box(truth, low, ground_plane, CAR, RefinementConfig())
    assert abs(fitted[3] - 1.7) < 0.1 < abs(alone[3] - 1.7)


@pytest.mark.parametrize(
    "truth",
    [
        [5.0, CAMERA_HEIGHT_M, 15.0, 1.45, 1.55, 3.1, -1.9],
        [-4.0, CAMERA_HEIGHT_M, 12.0, 1.5, 1.7, 4.4, -1.3],
        [3.0, CAMERA_HEIGHT_M, 25.0, 1.5, 1.6, 3.6, -1.75],
    ],
)
def test_a_face_seen_whole_spans_its_size_and_no_more(truth):
    # the rear and a side seen whole, as the LiDAR samples them: a car's points reach its
    # label's ends (tracking 0001), nothing is added to them
    truth = np.array(truth)
    wrong = truth + np.array([0.2, 0.0, 0.3, 0.05, 0.05, 0.8, -0.1])
    fitted, _ = fit_box(
        wrong, _lidar_sees(truth), GROUND, CAR, RefinementConfig(), class_name="Car"
    )
    assert abs(fitted[4] - truth[4]) < 0.05
    assert iou_3d(fitted[None], truth[None])[0, 0] >= 0.85


def test_a_tall_car_seen_from_behind_takes_the_length_of_tall_cars():
    # only the rear is seen (sampled evenly: its height and width shown exactly): the length is
    # the labels' given the height and width seen (the joint distribution), not the median
    truth = np.array([0.2, CAMERA_HEIGHT_M, 20.0, 1.7, 1.8, 4.2, -np.pi / 2])
    wrong = truth + np.array([0.0, 0.0, 0.3, 0.0, 0.0, -0.6, 0.0])
    fitted, _ = fit_box(
        wrong, _visible_faces(truth), GROUND, CAR, RefinementConfig(), class_name="Car"
    )
    cars = load_class_sizes()["Car"]
    alike = (np.abs(cars.hwl_m[:, :2] - truth[3:5]) < 0.05).all(axis=1)
    alike_length = np.median(np.repeat(cars.hwl_m[alike, 2], cars.count[alike].astype(int)))
    assert alike_length > CAR.hwl_m[2] + 0.2  # tall, wide cars are long ones
    assert abs(fitted[5] - alike_length) < abs(CAR.hwl_m[2] - alike_length) / 2
    rear = truth[2] - truth[5] / 2
    assert abs(fitted[2] - fitted[5] / 2 - rear) < 0.1  # the rear stays where it was seen


@pytest.mark.parametrize("length", [3.2, 4.5])
def test_the_mask_s_sides_give_the_length_of_a_car_seen_at_an_angle(kitti_root, length):
    # a car turned 34° to the camera's axis whose far half returns no points (dark paint, the
    # range): the LiDAR shows a lower bound of its length; the mask's sides, where the box's
    # projection ends (2 px inside it, about what tracking 0001 measures), show where its far end is
    calib = kitti_calib(kitti_root)
    truth = np.array([-3.0, CAMERA_HEIGHT_M, 12.0, 1.5, 1.6, length, 0.6])
    faces = _visible_faces(truth)
    along = (faces[:, [0, 2]] - truth[[0, 2]]) @ np.array([np.cos(0.6), -np.sin(0.6)])
    near_half = faces[along > -0.2]  # its length axis points towards the sensor
    x1, y1, x2, y2 = project_boxes_extent(truth[None], calib.P2)[0]
    mask = np.zeros(IMAGE_SHAPE, bool)
    mask[int(y1) : int(y2), int(round(x1 + 2)) : int(round(x2 - 2))] = True
    silhouette = Silhouette.of_mask(mask, calib.P2, 2.0)
    assert None not in silhouette.columns
    wrong = truth + np.array([0.1, 0.0, 0.3, 0.0, 0.0, 3.9 - length, 0.05])
    args = (wrong, near_half, GROUND, CAR, RefinementConfig())
    fitted, refinement = fit_box(*args, silhouette, class_name="Car")
    alone, _ = fit_box(*args, class_name="Car")
    assert "length seen in part" in refinement.reason
    assert abs(fitted[5] - length) < 0.15 < 0.4 < abs(alone[5] - length)
    assert iou_3d(fitted[None], truth[None])[0, 0] >= 0.85


def test_a_box_s_own_mask_is_the_one_its_projection_covers(kitti_root):
    # fusion's refinement fits a draft box before and beside any match: the mask it uses is the
    # one of the box's class whose 2D box its projection overlaps (IoU >= 0.5), chosen from
    # the box alone
    calib = kitti_calib(kitti_root)
    box = np.array([2.0, CAMERA_HEIGHT_M, 15.0, 1.5, 1.6, 3.9, -np.pi / 2])
    x1, y1, x2, y2 = project_boxes_extent(box[None], calib.P2)[0]
    own, person, other = (np.zeros(IMAGE_SHAPE, bool) for _ in range(3))
    own[int(y1) : int(y2), int(x1) : int(x2)] = True
    person[int(y1) : int(y2), int(x1) : int(x2)] = True
    other[150:250, 100:300] = True
    masks = np.stack([other, person, own])
    xyxy = np.array([[100, 150, 300, 250], [x1, y1, x2, y2], [x1, y1, x2, y2]])
    detections = Detections2D(
        np.array(["Car", "Pedestrian", "Car"]), np.array([0.9, 0.9, 0.9]), xyxy, masks
    )
    silhouette = Silhouette.covering(box, "Car", detections, calib.P2, 2.0)
    assert silhouette.columns == (float(int(x1)), float(int(x2)))
    assert silhouette.top_row == float(int(y1))
    elsewhere = box + np.array([-12.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0])
    assert Silhouette.covering(elsewhere, "Car", detections, calib.P2, 2.0) is None
    assert Silhouette.covering(box, "Cyclist", detections, calib.P2, 2.0) is None
