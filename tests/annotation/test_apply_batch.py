"""``apply`` writes its frames as one batch: a save that fails or a process killed while saving
leaves every frame with the script or none, and the next open completes or rolls it back."""

from __future__ import annotations

import errno
import json
import os
import shutil
from functools import partial
from pathlib import Path

from save_faults import SAVE_CALLS, failing_call, killed_before_call

from fusion_core.annotation import operations as ops
from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.review import FrameState
from fusion_core.annotation.review_file import review_path
from fusion_core.annotation.script import apply_script, read_script
from fusion_core.annotation.session import ReviewSession, labels_as_they_stand
from fusion_core.cli import main
from fusion_core.lockfile import GUARD
from reviewer.session_bridge import frame_review_state

FRAMES = ("000008", "000010")
FAILING_CALLS = SAVE_CALLS[:3]
#: a bound on the calls of one apply (locks, staged files, commit, renames, releases)
MAX_CALLS = 40


def _prepare(review_run: Path, into: Path) -> tuple[Path, Path]:
    """(run, script): a copy of the run whose frame 000010 already has a review, and a script
    that rejects label 0 of both frames."""
    run = Path(shutil.copytree(review_run, into / "run"))
    with ReviewSession.open(run, "000010", annotator="earlier") as session:
        session.apply(ops.Accept(1))
    script = into / "script.json"
    script.write_text(
        json.dumps(
            {
                "operations": [
                    {"frame_id": frame_id, "op": "reject", "args": {"label_id": 0}}
                    for frame_id in FRAMES
                ]
            }
        )
    )
    return run, script


def _applied(run: Path) -> list[bool]:
    """Per frame, whether the script's reject is in the review as readers see it."""
    return [
        labels_as_they_stand(run, frame_id)[0].state is ReviewState.REJECTED for frame_id in FRAMES
    ]


def _settled(run: Path) -> list[bool]:
    """Open (and close) every frame's review, which completes or rolls back a batch; then no
    file of a batch or a save is left, and the reviews are whole."""
    applied = []
    for frame_id in FRAMES:
        with ReviewSession.open(run, frame_id, annotator="next") as session:
            assert not session.read_only
            applied.append(session.labels[0].state is ReviewState.REJECTED)
            assert session.labels[1].state is (
                ReviewState.ACCEPTED if frame_id == "000010" else ReviewState.UNREVIEWED
            )
    # (the locks' guard, and a lock's own temp file left by a kill while it was taken, are no
    # part of a review)
    leftovers = [
        p.name for p in (run / "review").glob(".*") if ".lock." not in p.name and p.name != GUARD
    ]
    assert leftovers == []
    return applied


def _no_space(name: str):
    code = errno.ENOSPC if name == "fsync" else errno.EIO
    raise OSError(code, os.strerror(code))


def test_a_save_that_fails_anywhere_applies_all_or_nothing(review_run, tmp_path, capsys):
    for k in range(1, MAX_CALLS):
        run, script = _prepare(review_run, tmp_path / str(k))
        with failing_call(k, _no_space, FAILING_CALLS) as calls:
            status = main(["apply", str(run), str(script)])
        error = capsys.readouterr().err
        if len(calls) < k:  # no call left to fail: it applied
            assert status == 0 and _applied(run) == [True, True] == _settled(run)
            break
        assert status == 2, error
        seen = _applied(run)
        assert seen in ([True, True], [False, False]), f"failed at {calls[-1]}: {seen}, {error}"
        assert _settled(run) == seen
        if seen == [False, False]:
            assert "nothing was applied" in error, error
            assert main(["apply", str(run), str(script)]) == 0  # the rerun applies it
            assert _applied(run) == [True, True]
        else:
            assert "the batch is committed" in error, error
    else:
        raise AssertionError(f"apply made more than {MAX_CALLS} calls")


def test_a_process_killed_anywhere_while_applying_leaves_all_or_nothing(review_run, tmp_path):
    """A SIGKILL before each system call of the save (the child kills itself there), then the
    frames as readers see them, and as the next session leaves them."""
    for k in range(1, MAX_CALLS):
        run, script = _prepare(review_run, tmp_path / str(k))
        steps = read_script(script)
        apply = partial(apply_script, run, steps, "batch", script=script)
        if not killed_before_call(k, apply):
            assert _applied(run) == [True, True] == _settled(run)
            break
        seen = _applied(run)
        assert seen in ([True, True], [False, False]), f"killed before call {k}: {seen}"
        assert _settled(run) == seen
        if seen == [False, False]:
            apply_script(run, steps, "rerun", script=script)
            assert _applied(run) == [True, True]
    else:
        raise AssertionError(f"apply made more than {MAX_CALLS} calls")
    assert k > 5, k  # the kills fell on the saves, not just before them


def test_readers_see_a_committed_batch_whole_before_it_is_put_in_place(review_run, tmp_path):
    run, script = _prepare(review_run, tmp_path)
    dry_run = Path(shutil.copytree(run, tmp_path / "dry"))
    with failing_call(0, _no_space) as calls:
        apply_script(dry_run, read_script(script), "dry", script=script)
    # the first rename of a staged file over its frame's file: after the commit record
    first = 1 + next(
        i
        for i, (name, path) in enumerate(calls)
        if name == "replace" and path.parent.name.startswith(".batch-")
        and not path.name.startswith(".")
    )  # fmt: skip
    before = review_path(run, "000010").read_bytes()

    def stop(name: str):
        raise KeyboardInterrupt  # the process stops between the commit and the renames

    with failing_call(first, stop):
        try:
            apply_script(run, read_script(script), "batch", script=script)
        except KeyboardInterrupt:
            pass
    assert review_path(run, "000010").read_bytes() == before  # not in place yet,
    assert _applied(run) == [True, True]  # but what every reader reads
    assert frame_review_state(run, "000008") == str(FrameState.IN_PROGRESS)  # the reviewer's
    assert _settled(run) == [True, True]


def test_a_review_file_written_by_a_batch_keeps_its_mode(review_run, tmp_path):
    run, script = _prepare(review_run, tmp_path)
    review_path(run, "000010").chmod(0o640)
    apply_script(run, read_script(script), "batch", script=script)
    assert _applied(run) == [True, True]
    assert review_path(run, "000010").stat().st_mode & 0o777 == 0o640
