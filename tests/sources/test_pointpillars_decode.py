"""PointPillars pillarisation, anchors and decoding on constructed cases and real KITTI data."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.geometry import (
    bev_iou,
    box_corners_rect,
    boxes_lidar_bottom_to_rect,
    iou_3d,
    project_boxes_to_image,
)
from fusion_core.kitti import read_calib, read_label, read_velodyne
from fusion_core.sources.pointpillars import PointPillarsConfig, detections_to_rect
from fusion_core.sources.pointpillars.anchors import anchor_grid
from fusion_core.sources.pointpillars.decode import (
    LidarDetections,
    bev_iou_lidar,
    decode_deltas,
    decode_head,
    resolve_direction,
    rotated_nms,
    to_zhulf0804_boxes,
)
from fusion_core.sources.pointpillars.pillars import FEATURES_10, pillarise

CONFIG = PointPillarsConfig()


def reference_pillars(points: np.ndarray, config: PointPillarsConfig):
    """Pillars by a plain loop over the points, in scan order (hard voxelisation)."""
    x0, y0, z0, x1, y1, z1 = config.point_range_m
    pillars: dict[tuple[int, int], list[np.ndarray]] = {}
    for point in points:
        x, y, z = (float(v) for v in point[:3])
        if not (x0 < x < x1 and y0 < y < y1 and z0 < z < z1):
            continue
        # float32 voxel index on each axis, as the voxeliser computes it
        index = [
            int(np.floor((np.float32(value) - np.float32(low)) / np.float32(size)))
            for value, low, size in zip(point[:3], (x0, y0, z0), config.voxel_size_m, strict=True)
        ]
        if all(0 <= i < n for i, n in zip(index, config.voxel_counts, strict=True)):
            col, row, _ = index
            pillars.setdefault((row, col), []).append(point)
    return pillars


def test_pillarisation_matches_a_loop_over_a_real_scan(kitti_root):
    points = read_velodyne(kitti_root / "training" / "velodyne" / "000008.bin")
    pillars = pillarise(points, CONFIG)
    expected = reference_pillars(points, CONFIG)

    assert len(pillars) == len(expected) > 5000
    assert [tuple(c) for c in pillars.coords] == list(expected)  # first-appearance order
    assert pillars.features.shape == (len(expected), 32, 9)
    assert pillars.num_points.max() == 32  # dense pillars near the car are capped
    for i in np.linspace(0, len(pillars) - 1, 200).astype(int):
        row, col = pillars.coords[i]
        kept = np.array(expected[(row, col)][:32], np.float32)
        n = len(kept)
        assert pillars.num_points[i] == n
        center = np.array([col * 0.16 + 0.08, row * 0.16 - 39.68 + 0.08])
        features = pillars.features[i]
        np.testing.assert_allclose(features[:n, 0], kept[:, 0] - center[0], atol=1e-5)
        np.testing.assert_allclose(features[:n, 1], kept[:, 1] - center[1], atol=1e-5)
        np.testing.assert_allclose(features[:n, 2:4], kept[:, 2:4], atol=1e-6)
        np.testing.assert_allclose(features[:n, 4:7], kept[:, :3] - kept[:, :3].mean(0), atol=1e-5)
        np.testing.assert_array_equal(features[:n, 7:9], features[:n, 0:2])
        assert not features[n:].any()


def test_the_ten_feature_set_adds_the_z_offset_to_the_pillar_center(kitti_root):
    """mmdetection3d's encoder with a z term: z − (z0 + h/2) replaces z (and is appended)."""
    points = read_velodyne(kitti_root / "training" / "velodyne" / "000008.bin")
    nine, ten = pillarise(points, CONFIG), pillarise(points, CONFIG, FEATURES_10)
    used = np.arange(32)[None, :] < nine.num_points[:, None]
    np.testing.assert_array_equal(ten.coords, nine.coords)
    np.testing.assert_array_equal(
        ten.features[..., [0, 1, 3, 4, 5, 6, 7, 8]], nine.features[..., [0, 1, 3, 4, 5, 6, 7, 8]]
    )
    np.testing.assert_allclose(
        ten.features[..., 2][used], nine.features[..., 2][used] + 1.0, atol=1e-6
    )
    np.testing.assert_array_equal(ten.features[..., 9], ten.features[..., 2])
    assert not ten.features[~used].any()


