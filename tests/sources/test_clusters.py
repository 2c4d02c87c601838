"""The weight-free clusters detector: constructed clusters and the 33 shared KITTI frames."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fusion_core.errors import ConfigError
from fusion_core.geometry import (
    alpha_from_rotation_y,
    box_corners_rect,
    points_in_boxes_rect,
    rect_to_image,
)
from fusion_core.kitti import KittiDataset
from fusion_core.pointcloud import fit_ground_plane
from fusion_core.sources import lidar_source
from fusion_core.sources.clusters import ClustersConfig, detect_clusters

GROUND_Y = 1.65  # rect y of the synthetic road: the camera 1.65 m above it


def yaw_error_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Absolute yaw difference modulo π (a box is the same turned half a turn), degrees."""
    return np.degrees(np.abs((np.asarray(a) - b + np.pi / 2) % np.pi - np.pi / 2))


def road(rng: np.random.Generator, n: int = 20000) -> np.ndarray:
    """(n, 3) rect points on a road plane 1.65 m below the camera with 2 cm noise."""
    x = rng.uniform(-20, 20, n)
    z = rng.uniform(2, 45, n)
    return np.column_stack([x, GROUND_Y + rng.normal(0, 0.02, n), z])


def box_surface(box7: np.ndarray, rng: np.random.Generator, faces: str, n: int = 3000):
    """(M, 3) rect points on the side faces of a [x, y, z, h, w, l, ry] box named in ``faces``.

    Faces: "front" (+l/2), "rear" (−l/2), "left" (+w/2), "right" (−w/2) of the box's local
    (length, width) axes; heights from 0.2 m above the bottom to the top.
    """
    x, y, z, h, w, l, ry = box7  # noqa: E741
    u = rng.uniform(-0.5, 0.5, n)
    offsets = {
        "front": (np.full(n, l / 2), u * w),
        "rear": (np.full(n, -l / 2), u * w),
        "left": (u * l, np.full(n, w / 2)),
        "right": (u * l, np.full(n, -w / 2)),
    }
    along_l = np.concatenate([offsets[f][0] for f in faces.split()])
    along_w = np.concatenate([offsets[f][1] for f in faces.split()])
    m = len(along_l)
    length_dir = np.array([np.cos(ry), -np.sin(ry)])  # in (x, z)
    width_dir = np.array([np.sin(ry), np.cos(ry)])
    xz = np.array([x, z]) + np.outer(along_l, length_dir) + np.outer(along_w, width_dir)
    heights = rng.uniform(0.2, h, m)
    return np.column_stack([xz[:, 0], y - heights, xz[:, 1]])


def test_car_shaped_cluster_on_a_plane_gives_a_car_box_of_its_size_and_yaw():
    rng = np.random.default_rng(0)
    car = np.array([3.0, GROUND_Y, 15.0, 1.5, 1.75, 4.3, 0.6])  # x y z h w l ry, bottom centre
    # Seen from the origin, the box shows its rear face and its left (−x side) face.
    points = np.vstack([road(rng), box_surface(car, rng, "rear left")])

    boxes = detect_clusters(points, ClustersConfig())

    assert [b[0] for b in boxes] == ["Car"]
    name, score, box = boxes[0]
    assert 0.5 < score <= 1.0
    x, y, z, h, w, l, ry = box  # noqa: E741
    assert np.hypot(x - car[0], z - car[2]) < 0.15
    assert y == pytest.approx(GROUND_Y, abs=0.05)
    assert (h, w, l) == pytest.approx((1.5, 1.75, 4.3), abs=0.1)
    assert yaw_error_deg(ry, car[6]) < 2.0


