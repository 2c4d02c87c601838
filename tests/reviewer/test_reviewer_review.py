"""Corrections in the reviewer window, through the review session, on a run made here from two
shared frames: reject, undo, redo; unmatch; a drag in the bird's-eye editor; save, close and
reopen; a corrupt review file; a second window on a frame another holds.

The run matches up to 8 m apart with rescue on, so that it makes false matches (a camera car
paired with its neighbour's LiDAR box) whose halves, unmatched, both stand as labels again."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import QInputDialog
from reviewer_window import click_table_row, make_run, matched_row, open_window, settle

from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.review_file import read_review, review_path
from fusion_core.geometry import project_boxes_to_image
from fusion_core.model import Rule
from fusion_core.render import BevOptions, render_bev
from reviewer import box_edit
from reviewer.bev_editor import AXIS_NUDGES
from reviewer.commands import COMMANDS
from reviewer.main_window import MainWindow
from reviewer.object_table import HEADERS, ID_ROLE


@pytest.fixture(scope="module")
def made_run(tmp_path_factory, kitti_root, models_dir) -> Path:
    out = tmp_path_factory.mktemp("reviewer-review") / "run"
    loose = ("--set", "decisions.rescue=true", "--set", "matching.match_distance_m=8")
    return make_run(kitti_root, models_dir, out, *loose)


@pytest.fixture
def run_dir(made_run, tmp_path) -> Path:
    """A copy of the run for one test: reviews are written into it."""
    return Path(shutil.copytree(made_run, tmp_path / "run"))


def _state_of(window: MainWindow, label_id: int) -> ReviewState:
    return window.model.review.label(label_id).state


def _stored(run_dir: Path, frame_id: str):
    return read_review(review_path(run_dir, frame_id)).review


def _press(qtbot, window: MainWindow, key, modifiers=Qt.KeyboardModifier.NoModifier) -> None:
    qtbot.keyClick(window, key, modifiers)
    settle(qtbot, window)


def test_reject_undo_redo_from_the_keyboard(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    row = matched_row(window)
    click_table_row(qtbot, window, row.object_id)
    settle(qtbot, window)
    before = window.bev.shown_image()
    _press(qtbot, window, Qt.Key.Key_X)
    assert _state_of(window, row.object_id) is ReviewState.REJECTED
    assert _stored(run_dir, "000008").label(row.object_id).state is ReviewState.REJECTED
    shown = {r.object_id: r.state for r in window.frame.rows}
    assert shown[row.object_id] == "rejected"
    assert row.object_id in window.frame.rejected_ids
    assert not np.array_equal(window.bev.shown_image(), before)  # drawn dimmed now
    assert window.actions["undo"].isEnabled() and "reject" in window.actions["undo"].text()
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert _state_of(window, row.object_id) is ReviewState.UNREVIEWED
    assert {r.object_id: r.state for r in window.frame.rows}[row.object_id] == "unreviewed"
    assert window.model.selected != row.object_id  # the reject moved on to the next object
    window.model.select(row.object_id)
    settle(qtbot, window)
    assert np.array_equal(window.bev.shown_image(), before)
    redo = Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.ShiftModifier
    _press(qtbot, window, Qt.Key.Key_Z, redo)
    assert _state_of(window, row.object_id) is ReviewState.REJECTED
    assert _stored(run_dir, "000008").label(row.object_id).state is ReviewState.REJECTED


def test_unmatch_gives_back_both_halves_with_their_provenance(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    pairs = [lab for lab in window.frame.labels if lab.provenance.rule is Rule.MATCHED]
    pair = max(pairs, key=lambda lab: lab.provenance.match_distance_m)  # the falsest match
    assert pair.provenance.match_distance_m > 4.0  # no car is that long: two objects
    camera, lidar = pair.provenance.camera_index, pair.provenance.lidar_index
    known = {lab.label_id for lab in window.frame.labels}
    window.model.select(pair.label_id)
    settle(qtbot, window)
    _press(qtbot, window, Qt.Key.Key_U)
    labels = {lab.label_id: lab for lab in window.frame.labels}
    assert pair.label_id not in labels
    halves = {lab.provenance.rule: lab for i, lab in labels.items() if i not in known}
    assert set(halves) in (
        {Rule.RESCUED, Rule.OVERRIDE_CLUSTER},
        {Rule.RESCUED, Rule.OVERRIDE_PRIOR},
    )
    assert halves[Rule.RESCUED].provenance.lidar_index == lidar
    override = next(lab for rule, lab in halves.items() if rule is not Rule.RESCUED)
    assert override.provenance.camera_index == camera
    assert all(lab.state is ReviewState.UNREVIEWED for lab in halves.values())
    assert {r.object_id for r in window.frame.rows} == set(labels)
    # The window selected one of them and explains its new provenance.
    selected = labels[window.model.selected]
    assert selected in halves.values()
    assert f"Rule: {selected.provenance.rule.value}" in window.decision.text_shown()
    # Undo puts the pair back.
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert {lab.label_id for lab in window.frame.labels} == known


def test_a_drag_in_the_bird_s_eye_editor_moves_the_box_in_the_session(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    row = matched_row(window)
    window.model.select(row.object_id)
    settle(qtbot, window)
    before = window.model.review.label(row.object_id).box.array7[0]
    bev = window.bev
    start = bev.scene_to_widget((before[0], before[2])).toPoint()
    end = bev.scene_to_widget((before[0] + 1.0, before[2] + 0.5)).toPoint()
    viewport = bev.viewport()
    qtbot.mousePress(viewport, Qt.MouseButton.LeftButton, pos=start)
    for t in np.linspace(0, 1, 6)[1:]:
        qtbot.mouseMove(
            viewport, start + QPoint(round(t * (end - start).x()), round(t * (end - start).y()))
        )
    qtbot.mouseRelease(viewport, Qt.MouseButton.LeftButton, pos=end)
    settle(qtbot, window)
    label = window.model.review.label(row.object_id)
    after = label.box.array7[0]
    metres_per_px = bev.bev_view.metres_per_pixel / bev.transform().m11()
    assert after[[0, 2]] - before[[0, 2]] == pytest.approx([1.0, 0.5], abs=2 * metres_per_px)
    assert np.array_equal(after[[1, 3, 4, 5, 6]], before[[1, 3, 4, 5, 6]])
    assert label.state is ReviewState.CORRECTED
    assert np.array_equal(window.bev.selected_box(), after)
    expected = render_bev(window.frame.data, bev.bev_view, BevOptions(selected=row.object_id))
    assert np.array_equal(window.bev.shown_image(), expected)
    assert _stored(run_dir, "000008").label(row.object_id).box.array7[0] == pytest.approx(after)
    counts = {r.object_id: r.points_in_box for r in window.frame.rows}
    assert counts[row.object_id] == window.model.review.point_count(row.object_id)
    # keyboard nudges: every press applies, before the views are redrawn; a burst is one step
    bev.setFocus()
    for _ in range(10):
        qtbot.keyClick(bev, Qt.Key.Key_Right)
    qtbot.keyClick(bev, Qt.Key.Key_BracketRight)
    settle(qtbot, window)
    nudged = window.model.review.label(row.object_id).box.array7[0]
    assert nudged[0] - after[0] == pytest.approx(1.0)
    assert nudged[6] - after[6] == pytest.approx(np.radians(1.0))
    assert np.array_equal(window.bev.selected_box(), nudged)
    assert window.errors == [] and window.message_bar.text() == ""
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert window.model.review.label(row.object_id).box.array7[0] == pytest.approx(after)
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)  # the drag
    assert window.model.review.label(row.object_id).box.array7[0] == pytest.approx(before)


def test_w_s_q_e_nudge_the_box_along_its_own_axes_in_the_bird_s_eye_view(
    qtbot, kitti_root, run_dir
):
    """At a yaw that is no view axis, W / S move the box along its heading and Q / E across it,
    pressed at typing speed; the burst is one undo step, and no window command takes the keys."""
    taken = {QKeySequence(k) for c in COMMANDS for k in c.keys}
    assert not taken & {QKeySequence(key) for key in AXIS_NUDGES}
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    row = matched_row(window)
    window.model.select(row.object_id)
    settle(qtbot, window)
    box = window.model.review.label(row.object_id).box.array7[0].copy()
    box[6] = 0.7  # rad: the heading points between the view's axes
    window.review_actions.set_box(row.object_id, box)
    settle(qtbot, window)
    bev = window.bev
    bev.setFocus()
    presses = [Qt.Key.Key_W] * 6 + [Qt.Key.Key_S] + [Qt.Key.Key_Q] * 3 + [Qt.Key.Key_E]
    for key in presses:
        qtbot.keyClick(bev, key, delay=100)
    qtbot.keyClick(bev, Qt.Key.Key_W, Qt.KeyboardModifier.ShiftModifier, delay=100)  # ×5
    settle(qtbot, window)
    nudged = window.model.review.label(row.object_id).box.array7[0]
    heading = np.array([np.cos(0.7), -np.sin(0.7)])  # rect (x, z), as KITTI defines rotation_y
    left = np.array([np.sin(0.7), np.cos(0.7)])  # a quarter turn from it, seen from above
    assert nudged[[0, 2]] - box[[0, 2]] == pytest.approx(1.0 * heading + 0.2 * left)
    assert nudged[[1, 3, 4, 5, 6]] == pytest.approx(box[[1, 3, 4, 5, 6]])
    assert np.array_equal(window.bev.selected_box(), nudged)
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert window.model.review.label(row.object_id).box.array7[0] == pytest.approx(box)


def test_corrections_survive_closing_and_reopening(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000010")
    first, second = [lab.label_id for lab in window.frame.labels][:2]
    window.model.select(first)
    _press(qtbot, window, Qt.Key.Key_X)
    window.model.select(second)
    _press(qtbot, window, Qt.Key.Key_H)  # flip heading
    flipped = window.model.review.label(second).box.array7[0]
    window.close()
    assert not review_path(run_dir, "000010").with_suffix(".lock").exists()
    again = open_window(qtbot, kitti_root, run_dir, frame_id="000010")
    assert again.model.review is not None and not again.model.read_only
    assert again.model.review.label(first).state is ReviewState.REJECTED
    assert again.model.review.label(second).box.array7[0] == pytest.approx(flipped)
    assert {r.object_id: r.state for r in again.frame.rows}[first] == "rejected"
    assert again.actions["undo"].isEnabled()  # the history came back with the journal
    again.actions["undo"].trigger()
    settle(qtbot, again)
    assert again.model.review.label(second).state is ReviewState.UNREVIEWED


def test_a_corrupt_review_file_is_reported_and_kept(qtbot, kitti_root, run_dir):
    path = review_path(run_dir, "000010")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('{"schema": "fusion-review/review", "version": 2, "labels": [', "utf-8")
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000010")
    assert str(path) in window.message_bar.text()
    assert window.model.review is None and window.frame is not None  # shown, view only
    assert window.camera.view.has_image()
    assert not window.actions["reject"].isEnabled()
    assert path.read_text("utf-8").endswith('"labels": [')  # never overwritten
    window.actions["set_aside"].trigger()
    settle(qtbot, window)
    kept = [p for p in path.parent.glob("000010.*.json")]
    assert len(kept) == 1 and kept[0].read_text("utf-8").endswith('"labels": [')
    assert window.model.review is not None and not window.model.read_only


def test_a_second_window_on_a_held_frame_says_who_holds_it(qtbot, kitti_root, run_dir):
    first = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    second = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    assert second.model.read_only
    holder = second.model.holder
    assert holder and "pid" in holder and holder in second.message_bar.text()
    assert not second.actions["accept"].isEnabled() and not second.bev.editable
    assert second.actions["take_over"].isEnabled()
    assert not first.model.read_only
    second.close()
    assert first.model.review.holder is None  # the reader's close leaves the lock alone


def test_a_box_lifted_off_the_ground_is_flagged_by_lint_in_the_object_table(
    qtbot, kitti_root, run_dir
):
    """Lint follows the labels as they stand: a matched box raised 1 m (an edit through the
    review session) gets an off-ground flag in the table's lint column, with its finding's
    numbers in the tooltip; undo clears it."""
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    row = matched_row(window)
    assert "off-ground" not in row.lint_flag
    raised = window.model.review.label(row.object_id).box.array7[0].copy()
    raised[1] -= 1.0  # rect y points down
    window.review_actions.set_box(row.object_id, raised)
    settle(qtbot, window)
    flagged = {r.object_id: r for r in window.frame.rows}[row.object_id]
    assert "off-ground" in flagged.lint_flag
    lint_column = HEADERS.index("lint")
    model = window.table.model
    shown = next(
        model.index(k, lint_column)
        for k in range(model.rowCount())
        if model.row_data(k).object_id == row.object_id
    )
    assert "off-ground" in shown.data(Qt.ItemDataRole.DisplayRole)
    assert "above the ground" in shown.data(Qt.ItemDataRole.ToolTipRole)
    window.model.select(row.object_id)
    settle(qtbot, window)
    assert "above the ground" in window.decision.text_shown()  # in the details, not only a tip
    window.resize(1920, 1080)  # maximised: the lint column ends inside the table
    qtbot.waitUntil(lambda: window.table.view.viewport().width() > 300)
    header = window.table.view.horizontalHeader()
    right = header.sectionViewportPosition(lint_column) + header.sectionSize(lint_column)
    assert right <= window.table.view.viewport().width()
    assert header.sectionSize(lint_column) >= 60
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    again = {r.object_id: r for r in window.frame.rows}[row.object_id]
    assert "off-ground" not in again.lint_flag


def test_boxes_added_by_hand_and_from_a_point_are_shown_and_the_frame_goes_on(
    qtbot, kitti_root, run_dir, monkeypatch
):
    """Shift+B (a box of the class's size at the view's centre) and Shift+G then a click on a
    car's point: each new label is in the table and the views, nothing is reported, and after
    another frame the frame opens again with its undo history."""
    offered = []

    def choose_car(_parent, _title, _label, items, *_args):
        offered.append(list(items))
        return "Car", True

    monkeypatch.setattr(QInputDialog, "getItem", choose_car)
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    known = {r.object_id for r in window.frame.rows}
    before = window.bev.shown_image()
    _press(qtbot, window, Qt.Key.Key_B, Qt.KeyboardModifier.ShiftModifier)
    (by_hand,) = {r.object_id for r in window.frame.rows} - known
    assert window.model.selected == by_hand  # selected, to drag in place
    row = matched_row(window)
    inside = window.model.review.point_indices(row.object_id)
    _press(qtbot, window, Qt.Key.Key_G, Qt.KeyboardModifier.ShiftModifier)
    x, _, z = window.frame.data.points_rect[inside[len(inside) // 2]]
    qtbot.mouseClick(
        window.bev.viewport(),
        Qt.MouseButton.LeftButton,
        pos=window.bev.scene_to_widget((x, z)).toPoint(),
    )
    settle(qtbot, window)
    added = {r.object_id: r for r in window.frame.rows if r.object_id not in known}
    assert [r.rule for r in added.values()] == ["by hand", "by hand"]
    kitti = ["Van", "Truck", "Person_sitting", "Tram", "Misc", "DontCare"]
    assert offered == 2 * [["Car", "Pedestrian", "Cyclist", *kitti]]  # the run's classes first
    assert window.message_bar.text() == "" and window.errors == []
    assert not np.array_equal(window.bev.shown_image(), before)
    window.open_frame("000010")
    settle(qtbot, window)
    window.open_frame("000008")
    settle(qtbot, window)
    assert set(added) <= {r.object_id for r in window.frame.rows}
    assert window.actions["undo"].isEnabled() and window.errors == []


def _panels(window: MainWindow):
    """The outermost splitter: every panel of the window."""
    return window.centralWidget().layout().itemAt(0).widget()


def test_messages_cover_the_panels_and_go_when_no_longer_true(
    qtbot, kitti_root, run_dir, monkeypatch
):
    """A held frame's message goes once taken over; the window that lost the lock shows the
    file's review and says its edit was not saved; a refusal goes after a while."""
    first = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    second = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    assert second.message_bar.isVisible() and not first.message_bar.isVisible()
    assert _panels(second).geometry() == _panels(first).geometry()  # not pushed down
    second.actions["take_over"].trigger()
    settle(qtbot, second)
    assert not second.message_bar.isVisible() and not second.model.read_only
    label_id = first.frame.labels[0].label_id
    first.model.select(label_id)
    first.actions["reject"].trigger()
    settle(qtbot, first)
    assert first.model.read_only and "not saved" in first.message_bar.text()
    assert {r.object_id: r.state for r in first.frame.rows}[label_id] == "unreviewed"
    monkeypatch.setattr("reviewer.main_window.REFUSAL_SHOWN_MS", 50)
    second.model.select(None)
    second.review_actions.handlers()["accept"]()  # nothing selected: refused
    assert "select a label first" in second.message_bar.text()
    qtbot.waitUntil(lambda: not second.message_bar.isVisible(), timeout=5000)


