"""Other processes: one killed (SIGKILL) in the middle of saving leaves the previous review file
intact and loadable; one holding a frame's lock keeps every other session from writing it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from waiting import TIMEOUT_S

from fusion_core.annotation import operations as ops
from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.review_file import lock_path, read_review, review_path
from fusion_core.annotation.session import ReviewSession
from fusion_core.cli import main
from fusion_core.errors import FrameLockedError
from fusion_core.lockfile import LockFile

PROJECT_ROOT = Path(__file__).resolve().parents[2]

FRAME = "000008"

#: opens the frame, accepts label 0 (saved), reports "saved", waits for a line on stdin, then
#: rejects label 1 with a save that stops inside its fsync (the new file written, not renamed)
CHILD = textwrap.dedent(
    """
    import os, sys, time
    from fusion_core.annotation import operations as ops
    from fusion_core.annotation.session import ReviewSession

    session = ReviewSession.open(sys.argv[1], sys.argv[2], annotator="child")
    session.apply(ops.Accept(session.labels[0].label_id))
    print("saved", flush=True)
    sys.stdin.readline()
    if sys.argv[3] == "stall-save":
        def stalled_fsync(fd):
            print("saving", flush=True)
            time.sleep(120)
        os.fsync = stalled_fsync
        session.apply(ops.Reject(session.labels[1].label_id))
    else:
        sys.stdin.readline()
        session.close()
    """
)


def _child(run, mode: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT)}
    process = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(run), FRAME, mode],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert process.stdout.readline().strip() == "saved"
    return process


def _kill(process: subprocess.Popen) -> None:
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=TIMEOUT_S)  # reaped: its pid is gone


def test_a_process_killed_while_saving_leaves_the_previous_file(run_copy):
    process = _child(run_copy, "stall-save")
    path = review_path(run_copy, FRAME)
    try:
        before = path.read_bytes()
        process.stdin.write("go\n")
        process.stdin.flush()
        assert process.stdout.readline().strip() == "saving"
        assert list(path.parent.glob(f".{path.name}.*.tmp"))  # the new file, half-way saved
    finally:
        _kill(process)
    assert path.read_bytes() == before
    stored = read_review(path)
    assert [entry.op for entry in stored.journal] == ["accept"]
    # the dead process's lock is stale (same host, no such pid): taken over without asking
    with ReviewSession.open(run_copy, FRAME, annotator="tester") as session:
        assert not session.read_only and session.history_restored
        assert session.labels[0].state is ReviewState.ACCEPTED
        assert session.labels[1].state is ReviewState.UNREVIEWED
        assert not list(path.parent.glob(f".{path.name}.*.tmp"))  # its leftover cleared


def test_a_frame_locked_by_a_live_process_is_refused_write_access(run_copy, capsys):
    process = _child(run_copy, "hold")
    try:
        with ReviewSession.open(run_copy, FRAME, annotator="tester") as session:
            assert session.read_only and session.holder.pid == process.pid
            assert session.labels[0].state is ReviewState.ACCEPTED  # it reads what was saved
            with pytest.raises(FrameLockedError, match=f"child on .* \\(pid {process.pid}\\)"):
                session.apply(ops.Reject(session.labels[1].label_id))
        script = run_copy / "script.json"
        script.write_text(
            '{"operations": [{"frame_id": "8", "op": "reject", "args": {"label_id": 1}}]}'
        )
        saved = review_path(run_copy, FRAME).read_bytes()
        assert main(["apply", str(run_copy), str(script)]) == 2
        assert f"pid {process.pid}" in capsys.readouterr().err
        assert review_path(run_copy, FRAME).read_bytes() == saved
    finally:
        process.stdin.write("\n\n")
        process.stdin.flush()
        process.wait(timeout=TIMEOUT_S)
    assert process.returncode == 0
    assert not review_path(run_copy, FRAME).with_suffix(".lock").exists()  # released on close


def test_taking_over_a_live_session_leaves_its_save_in_flight(run_copy):
    """A live holder's temp file (a save under way) survives a take-over; the new holder's next
    save is its own, and the review is whole."""
    with ReviewSession.open(run_copy, FRAME, annotator="earlier") as session:
        session.apply(ops.Accept(session.labels[0].label_id))
    path = review_path(run_copy, FRAME)
    live = LockFile(lock_path(path), "alice")  # held by this process: alive
    assert live.acquire() is None
    in_flight = path.parent / f".{path.name}.0123abcd.tmp"
    in_flight.write_text("alice's save, half written")
    with ReviewSession.open(run_copy, FRAME, annotator="bob", take_over=True) as session:
        assert not session.read_only
        session.apply(ops.Reject(session.labels[1].label_id))
    assert in_flight.read_text() == "alice's save, half written"
    assert [entry.op for entry in read_review(path).journal] == ["accept", "reject"]
    assert not live.holds()
