"""The timeline and the Track menu in the reviewer window, on a sequence run (0001 frames
31–50, PointRCNN, no camera): a click on a cell goes to its frame with its track's object
selected, the keys step through frames keeping the track, and track operations (on the
selected track, or a box drawn joining a track or starting one) change every frame they touch
as one batch, undone by one Undo and redone by one Redo; a refusal is one line."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QEvent, QPointF, Qt, QTimer
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import QApplication, QInputDialog
from reviewer_window import open_window, settle
from sequence_run import gt_box

from fusion_core.annotation.operations import Reject
from fusion_core.annotation.script import ScriptStep, apply_script
from fusion_core.annotation.session import labels_as_they_stand
from fusion_core.geometry import iou_3d
from fusion_core.runs import RunFolder
from reviewer.review_actions import add_box
from reviewer.timeline import TimelineStrip
from reviewer.track_view import TrackRow, TrackTimeline


@pytest.fixture
def window(qtbot, sequence_run, tracking_dataset, tmp_path):
    run = Path(shutil.copytree(sequence_run, tmp_path / "run"))
    return open_window(qtbot, tracking_dataset.root, run, frame_id="35", annotator="tester")


def track_labels(window, track_id: int) -> dict[str, object]:
    """Frame id → the track's exported label, as the review files stand."""
    run = window.source.results
    held = {}
    for frame_id in RunFolder(run).frame_ids():
        labels = labels_as_they_stand(run, frame_id)
        held.update((frame_id, lb) for lb in labels if lb.track_id == track_id and lb.exported)
    return held


def go(qtbot, window, frame_id: str) -> None:
    qtbot.waitUntil(lambda: window.frame.frame_id == frame_id, timeout=60_000)
    settle(qtbot, window)


def test_a_click_on_a_cell_and_the_keys_scrub_with_the_track_selected(qtbot, window):
    strip = window.tracks.strip
    assert window.frame.frame_id == "000035" and strip.isVisible()
    track3 = window.tracks.timeline.row(3)
    qtbot.mouseClick(strip, Qt.MouseButton.LeftButton, pos=strip.cell_rect("000040", 3).center())
    go(qtbot, window, "000040")
    assert window.model.track == 3 and window.model.selected == track3.labels["000040"]
    assert window.tracks.panel.text().startswith("Track 3: Car")
    assert len(window.tracks.trail.footprints) == 19  # its other frames' boxes
    qtbot.keyClick(strip, Qt.Key.Key_Right)
    go(qtbot, window, "000041")
    assert window.model.selected == track3.labels["000041"]  # the track kept through frames
    qtbot.keyClick(strip, Qt.Key.Key_Home)
    go(qtbot, window, "000031")
    assert window.model.selected == track3.labels["000031"]
    selected = window.table.view.selectionModel().selectedRows()
    assert [i.data() for i in selected] == [str(track3.labels["000031"])]
    drag_to = QPointF(strip.cell_rect("000045", 3).center())  # a drag along the strip scrubs
    held = QMouseEvent(
        QEvent.Type.MouseMove,
        drag_to,
        strip.mapToGlobal(drag_to),
        Qt.MouseButton.NoButton,
        Qt.MouseButton.LeftButton,
        Qt.KeyboardModifier.NoModifier,
    )
    QApplication.sendEvent(strip, held)
    go(qtbot, window, "000045")
    assert window.model.track == 3 and window.model.selected == track3.labels["000045"]


def test_set_the_tracks_class_changes_every_frame_one_undo_takes_it_back_one_redo_again(
    qtbot, window
):
    row = window.tracks.timeline.row(3)
    window.tracks.go_to("000035", 3)
    assert window.actions["track_set_class"].isEnabled()
    window.tracks.set_class("Van")
    go(qtbot, window, "000035")
    vans = track_labels(window, 3)
    assert len(vans) == 20 and {lb.class_name for lb in vans.values()} == {"Van"}
    assert window.model.selected_label.class_name == "Van"  # the window shows it
    assert window.tracks.panel.text().startswith("Track 3: Van")
    window.actions["undo"].trigger()
    go(qtbot, window, "000035")
    assert {lb.class_name for lb in track_labels(window, 3).values()} == {"Car"}
    assert window.actions["redo"].isEnabled()
    window.actions["redo"].trigger()  # in every frame of the track again
    go(qtbot, window, "000035")
    assert {lb.class_name for lb in track_labels(window, 3).values()} == {"Van"}
    assert window.tracks.panel.text().startswith("Track 3: Van")
    window.actions["undo"].trigger()
    go(qtbot, window, "000035")
    # another frame of the track changed since the undo: redo is refused, nothing changes
    label = track_labels(window, 3)["000045"].label_id
    apply_script(window.source.results, [ScriptStep(0, "000045", Reject(label))], "other")
    window.actions["redo"].trigger()
    go(qtbot, window, "000035")
    assert "frame 000045" in window.message_bar.text()
    assert "Van" not in {lb.class_name for lb in track_labels(window, 3).values()}
    assert window.tracks.timeline.row(3).frames == tuple(f for f in row.frames if f != "000045")


