"""The one worker pool of per-frame work (``fusion-review run`` and ``report``).

A *plan* is a picklable value whose ``start()`` builds, once in each process, the task that
does one frame: what cannot cross a process boundary (an ONNX Runtime session, an Open3D
renderer, open files) is built there, from the plan. Workers are started with ``spawn``, never
``fork``: a forked child inherits ONNX Runtime's thread pool with its locks held, and hangs.
Each worker gets an equal share of the machine's cores for its own threads
(:func:`fusion_core.cpus.share_cpus`), so that N workers never oversubscribe it.

A frame whose task raises a :class:`~fusion_core.errors.FusionReviewError` (a truncated scan, a
malformed record) becomes a :class:`FrameFailure` and the other frames go on, unless
``fail_fast``, where that error is raised. Any other exception is a bug and stops everything.
What a worker logs while on a frame (Python warnings included) comes back with its result and
is logged here, in frame order, where :mod:`.progress` prints it above the bar.

The workers belong to the process that started them: they ignore Ctrl-C (the parent stops
them), are terminated when the parent stops for any reason (an error, Ctrl-C, SIGTERM turned
into an exception by the CLI), and end by themselves within a second when the parent dies
without stopping them (SIGKILL). A worker that dies while on a frame (the out-of-memory killer)
stops the work with :class:`~fusion_core.errors.WorkerDiedError` naming that frame.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from fusion_core.cpus import share_cpus
from fusion_core.errors import FusionReviewError, InputFileError, WorkerDiedError
from fusion_core.runs.backend import LOCAL, Backend

Item = TypeVar("Item")
Result = TypeVar("Result")

#: how often a worker checks that its parent is alive, seconds
PARENT_CHECK_S = 0.5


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
    ``frame_id`` names an item's frame in failures. A local worker that dies raises
    :class:`~fusion_core.errors.WorkerDiedError`.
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
    workers = min(workers, len(items))
    context = multiprocessing.get_context("spawn")
    table = _WorkerTable(context, workers)
    pool = ProcessPoolExecutor(
        workers,
        mp_context=context,
        initializer=_start_process,
        initargs=(plan, workers, os.getpid(), table),
    )
    try:
        outcomes = _reported(
            _logged(pool.map(_attempt_here, enumerate(items))), pool, table, items, frame_id
        )
        yield from _checked(items, outcomes, fail_fast, frame_id)
    except BaseException:
        _terminate(pool)  # an error, a stop (fail-fast), Ctrl-C: do not wait for running frames
        raise
    finally:
        pool.shutdown(cancel_futures=True)


class _WorkerTable:
    """Shared with the workers: which worker (pid) is on which item (its index), so that the
    parent can name the frame of a worker that died."""

    def __init__(self, context, workers: int):
        self.pids = context.RawArray("q", workers)
        self.items = context.RawArray("q", workers)  # 1 + the item's index; 0: none
        self.claimed = context.Value("i", 0)

    def claim(self) -> int:
        """A worker's slot, taken once at its start."""
        with self.claimed.get_lock():
            slot = self.claimed.value
            self.claimed.value += 1
        self.pids[slot] = os.getpid()
        return slot

    def on(self) -> dict[int, int]:
        """pid -> index of the item that worker is on, for the workers on one."""
        return {pid: k - 1 for pid, k in zip(self.pids, self.items, strict=True) if k}


def _reported(outcomes: Iterator, pool, table: _WorkerTable, items, frame_id) -> Iterator:
    """``outcomes``; a broken pool (a worker died) as a :class:`WorkerDiedError` naming the
    frames the dead workers were on."""
    try:
        yield from outcomes
    except BrokenProcessPool:
        exits = _exit_codes(pool)
        on = table.on()
        # the pool terminates the other workers (SIGTERM) once it sees one die
        died = [pid for pid, code in exits.items() if code not in (None, -signal.SIGTERM)]
        if died:
            frames = tuple(frame_id(items[on[pid]]) for pid in died if pid in on)
            how = ", ".join(sorted({_ended(exits[pid]) for pid in died}))
        else:  # stopped by a SIGTERM of its own: it is among those on a frame
            frames = tuple(frame_id(items[index]) for index in on.values())
            how = "was stopped (SIGTERM)"
        where = f" on frame {', '.join(frames)}" if frames else " between frames"
        raise WorkerDiedError(
            f"a worker process {how}{where}; the frames done are kept, run the same command "
            "again to resume",
            frames,
        ) from None


def _exit_codes(pool: ProcessPoolExecutor, wait_s: float = 5.0) -> dict[int, int | None]:
    """The exit code of each worker (by pid) of a broken pool, once all have ended: the pool
    terminates them, and reaps them in a thread of its own (None: still not ended)."""
    deadline = time.monotonic() + wait_s
    while True:
        exits = {pid: process.exitcode for pid, process in _processes(pool).items()}
        if None not in exits.values() or time.monotonic() > deadline:
            return exits
        time.sleep(0.05)


def _ended(exitcode: int) -> str:
    """How a process ended, from its exit code (negative: the signal that killed it)."""
    if exitcode >= 0:
        return f"ended with status {exitcode}"
    try:
        name = signal.Signals(-exitcode).name
    except ValueError:
        name = f"signal {-exitcode}"
    if -exitcode == signal.SIGKILL:
        return f"was killed ({name}, as the out-of-memory killer does)"
    return f"was killed ({name})"


def _processes(pool: ProcessPoolExecutor) -> dict[int, multiprocessing.process.BaseProcess]:
    """The pool's worker processes by pid (``ProcessPoolExecutor`` keeps them there; Python
    3.14 adds ``terminate_workers`` for what :func:`_terminate` does)."""
    return dict(getattr(pool, "_processes", None) or {})


def _terminate(pool: ProcessPoolExecutor) -> None:
    for process in _processes(pool).values():
        if process.exitcode is None:
            process.terminate()


def _logged(outcomes: Iterator) -> Iterator:
    """Each worker's outcome, once the records it logged on the frame are logged here."""
    for outcome, records in outcomes:
        for name, level, message in records:
            logging.getLogger(name).log(level, message)
        yield outcome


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


# The per-process state of a pool worker, set once at its start: the task its plan started,
# and its slot in the parent's table.
_process_task: Callable | None = None
_process_slot: tuple[_WorkerTable, int] | None = None


class _Records(logging.Handler):
    """What this worker logs on a frame: (logger name, level, message) each."""

    def __init__(self):
        super().__init__(logging.WARNING)
        self.records: list[tuple[str, int, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append((record.name, record.levelno, record.getMessage()))


_process_records = _Records()


def _start_process(plan: FramePlan, workers: int, parent: int, table: _WorkerTable) -> None:
    global _process_task, _process_slot
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the parent, which stops us
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    logging.getLogger().handlers = [_process_records]  # sent back with each frame
    logging.captureWarnings(True)
    share_cpus(workers)
    _process_slot = (table, table.claim())
    _process_task = plan.start()


def _watch_parent(parent: int) -> None:
    """End this worker once its parent is gone (this process was then given another parent)."""
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)


def _attempt_here(indexed: tuple[int, Any]) -> tuple[Any, list[tuple[str, int, str]]]:
    """(outcome of the item, what was logged meanwhile)."""
    index, item = indexed
    table, slot = _process_slot
    table.items[slot] = index + 1
    _process_records.records = []
    try:
        return _attempt(_process_task, item), _process_records.records
    finally:
        table.items[slot] = 0
