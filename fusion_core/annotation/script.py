"""Batch corrections: a JSON script of operations on a run's frames, applied headless.

``{"operations": [{"frame_id": "000008", "op": "reject", "args": {"label_id": 3}}, ...]}``
(docs/formats.md); a track operation (:mod:`~fusion_core.annotation.tracks`) names no frame:
``{"op": "track_set_class", "args": {"track_id": 4, "class_name": "Car"}}``, and makes one
journal entry in each frame it touches. Each operation is validated and applied exactly as in
an interactive session and journalled under the script's annotator; the frames' review files
are written only once every operation has applied, so a script with a bad operation changes
nothing, and the error names the operation's index and what was wrong. They are written as one
batch
(:mod:`~fusion_core.annotation.batch`): a failed write, or a process killed while writing,
leaves every frame with the script or none.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fusion_core.annotation import batch
from fusion_core.annotation.operations import Operation, TrackEdit, operation_from_dict
from fusion_core.annotation.review_file import lock_path, review_path
from fusion_core.annotation.session import ReviewSession
from fusion_core.annotation.tracks import (
    SequenceView,
    TrackOperation,
    is_track_operation,
    track_operation_from_dict,
)
from fusion_core.errors import FrameLockedError, InputFileError, OperationError
from fusion_core.io_utils import atomic_write_text, read_json_object
from fusion_core.kitti import is_frame_id
from fusion_core.runs import RunFolder
from fusion_core.tracking import world_from_rect
from fusion_core.tracking.world import tracking_from_rect


@dataclass(frozen=True, slots=True)
class ScriptStep:
    """Operation ``index`` of a script: ``operation`` on frame ``frame_id``, or a track
    operation (``frame_id`` None) on the frames that hold its track."""

    index: int
    frame_id: str | None
    operation: Operation | TrackOperation


def read_script(path: str | Path) -> list[ScriptStep]:
    """The steps of a corrections script; :class:`InputFileError` naming the file and the
    operation's index when one is malformed."""
    path = Path(path)
    data = read_json_object(path)
    if not isinstance(data.get("operations"), list):
        raise InputFileError(path, 'expected {"operations": [...]}')
    steps = []
    for index, item in enumerate(data["operations"]):
        where = f"operations[{index}]"
        if is_track_operation(item) and "frame_id" not in item:
            try:
                steps.append(ScriptStep(index, None, track_operation_from_dict(item)))
            except OperationError as error:
                raise InputFileError(path, f"{where}: {error}") from None
            continue
        if not isinstance(item, dict) or not isinstance(item.get("frame_id"), str | int):
            raise InputFileError(path, f'{where}: expected {{"frame_id": ..., "op": ..., ...}}')
        frame_id = str(item["frame_id"])
        if not is_frame_id(frame_id):
            raise InputFileError(path, f"{where}: frame_id {frame_id!r} is not a frame id")
        operation = {key: value for key, value in item.items() if key != "frame_id"}
        try:
            steps.append(ScriptStep(index, f"{int(frame_id):06d}", operation_from_dict(operation)))
        except OperationError as error:
            raise InputFileError(path, f"{where}: {error}") from None
    return steps


def write_script(path: str | Path, steps: list[ScriptStep]) -> Path:
    """Write the steps as a corrections script (one operation a line), atomically."""
    lines = [f"  {json.dumps(_entry(step))}" for step in steps]
    return atomic_write_text(path, '{"operations": [\n' + ",\n".join(lines) + "\n]}\n")


def _entry(step: ScriptStep) -> dict:
    frame = {} if step.frame_id is None else {"frame_id": step.frame_id}
    return frame | step.operation.to_dict()


def apply_script(
    run_root: str | Path,
    steps: list[ScriptStep],
    annotator: str | None = None,
    dataset_root: str | Path | None = None,
    script: str | Path = "script",
) -> dict[str, int]:
    """Apply the steps to the run's reviews, all or none; the number applied per frame.

    Every frame's session is opened (its lock taken: a frame another session holds is refused)
    and its operations applied in memory, in script order; only when all have applied are the
    review files written, as one batch (:func:`~fusion_core.annotation.batch.commit`: its
    :class:`~fusion_core.errors.OutputFileError` says whether the batch was committed). An
    operation that fails raises :class:`InputFileError` naming ``script``, the operation's
    index, and what was wrong.
    """
    run = RunFolder(run_root)
    known = run.frame_ids()
    for step in steps:
        if step.frame_id is not None and step.frame_id not in known:
            raise InputFileError(
                script, f"operations[{step.index}]: frame {step.frame_id} is not in {run.root}"
            )
    counts: dict[str, int] = {}
    with _Sessions(run_root, annotator, dataset_root) as sessions:
        for step in steps:
            where = f"operations[{step.index}] ("
            try:
                if step.frame_id is None:
                    view = sessions.view(known)
                    parts = step.operation.plan(view, f"{step.index}-{secrets.token_hex(4)}")
                    if not parts:
                        raise OperationError(f"{step.operation.describe()}: nothing changes")
                else:
                    parts = {step.frame_id: step.operation}
                    where += f"frame {step.frame_id}, "
                for frame_id, operation in parts.items():
                    sessions.get(frame_id).apply(operation)
                    counts[frame_id] = counts.get(frame_id, 0) + 1
            except OperationError as error:
                raise InputFileError(  # its cause: the operation's own refusal
                    script, f"{where}{step.operation.name}): {error}; nothing was applied"
                ) from error
        sessions.commit(counts)
    return counts


