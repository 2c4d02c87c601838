"""Batch corrections: a JSON script of operations on a run's frames, applied headless.

``{"operations": [{"frame_id": "000008", "op": "reject", "args": {"label_id": 3}}, ...]}``
(docs/formats.md). Each operation is validated and applied exactly as in an interactive session
and journalled under the script's annotator; the frames' review files are written only once
every operation has applied, so a script with a bad operation changes nothing, and the error
names the operation's index and what was wrong. They are written as one batch
(:mod:`~fusion_core.annotation.batch`): a failed write, or a process killed while writing,
leaves every frame with the script or none.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from fusion_core.annotation import batch
from fusion_core.annotation.operations import Operation, operation_from_dict
from fusion_core.annotation.review_file import lock_path
from fusion_core.annotation.session import ReviewSession
from fusion_core.errors import FrameLockedError, InputFileError, OperationError
from fusion_core.io_utils import atomic_write_text, read_json_object
from fusion_core.kitti import is_frame_id
from fusion_core.runs import RunFolder


@dataclass(frozen=True, slots=True)
class ScriptStep:
    """Operation ``index`` of a script: ``operation`` on frame ``frame_id``."""

    index: int
    frame_id: str
    operation: Operation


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
    lines = [
        f"  {json.dumps({'frame_id': step.frame_id, **step.operation.to_dict()})}" for step in steps
    ]
    return atomic_write_text(path, '{"operations": [\n' + ",\n".join(lines) + "\n]}\n")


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
    known = set(run.frame_ids())
    for step in steps:
        if step.frame_id not in known:
            raise InputFileError(
                script, f"operations[{step.index}]: frame {step.frame_id} is not in {run.root}"
            )
    sessions: dict[str, ReviewSession] = {}
    try:
        for step in steps:
            session = sessions.get(step.frame_id)
            if session is None:
                session = ReviewSession.open(
                    run_root, step.frame_id, annotator, dataset_root, autosave=False
                )
                sessions[step.frame_id] = session
                if session.read_only:
                    raise FrameLockedError(
                        f"{lock_path(session.path)}: {session.why_read_only}; nothing was applied"
                    )
            try:
                session.apply(step.operation)
            except OperationError as error:
                raise InputFileError(
                    script,
                    f"operations[{step.index}] (frame {step.frame_id}, {step.operation.name}): "
                    f"{error}; nothing was applied",
                ) from None
        try:
            files = dict(session.pending() for session in sessions.values())
        except FrameLockedError as error:  # taken over while the script applied
            raise FrameLockedError(f"{error}; nothing was applied") from None
        batch.commit(files)
    finally:
        for session in sessions.values():
            session.close()
    counts: dict[str, int] = {}
    for step in steps:
        counts[step.frame_id] = counts.get(step.frame_id, 0) + 1
    return counts
