"""The one worker pool of per-frame work (``fusion-review run`` and ``report``).

A *plan* is a picklable value whose ``start()`` builds, once in each process, the task that
does one frame: what cannot cross a process boundary (an ONNX Runtime session, an Open3D
renderer, open files) is built there, from the plan. Workers are started with ``spawn``, never
``fork``: a forked child inherits ONNX Runtime's thread pool with its locks held, and hangs.

A frame whose task raises a :class:`~fusion_core.errors.FusionReviewError` (a truncated scan, a
malformed record) becomes a :class:`FrameFailure` and the other frames go on, unless
``fail_fast``, where that error is raised. Any other exception is a bug and stops everything.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import closing
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from fusion_core.errors import FusionReviewError, InputFileError
from fusion_core.runs.backend import LOCAL, Backend

Item = TypeVar("Item")
Result = TypeVar("Result")


class FramePlan(Protocol[Item, Result]):
    """Per-frame work, picklable; ``start`` builds the task that does one item."""

    def start(self) -> Callable[[Item], Result]: ...


@dataclass(frozen=True, slots=True)
class FrameFailure:
    """A frame that could not be read or processed: ``file`` the file the error names (None when
    it names none), ``message`` the error as one line (``PATH[:LINE]: what was wrong``)."""

    frame_id: str
    file: str | None
    message: str

    @classmethod
    def of(cls, frame_id: str, error: FusionReviewError) -> FrameFailure:
        path = error.path if isinstance(error, InputFileError) else None
        return cls(frame_id, None if path is None else str(path), " ".join(str(error).split()))

    def line(self) -> str:
        """One line for a summary of failed frames."""
        return f"frame {self.frame_id} failed: {self.message}"

    def to_dict(self) -> dict[str, Any]:
        return {"frame_id": self.frame_id, "file": self.file, "message": self.message}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FrameFailure:
        return cls(str(data["frame_id"]), data.get("file"), str(data["message"]))


def map_frames(
    plan: FramePlan[Item, Result],
    items: Sequence[Item],
    workers: int = 1,
    fail_fast: bool = False,
    frame_id: Callable[[Item], str] = str,
    task: Callable[[Item], Result] | None = None,
    backend: Backend = LOCAL,
) -> Iterator[Result | FrameFailure]:
    """Each item's result, in order, or its :class:`FrameFailure`.

    ``workers`` > 1: in that many spawned processes (fewer for fewer items), each running
    ``plan.start()`` once; else here, with ``task`` when this process has already started the
    plan. On a Ray ``backend``: in ``workers`` Ray actors (:mod:`.ray_pool`), however few.
    ``frame_id`` names an item's frame in failures.
    """
    if not items:
        return
    if backend.on_ray:
        from fusion_core.runs.ray_pool import ray_outcomes

        with closing(ray_outcomes(plan, items, workers, backend.address)) as outcomes:
            yield from _checked(items, outcomes, fail_fast, frame_id)
        return
    if workers == 1 or len(items) == 1:
        task = task or plan.start()
        outcomes = (_attempt(task, item) for item in items)
        yield from _checked(items, outcomes, fail_fast, frame_id)
        return
    pool = ProcessPoolExecutor(
        min(workers, len(items)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_process,
        initargs=(plan,),
    )
    try:
        yield from _checked(items, pool.map(_attempt_here, items), fail_fast, frame_id)
    finally:
        pool.shutdown(cancel_futures=True)  # a stop (error, fail-fast) drops the frames not begun


def _checked(items, outcomes, fail_fast: bool, frame_id) -> Iterator:
    for item, outcome in zip(items, outcomes, strict=True):
        if isinstance(outcome, FusionReviewError):
            if fail_fast:
                raise outcome
            yield FrameFailure.of(frame_id(item), outcome)
        else:
            yield outcome


def _attempt(task: Callable, item):
    """``task(item)``, or the bad-input error it raised (returned: it crosses processes)."""
    try:
        return task(item)
    except FusionReviewError as error:
        return error


# The per-process state of a pool worker: the task its plan started (set once, at its start).
_process_task: Callable | None = None


def _start_process(plan: FramePlan) -> None:
    global _process_task
    _process_task = plan.start()


def _attempt_here(item):
    return _attempt(_process_task, item)
