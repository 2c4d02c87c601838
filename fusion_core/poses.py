"""Ego poses of a drive: where the Velodyne was at each frame, in one world frame.

:class:`EgoPoses` is the one type: frame index → (4, 4) *world ← velo* transform. Two sources:

* KITTI raw / tracking **oxts** packets (:func:`read_oxts`, :func:`poses_from_oxts`), turned into
  poses exactly as the KITTI raw devkit's ``convertOxtsToPose.m`` does: a Mercator projection
  whose scale is set by the first packet's latitude, rotation ``Rz(yaw) Ry(pitch) Rx(roll)``,
  every pose relative to the first; then IMU → Velodyne through the calib's ``Tr_imu_to_velo``.
* KITTI **odometry** poses (:func:`read_odometry_poses`, :func:`poses_from_odometry`): camera 0
  of each frame in camera 0 of frame 0, moved to the Velodyne through the calib's ``Tr``.

Frames of reference: *velo* (x forward, y left, z up, metres) of each frame; *world* is the velo
frame of the drive's first frame (index 0 of the oxts or poses file), fixed to the ground, so
that ``world_from_velo[0]`` is the identity. A point p (velo, frame i) is
``world_from_velo[i] @ [p, 1]`` in the world. The world's z is up to the IMU's (oxts) mounting
accuracy, about 1e-3 rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fusion_core.errors import InputFileError

#: the WGS84 equatorial radius the devkit's Mercator projection uses, metres
EARTH_RADIUS_M = 6378137.0
#: the columns of an oxts packet (KITTI raw devkit, dataformat.txt), 30 a line
OXTS_FIELDS = (
    "lat lon alt roll pitch yaw vn ve vf vl vu ax ay az af al au wx wy wz wf wl wu "
    "pos_accuracy vel_accuracy navstat numsats posmode velmode orimode"
).split()
#: KITTI's scans (and so its tracking frames) come at 10 Hz
FRAME_PERIOD_S = 0.1


@dataclass(frozen=True, slots=True, eq=False)
class EgoPoses:
    """The ego vehicle's poses over a drive's frames.

    ``frame_index``: (F,) int64, the frames (sequence indices) that have a pose, increasing.
    ``world_from_velo``: (F, 4, 4) float64, velo of that frame → world (the module docstring).
    ``time_s``: (F,) float64 seconds since the first frame (times.txt, or 10 Hz for oxts).
    """

    frame_index: np.ndarray
    world_from_velo: np.ndarray
    time_s: np.ndarray

    def __len__(self) -> int:
        return len(self.frame_index)

    def __contains__(self, index: object) -> bool:
        return isinstance(index, int | np.integer) and self._position(int(index)) is not None

    def pose(self, index: int) -> np.ndarray:
        """(4, 4) world ← velo of frame ``index``; :class:`KeyError` if it has no pose."""
        position = self._position(index)
        if position is None:
            raise KeyError(
                f"frame {index} has no ego pose (poses of frames "
                f"{self.frame_index[0]}–{self.frame_index[-1]})"
            )
        return self.world_from_velo[position]

    def time(self, index: int) -> float:
        """Seconds from the first frame to frame ``index``."""
        self.pose(index)
        return float(self.time_s[self._position(index)])

    def world_from_rect(self, index: int, rect_to_velo: np.ndarray) -> np.ndarray:
        """(4, 4) rect of frame ``index`` → world, given the calib's (4, 4) rect → velo."""
        return self.pose(index) @ rect_to_velo

    def velo_to_velo(self, source: int, target: int) -> np.ndarray:
        """(4, 4) velo of frame ``source`` → velo of frame ``target`` (ego motion removed)."""
        return np.linalg.inv(self.pose(target)) @ self.pose(source)

    def to_world(self, index: int, points_velo: np.ndarray) -> np.ndarray:
        """(N, 3) float64 world points of (N, ≥3) velo points of frame ``index``."""
        pose = self.pose(index)
        return np.asarray(points_velo[:, :3], np.float64) @ pose[:3, :3].T + pose[:3, 3]

    def positions(self) -> np.ndarray:
        """(F, 3) the Velodyne's origin in the world at each frame: the ego path."""
        return self.world_from_velo[:, :3, 3].copy()

    def distance_m(self, first: int | None = None, last: int | None = None) -> float:
        """Metres driven (the ego path's length) from frame ``first`` to ``last`` (inclusive;
        default the poses' first and last)."""
        lo = 0 if first is None else self._position(first)
        hi = len(self) - 1 if last is None else self._position(last)
        if lo is None or hi is None:
            raise KeyError(f"frames {first}–{last}: not all have an ego pose")
        path = self.positions()[lo : hi + 1]
        return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())

    def _position(self, index: int) -> int | None:
        position = int(np.searchsorted(self.frame_index, index))
        if position < len(self.frame_index) and self.frame_index[position] == index:
            return position
        return None


def read_oxts(path: str | Path) -> np.ndarray:
    """(F, 30) float64 oxts packets of a tracking ``oxts/SSSS.txt`` (one a line, a frame each)
    or of the raw devkit's ``oxts/data/NNNNNNNNNN.txt`` concatenated; columns
    :data:`OXTS_FIELDS`. :class:`InputFileError` naming the line and field of a bad value."""
    return _read_table(Path(path), len(OXTS_FIELDS), OXTS_FIELDS)


