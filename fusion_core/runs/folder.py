"""A run folder: what ``fusion-review run --out DIR`` writes and what every reader of a run reads.

::

    DIR/
      run.json             the run manifest: setup, frame ids, the frames that failed
      frames/NNNNNN.json   the frame record (:mod:`.frame_record`), the source of truth
      fused/NNNNNN.txt     KITTI result file: export of the record's fused boxes (the decisions)
      baseline/NNNNNN.txt  KITTI result file: export of the record's LiDAR boxes
      ranked/NNNNNN.txt    KITTI result file: export of the record's ranking, every candidate
                           object scored by its fused probability (for KITTI AP, PR curves)
      camera/NNNNNN.json   the camera detections (COCO JSON; the camera spec ``file2d:DIR/camera``)
      done/NNNNNN.json     the frame's completion marker: its files' sha256, written last
      review/NNNNNN.json   the frame's review, kept by the annotation tools
      review-aside-STAMP/  the reviews of an earlier setup, set aside when the run was redone
      whatif/              what `fusion-review whatif` writes: whatif.json, heat maps
      run.lock             while a run writes the folder (:mod:`fusion_core.lockfile`)

:class:`RunFolder` names every one of these paths; no other module builds them. A frame is
*done* when its marker lists the record and both exports and every file it lists still has the
digest it was written with (:meth:`RunFolder.check_done`): a file cut short, replaced or removed
since makes the frame undone, and a rerun redoes it.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from functools import partial
from pathlib import Path

from fusion_core.errors import InputFileError, OutputFileError
from fusion_core.fusion.recorded import DecisionInputs
from fusion_core.io_utils import atomic_write_text, read_json_object
from fusion_core.kitti import read_results, write_results
from fusion_core.model import Boxes3D, Detections2D, Frame, FusionResult
from fusion_core.runs.frame_record import FrameRecord
from fusion_core.runs.manifest import RunManifest
from fusion_core.runs.pool import FrameFailure
from fusion_core.sources.coco_json import detections_path, read_detections, write_detections

MANIFEST, LOCK = "run.json", "run.lock"
FUSED, BASELINE, CAMERA, FRAMES, REVIEW = "fused", "baseline", "camera", "frames", "review"
WHATIF, RANKED = "whatif", "ranked"
DONE = "done"
#: what an undone frame's message tells
REDO = "`fusion-review run` redoes the frame"
#: the folders of KITTI result files, exports of the frame records
EXPORTS = (FUSED, BASELINE, RANKED)


@dataclass(frozen=True, slots=True)
class RunFrame:
    """One frame's fusion outputs: the fused and baseline (LiDAR stream) boxes (rect, from the
    frame record at full precision), the FusionResult whose ``lidar_index`` values index
    ``baseline``, the camera detections (None when not read or not written)."""

    fused: Boxes3D
    baseline: Boxes3D
    result: FusionResult
    camera: Detections2D | None


class RunFolder:
    """The run folder at ``root``. ``RunFolder(root)`` opens an existing one (it must have
    ``fused/`` and ``frames/``); :meth:`create` one to write into. The frame list is the frame
    records (``frames/``). Every reader raises
    :class:`InputFileError` naming the file that is missing or malformed."""

    __slots__ = ("root",)

    def __init__(self, root: str | Path):
        self.root = Path(root)
        missing = [name for name in (FUSED, FRAMES) if not (self.root / name).is_dir()]
        if missing:
            raise InputFileError(
                self.root,
                "not a `fusion-review run` output folder: expected fused/ and frames/, "
                f"no {' or '.join(f'{name}/' for name in missing)}",
            )

    @classmethod
    def create(cls, root: str | Path) -> RunFolder:
        """The run folder to be written at ``root``; nothing is made before the first write."""
        folder = cls.__new__(cls)
        folder.root = Path(root)
        return folder

    @classmethod
    def of_export(cls, folder: str | Path) -> tuple[RunFolder, str] | None:
        """(run folder, one of :data:`EXPORTS`) when ``folder`` is a run folder's export of
        KITTI result files, else None (any other folder of result files)."""
        folder = Path(folder)
        run = folder.parent
        if folder.name in EXPORTS and (run / FRAMES).is_dir() and (run / MANIFEST).is_file():
            return cls(run), folder.name
        return None

    # -- paths -------------------------------------------------------------------------------

    @property
    def manifest_path(self) -> Path:
        return self.root / MANIFEST

    @property
    def lock_path(self) -> Path:
        """The lock a run holds while it writes the folder."""
        return self.root / LOCK

    @property
    def camera_dir(self) -> Path:
        """The camera detections' folder (a ``file2d:`` source reads it back)."""
        return self.root / CAMERA

    @property
    def whatif_dir(self) -> Path:
        """Where ``fusion-review whatif`` writes by default."""
        return self.root / WHATIF

    def record_path(self, frame_id: str) -> Path:
        return self.root / FRAMES / f"{frame_id}.json"

    def export_dir(self, export: str) -> Path:
        """The folder of one of :data:`EXPORTS`."""
        return self.export_path(export, "").parent

    def export_path(self, export: str, frame_id: str) -> Path:
        """``fused/``, ``baseline/`` or ``ranked/NNNNNN.txt`` (``export`` one of
        :data:`EXPORTS`)."""
        if export not in EXPORTS:
            raise ValueError(f"export {export!r}: expected one of {EXPORTS}")
        return self.root / export / f"{frame_id}.txt"

    def camera_path(self, frame_id: str) -> Path:
        return detections_path(self.camera_dir, frame_id)

    def done_path(self, frame_id: str) -> Path:
        """The frame's completion marker."""
        return self.root / DONE / f"{frame_id}.json"

    @property
    def review_dir(self) -> Path:
        """The reviews' folder."""
        return self.root / REVIEW

    def review_path(self, frame_id: str) -> Path:
        """Where the annotation tools keep the frame's review."""
        return self.review_dir / f"{frame_id}.json"

    def input_paths(self, frame_id: str) -> list[Path]:
        """The files a run writes for one frame, which its readers depend on (for staleness
        checks) and its completion marker covers: fused and baseline exports, frame record,
        camera detections (absent where the fusion was written without them)."""
        return [
            self.export_path(FUSED, frame_id),
            self.export_path(BASELINE, frame_id),
            self.record_path(frame_id),
            self.camera_path(frame_id),
        ]

    def written_paths(self, frame_id: str) -> list[Path]:
        """Every file a run writes for one frame: :meth:`input_paths` and the ranking's export
        (made from the record, which the staleness checks already cover)."""
        return [*self.input_paths(frame_id), self.export_path(RANKED, frame_id)]

    # -- frames ------------------------------------------------------------------------------

    def frame_ids(self) -> list[str]:
        """The ids of the frames with a record, sorted."""
        ids = sorted(path.stem for path in (self.root / FRAMES).glob("*.json"))
        if not ids:
            raise InputFileError(self.root / FRAMES, "no frame records (NNNNNN.json) in it")
        return ids

    def set_reviews_aside(self) -> Path:
        """Rename ``review/`` to ``review-aside-YYYYMMDDTHHMMSSZ/`` (nothing is deleted); the
        new path."""
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        target = self.root / f"{REVIEW}-aside-{stamp}"
        n = 1
        while target.exists():
            n += 1
            target = self.root / f"{REVIEW}-aside-{stamp}-{n}"
        self.review_dir.rename(target)
        return target

    def discard_reviews(self) -> None:
        """Remove ``review/`` and every review in it."""
        shutil.rmtree(self.review_dir)

    def review_locks(self) -> list[Path]:
        """The review locks in ``review/`` (``NNNNNN.lock``)."""
        return sorted(self.review_dir.glob("*.lock"))

    def reviewed_frame_ids(self) -> list[str]:
        """The ids of the frames with a review file (``review/NNNNNN.json``), sorted."""
        return sorted(path.stem for path in self.review_dir.glob("*.json") if path.stem.isdigit())

    def frame_done(self, frame_id: str) -> bool:
        """Whether the frame is done (:meth:`check_done`)."""
        try:
            self.check_done(frame_id)
        except InputFileError:
            return False
        return True

    def check_done(self, frame_id: str) -> None:
        """Raise :class:`InputFileError` naming what makes the frame undone: no readable
        completion marker, a missing file (:meth:`check_present`), or a file the marker lists
        that is no longer the file written."""
        listed = self._marked(frame_id)
        if listed is None:
            problem = f"missing or unreadable: the frame is not complete; {REDO}"
            raise InputFileError(self.done_path(frame_id), problem)
        self.check_present(frame_id)
        for path, digest in listed.items():
            if _sha256(path) != digest:
                raise InputFileError(path, f"not the file the run wrote; {REDO}")

    def check_present(self, frame_id: str) -> None:
        """Raise :class:`InputFileError` naming the first of the frame's files that is missing:
        its record, an export, or a file its completion marker lists."""
        required = [self.record_path(frame_id), *(self.export_path(e, frame_id) for e in EXPORTS)]
        for path in [*required, *(self._marked(frame_id) or {})]:
            if not path.is_file():
                raise InputFileError(path, f"missing: the frame is not complete; {REDO}")

    def _marked(self, frame_id: str) -> dict[Path, str] | None:
        """The files the frame's completion marker lists, with their sha256 (None: no readable
        marker)."""
        try:
            digests = read_json_object(self.done_path(frame_id))["sha256"]
            return {self.root / name: str(digest) for name, digest in digests.items()}
        except (InputFileError, KeyError, AttributeError):
            return None

    def write_frame(
        self,
        frame: Frame,
        detections: Detections2D,
        lidar: Boxes3D,
        result: FusionResult,
        decision_inputs: DecisionInputs | None = None,
    ) -> None:
        """Write one frame's files, each atomically: the camera detections, the exports, the
        record (with ``decision_inputs`` when given), then the completion marker."""
        frame_id = frame.frame_id
        self.done_path(frame_id).unlink(missing_ok=True)
        write_detections(self.camera_path(frame_id), detections, frame.image_shape, frame_id)
        self._write_fusion(result, lidar, decision_inputs, frame.sequence)

    def write_fusion(
        self,
        result: FusionResult,
        lidar: Boxes3D,
        decision_inputs: DecisionInputs | None = None,
        sequence: str | None = None,
    ) -> None:
        """Write a frame's fusion without camera detections: its exports, its record (of
        ``sequence``'s frame, where the frame is one of a sequence), then its completion
        marker. A redone frame loses its old marker first, so that a frame cut off half-way is
        never done."""
        self.done_path(result.frame_id).unlink(missing_ok=True)
        self._write_fusion(result, lidar, decision_inputs, sequence)

    def _write_fusion(
        self,
        result: FusionResult,
        lidar: Boxes3D,
        decision_inputs: DecisionInputs | None,
        sequence: str | None,
    ) -> None:
        frame_id = result.frame_id
        write_results(self.export_path(FUSED, frame_id), result.boxes())
        write_results(self.export_path(BASELINE, frame_id), lidar)
        write_results(self.export_path(RANKED, frame_id), result.ranked_boxes())
        record = FrameRecord(result, lidar, decision_inputs, sequence)
        atomic_write_text(self.record_path(frame_id), record.to_json())
        self.mark_done(frame_id)

    def mark_done(self, frame_id: str) -> None:
        """Write the frame's completion marker: the sha256 of each of its files
        (:meth:`written_paths`). The writers here call it last; call it after writing a frame's
        files some other way (a copy under another id)."""
        digests = {
            path.relative_to(self.root).as_posix(): _sha256(path)
            for path in self.written_paths(frame_id)
            if path.is_file()
        }
        atomic_write_text(self.done_path(frame_id), json.dumps({"sha256": digests}, indent=1))

    def read_camera(self, frame: Frame) -> Detections2D:
        """The frame's camera detections (with their masks) as the run wrote them."""
        return read_detections(self.camera_path(frame.frame_id), frame.image_shape)

    def check_folders(self) -> None:
        """:class:`OutputFileError` naming the first of the folders a run writes into that
        stands there as something else (a file): before any frame is done."""
        for name in (*EXPORTS, CAMERA, FRAMES, DONE):
            path = self.root / name
            if path.exists() and not path.is_dir():
                raise OutputFileError(path, "not a folder: the run writes its files in it")

    def discard_frame(self, frame_id: str) -> None:
        """Remove a frame's files, its marker first (a frame that failed: none of an earlier
        run's are left)."""
        for path in (self.done_path(frame_id), *self.written_paths(frame_id)):
            path.unlink(missing_ok=True)

    def read_record(self, frame_id: str) -> FrameRecord:
        """The frame's record; its ``frame_id`` must be the file's."""
        path = self.record_path(frame_id)
        if not path.is_file():
            raise InputFileError(path, "missing: every fused frame needs its record")
        record = FrameRecord.from_dict(read_json_object(path), source=str(path))
        if record.result.frame_id != frame_id:
            raise InputFileError(
                path, f"frame_id {record.result.frame_id!r}: expected {frame_id!r}"
            )
        return record

    def exported_boxes(self, frame_id: str, export: str) -> Boxes3D:
        """The boxes of the frame's ``export`` file, at the record's full precision.

        A version-1 record holds no LiDAR boxes: its baseline export is then read (empty
        when absent). A record without a ranking (before version 3) ranks its decisions.
        """
        record = self.read_record(frame_id)
        if export == FUSED:
            return record.result.boxes()
        if export == RANKED:
            return record.result.ranked_boxes()
        return self._baseline(record)

    def read(self, frame: Frame, with_camera: bool = True) -> RunFrame:
        """The frame's outputs (the camera detections only ``with_camera``, and when written)."""
        record = self.read_record(frame.frame_id)
        camera = None
        camera_path = self.camera_path(frame.frame_id)
        if with_camera and camera_path.is_file():
            camera = read_detections(camera_path, frame.image_shape)
        return RunFrame(record.result.boxes(), self._baseline(record), record.result, camera)

    def _baseline(self, record: FrameRecord) -> Boxes3D:
        if record.lidar is not None:
            return record.lidar
        path = self.export_path(BASELINE, record.result.frame_id)
        return read_results(path) if path.is_file() else Boxes3D.empty()

    # -- the run manifest --------------------------------------------------------------------

    def manifest(self) -> RunManifest:
        """The run manifest ``run.json`` (setup, frame ids, failed frames); empty if absent."""
        return RunManifest.read(self.manifest_path)

    def sequence(self) -> str | None:
        """The sequence the run fused (the manifest's ``sequence``): what a reader of the run
        opens its dataset with; None for object frames or a run made before sequences."""
        return self.manifest().sequence

    def write_manifest(self, manifest: RunManifest) -> None:
        """Write ``manifest`` as this folder's ``run.json`` (its dataset relative to it)."""
        manifest = manifest.moved_to(self.manifest_path)
        atomic_write_text(self.manifest_path, json.dumps(manifest.to_dict(), indent=2) + "\n")

    def failed_frames(self) -> list[FrameFailure]:
        """The frames the manifest lists as failed, in its order."""
        return list(self.manifest().failed)


def remove_temp_files(root: str | Path, keep: tuple[Path, ...] = ()) -> list[Path]:
    """Remove the temp files of atomic writes (``.NAME.*.tmp``) that a killed process left in
    ``root`` and its folders but ``keep``; the paths removed. Call it holding the folder's lock:
    no writer is then at work there. ``keep``: folders whose writers hold locks of their own (a
    run folder's ``review/``, each frame's review session, which cleans up after itself)."""
    stale = [
        path
        for path in Path(root).rglob(".*.tmp")
        if path.is_file() and not any(path.is_relative_to(folder) for folder in keep)
    ]
    for path in stale:
        path.unlink(missing_ok=True)
    return stale


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def recorded_boxes(results_dir: str | Path) -> Callable[[str], Boxes3D] | None:
    """A frame's boxes from the frame records (picklable) when ``results_dir`` is one of a run
    folder's exports (``fused/``, ``baseline/``, ``ranked/``), else None: the KITTI files are all
    there is."""
    export = RunFolder.of_export(results_dir)
    if export is None:
        return None
    run, name = export
    return partial(run.exported_boxes, export=name)
