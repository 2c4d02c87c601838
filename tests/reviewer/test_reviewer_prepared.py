"""Frames prepared in the background: the next frame opens from what was prepared while the one
before was shown, and a prepared frame never shows labels that no longer stand — after this
window's correction or another session's. On ``run_copy`` (frames 000008 and 000010)."""

from __future__ import annotations

import numpy as np
from reviewer_window import open_window, settle

from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.operations import Reject
from fusion_core.annotation.session import ReviewSession
from fusion_core.render import BevOptions, render_bev
from reviewer.main_window import MainWindow


def _switch(qtbot, window: MainWindow, frame_id: str) -> None:
    window.open_frame(frame_id)
    qtbot.waitUntil(lambda: window.frame is not None and window.frame.frame_id == frame_id)
    settle(qtbot, window)


def _drawn_now(window: MainWindow) -> np.ndarray:
    """The bird's-eye view of the frame shown, drawn afresh from its labels as they stand."""
    frame = window.frame
    options = BevOptions(selected=window.model.selected, dimmed=frame.rejected_ids)
    return render_bev(frame.data, window.loader.bev_view, options)


def test_the_next_frame_comes_from_the_prepared_cache(qtbot, kitti_root, run_copy):
    window = open_window(qtbot, kitti_root, run_copy, frame_id="000008")
    assert window.loader.prepared_opens == 0
    shown = []
    window.loader.frame_loaded.connect(shown.append)
    _switch(qtbot, window, "000010")
    assert [opened.prepared for opened in shown] == [True]
    assert window.loader.prepared_opens == 1
    assert np.array_equal(window.bev.shown_image(), _drawn_now(window))


def test_a_correction_in_this_window_is_never_shown_stale(qtbot, kitti_root, run_copy):
    window = open_window(qtbot, kitti_root, run_copy, frame_id="000008")
    _switch(qtbot, window, "000010")
    label_id = window.frame.review_order[0]
    window.model.apply(Reject(label_id))
    settle(qtbot, window)
    _switch(qtbot, window, "000008")
    _switch(qtbot, window, "000010")
    assert window.model.review.label(label_id).state is ReviewState.REJECTED
    assert label_id in window.frame.rejected_ids
    assert {r.object_id: r.state for r in window.frame.rows}[label_id] == "rejected"
    assert np.array_equal(window.bev.shown_image(), _drawn_now(window))


def test_another_sessions_correction_is_never_shown_stale(qtbot, kitti_root, run_copy):
    window = open_window(qtbot, kitti_root, run_copy, frame_id="000008")
    # 000010 is prepared now, from its labels as they stood; another session rejects one
    with ReviewSession.open(run_copy, "000010", "someone-else", kitti_root) as other:
        label_id = other.labels[0].label_id
        other.apply(Reject(label_id))
    shown = []
    window.loader.frame_loaded.connect(shown.append)
    _switch(qtbot, window, "000010")
    assert [opened.prepared for opened in shown] == [False]  # derived again from the review
    assert label_id in window.frame.rejected_ids
    assert {r.object_id: r.state for r in window.frame.rows}[label_id] == "rejected"
    assert np.array_equal(window.bev.shown_image(), _drawn_now(window))