def test_height_and_elevation_are_fixed_by_typed_values_and_keys(qtbot, kitti_root, run_dir):
    """A box whose bottom is 0.30 m off: typed right in the box form; Alt+arrows raise and
    lower it, Ctrl+Alt+arrows change its height on the same bottom."""
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    row = matched_row(window)
    window.model.select(row.object_id)
    settle(qtbot, window)
    right = window.model.review.label(row.object_id).box.array7[0].copy()
    window.review_actions.set_box(row.object_id, box_edit.lifted(right, 0.30))
    settle(qtbot, window)
    y_field = window.box_form.fields[1]
    assert y_field.isEnabled() and y_field.value() == pytest.approx(right[1] - 0.30, abs=0.01)
    y_field.setFocus()
    y_field.lineEdit().selectAll()
    qtbot.keyClicks(y_field, f"{right[1]:.2f}")
    qtbot.keyClick(y_field, Qt.Key.Key_Return)
    settle(qtbot, window)
    fixed = window.model.review.label(row.object_id).box.array7[0]
    assert fixed[1] == pytest.approx(round(right[1], 2))
    assert np.array_equal(fixed[[0, 2, 3, 4, 5, 6]], right[[0, 2, 3, 4, 5, 6]])  # untouched
    bev = window.bev
    bev.setFocus()
    alt = Qt.KeyboardModifier.AltModifier
    for _ in range(3):
        qtbot.keyClick(bev, Qt.Key.Key_Up, alt)
    qtbot.keyClick(bev, Qt.Key.Key_Up, alt | Qt.KeyboardModifier.ControlModifier)
    settle(qtbot, window)
    nudged = window.model.review.label(row.object_id).box.array7[0]
    assert fixed[1] - nudged[1] == pytest.approx(0.30)  # rect y points down
    assert nudged[3] - fixed[3] == pytest.approx(0.10)


