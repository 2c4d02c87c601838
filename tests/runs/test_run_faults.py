"""``fusion-review run`` under faults: concurrent writers of one folder, damaged outputs on
resume, signals to the main process, a worker killed as the out-of-memory killer does.

The commands run as child processes of the test (``python -m fusion_core.cli`` of this tree) on
the shared :data:`cli_processes.FAULT_FRAMES` with empty camera detections and the clusters
detector (conftest).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pytest
from cli_processes import (
    FAULT_FRAMES,
    INTERRUPTIONS,
    assert_gone,
    cli,
    descendants,
    files,
    is_worker,
    start,
    wait_until,
)
from waiting import TIMEOUT_S

from fusion_core.cli import main
from fusion_core.lockfile import LockHolder
from fusion_core.runs import RunFolder


def run_args(links, out: Path, *extra: str) -> list[str]:
    root, camera = links
    return [
        "run",
        str(root),
        "--camera",
        f"file2d:{camera}",
        "--lidar",
        "clusters",
        "--out",
        str(out),
        *extra,
    ]


def frames_done(out: Path) -> int:
    return len(list((out / "done").glob("*.json")))


@pytest.fixture(scope="module")
def reference(shared_links, tmp_path_factory) -> dict[str, bytes]:
    """The files of an uninterrupted run with two workers."""
    out = tmp_path_factory.mktemp("reference") / "out"
    assert main(run_args(shared_links, out, "--workers", "2")) == 0
    return files(out)


@INTERRUPTIONS
def test_an_interrupted_run_leaves_no_process_and_resumes_byte_identical(
    shared_links, reference, tmp_path, signum, target, status, last_line
):
    out = tmp_path / "out"
    log = tmp_path / "log.txt"
    process = start(run_args(shared_links, out, "--workers", "2"), log)
    wait_until(lambda: frames_done(out) >= 1, process)
    family = descendants(process.pid)
    workers = [pid for pid in family if is_worker(pid)]
    assert len(workers) == 2
    # the workers held while the signal is sent: frames without camera detections take a few
    # ms each, and the run would otherwise end before it, mid-way no more
    _hold(workers)
    assert frames_done(out) < len(FAULT_FRAMES)
    os.kill(process.pid if target == "main" else workers[0], signum)
    _release(workers)
    assert process.wait(timeout=TIMEOUT_S) == status
    assert_gone(family)
    text = log.read_text()
    assert "Traceback" not in text
    if last_line is not None:
        line = text.rstrip("\n").split("\n")[-1]
        assert line.startswith(last_line)
        if target == "worker":
            # held by SIGSTOP, the killed worker was on a frame (named) or between two
            assert " on frame 0000" in line or " between frames" in line
            assert "run the same command again to resume" in line
    assert frames_done(out) < len(FAULT_FRAMES)

    # a writer killed mid-file leaves its temp file behind
    (out / "fused" / f".{FAULT_FRAMES[-1]}.txt.k1ll3d.tmp").write_text("cut off")
    resumed = cli(run_args(shared_links, out, "--workers", "2"))
    assert resumed.returncode == 0, resumed.stderr
    assert not list(out.rglob("*.tmp"))
    assert files(out) == reference


def test_a_run_started_with_sigint_ignored_goes_on_after_ctrl_c_and_stops_on_sigterm(
    shared_links, tmp_path
):
    """As from a background job of a script: SIGINT stays ignored, SIGTERM still stops it."""
    out = tmp_path / "out"
    log = tmp_path / "log.txt"
    process = start(run_args(shared_links, out, "--workers", "2"), log, sigint=signal.SIG_IGN)
    wait_until(lambda: frames_done(out) >= 1, process)
    family = descendants(process.pid)
    workers = [pid for pid in family if is_worker(pid)]
    _hold(workers)  # frames take a few ms: held, the run cannot end between two signals
    done = frames_done(out)
    process.send_signal(signal.SIGINT)
    _release(workers)
    wait_until(lambda: frames_done(out) > done, process, poll_s=0.005)  # it goes on
    _hold(workers)
    assert frames_done(out) < len(FAULT_FRAMES)
    process.send_signal(signal.SIGTERM)
    _release(workers)
    assert process.wait(timeout=TIMEOUT_S) == 128 + signal.SIGTERM
    assert_gone(family)
    assert log.read_text().rstrip("\n").split("\n")[-1] == "fusion-review: terminated"
    assert frames_done(out) < len(FAULT_FRAMES)


def test_a_run_of_another_setup_is_refused_while_one_writes_the_folder(
    shared_links, tmp_path, capsys
):
    out = tmp_path / "out"
    first = start(run_args(shared_links, out), tmp_path / "first.txt")
    wait_until(lambda: frames_done(out) >= 1, first)
    other = ["--set", "matching.match_distance_m=1.0", "--set", "decisions.rescue=false"]
    # --force too: it redoes a finished run of another setup, never a live one
    assert main(run_args(shared_links, out, *other, "--force")) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1
    assert error.startswith(f"fusion-review: error: {RunFolder(out).lock_path}: ")
    assert f"(pid {first.pid})" in error and "another setup" in error
    assert first.wait(timeout=TIMEOUT_S) == 0
    run = RunFolder(out)
    manifest = run.manifest()
    assert manifest.config["matching"]["match_distance_m"] == 2.5
    assert manifest.config["decisions"]["rescue"] is True
    assert all(run.frame_done(i) for i in manifest.frame_ids)
    assert len(run.frame_ids()) == len(FAULT_FRAMES)
    assert not run.lock_path.exists()


def test_a_run_of_the_same_setup_waits_for_the_one_writing(shared_links, tmp_path, capsys):
    out = tmp_path / "out"
    first = start(run_args(shared_links, out), tmp_path / "first.txt")
    wait_until(lambda: frames_done(out) >= 1, first)
    assert main(run_args(shared_links, out)) == 0
    captured = capsys.readouterr()
    assert first.wait(timeout=TIMEOUT_S) == 0
    assert "waiting for the run of the same setup by " in captured.err
    assert f"(pid {first.pid})" in captured.err
    assert "fused 0 frames" in captured.out
    assert f"({len(FAULT_FRAMES)} already done)" in captured.out


@pytest.mark.parametrize("pid", ["ended", "reused"])
def test_a_stale_lock_of_a_dead_run_is_taken_over(shared_links, tmp_path, pid):
    out = tmp_path / "out"
    if pid == "ended":
        ended = subprocess.run(
            [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, check=True
        )
        holder = LockHolder("x", socket.gethostname(), int(ended.stdout), "", "", "run", "other")
    else:  # the pid of a process started after the lock was taken: another process's now
        holder = LockHolder("x", socket.gethostname(), 1, "2020-01-01T00:00:00+00:00", "")
    out.mkdir()
    RunFolder.create(out).lock_path.write_text(json.dumps(asdict(holder)))
    assert main(run_args(shared_links, out, "--frames", "0")) == 0
    assert not RunFolder(out).lock_path.exists()


def test_resume_redoes_frames_whose_files_are_damaged(shared_links, tmp_path, capsys):
    out = tmp_path / "out"
    args = run_args(shared_links, out, "--frames", "0,1,2,3")
    assert main(args) == 0
    run = RunFolder(out)
    written = files(out)
    record = run.record_path("000000")
    record.write_bytes(record.read_bytes()[:100])  # truncated
    run.export_path("fused", "000001").write_text("garbage\n")
    run.camera_path("000002").unlink()
    capsys.readouterr()
    assert main(args) == 0
    assert "fused 3 frames into" in capsys.readouterr().out
    assert files(out) == written


def test_what_workers_log_is_printed_on_lines_of_its_own(
    shared_links, kitti_root, tmp_path, capsys
):
    root, camera = shared_links
    detections = kitti_root / "detections" / "pointpillars_zhulf0804"  # frame 000134 alone
    args = ["run", str(root), "--camera", f"file2d:{camera}", "--lidar"]
    args += [f"file3d:zhulf0804={detections}", "--frames", "0,1,2", "--out", str(tmp_path / "o")]
    assert main([*args, "--workers", "2"]) == 0
    # a terminal shows of each line what follows its last carriage return
    lines = [line.rsplit("\r", 1)[-1] for line in capsys.readouterr().err.split("\n")]
    assert [line for line in lines if "has no detections" in line] == [
        f"{detections / f'00000{i}.txt'}: no such file; frame 00000{i} has no detections"
        for i in range(3)
    ]


def _hold(pids: list[int]) -> None:
    for pid in pids:
        os.kill(pid, signal.SIGSTOP)


def _release(pids: list[int]) -> None:
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGCONT)