def test_max_pillars_keeps_the_first_pillars_to_appear(kitti_root):
    points = read_velodyne(kitti_root / "training" / "velodyne" / "000008.bin")
    full = pillarise(points, CONFIG)
    capped = pillarise(points, PointPillarsConfig(max_pillars=1000))
    assert len(capped) == 1000
    np.testing.assert_array_equal(capped.coords, full.coords[:1000])
    np.testing.assert_array_equal(capped.features, full.features[:1000])


def test_a_point_that_rounds_into_the_voxel_past_the_top_is_dropped(kitti_root):
    """z just below the range's top can give (z − z0) / size = nz in float32: the voxeliser
    drops that point, and keeps the highest z whose index is still inside the grid."""
    z0, z1 = (np.float32(CONFIG.point_range_m[k]) for k in (2, 5))
    size_z, levels = np.float32(CONFIG.voxel_size_m[2]), CONFIG.voxel_counts[2]

    def level(z: np.float32) -> int:
        return int(np.floor((z - z0) / size_z))

    past_top, z = None, z1
    while level(z := np.nextafter(z, z0)) >= levels:
        past_top = z
    highest_inside = z
    assert past_top is not None and z0 < past_top < z1 and level(past_top) == levels

    scan = read_velodyne(kitti_root / "training" / "velodyne" / "000008.bin")
    base = pillarise(scan, CONFIG)
    x, y = np.float32(60.05), np.float32(35.05)  # a cell no point of the scan falls in
    (x0, y0), (size_x, size_y) = CONFIG.point_range_m[:2], CONFIG.voxel_size_m[:2]
    cell = [int((y - y0) // size_y), int((x - x0) // size_x)]  # (row, column)
    assert cell not in base.coords.tolist()

    def with_point(z: np.float32):
        return pillarise(np.vstack([scan, np.array([[x, y, z, 0.5]], np.float32)]), CONFIG)

    dropped = with_point(past_top)
    np.testing.assert_array_equal(dropped.coords, base.coords)
    np.testing.assert_array_equal(dropped.features, base.features)
    kept = with_point(highest_inside)
    assert len(kept) == len(base) + 1 and kept.coords[-1].tolist() == cell
    assert kept.num_points[-1] == 1 and kept.features[-1, 0, 2] == highest_inside


def test_anchor_grid_covers_the_range_with_the_class_sizes():
    anchors = anchor_grid(CONFIG)
    assert anchors.shape == (248, 216, 3, 2, 7)
    np.testing.assert_allclose(anchors[0, 0, 2, 1], [0.16, -39.52, -1.78, 1.6, 3.9, 1.56, 1.57])
    np.testing.assert_allclose(anchors[-1, -1, 0, 0, :2], [68.96, 39.52])
    np.testing.assert_allclose(anchor_grid(CONFIG, "mmdet3d")[0, 0, 2, 0, 3:5], [3.9, 1.6])


def test_zero_deltas_give_the_anchors_back():
    anchors = anchor_grid(CONFIG).reshape(-1, 7)[::997]
    np.testing.assert_allclose(decode_deltas(anchors, np.zeros_like(anchors)), anchors, atol=1e-12)


def test_deltas_move_and_scale_the_anchor():
    anchor = np.array([[10.0, 2.0, -1.78, 1.6, 3.9, 1.56, 0.0]])
    deltas = np.array([[0.1, -0.2, 0.5, np.log(1.1), np.log(0.9), np.log(1.2), 0.3]])
    box = decode_deltas(anchor, deltas)[0]
    diagonal = np.hypot(1.6, 3.9)
    center_z = 0.5 * 1.56 + (-1.78 + 1.56 / 2)
    expected = [10 + 0.1 * diagonal, 2 - 0.2 * diagonal, center_z - 1.2 * 1.56 / 2]
    np.testing.assert_allclose(box, [*expected, 1.76, 3.51, 1.872, 0.3], atol=1e-12)


def test_the_direction_bin_flips_yaw_by_pi():
    yaw = np.array([-2.5, -0.4, 0.0, 0.7, 3.0, 4.0])
    for convention in ("zhulf0804", "mmdet3d"):
        bin0 = resolve_direction(yaw, np.zeros(6), convention)
        bin1 = resolve_direction(yaw, np.ones(6), convention)
        np.testing.assert_allclose(bin0 - bin1, -np.pi if convention == "mmdet3d" else np.pi)
        # only the half turn changes: the box axis (yaw modulo π) stays
        np.testing.assert_allclose(np.mod(bin0 - yaw, np.pi) % np.pi, 0, atol=1e-12)
    # zhulf0804: bin 1 -> [-π, 0), bin 0 -> [0, π)
    zhulf = resolve_direction(yaw, np.ones(6), "zhulf0804")
    assert np.all((zhulf >= -np.pi) & (zhulf < 0))


def test_nms_suppresses_a_duplicate_and_keeps_a_separate_box():
    car = [12.0, 3.0, -1.7, 1.6, 3.9, 1.5, 0.2]
    boxes = np.array(
        [car, [12.1, 3.05, -1.7, 1.6, 3.8, 1.5, 0.25], [20.0, -4.0, -1.7, 1.6, 3.9, 1.5, 1.5]]
    )
    keep = rotated_nms(boxes, np.array([0.6, 0.9, 0.5]), iou_threshold=0.01)
    np.testing.assert_array_equal(keep, [1, 2])


def test_lidar_bev_iou_is_the_rect_bev_iou(kitti_root):
    calib = read_calib(kitti_root / "training" / "calib" / "000008.txt")
    a = np.array([[12.0, 3.0, -1.7, 1.6, 3.9, 1.5, 0.2], [15.0, -2.0, -1.5, 0.6, 1.8, 1.7, -1.1]])
    b = a + [0.5, -0.3, 0.0, 0.1, -0.2, 0.0, 0.3]
    lidar = bev_iou_lidar(a, b)
    rect = iou_3d(boxes_lidar_bottom_to_rect(a, calib), boxes_lidar_bottom_to_rect(b, calib))
    assert 0.2 < lidar[0, 0] < 0.9
    # the 3D IoU of boxes with equal heights and bottoms equals the BEV IoU, up to calibration tilt
    np.testing.assert_allclose(np.diag(lidar), np.diag(rect), atol=0.02)
    assert lidar[0, 1] == 0


def test_mmdet3d_boxes_become_the_same_footprints_in_zhulf0804_convention():
    mmdet3d_anchors = anchor_grid(CONFIG, "mmdet3d")[100, 50].reshape(-1, 7)
    zhulf_anchors = anchor_grid(CONFIG)[100, 50].reshape(-1, 7)
    converted = to_zhulf0804_boxes(mmdet3d_anchors, "mmdet3d")
    np.testing.assert_allclose(converted[:, 3:6], zhulf_anchors[:, 3:6])
    # mmdet3d's yaw-0 anchor has the length along x: zhulf0804's yaw-1.57 anchor, and back
    iou = bev_iou_lidar(converted, zhulf_anchors)
    for k in range(3):
        assert iou[2 * k, 2 * k + 1] > 0.99 and iou[2 * k + 1, 2 * k] > 0.99


def encode(boxes: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """The inverse of decode_deltas (zhulf0804's training targets), for building head maps."""
    diagonal = np.hypot(anchors[:, 3], anchors[:, 4])
    center_z = boxes[:, 2] + boxes[:, 5] / 2
    anchor_center_z = anchors[:, 2] + anchors[:, 5] / 2
    return np.column_stack(
        [
            (boxes[:, 0] - anchors[:, 0]) / diagonal,
            (boxes[:, 1] - anchors[:, 1]) / diagonal,
            (center_z - anchor_center_z) / anchors[:, 5],
            np.log(boxes[:, 3:6] / anchors[:, 3:6]),
            boxes[:, 6] - anchors[:, 6],
        ]
    )


def head_maps_for(boxes, labels, scores, rng, convention: str = "zhulf0804"):
    """Head maps (batch dimension removed) that make the given boxes come out of the decoder.

    ``boxes`` (N, 7) are in ``convention``'s own box layout. Each is planted at the anchor of
    its class and cell whose yaw is nearer its axis; every other anchor gets a low score and
    random deltas.
    """
    anchors = anchor_grid(CONFIG, convention)  # (248, 216, 3, 2, 7)
    rows, cols = CONFIG.head_shape
    logits = np.full((rows, cols, 3, 2, 3), -8.0)
    deltas = rng.normal(0, 0.1, (rows, cols, 3, 2, 7))
    direction = rng.normal(0, 1, (rows, cols, 3, 2, 2))
    for box, label, score in zip(boxes, labels, scores, strict=True):
        col = int((box[0] - 0.0) / 0.32)
        row = int((box[1] + 39.68) / 0.32)
        # the regression holds the axis only: yaw modulo π, nearest to the anchor's yaw
        axis_offset = (box[6] - anchors[row, col, label, :, 6] + np.pi / 2) % np.pi - np.pi / 2
        rotation = int(np.abs(axis_offset).argmin())
        anchor = anchors[row, col, label, rotation]
        regressed = np.concatenate([box[:6], [anchor[6] + axis_offset[rotation]]])
        deltas[row, col, label, rotation] = encode(regressed[None], anchor[None])[0]
        logits[row, col, label, rotation, label] = np.log(score / (1 - score))
        if convention == "mmdet3d":  # bin 0: heading in [-π/2, π/2)
            bin0 = (box[6] + np.pi / 2) % (2 * np.pi) < np.pi
        else:  # bin 0: yaw in [0, π)
            bin0 = box[6] % (2 * np.pi) < np.pi
        direction[row, col, label, rotation] = [5.0, -5.0] if bin0 else [-5.0, 5.0]

    def channels_first(a):
        return a.reshape(rows, cols, -1).transpose(2, 0, 1)

    return channels_first(logits), channels_first(deltas), channels_first(direction)


def read_zhulf0804_outputs(shared_root) -> LidarDetections:
    path = shared_root / "kitti" / "detections" / "pointpillars_zhulf0804" / "000134.txt"
    table = np.loadtxt(path)
    return LidarDetections(table[:, :7], table[:, 7], table[:, 8].astype(np.int64))


def assert_same_detections(decoded: LidarDetections, real: LidarDetections) -> None:
    assert len(decoded) == len(real)
    order = np.lexsort((real.boxes[:, 0], real.label))
    got = np.lexsort((decoded.boxes[:, 0], decoded.label))
    np.testing.assert_array_equal(decoded.label[got], real.label[order])
    np.testing.assert_allclose(decoded.score[got], real.score[order], atol=1e-9)
    np.testing.assert_allclose(decoded.boxes[got, :6], real.boxes[order, :6], atol=1e-6)
    yaw_error = np.angle(np.exp(1j * (decoded.boxes[got, 6] - real.boxes[order, 6])))
    np.testing.assert_allclose(yaw_error, 0, atol=1e-6)
    assert np.all(np.diff(decoded.score) <= 0)


def test_decoding_planted_real_detections_gives_them_back(shared_root):
    """zhulf0804's real outputs on 000134, encoded into head maps, decode to themselves
    (they already passed NMS, so all of them survive it again)."""
    real = read_zhulf0804_outputs(shared_root)
    maps = head_maps_for(real.boxes, real.label, real.score, np.random.default_rng(0))
    assert_same_detections(decode_head(*maps, anchor_grid(CONFIG), CONFIG), real)


def test_mmdet3d_decoding_gives_the_same_boxes_in_zhulf0804_convention(shared_root):
    """The same objects as mmdetection3d ≥ 1.0 boxes ([x, y, z, l, w, h, heading], heading
    = −rotation_y − π/2) through mmdet3d anchors and direction rule."""
    real = read_zhulf0804_outputs(shared_root)
    x, y, z, w, length, h, yaw = real.boxes.T
    native = np.column_stack([x, y, z, length, w, h, -yaw - np.pi / 2])
    maps = head_maps_for(native, real.label, real.score, np.random.default_rng(2), "mmdet3d")
    decoded = decode_head(*maps, anchor_grid(CONFIG, "mmdet3d"), CONFIG, "mmdet3d")
    assert_same_detections(decoded, real)


def test_real_detections_land_on_the_kitti_labels_in_the_rect_frame(shared_root):
    """The LiDAR convention -> rect conversion puts zhulf0804's boxes on 000134's objects."""
    reduced = shared_root / "kitti" / "reduced" / "training"
    calib = read_calib(reduced / "calib" / "000134.txt")
    labels = read_label(reduced / "label_2" / "000134.txt")
    boxes = detections_to_rect(read_zhulf0804_outputs(shared_root), calib, (375, 1242), CONFIG)
    assert np.all(np.isfinite(boxes.box2d)) and np.all(np.isfinite(boxes.alpha))

    def matches(class_name: str) -> tuple[np.ndarray, np.ndarray]:
        """(BEV IoU, heading error) of each detection of the class with its best label."""
        found, truth = (
            boxes[boxes.class_name == class_name],
            labels[labels.class_name == class_name],
        )
        iou = bev_iou(found.array7, truth.array7)
        best = iou.argmax(axis=1)
        heading = np.angle(np.exp(1j * (found.rotation_y - truth.rotation_y[best])))
        return iou.max(axis=1), np.abs(heading)

    car_iou, car_heading = matches("Car")
    assert car_iou[0] > 0.7 and car_heading[0] < 0.05  # the near car at 12.7 m, score 0.96
    # rotated boxes too: heading, not only the axis, agrees for the well-placed cyclists
    cyclist_iou, cyclist_heading = matches("Cyclist")
    assert np.sum((cyclist_iou > 0.6) & (cyclist_heading < 0.15)) >= 3


def test_the_image_filter_keeps_a_box_straddling_the_camera_plane(kitti_dataset):
    """zhulf0804's filter projects all 8 corners at any depth. A car beside the camera at velo
    (0.77, 9.50, −1.74) on 000008 has corners behind the camera, and their projections reach
    into the image though its part in front is out of view to the left; it is kept. A box out
    of view in front and one behind the camera to the side are dropped."""
    frame = kitti_dataset.frame("000008")
    car = (1.6, 3.9, 1.56, 0.0)
    detections = LidarDetections(
        np.array([[0.77, 9.50, -1.74, *car], [10.0, 30.0, -1.7, *car], [-10.0, 30.0, -1.7, *car]]),
        np.array([0.9, 0.8, 0.7]),
        np.array([2, 2, 2]),
    )
    rect = boxes_lidar_bottom_to_rect(detections.boxes, frame.calib)
    depth = box_corners_rect(rect)[:, :, 2]
    assert depth[0].min() < 0 < depth[0].max() and np.all(depth[2] < 0)
    visible = project_boxes_to_image(rect[:1], frame.calib.P2, frame.image_shape)[0]
    assert visible[0] == visible[2] == 0  # the part in front projects left of the image

    kept = detections_to_rect(detections, frame.calib, frame.image_shape, CONFIG)
    assert len(kept) == 1
    np.testing.assert_array_equal(kept.array7, rect[:1])
    np.testing.assert_array_equal(kept.box2d[0], visible)
    unfiltered = PointPillarsConfig(keep_only_in_image=False)
    assert len(detections_to_rect(detections, frame.calib, frame.image_shape, unfiltered)) == 3


@pytest.mark.parametrize("threshold", [0.5, 0.9])
def test_score_threshold_drops_low_scores(shared_root, threshold):
    real = read_zhulf0804_outputs(shared_root)
    maps = head_maps_for(real.boxes, real.label, real.score, np.random.default_rng(1))
    config = PointPillarsConfig(score_threshold=threshold)
    decoded = decode_head(*maps, anchor_grid(config), config)
    assert len(decoded) == np.sum(real.score > threshold) > 0
