"""File → Adapt the frames not yet reviewed: learnt off the GUI thread, the leave-one-out
expectation shown and asked before anything is decided again, reviews never touched."""

from __future__ import annotations

import threading

import numpy as np
from PySide6.QtWidgets import QMessageBox
from reviewer_window import open_window, settle

from fusion_core.annotation import operations as ops
from fusion_core.annotation.session import ReviewSession
from fusion_core.runs import RunFolder
from fusion_core.whatif.adapt import Adaptation, search_grid
from fusion_core.whatif.redecide import RecordedRun
from reviewer import adapting

NOTE = "adapted: setting decisions.override_min_score=0.99 from 5 reviewed frames"


def _review(run_dir, frame_id: str) -> bytes:
    """Frame ``frame_id`` reviewed (every label accepted, finished): its review file's bytes."""
    with ReviewSession.open(run_dir, frame_id, annotator="tester") as session:
        for label in session.review.labels:
            session.apply(ops.Accept(label.label_id))
        session.apply(ops.Finish())
    return RunFolder(run_dir).review_path(frame_id).read_bytes()


def _adapt(qtbot, window, signal):
    with qtbot.waitSignal(signal, timeout=60_000) as answer:
        window.actions["adapt"].trigger()
        assert window.adapting.busy  # the GUI thread goes on while it learns
    return answer.args[0]


def test_the_plan_learns_from_the_reviewed_frames_and_leaves_the_shown_one(run_copy, kitti_root):
    _review(run_copy, "000008")
    folder = RunFolder(run_copy)
    dataset = RecordedRun(folder).dataset
    plan = adapting.plan_adaptation(folder, dataset, "000010", min_reviewed=1)
    assert plan.adaptation.reviewed == ("000008",) and plan.pending == ()
    plan = adapting.plan_adaptation(folder, dataset, None, min_reviewed=1)
    assert plan.pending == ("000010",) and not plan.changes  # one frame: nothing left out
    assert "expected gain by leave-one-out +0 over 1 blocks (no change)" in plan.question
    boxes = plan.adaptation.estimates.boxes  # the reviewed frame's clusters boxes, judged
    assert boxes > 0 and f"re-estimated from {boxes} LiDAR boxes" in plan.question


def test_adapt_without_gain_says_so_and_asks_nothing(qtbot, kitti_root, run_copy, monkeypatch):
    _review(run_copy, "000008")
    records = RunFolder(run_copy).record_path("000010").read_bytes()
    monkeypatch.setattr(QMessageBox, "question", lambda *a: (_ for _ in ()).throw(AssertionError))
    window = open_window(qtbot, kitti_root, run_copy, frame_id="000008")
    window.adapting.min_reviewed = 1
    said = _adapt(qtbot, window, window.adapting.refused)
    assert "+0 over 1 blocks (no change)" in said and "Nothing to adapt" in said
    assert RunFolder(run_copy).record_path("000010").read_bytes() == records
    assert "Nothing to adapt" in window.message_bar.text()


def test_adapt_asks_then_decides_the_unreviewed_frames_again(
    qtbot, kitti_root, run_copy, monkeypatch
):
    review = _review(run_copy, "000008")
    folder = RunFolder(run_copy)
    records = folder.record_path("000010").read_bytes()
    threads = []

    def learnt(run, truths, min_reviewed):  # a setting with a gain, as 5 frames would teach
        threads.append(threading.current_thread())
        assert list(truths) == ["000008"] and min_reviewed == 5
        settings, own = search_grid(run, ("decisions.override_min_score=0.99",))
        return Adaptation(settings, own, ("000008",) * 5, np.zeros((5, 2), int), 1, 2)

    monkeypatch.setattr(adapting, "learn", learnt)
    asked = []
    answers = iter([QMessageBox.StandardButton.No, QMessageBox.StandardButton.Yes])
    monkeypatch.setattr(
        QMessageBox, "question", lambda _w, _t, text, *a: asked.append(text) or next(answers)
    )
    window = open_window(qtbot, kitti_root, run_copy, frame_id="000008")
    said = _adapt(qtbot, window, window.adapting.refused)  # No: nothing written
    assert (
        said.startswith("nothing adapted") and folder.record_path("000010").read_bytes() == records
    )
    assert "expected gain by leave-one-out +2" in asked[0] and "Decide the 1 frames" in asked[0]
    said = _adapt(qtbot, window, window.adapting.done)  # Yes
    settle(qtbot, window)
    assert said == f"1 frames not yet reviewed decided again: {NOTE}"
    assert threads and all(t is not threading.main_thread() for t in threads)
    result = folder.read_record("000010").result
    assert result.objects and all(NOTE in o.provenance.detail for o in result.objects)
    assert folder.review_path("000008").read_bytes() == review
    assert not folder.review_path("000010").exists()