def test_delete_split_and_copy_from_the_track_menu(qtbot, window):
    window.tracks.go_to("000035", 3)
    window.actions["track_split"].trigger()
    go(qtbot, window, "000035")
    assert sorted(track_labels(window, 3)) == [f"{i:06d}" for i in range(31, 35)]
    new = window.model.track  # the object shown is now the new track's
    assert new not in (3, None) and len(track_labels(window, new)) == 16
    window.actions["track_delete"].trigger()
    go(qtbot, window, "000035")
    assert track_labels(window, new) == {}
    assert window.tracks.timeline.row(new) is None and window.model.track is None
    window.tracks.go_to("000034", 3)
    go(qtbot, window, "000034")
    window.actions["track_copy_next"].trigger()  # frame 35 of track 3 back, by its velocity
    go(qtbot, window, "000035")
    assert "000035" in track_labels(window, 3) and window.model.track == 3
    assert window.model.selected_label.track_id == 3


def test_a_rejected_box_is_a_gap_that_interpolate_fills_from_its_ends(qtbot, window):
    window.tracks.go_to("000035", 3)
    before = track_labels(window, 3)["000035"].box.array7[0]
    window.actions["reject"].trigger()  # the box of frame 35 is wrong: out (then the next object)
    settle(qtbot, window)
    row = window.tracks.timeline.row(3)
    assert row.gaps == ("000035",)
    strip = window.tracks.strip
    qtbot.mouseClick(strip, Qt.MouseButton.LeftButton, pos=strip.cell_rect("000035", 3).center())
    assert window.model.track == 3 and window.model.selected is None  # the gap: no object
    window.actions["track_interpolate"].trigger()
    go(qtbot, window, "000035")
    filled = track_labels(window, 3)["000035"]
    assert filled.label_id != row.labels.get("000035") and filled.state.value == "added"
    assert abs(filled.box.array7[0][[0, 2]] - before[[0, 2]]).max() < 0.5  # a parked car
    assert window.tracks.timeline.row(3).gaps == ()


def test_a_box_moved_in_one_frame_is_propagated_to_the_end_of_the_track(qtbot, window):
    window.tracks.go_to("000035", 3)
    before = {f: lb.box.array7[0] for f, lb in track_labels(window, 3).items()}
    moved = before["000035"] + np.array([0.3, 0, 0, 0, 0, 0, 0])  # 0.3 m to the right
    window.review_actions.set_box(window.model.selected, moved)
    settle(qtbot, window)
    window.actions["track_propagate"].trigger()
    go(qtbot, window, "000035")
    after = {f: lb.box.array7[0] for f, lb in track_labels(window, 3).items()}
    shifts = {f: np.linalg.norm(after[f][[0, 2]] - before[f][[0, 2]]) for f in before}
    assert all(shifts[f] < 1e-6 for f in before if f < "000035")  # the frames before: as they were
    assert all(abs(shifts[f] - 0.3) < 0.02 for f in before if f >= "000035")


def pick_nearest(monkeypatch) -> list[str]:
    """Answer the next choice of a track with the first offered (the nearest); the items."""
    offered = []

    def first(_parent, _title, _prompt, items, current, _editable):
        offered.extend(items)
        return items[current], True

    monkeypatch.setattr(QInputDialog, "getItem", first)
    return offered


