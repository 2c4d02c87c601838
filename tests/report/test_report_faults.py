"""``fusion-review report`` under faults: a run folder missing a frame's file, signals to the
main process and a worker killed during ``report --workers 2``, concurrent reports into one
folder.

The report is of a ``fusion-review run`` of the shared :data:`cli_processes.FAULT_FRAMES`
(empty camera detections, the clusters detector), against their labels, without the 3D view.
"""

from __future__ import annotations

import os
import shutil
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
from fusion_core.report import layout
from fusion_core.runs import RunFolder

#: one worker runs them all, so that the run and the reference report are made once (xdist
#: makes a module fixture in each worker that runs a test of the module)
pytestmark = pytest.mark.xdist_group("report-faults")

#: what differs between two reports of the same run: the time written, frames rendered this time
VARYING = (layout.INDEX,)


def report_args(links, run: Path, out: Path, *extra: str) -> list[str]:
    root, _ = links
    args = ["report", str(root), "--results", str(run), "--out", str(out), "--no-3d"]
    return [*args, *extra]


def stamps(out: Path) -> int:
    return len(list((out / "frames").glob("*.json")))


@pytest.fixture(scope="module")
def run_dir(shared_links, tmp_path_factory) -> Path:
    root, camera = shared_links
    out = tmp_path_factory.mktemp("run") / "run"
    args = ["run", str(root), "--camera", f"file2d:{camera}", "--lidar", "clusters"]
    assert main([*args, "--out", str(out), "--workers", "2"]) == 0
    return out


@pytest.fixture(scope="module")
def reference(shared_links, run_dir, tmp_path_factory) -> Path:
    """An uninterrupted report with two workers (read it only)."""
    out = tmp_path_factory.mktemp("reference") / "report"
    assert main(report_args(shared_links, run_dir, out, "--workers", "2")) == 0
    assert (out / layout.SUMMARY).is_file()
    return out


@INTERRUPTIONS
def test_an_interrupted_report_leaves_no_process_and_resumes_byte_identical(
    shared_links, run_dir, reference, tmp_path, signum, target, status, last_line
):
    out = tmp_path / "report"
    log = tmp_path / "log.txt"
    process = start(report_args(shared_links, run_dir, out, "--workers", "2"), log)
    wait_until(lambda: stamps(out) >= 3, process)
    family = descendants(process.pid)
    workers = [pid for pid in family if is_worker(pid)]
    assert len(workers) == 2
    os.kill(process.pid if target == "main" else workers[0], signum)
    assert process.wait(timeout=TIMEOUT_S) == status
    assert_gone(family)
    text = log.read_text()
    assert "Traceback" not in text
    if last_line is not None:
        assert text.rstrip("\n").split("\n")[-1].startswith(last_line)
    assert stamps(out) < len(FAULT_FRAMES)

    (out / "frames" / f".{FAULT_FRAMES[-1]}.html.k1ll3d.tmp").write_text("cut off")
    resumed = cli(report_args(shared_links, run_dir, out, "--workers", "2"))
    assert resumed.returncode == 0, resumed.stderr
    assert not list(out.rglob("*.tmp"))
    assert files(out, VARYING) == files(reference, VARYING)  # summary.json included


def test_a_resumed_report_sums_as_a_fresh_one(shared_links, run_dir, reference, tmp_path):
    out = tmp_path / "report"
    shutil.copytree(reference, out)
    for frame_id in FAULT_FRAMES[: len(FAULT_FRAMES) // 2]:  # rendered again, before the rest
        (out / layout.frame_stamp(frame_id)).unlink()
    assert main(report_args(shared_links, run_dir, out)) == 0
    assert (out / layout.SUMMARY).read_bytes() == (reference / layout.SUMMARY).read_bytes()


def test_a_frame_missing_a_file_of_the_run_is_a_listed_gap(shared_links, run_dir, tmp_path, capsys):
    run = RunFolder(shutil.copytree(run_dir, tmp_path / "run"))
    missing = run.export_path("fused", "000004")
    missing.unlink()
    out = tmp_path / "report"
    assert main(report_args(shared_links, run.root, out)) == 1
    failures = [line for line in capsys.readouterr().err.split("\n") if " failed: " in line]
    assert failures == [
        f"fusion-review: frame 000004 failed: {missing}: missing: the frame is not complete; "
        "`fusion-review run` redoes the frame"
    ]
    index = (out / layout.INDEX).read_text()
    assert "Frames that failed" in index and f"{len(FAULT_FRAMES)} frames" not in index
    assert "not complete" in (out / layout.frame_page("000004")).read_text()


def test_a_report_of_another_setup_is_refused_while_one_writes_the_folder(
    shared_links, run_dir, kitti_root, tmp_path, capsys
):
    out = tmp_path / "report"
    first = start(report_args(shared_links, run_dir, out), tmp_path / "first.txt")
    wait_until(lambda: stamps(out) >= 1, first)
    other_labels = ["--gt", str(kitti_root / "training" / "label_2")]
    assert main(report_args(shared_links, run_dir, out, *other_labels)) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"(pid {first.pid})" in error
    assert error.startswith(f"fusion-review: error: {out / layout.LOCK}: ")
    assert first.wait(timeout=TIMEOUT_S) == 0
    assert not (out / layout.LOCK).exists()