def test_one_key_per_class_and_accept_moves_to_the_next_object(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    order = window.frame.review_order
    window.model.select(order[0])
    settle(qtbot, window)
    classes = window.model.classes
    assert window.actions["class_2"].text() == f"Class 2: {classes[1]}"
    window.actions["class_2"].trigger()
    settle(qtbot, window)
    assert window.model.review.label(order[0]).class_name == classes[1]
    assert window.model.selected == order[0]  # a class change stays on the object
    for k, (command, state) in enumerate(
        (("accept", ReviewState.ACCEPTED), ("reject", ReviewState.REJECTED)), start=1
    ):
        window.model.select(order[k])
        window.actions[command].trigger()
        settle(qtbot, window)
        assert window.model.review.label(order[k]).state is state
        assert window.model.selected == order[k + 1]  # moved on to the next of the queue


def test_a_bottom_0_30_m_off_is_dragged_down_in_the_side_view_in_one_undo_step(
    qtbot, kitti_root, run_dir
):
    """The car whose bottom floats 0.30 m over the ground: its bottom edge dragged down in the
    side view sets it right, the top held; one undo step; arrows in the front view move it
    across its heading."""
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    row = matched_row(window)
    window.model.select(row.object_id)
    settle(qtbot, window)
    right = window.model.review.label(row.object_id).box.array7[0].copy()
    lifted = box_edit.lifted(right, 0.30)
    window.review_actions.set_box(row.object_id, lifted)
    settle(qtbot, window)
    side = window.sides.side
    assert side.shown_box() == pytest.approx(lifted)
    grab = side.to_widget(0.0, -lifted[1]).toPoint()
    drop = side.to_widget(0.0, -right[1]).toPoint()
    qtbot.mousePress(side, Qt.MouseButton.LeftButton, pos=grab)
    qtbot.mouseMove(side, drop)
    qtbot.mouseRelease(side, Qt.MouseButton.LeftButton, pos=drop)
    settle(qtbot, window)
    fixed = window.model.review.label(row.object_id).box.array7[0]
    pixel_m = abs(side.to_metres(QPoint(0, 1))[1] - side.to_metres(QPoint(0, 0))[1])
    assert fixed[1] == pytest.approx(right[1], abs=pixel_m)
    assert -fixed[1] + fixed[3] == pytest.approx(-lifted[1] + lifted[3])  # the top held
    assert np.array_equal(fixed[[0, 2, 4, 5, 6]], lifted[[0, 2, 4, 5, 6]])
    assert window.sides.side.shown_box() == pytest.approx(fixed)  # the views follow
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert window.model.review.label(row.object_id).box.array7[0] == pytest.approx(lifted)
    front = window.sides.front
    front.setFocus()
    for _ in range(3):
        qtbot.keyClick(front, Qt.Key.Key_Right)
    settle(qtbot, window)
    moved = window.model.review.label(row.object_id).box.array7[0]
    width_axis = np.array([np.sin(lifted[6]), np.cos(lifted[6])])
    assert moved[[0, 2]] - lifted[[0, 2]] == pytest.approx(0.3 * width_axis)


def test_z_zooms_every_view_to_the_selected_box_and_shift_z_shows_the_whole_frame(
    qtbot, kitti_root, run_dir
):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008", scene_3d=True)
    far = max(window.frame.labels, key=lambda label: label.box.array7[0, 2])  # small in view
    window.model.select(far.label_id)
    settle(qtbot, window)
    box = window.model.box_of(far.label_id)
    whole_bev = window.bev.mapToScene(window.bev.viewport().rect()).boundingRect()
    _press(qtbot, window, Qt.Key.Key_Z)
    view = window.camera.view
    c0, r0, c1, r1 = project_boxes_to_image(
        box[None], window.frame.data.frame.calib.P2, window.frame.data.frame.image.shape[:2]
    )[0]
    col, row_px = view.to_image(view.image_rect().center())  # clicks still land on the image
    assert c0 <= col <= c1 and r0 <= row_px <= r1
    shown = (
        view.to_image(view.image_rect().topLeft()),
        view.to_image(view.image_rect().bottomRight()),
    )
    assert shown[1][0] - shown[0][0] < view.shown_image().shape[1] / 2  # zoomed in
    assert window.bev.view_centre_m() == pytest.approx((box[0], box[2]), abs=0.2)
    zoomed_bev = window.bev.mapToScene(window.bev.viewport().rect()).boundingRect()
    assert zoomed_bev.width() < whole_bev.width() / 2
    target = window.scene3d.camera.target_m
    assert target == pytest.approx((box[0], box[1] - box[3] / 2, box[2]))
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ShiftModifier)
    assert view.to_image(view.image_rect().topLeft()) == pytest.approx((-0.5, -0.5))