def test_a_box_drawn_joins_a_track_or_starts_one_and_a_track_extended_or_filled_one_undo_each(
    qtbot, window, tracking_dataset, monkeypatch
):
    window.tracks.go_to("000043", 1)  # object 5: track 1 holds it until frame 43
    go(qtbot, window, "000043")
    window.actions["next_frame"].trigger()
    go(qtbot, window, "000044")
    assert window.model.track == 1 and window.model.selected is None
    window.model.apply(add_box("Car", np.array(gt_box(tracking_dataset, 5, 44))))
    settle(qtbot, window)
    drawn = window.model.selected  # the box drawn is selected: it holds no track
    assert window.model.selected_label.state.value == "added" and window.model.track is None
    join = window.actions["track_join_previous"]
    assert join.isEnabled() and join.text() == "Join track 1 (the previous selection's)"
    join.trigger()
    go(qtbot, window, "000044")
    assert track_labels(window, 1)["000044"].label_id == drawn and window.model.track == 1
    window.actions["undo"].trigger()
    go(qtbot, window, "000044")
    assert "000044" not in track_labels(window, 1)
    assert window.model.selected == drawn and window.model.track is None  # drawn, no track
    offered = pick_nearest(monkeypatch)
    window.actions["track_join"].trigger()
    go(qtbot, window, "000044")
    assert offered[0] == "Track 1 (Car): 0.0 m off, its nearest box in frame 000043"
    assert len(offered) > 1 and "Track 3 (Car)" not in " ".join(offered)  # 3 holds frame 44
    assert track_labels(window, 1)["000044"].label_id == drawn
    window.actions["undo"].trigger()
    go(qtbot, window, "000044")
    window.actions["track_new"].trigger()
    go(qtbot, window, "000044")
    assert window.model.track == 16  # the next free id
    assert {f: lb.label_id for f, lb in track_labels(window, 16).items()} == {"000044": drawn}
    assert not window.actions["track_new"].isEnabled()  # it holds a track now
    window.actions["undo"].trigger()
    go(qtbot, window, "000044")
    assert track_labels(window, 16) == {} and window.model.selected == drawn
    held = track_labels(window, 3)["000044"].label_id
    window.model.select(held)  # track 3, then the box drawn: track 3 is the previous selection's
    window.model.select(drawn)
    window.actions["track_join_previous"].trigger()  # refused: the operation's own one line
    go(qtbot, window, "000044")
    assert window.message_bar.text() == f"frame 000044: track 3 holds label {held}"
    assert track_labels(window, 3)["000044"].label_id == held
    window.tracks.go_to("000034", 7)  # object 10: track 7 holds it from frame 37 on
    go(qtbot, window, "000034")
    assert window.model.track == 7 and window.model.selected is None
    window.actions["track_extend"].trigger()
    go(qtbot, window, "000034")
    held = track_labels(window, 7)
    assert min(held) == "000034" and len(held) == 17
    assert {held[f].state.value for f in ("000034", "000035", "000036")} == {"added"}
    truth = np.array(gt_box(tracking_dataset, 10, 34))
    assert np.linalg.norm(held["000034"].box.array7[0][[0, 2]] - truth[[0, 2]]) < 2.0
    assert window.model.selected == held["000034"].label_id  # the box made here, selected
    window.actions["undo"].trigger()
    go(qtbot, window, "000034")
    assert min(track_labels(window, 7)) == "000037"
    window.tracks.go_to("000040", 7)
    go(qtbot, window, "000040")
    window.actions["track_extend"].trigger()  # refused where it holds the frame: one line
    settle(qtbot, window)
    assert window.message_bar.text() == "track 7 holds frame 000040 already"
    window.tracks.go_to("000041", 10)
    go(qtbot, window, "000041")
    gaps = window.tracks.timeline.row(10).gaps
    assert gaps == ("000042", "000043", "000046", "000047")
    window.actions["track_fill_gaps"].trigger()
    go(qtbot, window, "000042")  # frame 41 unchanged: the nearest frame filled is shown
    assert sorted(track_labels(window, 10)) == [f"{i:06d}" for i in range(41, 51)]
    assert window.tracks.timeline.row(10).gaps == ()
    window.actions["undo"].trigger()
    go(qtbot, window, "000042")
    assert window.tracks.timeline.row(10).gaps == gaps


