"""A run's per-frame pipeline: read the frame, run both sources, fuse, write the frame's files.

:func:`fuse_frames` runs it over a dataset's frames into a run folder, resuming: frames already
done are skipped, frames that failed before are tried again. A frame that cannot be read or
processed is recorded in the manifest's ``failed`` list and the others go on (unless
``fail_fast``); a frame that succeeds leaves that list. A run over a sequence ends with its
sequence pass (:mod:`.sequence_pass`: tracks and the temporal rule over every frame done). The
run holds the folder's lock from before its first write to its end: a second run of the same
setup waits for it, one of another setup is refused. A folder redone with another setup
(``force``) whose frames are reviewed is refused, naming them, unless told what to do with the
reviews (:data:`REVIEW_CHOICES`): they would all be stale.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass, replace
from pathlib import Path

from fusion_core.config import FusionConfig, config_to_dict
from fusion_core.cpus import one_blas_thread
from fusion_core.errors import ConfigError, FolderInUseError, InputFileError
from fusion_core.fusion.engine import FrameFusion, decide
from fusion_core.fusion.recorded import capture
from fusion_core.kitti import KittiDataset
from fusion_core.lockfile import LockFile, LockHolder, folder_lock
from fusion_core.runs.backend import LOCAL, Backend
from fusion_core.runs.folder import RunFolder, remove_temp_files
from fusion_core.runs.manifest import RunManifest
from fusion_core.runs.pool import FrameFailure, map_frames
from fusion_core.runs.progress import progress_bar
from fusion_core.runs.sequence_pass import track_run
from fusion_core.sources import camera_source, lidar_source

#: the manifest keys a resumed run must share with the run that made the folder
SETUP_KEYS = ("sequence", "camera", "lidar", "config")
#: what a run redone with another setup does with the folder's reviews: rename ``review/``
#: aside (``review-aside-STAMP/``) or remove it
KEEP_ASIDE, DISCARD = "keep-aside", "discard"
REVIEW_CHOICES = (KEEP_ASIDE, DISCARD)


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
    reviews: str | None = None,
) -> RunOutcome:
    """Fuse ``frame_ids`` into ``setup.out`` in ``workers`` processes (or Ray actors, on a Ray
    ``backend``: then ``setup``'s paths must be those every node sees).

    The sources are built before anything is written; a folder holding a run of another setup
    is refused (:class:`ConfigError`) unless ``force``, which also redoes done frames. A folder
    that another live run of another setup is writing is refused
    (:class:`~fusion_core.errors.FolderInUseError`), ``force`` or not; one of the same setup is
    waited for. Temp files a killed run left are removed. ``reviews`` (one of
    :data:`REVIEW_CHOICES`) says what a redo with another setup does with the folder's reviews;
    without it such a redo of a reviewed folder is refused (:class:`ConfigError`).
    """
    if workers < 1:
        raise ConfigError(f"workers: expected a positive number, got {workers}")
    fuser = setup.start()  # a bad spec fails before anything is written
    folder = fuser.folder
    manifest = _manifest(setup, folder, frame_ids)
    setup_digest = hashlib.sha256(
        json.dumps([getattr(manifest, key) for key in SETUP_KEYS], sort_keys=True).encode()
    ).hexdigest()
    with folder_lock(folder.lock_path, setup_digest, "this run folder", _tell_waiting):
        remove_temp_files(folder.root, keep=(folder.review_dir,))
        folder.check_folders()
        if force:
            _settle_reviews(folder, manifest, reviews)
        return _fuse_locked(setup, fuser, manifest, workers, force, fail_fast, progress, backend)


def _tell_waiting(holder: LockHolder) -> None:
    print(
        f"fusion-review: waiting for the run of the same setup by {holder.describe()}",
        file=sys.stderr,
    )


def _settle_reviews(folder: RunFolder, manifest: RunManifest, reviews: str | None) -> None:
    """Before a forced redo: the reviews of a run of another setup set aside or removed as
    ``reviews`` says; refused when it says nothing, or while a review session holds a frame."""
    reviewed = folder.reviewed_frame_ids()
    if not reviewed:
        return
    try:
        previous = folder.manifest()
    except InputFileError:
        previous = None  # unreadable: its setup is unknown, maybe another
    if previous is not None and all(
        getattr(previous, key) == getattr(manifest, key) for key in SETUP_KEYS
    ):
        return  # the same setup: the frames come out as the reviews knew them
    if reviews not in REVIEW_CHOICES:
        raise ConfigError(
            f"{folder.review_dir}: frames {', '.join(reviewed)} are reviewed; "
            "redoing the run with another setup would make every review stale: say what to do "
            f"with them (reviews: {KEEP_ASIDE}, to rename review/ aside, or {DISCARD})"
        )
    for path in folder.review_locks():
        holder = LockFile(path, "").holder()
        if holder is not None and not holder.is_stale():
            raise FolderInUseError(path, f"a review session of {holder.describe()} is open")
    if reviews == KEEP_ASIDE:
        aside = folder.set_reviews_aside()
        print(f"fusion-review: the reviews of the earlier setup are in {aside}", file=sys.stderr)
    else:
        folder.discard_reviews()
        print(
            f"fusion-review: removed the reviews of frames {', '.join(reviewed)}", file=sys.stderr
        )


def _fuse_locked(
    setup: RunSetup,
    fuser: FrameFuser,
    manifest: RunManifest,
    workers: int,
    force: bool,
    fail_fast: bool,
    progress: bool,
    backend: Backend,
) -> RunOutcome:
    folder, frame_ids = fuser.folder, manifest.frame_ids
    manifest, failed_before = _begin(folder, manifest, force)
    retried = {f.frame_id for f in failed_before}
    todo = [i for i in frame_ids if force or i in retried or not folder.frame_done(i)]
    folder.tracks_path.unlink(missing_ok=True)  # the sequence pass writes it again at the end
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
    if setup.sequence is not None and fuser.dataset.ego_poses() is not None:
        done = [i for i in manifest.frame_ids if folder.frame_done(i)]
        if done:
            track_run(folder, fuser.dataset, done, setup.config)
    return RunOutcome(len(todo) - len(failures), len(frame_ids) - len(todo), tuple(failures))


def _manifest(setup: RunSetup, folder: RunFolder, frame_ids: list[str]) -> RunManifest:
    """The manifest of this run alone: its setup and frame ids."""
    return RunManifest.of_run(
        folder.manifest_path,
        setup.dataset_root,
        split=setup.split,
        sequence=setup.sequence,
        camera=setup.camera,
        lidar=setup.lidar,
        config=config_to_dict(setup.config),
        frame_ids=tuple(frame_ids),
    )


def _begin(
    folder: RunFolder, manifest: RunManifest, force: bool
) -> tuple[RunManifest, list[FrameFailure]]:
    """The run's ``manifest``, written before any frame (with the frame ids of the earlier runs
    into the folder unless ``force``), and the frames that failed in those runs."""
    frame_ids = manifest.frame_ids
    failed: list[FrameFailure] = []
    if not force and folder.manifest_path.is_file():
        try:
            previous = folder.manifest()
            failed = folder.failed_frames()
        except InputFileError as error:
            hint = "redo the run (force), or write to another folder"
            raise InputFileError(error.path, f"{error.problem}; {hint}") from None
        for key in SETUP_KEYS:
            if getattr(previous, key) != getattr(manifest, key):
                raise ConfigError(
                    f"{folder.manifest_path}: this folder holds a run with another {key}; redo "
                    "it with the new setup (force), or write to another folder"
                )
        manifest = replace(manifest, frame_ids=tuple(sorted({*previous.frame_ids, *frame_ids})))
    _write_manifest(folder, manifest, failed)
    return manifest, failed


def _write_manifest(folder: RunFolder, manifest: RunManifest, failed: list[FrameFailure]) -> None:
    """``manifest`` with its ``failed`` list."""
    folder.write_manifest(replace(manifest, failed=tuple(failed)))
