"""A review where the run folder cannot be written, the lock cannot be read, or a FIFO stands in
place of the review file: read-only or refused, saying why, never hidden, never hanging."""

from __future__ import annotations

import os
import shutil
import threading
from pathlib import Path

from other_user import as_other_user, make_read_only, shared_folder
from waiting import TIMEOUT_S

from fusion_core.annotation import operations as ops
from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.review_file import lock_path, review_path
from fusion_core.annotation.session import ReviewSession
from fusion_core.cli import main
from fusion_core.lockfile import LockFile
from reviewer.session_bridge import ReviewBridge, open_review

FRAME = "000008"


def _reviewed_copy(review_run: Path, into: Path) -> Path:
    """A copy of the run in which label 0 of frame 000008 is rejected."""
    run = Path(shutil.copytree(review_run, into / "run"))
    with ReviewSession.open(run, FRAME, annotator="alice") as session:
        session.apply(ops.Reject(0))
    return run


def test_a_review_in_a_read_only_run_folder_opens_read_only_with_its_corrections(review_run):
    with shared_folder() as folder:
        run = _reviewed_copy(review_run, folder)
        make_read_only(run)

        def check():
            session = ReviewSession.open(run, FRAME, annotator="bob")
            assert session.read_only and session.holder is None
            assert "cannot write the lock" in session.why_read_only
            assert "the review can only be read" in session.why_read_only
            assert session.labels[0].state is ReviewState.REJECTED  # not hidden
            try:
                session.apply(ops.Accept(1))
            except Exception as error:  # noqa: BLE001 - the refusal is the check
                assert "read-only" in str(error), error
            else:
                raise AssertionError("a read-only session applied a correction")
            session.close()
            opened = open_review(run, FRAME, None, "bob")  # what the reviewer opens
            assert opened.problem is None and opened.session.labels[0].state is (
                ReviewState.REJECTED
            )
            assert "cannot write the lock" in ReviewBridge(opened.session).read_only_reason

        as_other_user(check)
        assert not lock_path(review_path(run, FRAME)).exists()


def test_a_lock_another_user_cannot_read_opens_the_review_read_only(review_run):
    with shared_folder() as folder:
        run = _reviewed_copy(review_run, folder)
        lock = LockFile(lock_path(review_path(run, FRAME)), "alice")
        assert lock.acquire() is None
        lock.path.chmod(0o600 if os.geteuid() == 0 else 0)
        (run / "review").chmod(0o777)  # a group-shared folder: others may write in it

        def check():
            opened = open_review(run, FRAME, None, "bob")
            assert opened.problem is None, opened.problem
            bridge = ReviewBridge(opened.session)
            assert bridge.read_only and "an unknown holder" in bridge.read_only_reason
            assert opened.session.labels[0].state is ReviewState.REJECTED
            opened.session.close()

        as_other_user(check)
        lock.path.chmod(0o600)  # readable again by alice, were she not root
        assert lock.holds()  # bob left alice's lock alone


def _returns_within(seconds: float, call, unblock: Path):
    """``call()``'s result, or AssertionError when it has not returned in ``seconds`` (the FIFO
    ``unblock`` is then opened for writing, which lets a reader blocked on it go on)."""
    result = []
    thread = threading.Thread(target=lambda: result.append(call()), daemon=True)
    thread.start()
    thread.join(seconds)
    if thread.is_alive():
        os.close(os.open(unblock, os.O_WRONLY | os.O_NONBLOCK))
        thread.join(seconds)
        raise AssertionError(f"still reading the FIFO {unblock} after {seconds} s")
    return result[0]


def test_a_fifo_in_place_of_a_review_file_is_refused_not_waited_on(run_copy, tmp_path, capsys):
    fifo = review_path(run_copy, FRAME)
    fifo.parent.mkdir()
    os.mkfifo(fifo)
    script = tmp_path / "script.json"
    script.write_text('{"operations": [{"frame_id": "8", "op": "finish", "args": {}}]}')
    for command in (
        ["apply", str(run_copy), str(script)],
        ["export", str(run_copy), "--format", "kitti", "--out", str(tmp_path / "out")],
    ):
        assert _returns_within(TIMEOUT_S, lambda command=command: main(command), fifo) == 2
        assert f"{fifo}: not a regular file" in capsys.readouterr().err
