"""What one frame's corrections are computed from, read from a ``fusion-review run`` folder.

:class:`ReviewInputs` holds the frame (calibration, scan), its fusion record, both input streams
and the run's fusion config; :class:`MadeFrom` fingerprints them (source specs, a config hash,
the sha256 of every file the frame's review depends on), so that a review made from other
inputs (the run was redone) is recognised.
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.errors import InputFileError
from fusion_core.fusion import FrameFusion
from fusion_core.fusion.fit import Silhouette
from fusion_core.geometry import points_in_boxes_rect, velo_to_rect
from fusion_core.kitti import KittiDataset
from fusion_core.model import Boxes3D, Detections2D, Frame, FusionResult
from fusion_core.runs import RunFolder, RunManifest


@dataclass(frozen=True, slots=True)
class MadeFrom:
    """The fingerprint of a frame's review inputs.

    ``camera``, ``lidar``: the run's source specs; ``config_sha256``: SHA-256 of the run's
    config (``run.json`` ``config``, canonical JSON); ``files``: SHA-256 of each file the review
    depends on (None for an optional file that is absent), keyed by its path relative to the
    run folder (``frames/NNNNNN.json``, ``fused/``, ``baseline/``, ``camera/``) or to the
    dataset's data folder (``calib/NNNNNN.txt``, ``velodyne/NNNNNN.bin``).
    """

    camera: str
    lidar: str
    config_sha256: str
    files: dict[str, str | None]

    def differences(self, current: MadeFrom) -> list[str]:
        """What differs from ``current``, in words (empty when nothing does)."""
        found = [
            f"{name}: {getattr(self, name)!r} then, {getattr(current, name)!r} now"
            for name in ("camera", "lidar")
            if getattr(self, name) != getattr(current, name)
        ]
        if self.config_sha256 != current.config_sha256:
            found.append("the run's config changed")
        for name in sorted(self.files.keys() | current.files.keys()):
            then, now = self.files.get(name, "not recorded"), current.files.get(name, "absent")
            if then != now:
                found.append(f"{name}: {_short(then)} then, {_short(now)} now")
        return found


def _short(digest: str | None) -> str:
    if digest is None:
        return "absent"
    return f"sha256 {digest[:12]}" if len(digest) == 64 else digest


@dataclass(frozen=True, eq=False)
class ReviewInputs:
    """One frame's inputs to its corrections.

    ``result``: the frame's fusion record; ``camera``: the camera detections the run fused
    (empty when it wrote none); ``lidar``: the LiDAR boxes as the run read them (``baseline/``,
    rect frame, raw scores; ``lidar_index`` of a provenance indexes them); ``config``: the
    run's fusion config. Derived data (fusion's per-frame state, the scan in rect) is computed
    on first use and kept.
    """

    frame: Frame
    result: FusionResult
    camera: Detections2D
    lidar: Boxes3D
    config: FusionConfig

    @cached_property
    def fusion(self) -> FrameFusion:
        """Fusion's decisions on this frame's inputs (calibrated scores, points in view, each
        camera object lifted), the same as ``fuse`` made them."""
        return FrameFusion(self.frame, self.camera, self.lidar, self.config)

    @cached_property
    def points_rect(self) -> np.ndarray:
        """(N, 3) float64: the whole scan (``frame.points_velo`` rows) in the rect frame."""
        return velo_to_rect(np.asarray(self.frame.points_velo[:, :3], np.float64), self.frame.calib)

    def silhouette(self, camera_index: int | None) -> Silhouette | None:
        """The silhouette of camera detection ``camera_index``'s mask (a provenance's
        ``camera_index``), as the fit reads it; None without one."""
        masks = self.camera.mask
        if camera_index is None or masks is None or camera_index >= len(masks):
            return None
        sigma = self.config.pseudo3d.edge_sigma_px
        return Silhouette.of_mask(masks[camera_index], self.frame.calib.P2, sigma)

    def points_in_box(self, box7: np.ndarray) -> np.ndarray:
        """(K,) rows of ``frame.points_velo`` inside the (7,) rect box ``[x, y, z, h, w, l, ry]``
        (boundary included)."""
        box7 = np.asarray(box7, np.float64)
        points = self.points_rect
        reach = np.hypot(box7[4], box7[5]) / 2
        near = np.flatnonzero((np.abs(points[:, [0, 2]] - box7[[0, 2]]) <= reach).all(axis=1))
        return near[points_in_boxes_rect(points[near], box7[None])[:, 0]]


def load_inputs(
    run_root: str | Path, frame_id: str, dataset_root: str | Path | None = None
) -> tuple[ReviewInputs, MadeFrom]:
    """The review inputs of frame ``frame_id`` of a run folder and their fingerprint.

    The frame is read from the dataset the run recorded in ``run.json`` (``dataset_root``
    replaces it, for a dataset that has moved).
    """
    run = RunFolder(run_root)
    record = _reviewable(run)
    config = record.fusion_config()
    dataset = record.open_dataset(dataset_root)
    frame = dataset.frame(frame_id)
    outputs = run.read(frame)
    camera = outputs.camera if outputs.camera is not None else Detections2D.empty()
    inputs = ReviewInputs(frame, outputs.result, camera, outputs.baseline, config)
    return inputs, _fingerprint(run, record, dataset, frame_id)


def fingerprint(
    run_root: str | Path, frame_id: str, dataset_root: str | Path | None = None
) -> MadeFrom:
    """The fingerprint of frame ``frame_id``'s review inputs, as :func:`load_inputs` gives it,
    without reading the frame."""
    run = RunFolder(run_root)
    record = _reviewable(run)
    return _fingerprint(run, record, record.open_dataset(dataset_root), frame_id)


def _reviewable(run: RunFolder) -> RunManifest:
    """The run's manifest; :class:`InputFileError` where it names no sources to review."""
    record = run.manifest()
    for key in ("camera", "lidar"):
        if getattr(record, key) is None:
            raise InputFileError(record.path, f"no {key!r}: a review needs the run's sources")
    return record


