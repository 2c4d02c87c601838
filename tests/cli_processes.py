"""The CLI as a child process of a test, and the processes it leaves: for the tests that
interrupt ``run`` and ``report`` with signals (Linux: they read ``/proc``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from waiting import TIMEOUT_S

PROJECT_ROOT = Path(__file__).resolve().parents[1]
#: the child processes import this tree's fusion_core
CHILD_ENV = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT)}
#: the frames of the runs that the fault tests interrupt, resume and compare: enough for two
#: workers to be stopped with frames done and frames still to do (000004, 000005: the frames
#: those tests damage)
FAULT_FRAMES = tuple(f"{k:06d}" for k in range(10))
#: seconds after which a process left behind is a failure
PROCESSES_GONE_S = 10.0

#: the ways a command is stopped (a signal, to the main process or a worker) and how it then
#: ends: exit status and the last line it prints (None: killed, it prints nothing)
INTERRUPTIONS = pytest.mark.parametrize(
    ("signum", "target", "status", "last_line"),
    [
        (signal.SIGINT, "main", 130, "fusion-review: interrupted"),
        (signal.SIGTERM, "main", 143, "fusion-review: terminated"),
        (signal.SIGKILL, "main", -signal.SIGKILL, None),
        (signal.SIGKILL, "worker", 1, "fusion-review: a worker process was killed (SIGKILL"),
    ],
    ids=["sigint", "sigterm", "sigkill", "sigkill-worker"],
)


def sigint_as(disposition) -> Callable[[], None]:
    """What a child runs before its program: SIGINT set to ``disposition``, whatever the test's
    parent gave it (a background job of a non-interactive shell, ``nohup``, starts its children
    with SIGINT ignored, and a Python started so never raises KeyboardInterrupt)."""
    return lambda: signal.signal(signal.SIGINT, disposition)


def start(args: list[str], log: Path, sigint=signal.SIG_DFL) -> subprocess.Popen:
    """The CLI with ``args`` as a child process, its stdout and stderr into ``log``, SIGINT at
    ``sigint`` (its default: Ctrl-C interrupts it)."""
    with log.open("w") as handle:
        return subprocess.Popen(
            [sys.executable, "-m", "fusion_core.cli", *args],
            env=CHILD_ENV,
            stdout=handle,
            stderr=subprocess.STDOUT,
            preexec_fn=sigint_as(sigint),
        )


def wait_until(
    condition, process: subprocess.Popen, timeout_s: float = TIMEOUT_S, poll_s: float = 0.05
) -> None:
    """Until ``condition()`` holds, asked every ``poll_s``: a failure when ``process`` ends
    first or ``timeout_s`` passes."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert process.poll() is None, "the command ended before the moment to interrupt it"
        assert time.monotonic() < deadline, "the command made no progress"
        time.sleep(poll_s)


def descendants(pid: int) -> list[int]:
    """The processes below ``pid`` (its workers and multiprocessing's resource tracker)."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = [], [pid]
    while frontier:
        children = [p for p, parent in parents.items() if parent in frontier]
        found += children
        frontier = children
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, ended and not yet reaped, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def is_worker(pid: int) -> bool:
    try:
        return b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def assert_gone(pids: list[int]) -> None:
    deadline = time.monotonic() + PROCESSES_GONE_S
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in pids if alive(p)], f"still running {PROCESSES_GONE_S} s later"


def cli(args: list[str], timeout_s: float = TIMEOUT_S) -> subprocess.CompletedProcess:
    """The CLI with ``args`` as a child process, waited for; its output captured."""
    return subprocess.run(
        [sys.executable, "-m", "fusion_core.cli", *args],
        env=CHILD_ENV,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        preexec_fn=sigint_as(signal.SIG_DFL),
    )


def files(root: Path, leave_out: tuple[str, ...] = ()) -> dict[str, bytes]:
    """Every file under ``root`` by its relative path (those named in ``leave_out`` left out)."""
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name not in leave_out
    }