def test_a_tracks_size_set_or_fitted_its_head_or_tail_deleted_a_split_merged_one_undo_each(
    qtbot, window, monkeypatch
):
    window.tracks.go_to("000035", 3)
    go(qtbot, window, "000035")
    before = {f: lb.box.array7[0][3:6] for f, lb in track_labels(window, 3).items()}
    assert len({tuple(hwl) for hwl in before.values()}) > 1  # sizes as detected
    QTimer.singleShot(0, lambda: QApplication.activeModalWidget().accept())  # as offered
    window.actions["track_set_size"].trigger()
    go(qtbot, window, "000035")
    sizes = {f: lb.box.array7[0][3:6] for f, lb in track_labels(window, 3).items()}
    for hwl in sizes.values():
        np.testing.assert_allclose(hwl, before["000035"], atol=0.005)  # the dialog's 2 decimals
    window.actions["undo"].trigger()
    go(qtbot, window, "000035")
    after = {f: lb.box.array7[0][3:6] for f, lb in track_labels(window, 3).items()}
    assert all(np.array_equal(after[f], before[f]) for f in before)
    window.actions["track_fit_size"].trigger()
    go(qtbot, window, "000035")
    fitted = {tuple(lb.box.array7[0][3:6]) for lb in track_labels(window, 3).values()}
    (h, w, length), *others = fitted
    assert not others and 1.2 < h < 2.0 and 1.4 < w < 2.1 and 3.3 < length < 5.0  # a car
    window.actions["undo"].trigger()
    go(qtbot, window, "000035")
    after = {f: lb.box.array7[0][3:6] for f, lb in track_labels(window, 3).items()}
    assert all(np.array_equal(after[f], before[f]) for f in before)
    window.tracks.go_to("000040", 3)
    go(qtbot, window, "000040")
    window.actions["track_delete_up_to"].trigger()
    go(qtbot, window, "000040")
    assert sorted(track_labels(window, 3)) == [f"{i:06d}" for i in range(41, 51)]
    assert window.model.track == 3 and window.model.selected is None  # its rest selected
    window.actions["undo"].trigger()
    go(qtbot, window, "000040")
    assert len(track_labels(window, 3)) == 20
    window.actions["track_delete_on"].trigger()
    go(qtbot, window, "000040")
    assert sorted(track_labels(window, 3)) == [f"{i:06d}" for i in range(31, 40)]
    window.actions["undo"].trigger()
    go(qtbot, window, "000040")
    window.actions["track_split"].trigger()
    go(qtbot, window, "000040")
    tail = window.model.track
    assert sorted(track_labels(window, tail)) == [f"{i:06d}" for i in range(40, 51)]
    offered = pick_nearest(monkeypatch)
    window.actions["track_merge"].trigger()  # the split undone by hand: track 3 the nearest
    go(qtbot, window, "000040")
    assert offered[0].startswith("Track 3 (Car): 0.")
    assert len(track_labels(window, 3)) == 20 and track_labels(window, tail) == {}
    assert window.model.track == 3
    window.actions["undo"].trigger()
    go(qtbot, window, "000040")
    assert sorted(track_labels(window, tail)) == [f"{i:06d}" for i in range(40, 51)]


def test_the_strip_moves_its_frame_mark_as_a_strip_drawn_afresh_shows_it(qtbot):
    """The strip keeps its cells drawn and moves only the current frame's mark while the track
    stays (a drive played): what it shows after each frame and track marked is what a strip
    drawn afresh on them shows."""
    frames = tuple(f"{k:06d}" for k in range(31, 51))
    rows = tuple(
        TrackRow(t, {f: t for f in frames[t : t + 12]}, ("Car",), (4.0, 1.6, 1.5), (), (), {})
        for t in range(1, 5)
    )
    timeline = TrackTimeline(frames, rows)

    def strip_on(frame_id: str, track_id: int) -> TimelineStrip:
        strip = TimelineStrip()
        qtbot.addWidget(strip)
        strip.resize(400, 80)
        strip.show_timeline(timeline)
        strip.set_current(frame_id, track_id)
        return strip

    played = strip_on(frames[0], 2)
    played.show()  # shown, so that a grab does not resize it (which draws its cells anew)
    qtbot.waitExposed(played)
    first = played.grab().toImage()
    for frame_id, track_id in ((frames[5], 2), (frames[6], 2), (frames[6], 3)):
        played.set_current(frame_id, track_id)
        shown = played.grab().toImage()
        assert shown == strip_on(frame_id, track_id).grab().toImage()
        assert shown != first


def test_two_keyframes_set_the_boxes_between_them_where_the_detector_missed(
    qtbot, window, tracking_dataset
):
    # track 8 holds object 11; PointRCNN's boxes of frames 40 and 41 miss it at 3D IoU 0.7
    window.tracks.go_to("000039", 8)
    go(qtbot, window, "000039")
    window.actions["track_interpolate_keyframes"].trigger()  # no keyframe yet: one line
    settle(qtbot, window)
    assert window.message_bar.text() == (
        "track 8 has no keyframe before frame 000039: accept or correct its box in an earlier "
        "frame first"
    )
    window.actions["accept"].trigger()  # frame 39's box is right: a keyframe
    settle(qtbot, window)
    window.tracks.go_to("000042", 8)
    go(qtbot, window, "000042")
    assert window.tracks.timeline.row(8).keyframes == ("000039",)
    before = track_labels(window, 8)
    window.actions["track_interpolate_keyframes"].trigger()
    go(qtbot, window, "000041")  # the frame changed nearest the one shown
    after = track_labels(window, 8)
    moved = {f for f in after if not np.array_equal(after[f].box.array7, before[f].box.array7)}
    assert moved == {"000040", "000041"}
    for frame in (40, 41):
        truth = np.array(gt_box(tracking_dataset, 11, frame))[None]
        was, now = (iou_3d(b[f"{frame:06d}"].box.array7, truth)[0, 0] for b in (before, after))
        assert was < 0.7 <= now
    window.actions["undo"].trigger()  # one step
    go(qtbot, window, "000041")
    undone = track_labels(window, 8)
    assert all(np.array_equal(undone[f].box.array7, before[f].box.array7) for f in before)