def test_rows_ctrl_clicked_together_are_rejected_and_given_a_class_in_one_undo_step(
    qtbot, kitti_root, run_dir
):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    first, second = (label.label_id for label in window.frame.labels[:2])
    click_table_row(qtbot, window, first)
    view = window.table.view
    for row in range(window.table.proxy.rowCount()):
        index = window.table.proxy.index(row, 0)
        if index.data(ID_ROLE) == second:
            qtbot.mouseClick(
                view.viewport(),
                Qt.MouseButton.LeftButton,
                Qt.KeyboardModifier.ControlModifier,
                view.visualRect(index).center(),
            )
    settle(qtbot, window)
    assert window.model.targets == tuple(sorted((first, second)))
    view.setFocus()
    _press(qtbot, window, Qt.Key.Key_X)
    assert {_state_of(window, i) for i in (first, second)} == {ReviewState.REJECTED}
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert {_state_of(window, i) for i in (first, second)} == {ReviewState.UNREVIEWED}
    window.model.select(first)
    window.model.choose(frozenset({first, second}))
    settle(qtbot, window)
    van = window.model.classes.index("Van") + 1
    _press(qtbot, window, getattr(Qt.Key, f"Key_{van}"))
    classes = {window.model.review.label(i).class_name for i in (first, second)}
    assert classes == {"Van"}
    _press(qtbot, window, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert {window.model.review.label(i).class_name for i in (first, second)} == {"Car"}