def poses_from_oxts(
    oxts: np.ndarray, imu_to_velo: np.ndarray, period_s: float = FRAME_PERIOD_S
) -> EgoPoses:
    """Ego poses of F oxts packets (frames 0..F-1), as the KITTI raw devkit computes them.

    ``oxts``: (F, 30) (:func:`read_oxts`); ``imu_to_velo``: (3, 4) or (4, 4) IMU → velo (the
    calib's ``Tr_imu_to_velo``). The devkit's ``pose{i}`` (IMU of frame i → IMU of frame 0) is
    moved to the Velodyne: ``world_from_velo[i] = Tr_imu_to_velo @ pose{i} @ inv(Tr_imu_to_velo)``.
    """
    oxts = np.asarray(oxts, np.float64)
    lat, lon, alt = oxts[:, 0], oxts[:, 1], oxts[:, 2]
    scale = math.cos(math.radians(lat[0]))
    translation = np.stack(
        [
            scale * EARTH_RADIUS_M * np.radians(lon),
            scale * EARTH_RADIUS_M * np.log(np.tan(np.radians(90.0 + lat) / 2.0)),
            alt,
        ],
        axis=1,
    )
    world_from_imu = np.tile(np.eye(4), (len(oxts), 1, 1))
    world_from_imu[:, :3, :3] = _rotation_zyx(oxts[:, 5], oxts[:, 4], oxts[:, 3])
    world_from_imu[:, :3, 3] = translation
    imu0_from_imu = np.linalg.inv(world_from_imu[0]) @ world_from_imu
    velo_from_imu = _homogeneous(imu_to_velo)
    world_from_velo = velo_from_imu @ imu0_from_imu @ np.linalg.inv(velo_from_imu)
    index = np.arange(len(oxts), dtype=np.int64)
    return EgoPoses(index, world_from_velo, index * period_s)


def read_odometry_poses(path: str | Path) -> np.ndarray:
    """(F, 4, 4) float64 poses of an odometry ``poses/SS.txt``: 12 values a line, the 3×4
    row-major camera 0 of frame i → camera 0 of frame 0."""
    table = _read_table(Path(path), 12, tuple(f"T{r}{c}" for r in range(3) for c in range(4)))
    poses = np.tile(np.eye(4), (len(table), 1, 1))
    poses[:, :3, :] = table.reshape(-1, 3, 4)
    return poses


def read_times(path: str | Path) -> np.ndarray:
    """(F,) float64 seconds of an odometry ``times.txt``, one a line."""
    return _read_table(Path(path), 1, ("time",))[:, 0]


def poses_from_odometry(
    cam0_poses: np.ndarray, velo_to_cam0: np.ndarray, time_s: np.ndarray | None = None
) -> EgoPoses:
    """Ego poses of odometry poses (frames 0..F-1).

    ``cam0_poses``: (F, 4, 4) camera 0 of frame i → camera 0 of frame 0
    (:func:`read_odometry_poses`); ``velo_to_cam0``: (3, 4) or (4, 4) the calib's ``Tr``;
    ``time_s``: (F,) seconds (times.txt), else 10 Hz. ``world_from_velo[i] =
    inv(Tr) @ cam0_poses[i] @ Tr``.
    """
    cam_from_velo = _homogeneous(velo_to_cam0)
    world_from_velo = np.linalg.inv(cam_from_velo) @ np.asarray(cam0_poses) @ cam_from_velo
    index = np.arange(len(cam0_poses), dtype=np.int64)
    times = index * FRAME_PERIOD_S if time_s is None else np.asarray(time_s, np.float64)
    if len(times) < len(index):
        raise ValueError(f"time_s: {len(times)} times for {len(index)} poses")
    return EgoPoses(index, world_from_velo, times[: len(index)] - times[0])


def _rotation_zyx(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """(F, 3, 3) ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, the oxts base → navigation rotation."""
    cz, sz, cy, sy, cx, sx = (f(a) for a in (yaw, pitch, roll) for f in (np.cos, np.sin))
    one, zero = np.ones_like(yaw), np.zeros_like(yaw)
    rz = np.stack([cz, -sz, zero, sz, cz, zero, zero, zero, one], 1).reshape(-1, 3, 3)
    ry = np.stack([cy, zero, sy, zero, one, zero, -sy, zero, cy], 1).reshape(-1, 3, 3)
    rx = np.stack([one, zero, zero, zero, cx, -sx, zero, sx, cx], 1).reshape(-1, 3, 3)
    return rz @ ry @ rx


def _homogeneous(transform: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[: transform.shape[0], :] = transform
    return out


def _read_table(path: Path, columns: int, names: tuple[str, ...]) -> np.ndarray:
    """(R, columns) float64 of a whitespace-separated table; blank lines skipped."""
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise InputFileError(path, "no such file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputFileError(path, f"cannot read the file ({error})") from None
    rows = []
    for number, line in enumerate(lines, start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != columns:
            raise InputFileError(path, f"expected {columns} values, got {len(parts)}", number)
        row = []
        for name, text in zip(names, parts, strict=True):
            try:
                value = float(text)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise InputFileError(
                    path, f"{name}: expected a finite number, got {text!r}", number
                )
            row.append(value)
        rows.append(row)
    if not rows:
        raise InputFileError(path, "no lines")
    return np.asarray(rows, np.float64)
