"""Ego poses of the two shared drives: the oxts poses of tracking 0001 and the odometry poses of
04 agree with the vehicle's own speed, and static things stay put in the world frame."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ego_pose_checks import path_over_speed, scan_overlay, track_drift

from fusion_core.errors import InputFileError
from fusion_core.poses import EgoPoses, poses_from_oxts, read_oxts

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


def test_pose_steps_match_speed_times_frame_period(tracking_dataset):
    """Over frames 31–50 the ego path is as long as the oxts speed (vf, vl) integrated over
    10 Hz frames, and each step is within 15 %.

    Why these bounds: KITTI's scanner (and so the frame clock) turns at slightly under 10 Hz —
    the odometry times.txt of another drive with the same rig steps 0.1036–0.1042 s — so the
    path is up to ~4 % longer than speed × 0.1 s; a single step also carries the GPS fix's
    noise, centimetres on a 1.05 m step."""
    steps, expected = path_over_speed(tracking_dataset, FIRST, LAST)
    assert 0.99 < steps.sum() / expected.sum() < 1.06
    np.testing.assert_allclose(steps, expected, rtol=0.15)
    # the step is forward in the Velodyne's own frame (x), not sideways or up
    poses = tracking_dataset.ego_poses()
    step_in_velo = np.stack([poses.velo_to_velo(i + 1, i) for i in range(FIRST, LAST)])[:, :3, 3]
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
    assert dataset.ego_poses().distance_m(first, last) > 10
    in_world, in_velo = scan_overlay(dataset, first, last)
    assert in_world < 0.3 < 1.0 < in_velo


def test_a_parked_cars_points_stay_put_in_the_world(tracking_dataset):
    """Track 6 of 0001, a parked car (its label boxes stay within 0.5 m in the world over its
    13 frames, while the ego drives ~14 m past it): its LiDAR points' world centroid moves
    less than 1 m — a quarter of the car's length; the visible side of the car changes as we
    pass, so the centroid moves within the box, but a pose error of more than 7 % of the drive
    would carry it further. In the velo frame the same centroid moves by the whole drive."""
    drift = track_drift(tracking_dataset, 6)
    assert drift["frames"] >= 10 and drift["points"] > 100
    assert drift["box"] < 0.5  # the label says: parked
    assert drift["points_world"] < 1.0
    assert drift["points_velo"] > 10.0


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
