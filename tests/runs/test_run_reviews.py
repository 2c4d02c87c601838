"""``run --force`` with another setup in a reviewed folder: refused, naming the reviewed frames,
unless told to keep the reviews aside or discard them."""

from __future__ import annotations

from pathlib import Path

from fusion_core.annotation import operations as ops
from fusion_core.annotation.review_file import review_path
from fusion_core.annotation.session import ReviewSession
from fusion_core.cli import main
from fusion_core.lockfile import LockFile

PROJECT_ROOT = Path(__file__).resolve().parents[2]
FRAMES = "000008,000010"


def _redo(kitti_root, review_run, out, *more: str) -> int:
    """``run --force`` into ``out`` with another camera source: the detections ``review_run``
    recorded, read back (cheap)."""
    config = PROJECT_ROOT / "resources" / "configs" / "clusters.toml"
    sources = ["--camera", f"file2d:{review_run / 'camera'}", "--lidar", "clusters"]
    options = ["--frames", FRAMES, "--config", str(config), "--out", str(out), "--force"]
    return main(["run", str(kitti_root), *sources, *options, *more])


def _reviewed(run: Path) -> bytes:
    with ReviewSession.open(run, "000008", annotator="alice") as session:
        session.apply(ops.Reject(0))
    return review_path(run, "000008").read_bytes()


def test_a_redo_with_another_setup_is_refused_while_frames_are_reviewed(
    run_copy, review_run, kitti_root, capsys
):
    review = _reviewed(run_copy)
    before = {p: p.read_bytes() for p in run_copy.rglob("*") if p.is_file()}
    assert _redo(kitti_root, review_run, run_copy) == 2
    error = capsys.readouterr().err
    assert f"{run_copy / 'review'}: frames 000008 are reviewed" in error
    assert "(reviews: keep-aside, to rename review/ aside, or discard)" in error
    assert {p: p.read_bytes() for p in run_copy.rglob("*") if p.is_file()} == before

    assert _redo(kitti_root, review_run, run_copy, "--reviews", "keep-aside") == 0
    aside = [p for p in run_copy.iterdir() if p.name.startswith("review-aside-")]
    assert len(aside) == 1 and (aside[0] / "000008.json").read_bytes() == review
    assert f"the reviews of the earlier setup are in {aside[0]}" in capsys.readouterr().err
    assert not (run_copy / "review").exists()
    assert main(["export", str(run_copy), "--format", "kitti", "--out", str(run_copy / "x")]) == 0


def test_a_redo_may_discard_the_reviews_but_not_under_an_open_session(
    run_copy, review_run, kitti_root, capsys
):
    _reviewed(run_copy)
    session = LockFile(review_path(run_copy, "000010").with_suffix(".lock"), "bob")
    assert session.acquire() is None  # a live session (this process) holds frame 000010
    assert _redo(kitti_root, review_run, run_copy, "--reviews", "discard") == 2
    assert "000010.lock: a review session of bob on" in capsys.readouterr().err
    assert review_path(run_copy, "000008").is_file()
    session.release()

    assert _redo(kitti_root, review_run, run_copy, "--reviews", "discard") == 0
    assert "removed the reviews of frames 000008" in capsys.readouterr().err
    assert not (run_copy / "review").exists()


def test_a_rerun_leaves_the_temp_file_of_a_review_being_saved(review_run, kitti_root, tmp_path):
    """A run cleans up after killed runs, not after review sessions: those hold locks of their
    own, and one may be saving as the run starts."""
    out = tmp_path / "run"
    assert _redo(kitti_root, review_run, out) == 0
    saving = out / "review" / ".000008.json.s4v1ng.tmp"
    saving.parent.mkdir()
    saving.write_text("a save in flight")
    left = out / "fused" / ".000008.txt.k1ll3d.tmp"
    left.write_text("cut off")
    assert _redo(kitti_root, review_run, out) == 0  # the same setup: a resume
    assert not left.exists()
    assert saving.read_text() == "a save in flight"
