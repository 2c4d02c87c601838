"""Ego poses of the two shared drives: the oxts poses of tracking 0001 and the odometry poses of
04 agree with the vehicle's own speed, and static things stay put in the world frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from fusion_core.errors import InputFileError
from fusion_core.geometry import points_in_boxes_rect, velo_to_rect
from fusion_core.poses import FRAME_PERIOD_S, EgoPoses, poses_from_oxts, read_oxts

#: the frames of 0001 in ../shared
FIRST, LAST = 31, 50


@pytest.fixture(scope="module")
def oxts(tracking_dataset) -> np.ndarray:
    return read_oxts(tracking_dataset.layout.oxts_path)


def test_oxts_poses_follow_the_devkit_formula(tracking_dataset, oxts):
    """convertOxtsToPose.m by hand: Mercator (scale cos(lat0)) east, north, up,
    ``R = Rz(yaw) Ry(pitch) Rx(roll)``, pose relative to packet 0; then moved from the IMU to
    the Velodyne (the dataset's poses: velo of frame i → velo of frame 0)."""
    poses = poses_from_oxts(oxts, np.eye(4)[:3])  # IMU = velo: the devkit's pose{i} itself
    np.testing.assert_allclose(poses.pose(0), np.eye(4), atol=1e-9)

    def devkit_pose(packet):
        lat, lon, alt, roll, pitch, yaw = packet[:6]
        scale = math.cos(oxts[0, 0] * math.pi / 180)
        t = [
            scale * lon * math.pi * 6378137.0 / 180,
            scale * 6378137.0 * math.log(math.tan((90 + lat) * math.pi / 360)),
            alt,
        ]
        c, s = math.cos, math.sin
        rx = [[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]]
        ry = [[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]]
        rz = [[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]]
        pose = np.eye(4)
        pose[:3, :3] = np.array(rz) @ np.array(ry) @ np.array(rx)
        pose[:3, 3] = t
        return pose

    for i in (5, 40, 446):
        expected = np.linalg.inv(devkit_pose(oxts[0])) @ devkit_pose(oxts[i])
        np.testing.assert_allclose(poses.pose(i), expected, atol=1e-6)
        velo_from_imu = np.eye(4)
        velo_from_imu[:3] = tracking_dataset.frame("000031").calib.Tr_imu_to_velo
        in_velo = velo_from_imu @ expected @ np.linalg.inv(velo_from_imu)
        np.testing.assert_allclose(tracking_dataset.ego_poses().pose(i), in_velo, atol=1e-6)


def test_pose_steps_match_speed_times_frame_period(tracking_dataset, oxts):
    """Over frames 31–50 the ego path is as long as the oxts speed (vf, vl) integrated over
    10 Hz frames, and each step is within 15 %.

    Why these bounds: KITTI's scanner (and so the frame clock) turns at slightly under 10 Hz —
    the odometry times.txt of another drive with the same rig steps 0.1036–0.1042 s — so the
    path is up to ~4 % longer than speed × 0.1 s; a single step also carries the GPS fix's
    noise, centimetres on a 1.05 m step."""
    poses = tracking_dataset.ego_poses()
    steps = np.linalg.norm(np.diff(poses.positions(), axis=0), axis=1)  # step i: frame i → i+1
    speed = np.hypot(oxts[:, 8], oxts[:, 9])  # m/s, forward and leftward
    expected = FRAME_PERIOD_S * (speed[1:] + speed[:-1]) / 2
    window = slice(FIRST, LAST)
    ratio = steps[window].sum() / expected[window].sum()
    assert 0.99 < ratio < 1.06
    np.testing.assert_allclose(steps[window], expected[window], rtol=0.15)
    # the step is forward in the Velodyne's own frame (x), not sideways or up
    step_in_velo = np.stack(
        [np.linalg.inv(poses.pose(i)) @ poses.pose(i + 1) for i in range(FIRST, LAST)]
    )[:, :3, 3]
    assert (step_in_velo[:, 0] > 0.9).all()
    assert (np.abs(step_in_velo[:, 1:]) < 0.1).all()


def test_odometry_times_and_forward_motion(odometry_dataset):
    poses = odometry_dataset.ego_poses()
    assert len(poses) == 31 and poses.time(0) == 0.0
    np.testing.assert_allclose(np.diff(poses.time_s), 0.104, atol=0.002)  # times.txt
    np.testing.assert_allclose(poses.pose(0), np.eye(4), atol=1e-9)
    steps = np.stack([poses.velo_to_velo(i + 1, i) for i in range(30)])[:, :3, 3]
    assert (steps[:, 0] > 1.0).all()  # a highway drive, forward along velo x
    assert (np.abs(steps[:, 1:]) < 0.1).all()


@pytest.mark.parametrize("drive, first, last", [("tracking", 31, 41), ("odometry", 0, 10)])
def test_static_scene_stays_put_in_the_world(
    tracking_dataset, odometry_dataset, drive, first, last
):
    """The scans of two frames ~11–13 m apart overlay in the world frame: the median distance
    of a scan's points to the other's nearest is ~0.2 m (the HDL-64's ring spacing at 5–30 m),
    where the raw velo frames put it ~1.8 m apart."""
    dataset = tracking_dataset if drive == "tracking" else odometry_dataset
    poses = dataset.ego_poses()
    assert poses.distance_m(first, last) > 10

    def scan(index):
        points = dataset.frame(f"{index:06d}").points_velo
        reach = np.linalg.norm(points[:, :2], axis=1)
        return points[(reach > 5) & (reach < 30) & (points[:, 2] > -1.2)]  # no road, no far

    a, b = scan(first), scan(last)
    in_world = np.median(cKDTree(poses.to_world(first, a)).query(poses.to_world(last, b))[0])
    in_velo = np.median(cKDTree(a[:, :3]).query(b[:, :3])[0])
    assert in_world < 0.3 < 1.0 < in_velo


def test_a_parked_cars_points_stay_put_in_the_world(tracking_dataset):
    """Track 6 of 0001, a parked car (its label boxes stay within 0.5 m in the world over its
    13 frames, while the ego drives ~14 m past it): its LiDAR points' world centroid drifts
    less than 1 m — a quarter of the car's length; the visible side of the car changes as we
    pass, so the centroid moves within the box, but a pose error of more than 7 % of the drive
    would carry it further. In the velo frame the same centroid moves by the whole drive."""
    poses = tracking_dataset.ego_poses()
    world, velo, boxes = [], [], []
    for frame_id in tracking_dataset.frame_ids:
        labels, tracks = tracking_dataset.labels(frame_id), tracking_dataset.track_ids(frame_id)
        if 6 not in tracks:
            continue
        frame, index = tracking_dataset.frame(frame_id), tracking_dataset.frame_index(frame_id)
        box = labels.array7[tracks == 6]
        inside = points_in_boxes_rect(velo_to_rect(frame.points_velo[:, :3], frame.calib), box)
        points = frame.points_velo[inside[:, 0]]
        assert len(points) > 100
        world.append(poses.to_world(index, points).mean(axis=0))
        velo.append(points[:, :3].mean(axis=0))
        centre = poses.world_from_rect(index, frame.calib.rect_to_velo) @ [*box[0, :3], 1]
        boxes.append(centre[:3])
    assert len(world) >= 10
    assert np.ptp(np.array(boxes)[:, :2], axis=0).max() < 0.5  # the label says: parked
    assert np.linalg.norm(np.ptp(np.array(world), axis=0)) < 1.0
    assert np.linalg.norm(np.ptp(np.array(velo), axis=0)) > 10.0


def test_ego_poses_api():
    poses = EgoPoses(
        np.array([3, 4, 5]),
        np.stack([np.eye(4) + np.pad([[0, 0, 0, x]], ((0, 3), (0, 0))) for x in (0, 1, 3)]),
        np.array([0.0, 0.1, 0.2]),
    )
    assert 4 in poses and 6 not in poses and len(poses) == 3
    assert poses.distance_m() == 3.0 and poses.distance_m(4, 5) == 2.0
    np.testing.assert_allclose(poses.to_world(5, np.zeros((1, 4))), [[3, 0, 0]])
    np.testing.assert_allclose(poses.velo_to_velo(3, 5)[:3, 3], [-3, 0, 0])
    with pytest.raises(KeyError, match="frame 6 has no ego pose"):
        poses.pose(6)


def test_bad_oxts_line_is_named(tmp_path):
    path = tmp_path / "0001.txt"
    path.write_text(" ".join(["1"] * 30) + "\n" + " ".join(["1"] * 5 + ["x"] + ["1"] * 24) + "\n")
    with pytest.raises(InputFileError, match=r"0001.txt:2: yaw: expected a finite number, got 'x'"):
        read_oxts(path)
    path.write_text("1 2 3\n")
    with pytest.raises(InputFileError, match=r"0001.txt:1: expected 30 values, got 3"):
        read_oxts(path)
