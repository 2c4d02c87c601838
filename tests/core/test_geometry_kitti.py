"""Geometry against the real KITTI frames of the sample pack (``kitti_root``)."""

from __future__ import annotations

import numpy as np

from fusion_core import geometry
from fusion_core.kitti import read_calib, read_label

# Classes whose label_2 2D box is the tight box of the projected cuboid. A pedestrian's cuboid
# encloses the limbs of any stride, so only its vertical extent matches its 2D box.
RIGID_CLASSES = ("Car", "Van", "Truck", "Tram", "Misc", "Cyclist")
ZHULF0804_CAR_LABEL = 2  # zhulf0804's class index of Car


def unoccluded_untruncated(kitti_dataset, frame_id):
    """The frame (with calib, image shape) and its fully visible labelled objects."""
    frame = kitti_dataset.frame(frame_id)
    labels = kitti_dataset.labels(frame_id)
    visible = (labels.class_name != "DontCare") & (labels.occluded == 0)
    return frame, labels[visible & (labels.truncated == 0)]


def test_label_2d_boxes_agree_with_projected_3d_boxes(kitti_dataset):
    rigid_ious, pedestrian_rows = [], []
    for frame_id in kitti_dataset.frame_ids:
        frame, boxes = unoccluded_untruncated(kitti_dataset, frame_id)
        projected = geometry.project_boxes_to_image(boxes.array7, frame.calib.P2, frame.image_shape)
        iou = np.diag(geometry.iou_2d(projected, boxes.box2d))
        rigid = np.isin(boxes.class_name, RIGID_CLASSES)
        rigid_ious += [
            (frame_id, name, value)
            for name, value in zip(boxes.class_name[rigid], iou[rigid], strict=True)
        ]
        pedestrian = boxes.class_name == "Pedestrian"
        pedestrian_rows += list(zip(projected[pedestrian], boxes.box2d[pedestrian], strict=True))
    assert len(rigid_ious) >= 40  # the sample pack holds ~55 such objects
    bad = [row for row in rigid_ious if row[2] < 0.9]
    assert not bad, f"label 2D box vs projected 3D box IoU < 0.9: {bad}"
    assert pedestrian_rows
    for projected, label in pedestrian_rows:
        top, bottom = max(projected[1], label[1]), min(projected[3], label[3])
        vertical_iou = (bottom - top) / (max(projected[3], label[3]) - min(projected[1], label[1]))
        assert vertical_iou >= 0.9
        assert projected[0] <= (label[0] + label[2]) / 2 <= projected[2]


def test_lidar_points_of_frame_000008_cars(kitti_dataset):
    frame = kitti_dataset.frame("000008")
    labels = kitti_dataset.labels("000008")
    cars = labels[(labels.class_name == "Car") & (labels.occluded == 0)]
    assert len(cars) >= 2
    projected = frame.projected
    inside = geometry.points_in_boxes_rect(projected.points_rect, cars.array7)
    mirrored = cars.array7 * [1, 1, 1, 1, 1, 1, -1]  # rotation_y with the wrong sign
    inside_mirrored = geometry.points_in_boxes_rect(projected.points_rect, mirrored)
    nearest_corner_depth = geometry.box_corners_rect(cars.array7)[..., 2].min(axis=1)
    u, v = projected.uv.T
    for k, (x1, y1, x2, y2) in enumerate(cars.box2d):
        in_box2d = (u >= x1) & (u <= x2) & (v >= y1) & (v <= y2)
        points = in_box2d & inside[:, k]
        # The points of the 3D box project into its label's 2D box (all of them, measured).
        assert points.sum() >= 0.95 * inside[:, k].sum()
        if cars.center[k, 2] < 40:
            assert points.sum() >= 10
        # The scan sees the faces towards the sensor: the points lie on the box's near side, so
        # their median depth is compared with the nearest corner's (the centre's is up to l/2
        # further: 1.5 m for the car 33 m ahead, seen from behind).
        median_depth = np.median(projected.depth[points])
        assert abs(median_depth - nearest_corner_depth[k]) < 1.0
        assert median_depth < cars.center[k, 2]
        # The right rotation_y sign gathers clearly more of the car than the mirrored box.
        assert inside[:, k].sum() > 1.3 * inside_mirrored[:, k].sum()


def test_zhulf0804_pointpillars_car_lands_on_ground_truth(kitti_root):
    data = kitti_root / "reduced" / "training"
    calib = read_calib(data / "calib" / "000134.txt")
    labels = read_label(data / "label_2" / "000134.txt")
    # One box a line: x y z w l h yaw score label (bottom centre in velo; docs/lidar_sources.md).
    rows = np.loadtxt(kitti_root / "detections" / "pointpillars_zhulf0804" / "000134.txt", ndmin=2)
    cars = rows[rows[:, 8] == ZHULF0804_CAR_LABEL]
    detected = geometry.boxes_lidar_bottom_to_rect(cars[:, :7], calib)
    truth = labels[labels.class_name == "Car"].array7
    best = int(np.argmax(cars[:, 7]))
    iou_3d = geometry.iou_3d(detected[best], truth)[0]
    bev_iou = geometry.bev_iou(detected[best], truth)[0]
    nearest = int(np.argmin(np.linalg.norm(truth[:, [0, 2]] - detected[best, [0, 2]], axis=1)))
    assert np.argmax(iou_3d) == nearest
    # Measured 0.746 BEV and 0.689 3D (the detection sits 0.3 m nearer and 0.1 m higher than
    # the label): a hit at KITTI's 0.5 threshold, just under the 0.7 one.
    assert bev_iou[nearest] > 0.7
    assert iou_3d[nearest] > 0.65
    assert np.count_nonzero(iou_3d) == 1


def test_label_boxes_round_trip_through_both_lidar_conventions(kitti_dataset):
    """Every labelled box of the 33 frames, camera → LiDAR → camera with its frame's calib."""
    count = 0
    for frame_id in kitti_dataset.frame_ids:
        calib = kitti_dataset.frame(frame_id).calib
        labels = kitti_dataset.labels(frame_id)
        boxes = labels[labels.class_name != "DontCare"].array7
        for to_lidar, to_rect in (
            (geometry.boxes_rect_to_lidar_center, geometry.boxes_lidar_center_to_rect),
            (geometry.boxes_rect_to_lidar_bottom, geometry.boxes_lidar_bottom_to_rect),
        ):
            back = to_rect(to_lidar(boxes, calib), calib)
            np.testing.assert_allclose(back[:, :6], boxes[:, :6], atol=1e-6, err_msg=frame_id)
            np.testing.assert_array_less(
                np.abs(geometry.wrap_angle(back[:, 6] - boxes[:, 6])), 1e-6
            )
        count += len(boxes)
    assert count >= 100  # 114 boxes besides DontCare
