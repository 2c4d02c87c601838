"""A run's per-frame pipeline: read the frame, run both sources, fuse, write the frame's files.

:func:`fuse_frames` runs it over a dataset's frames into a run folder, resuming: frames already
done are skipped, frames that failed before are tried again. A frame that cannot be read or
processed is recorded in the manifest's ``failed`` list and the others go on (unless
``fail_fast``); a frame that succeeds leaves that list. The run holds the folder's lock from
before its first write to its end: a second run of the same setup waits for it, one of another
setup is refused.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from fusion_core.config import FusionConfig, config_to_dict
from fusion_core.cpus import one_blas_thread
from fusion_core.errors import ConfigError, InputFileError
from fusion_core.fusion.engine import FrameFusion, decide
from fusion_core.fusion.recorded import capture
from fusion_core.kitti import KittiDataset
from fusion_core.lockfile import LockHolder, folder_lock
from fusion_core.runs.backend import LOCAL, Backend
from fusion_core.runs.folder import RunFolder, remove_temp_files
from fusion_core.runs.pool import FrameFailure, map_frames
from fusion_core.runs.progress import progress_bar
from fusion_core.sources import camera_source, lidar_source

#: the manifest keys a resumed run must share with the run that made the folder
SETUP_KEYS = ("sequence", "camera", "lidar", "config")


@dataclass(frozen=True, slots=True)
class RunSetup:
    """What one run fuses, and where: the dataset (its ``split`` or ``sequence``), the two
    source specs, the config, the output folder. A :class:`~fusion_core.runs.pool.FramePlan`."""

    dataset_root: str
    split: str | None
    camera: str
    lidar: str
    config: FusionConfig
    out: Path
    sequence: str | None = None

    def start(self) -> FrameFuser:
        return FrameFuser(self)


class FrameFuser:
    """One process's fusion of frames: the dataset, both sources and the run folder, built once
    (a bad source spec raises here)."""

    def __init__(self, setup: RunSetup):
        self.setup = setup
        self.dataset = KittiDataset(setup.dataset_root, split=setup.split, sequence=setup.sequence)
        self.camera = camera_source(setup.camera)
        self.lidar = lidar_source(setup.lidar)
        self.folder = RunFolder.create(setup.out)

    def __call__(self, frame_id: str) -> str:
        """Fuse one frame and write its files; its id back. BLAS runs on one thread
        (:func:`~fusion_core.cpus.one_blas_thread`)."""
        with one_blas_thread():
            frame = self.dataset.frame(frame_id)
            detections = self.camera(frame)
            boxes = self.lidar(frame)
            fusion = FrameFusion(frame, detections, boxes, self.setup.config)
            result = decide(fusion)
            self.folder.write_frame(frame, detections, boxes, result, capture(fusion))
        return frame_id


@dataclass(frozen=True, slots=True)
class RunOutcome:
    """What :func:`fuse_frames` did: frames fused, frames skipped as done, frames that failed."""

    fused: int
    skipped: int
    failed: tuple[FrameFailure, ...]


def fuse_frames(
    setup: RunSetup,
    frame_ids: list[str],
    workers: int = 1,
    force: bool = False,
    fail_fast: bool = False,
    progress: bool = True,
    backend: Backend = LOCAL,
) -> RunOutcome:
    """Fuse ``frame_ids`` into ``setup.out`` in ``workers`` processes (or Ray actors, on a Ray
    ``backend``: then ``setup``'s paths must be those every node sees).

    The sources are built before anything is written; a folder holding a run of another setup
    is refused (:class:`ConfigError`) unless ``force``, which also redoes done frames. A folder
    that another live run of another setup is writing is refused
    (:class:`~fusion_core.errors.FolderInUseError`), ``force`` or not; one of the same setup is
    waited for. Temp files a killed run left are removed.
    """
    if workers < 1:
        raise ConfigError(f"--workers: expected a positive number, got {workers}")
    fuser = setup.start()  # a bad spec fails before anything is written
    folder = fuser.folder
    manifest = _manifest(setup, frame_ids)
    setup_digest = hashlib.sha256(
        json.dumps([manifest[key] for key in SETUP_KEYS], sort_keys=True).encode()
    ).hexdigest()
    with folder_lock(folder.lock_path, setup_digest, "this run folder", _tell_waiting):
        remove_temp_files(folder.root)
        return _fuse_locked(setup, fuser, manifest, workers, force, fail_fast, progress, backend)


def _tell_waiting(holder: LockHolder) -> None:
    print(
        f"fusion-review: waiting for the run of the same setup by {holder.describe()}",
        file=sys.stderr,
    )


def _fuse_locked(
    setup: RunSetup,
    fuser: FrameFuser,
    manifest: dict,
    workers: int,
    force: bool,
    fail_fast: bool,
    progress: bool,
    backend: Backend,
) -> RunOutcome:
    folder, frame_ids = fuser.folder, manifest["frame_ids"]
    manifest, failed_before = _begin(folder, manifest, force)
    retried = {f.frame_id for f in failed_before}
    todo = [i for i in frame_ids if force or i in retried or not folder.frame_done(i)]
    failures: list[FrameFailure] = []
    with progress_bar(len(todo), "fusion", progress) as bar:
        for outcome in map_frames(setup, todo, workers, fail_fast, task=fuser, backend=backend):
            if isinstance(outcome, FrameFailure):
                folder.discard_frame(outcome.frame_id)
                failures.append(outcome)
                bar.set_postfix(failed=len(failures), refresh=False)
            bar.update()
    done = set(todo)
    failed = [f for f in failed_before if f.frame_id not in done] + failures
    _write_manifest(folder, manifest, failed)
    return RunOutcome(len(todo) - len(failures), len(frame_ids) - len(todo), tuple(failures))


def _manifest(setup: RunSetup, frame_ids: list[str]) -> dict:
    """The manifest of this run alone: its setup and frame ids."""
    return {
        "dataset": setup.dataset_root,
        "split": setup.split,
        "sequence": setup.sequence,
        "camera": setup.camera,
        "lidar": setup.lidar,
        "config": config_to_dict(setup.config),
        "frame_ids": frame_ids,
    }


def _begin(folder: RunFolder, manifest: dict, force: bool) -> tuple[dict, list[FrameFailure]]:
    """The run's ``manifest``, written before any frame (with the frame ids of the earlier runs
    into the folder unless ``force``), and the frames that failed in those runs."""
    frame_ids = manifest["frame_ids"]
    failed: list[FrameFailure] = []
    if not force and folder.manifest_path.is_file():
        try:
            previous = folder.manifest()
            failed = folder.failed_frames()
        except InputFileError as error:
            hint = "use --force to redo the run, or another --out"
            raise InputFileError(error.path, f"{error.problem}; {hint}") from None
        for key in SETUP_KEYS:
            if previous.get(key) != manifest[key]:
                raise ConfigError(
                    f"{folder.manifest_path}: this folder holds a run with another {key}; use "
                    "--force to redo it with the new setup, or another --out"
                )
        manifest["frame_ids"] = sorted(set(previous.get("frame_ids", [])) | set(frame_ids))
    _write_manifest(folder, manifest, failed)
    return manifest, failed


def _write_manifest(folder: RunFolder, manifest: dict, failed: list[FrameFailure]) -> None:
    """``manifest`` with its ``failed`` list (left out when no frame failed)."""
    if failed:
        failed = sorted(failed, key=lambda f: f.frame_id)
        manifest = {**manifest, "failed": [f.to_dict() for f in failed]}
    folder.write_manifest(manifest)