def undo_track_operation(
    run_root: str | Path,
    op_id: str,
    annotator: str | None = None,
    dataset_root: str | Path | None = None,
) -> list[str]:
    """Undo the track operation ``op_id`` in every frame it touched, as one batch; the frames.

    Refused (:class:`OperationError`, nothing changed) unless it is the last step of each of
    those frames (a later correction there is undone first)."""
    return _step_track_operation(run_root, op_id, annotator, dataset_root, redo=False)


def redo_track_operation(
    run_root: str | Path,
    op_id: str,
    annotator: str | None = None,
    dataset_root: str | Path | None = None,
) -> list[str]:
    """Redo the track operation ``op_id`` undone, in every frame it touched, as one batch (one
    ``redo`` entry a frame: each journal still replays alone); the frames.

    Refused (:class:`OperationError`, nothing changed) unless it is the step each of those
    frames would redo: a frame changed since the undo (a correction made there, or an earlier
    step undone too) cannot take it back."""
    return _step_track_operation(run_root, op_id, annotator, dataset_root, redo=True)


def _step_track_operation(run_root, op_id, annotator, dataset_root, redo: bool) -> list[str]:
    """Undo (or redo) the track operation ``op_id`` in every frame whose journal holds its part,
    all or none."""
    run = RunFolder(run_root)
    with _Sessions(run_root, annotator, dataset_root) as sessions:
        touched = []
        for frame_id in run.frame_ids():
            if not review_path(run_root, frame_id).exists():
                continue
            session = sessions.get(frame_id)
            if any(
                e.op == TrackEdit.name and e.args.get("op_id") == op_id for e in session.journal
            ):
                touched.append(frame_id)
                tag = f"[{op_id}]"
                if redo and not (session.can_redo and session.redo_text.endswith(tag)):
                    raise OperationError(
                        f"frame {frame_id}: track operation {op_id} is not the step to redo there "
                        "(the frame changed since it was undone); nothing was redone"
                    )
                if not redo and not (session.can_undo and session.undo_text.endswith(tag)):
                    raise OperationError(
                        f"frame {frame_id}: track operation {op_id} is not its last step; undo "
                        "its later corrections first"
                    )
        if not touched:
            raise OperationError(f"no frame of {run.root} holds track operation {op_id}")
        for frame_id in touched:
            session = sessions.get(frame_id)
            (session.redo if redo else session.undo)()
        sessions.commit(touched)
    return touched


class _Sessions:
    """The sessions a script opens, one per frame, on first use (its lock taken, refused when
    another session holds it), committed as one batch and closed."""

    def __init__(self, run_root, annotator, dataset_root):
        self.run_root, self.annotator, self.dataset_root = run_root, annotator, dataset_root
        self.sessions: dict[str, ReviewSession] = {}
        self._poses: np.ndarray | None = None

    def get(self, frame_id: str) -> ReviewSession:
        session = self.sessions.get(frame_id)
        if session is None:
            session = ReviewSession.open(
                self.run_root, frame_id, self.annotator, self.dataset_root, autosave=False
            )
            self.sessions[frame_id] = session
            if session.read_only:
                raise FrameLockedError(
                    f"{lock_path(session.path)}: {session.why_read_only}; nothing was applied"
                )
        return session

    def view(self, frame_ids: list[str]) -> SequenceView:
        """Every frame's review as it stands now."""
        sessions = [self.get(f) for f in frame_ids]
        if self._poses is None:
            dataset = RunFolder(self.run_root).manifest().open_dataset(self.dataset_root)
            self._poses = tracking_from_rect(world_from_rect(dataset, frame_ids))
        return SequenceView(
            tuple(frame_ids),
            {s.frame_id: s.review for s in sessions},
            {s.frame_id: s.inputs for s in sessions},
            self._poses,
        )

    def commit(self, frame_ids: Iterable[str]) -> None:
        """Write the review files of ``frame_ids`` (the frames changed; a frame only read, to
        plan a track operation, keeps its file, or its lack of one) as one batch."""
        try:
            files = dict(self.sessions[f].pending() for f in frame_ids)
        except FrameLockedError as error:  # taken over while the script applied
            raise FrameLockedError(f"{error}; nothing was applied") from None
        batch.commit(files)

    def __enter__(self) -> _Sessions:
        return self

    def __exit__(self, *exc) -> None:
        for session in self.sessions.values():
            session.close()