def test_rear_view_of_a_car_is_completed_away_from_the_sensor():
    rng = np.random.default_rng(2)
    car = np.array([0.5, GROUND_Y, 20.0, 1.45, 1.7, 4.0, -np.pi / 2])  # ahead, heading +z
    points = np.vstack([road(rng), box_surface(car, rng, "rear")])
    ((name, _, box),) = detect_clusters(points, ClustersConfig())
    assert name == "Car"
    x, _, z, _, w, l, ry = box  # noqa: E741
    # Only the rear (at z = 18) is seen: the length must run along the line of sight and the box
    # must grow away from the sensor to the typical car length, not around the visible face.
    assert yaw_error_deg(ry, car[6]) < 3.0
    assert l == pytest.approx(3.9, abs=0.05) and w == pytest.approx(1.7, abs=0.1)
    assert z - l / 2 == pytest.approx(18.0, abs=0.1)
    assert x == pytest.approx(0.5, abs=0.1)


def test_pedestrian_shaped_cluster_is_a_pedestrian_and_a_low_wall_is_nothing():
    rng = np.random.default_rng(3)
    person = np.array([-2.0, GROUND_Y, 12.0, 1.75, 0.6, 0.7, 0.0])
    wall = np.array([6.0, GROUND_Y, 25.0, 0.7, 0.3, 12.0, 1.2])  # a 0.7 m kerb wall
    points = np.vstack(
        [
            road(rng),
            box_surface(person, rng, "front rear left right", 300),
            box_surface(wall, rng, "left"),
        ]
    )
    boxes = detect_clusters(points, ClustersConfig())
    assert [b[0] for b in boxes] == ["Pedestrian"]
    x, y, z, h = boxes[0][2][:4]
    assert np.hypot(x + 2.0, z - 12.0) < 0.2 and h == pytest.approx(1.75, abs=0.1)


@pytest.mark.parametrize("pitch_deg", [0.0, 3.0])
def test_ground_alone_gives_no_boxes_and_its_plane_is_found(pitch_deg):
    rng = np.random.default_rng(4)
    points = road(rng)
    points[:, 1] -= np.tan(np.radians(pitch_deg)) * points[:, 2]  # the road climbs ahead
    points[:, 1] += 0.03 * np.sin(points[:, 0]) * np.cos(points[:, 2] / 3)  # 3 cm bumps
    plane = fit_ground_plane(points, ClustersConfig().ground)
    x, z = np.array([0.0, 10.0, -15.0]), np.array([5.0, 40.0, 25.0])
    expected = GROUND_Y - np.tan(np.radians(pitch_deg)) * z
    assert plane.ground_y(x, z) == pytest.approx(expected, abs=0.05)
    assert detect_clusters(points, ClustersConfig()) == []


@pytest.fixture(scope="module")
def detections(kitti_root):
    """(frame, labels, clusters boxes) of the 33 shared frames."""
    dataset = KittiDataset(kitti_root / "training")
    source = lidar_source("clusters")
    out = []
    for frame_id in dataset.frame_ids:
        frame = dataset.frame(frame_id)
        out.append((frame, dataset.labels(frame_id), source(frame)))
    return out


def near_unoccluded_cars(labels):
    keep = (labels.class_name == "Car") & (labels.occluded == 0) & (labels.truncated < 0.3)
    return labels[keep & (labels.location[:, 2] < 25.0)]


def test_finds_near_unoccluded_cars_in_the_rect_frame(detections):
    found, total, yaw_errors = 0, 0, []
    for frame, labels, boxes in detections:
        cars, detected = near_unoccluded_cars(labels), boxes[boxes.class_name == "Car"]
        if not len(cars):
            continue
        points_in = points_in_boxes_rect(frame.projected.points_rect, cars.array7).sum(axis=0)
        for i in range(len(cars)):
            total += 1
            if not len(detected):
                continue
            distance = np.hypot(*(detected.location[:, [0, 2]] - cars.location[i, [0, 2]]).T)
            j = int(np.argmin(distance))
            if distance[j] >= 1.0:
                continue
            found += 1
            # Rect frame: the box stands on the labelled car's ground, and its centre projects
            # into the image inside the labelled car's 2D box.
            assert detected.location[j, 1] == pytest.approx(cars.location[i, 1], abs=0.25)
            uv, depth = rect_to_image(detected.center[j : j + 1], frame.calib.P2)
            x1, y1, x2, y2 = cars.box2d[i]
            assert depth[0] > 0 and x1 <= uv[0, 0] <= x2 and y1 <= uv[0, 1] <= y2
            if points_in[i] >= 300:  # well observed
                yaw_errors.append(yaw_error_deg(detected.rotation_y[j], cars.rotation_y[i]))
    assert total >= 15
    assert found / total >= 0.85, f"{found} of {total} near unoccluded cars found"
    yaw_errors = np.array(yaw_errors)
    assert len(yaw_errors) >= 8
    assert np.mean(yaw_errors <= 10.0) >= 0.8 and yaw_errors.max() < 15.0, yaw_errors