def _fingerprint(
    run: RunFolder, record: RunManifest, dataset: KittiDataset, frame_id: str
) -> MadeFrom:
    files = {path.relative_to(run.root).as_posix(): path for path in run.input_paths(frame_id)}
    for path in (dataset.calib_path(frame_id), dataset.velodyne_path(frame_id)):
        files[path.relative_to(dataset.data_dir).as_posix()] = path
    return MadeFrom(
        record.camera,
        record.lidar,
        _sha256(json.dumps(record.config, sort_keys=True, separators=(",", ":")).encode()),
        {name: _file_sha256(path) for name, path in files.items()},
    )


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _file_sha256(path: Path) -> str | None:
    """SHA-256 of a file's bytes, None when it does not exist. A digest is remembered against
    the file's identity and times (device, inode, size, mtime and ctime in ns), as build tools
    do, unless the file changed within :data:`RACY_S` before it was hashed (a change in the
    same clock tick would leave its times as they were)."""
    try:
        with open(path, "rb") as handle:
            stat = os.fstat(handle.fileno())
            key = (stat.st_dev, stat.st_ino, stat.st_size, stat.st_mtime_ns, stat.st_ctime_ns)
            with _DIGESTS_LOCK:
                known = _DIGESTS.get(key)
                if known is not None:
                    _DIGESTS.move_to_end(key)
                    return known
            digest = hashlib.file_digest(handle, "sha256").hexdigest()
    except FileNotFoundError:
        return None
    except OSError as error:
        raise InputFileError(path, f"cannot read it: {error.strerror or error}") from None
    if time.time_ns() - max(stat.st_mtime_ns, stat.st_ctime_ns) > RACY_S * 1e9:
        with _DIGESTS_LOCK:
            _DIGESTS[key] = digest
            if len(_DIGESTS) > DIGESTS_KEPT:
                _DIGESTS.popitem(last=False)
    return digest


#: seconds: a file changed more recently than this before it is hashed is hashed again next time
RACY_S = 2.0
#: digests remembered, the least recently used forgotten (a 20-frame drive's reviews need 120)
DIGESTS_KEPT = 4096
_DIGESTS: OrderedDict[tuple[int, ...], str] = OrderedDict()
_DIGESTS_LOCK = threading.Lock()  # the reviewer reads frames on a thread pool