def test_boxes_carry_image_boxes_and_alpha(detections):
    frame, _, boxes = detections[8]
    assert len(boxes)
    corners = box_corners_rect(boxes.array7)
    uv, _ = rect_to_image(corners.reshape(-1, 3), frame.calib.P2)
    uv = uv.reshape(-1, 8, 2)
    height, width = frame.image_shape
    np.testing.assert_allclose(boxes.box2d[:, 0], np.clip(uv[..., 0].min(1), 0, width - 1))
    np.testing.assert_allclose(boxes.box2d[:, 3], np.clip(uv[..., 1].max(1), 0, height - 1))
    np.testing.assert_allclose(boxes.alpha, alpha_from_rotation_y(boxes.rotation_y, boxes.location))
    assert set(boxes.class_name) <= {"Car", "Pedestrian", "Cyclist"}
    assert ((boxes.score > 0) & (boxes.score <= 1)).all()


def test_ground_plane_lies_under_the_labelled_cars(detections):
    """On the real scans the fitted ground passes under the near cars' bottoms."""
    offsets = []
    for frame, labels, _ in detections:
        cars = labels[(labels.class_name == "Car") & (labels.location[:, 2] < 20)]
        if len(cars):
            plane = fit_ground_plane(frame.projected.points_rect, ClustersConfig().ground)
            offsets += list(
                plane.ground_y(cars.location[:, 0], cars.location[:, 2]) - cars.location[:, 1]
            )
    assert len(offsets) >= 20
    assert np.median(np.abs(offsets)) < 0.1 and np.percentile(np.abs(offsets), 90) < 0.25


def test_config_from_toml(tmp_path):
    path = tmp_path / "clusters.toml"
    path.write_text(
        "max_depth_m = 30\ngrid_cells_m = [0.2, 0.1]\nground_inlier_m = 0.2\nseed = 3\n"
        "[classes.Car]\nheight_m = [1.0, 2.5]\n"
        "[classes.Van]\nheight_m = [1.8, 2.6]\nlong_side_m = [1.5, 6.0]\n"
        "short_side_m = [0.0, 2.3]\ntypical_hwl_m = [2.1, 1.9, 5.0]\n"
    )
    config = ClustersConfig.from_toml(path)
    default = ClustersConfig()
    assert config.max_depth_m == 30.0 and config.grid_cells_m == (0.2, 0.1)
    assert config.ground == replace(default.ground, inlier_m=0.2, seed=3)
    assert config.classes["Car"] == replace(default.classes["Car"], height_m=(1.0, 2.5))
    assert config.classes["Van"].typical_hwl_m == (2.1, 1.9, 5.0)
    assert config.classes["Pedestrian"] == default.classes["Pedestrian"]
    assert lidar_source(f"clusters:{path}").config == config


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("max_range = 3\n", "unknown key 'max_range'"),
        ("min_points = 2.5\n", "min_points: expected an integer"),
        ("max_depth_m = 'far'\n", "max_depth_m: expected a number"),
        ("[classes.Car]\nheight_m = [1.0]\n", r"classes.Car.height_m: expected 2 values"),
        ("[classes.Van]\nheight_m = [1.8, 2.6]\n", "classes.Van: expected a table with the keys"),
        ("ransac_iterations = 2.5\n", "ransac_iterations: expected an integer"),
    ],
)
def test_bad_config_names_the_key(tmp_path, text, problem):
    path = tmp_path / "clusters.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=problem):
        ClustersConfig.from_toml(path)
