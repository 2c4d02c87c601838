"""The reviewer window driven as a user would, offscreen, on a run made here from two shared
frames (YOLOv8n-seg 320 int8 live + the clusters detector): one selection everywhere, the
decision panel's explanation, picking in each view, the keyboard path, errors in the window,
the screenshot mode."""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtGui import QMouseEvent, QTextDocument, QWheelEvent
from PySide6.QtWidgets import QApplication, QLabel
from reviewer_window import (
    PROJECT_ROOT,
    SETTLE_MS,
    click_table_row,
    make_run,
    matched_row,
    open_window,
    settle,
)
from waiting import TIMEOUT_S

from fusion_core.geometry import rect_to_image
from fusion_core.model import Rule
from fusion_core.render import BevOptions, CameraOptions, render_bev, render_camera
from fusion_core.render.style import ROLE_COLOURS
from fusion_core.runs import RunFolder
from fusion_core.whatif.margins import recorded_calls
from fusion_core.whatif.redecide import RecordedRun
from reviewer.bev_editor import ZOOM_STEP
from reviewer.loader import TAG_SCALE

NO_KEYS = Qt.KeyboardModifier.NoModifier


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, kitti_root, models_dir) -> Path:
    return make_run(kitti_root, models_dir, tmp_path_factory.mktemp("reviewer") / "run")


def test_a_table_selection_is_shown_in_every_view_and_explained(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008", scene_3d=True)
    row = matched_row(window)
    click_table_row(qtbot, window, row.object_id)
    settle(qtbot, window)
    assert window.model.selected == row.object_id
    frame = window.frame
    data = frame.data
    # The camera and bird's-eye panels show the renderers' pictures with it highlighted.
    options = CameraOptions(mask_colours="object", tag_scale=TAG_SCALE, selected=row.object_id)
    camera = render_camera(data, options)
    assert np.array_equal(window.camera.view.shown_image(), camera)
    bev = render_bev(data, window.loader.bev_view, BevOptions(selected=row.object_id))
    assert np.array_equal(window.bev.shown_image(), bev)
    plain = render_bev(data, window.loader.bev_view, BevOptions())
    assert not np.array_equal(bev, plain)
    label = frame.label(row.object_id)
    assert np.array_equal(window.bev.selected_box(), label.box.array7[0])
    assert window.scene3d.has_image()
    # The decision panel explains it: its inputs, the distance against the run's threshold.
    text = window.decision.text_shown()
    p = label.provenance
    threshold = json.loads((run_dir / "run.json").read_text())["config"]["matching"][
        "match_distance_m"
    ]
    assert f"Object {row.object_id}: {label.class_name}" in text
    assert f"#{p.camera_index}: {p.camera_class}, score {p.camera_score:.2f}" in text
    assert f"#{p.lidar_index}: score {p.lidar_score:.2f}" in text
    assert (
        f"centre distance {p.match_distance_m:.2f} m ≤ match_distance_m {threshold:.2f} m" in text
    )
    assert "Rule: matched" in text and p.detail in text


def test_a_click_in_any_view_selects_the_object_there(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008", scene_3d=True)
    data = window.frame.data
    row = matched_row(window)
    k = data.row_of(row.object_id)
    centre = data.fused.center[k]
    # bird's-eye view: a click on the box's centre
    where = window.bev.scene_to_widget((centre[0], centre[2]))
    qtbot.mouseClick(window.bev.viewport(), Qt.MouseButton.LeftButton, pos=where.toPoint())
    assert window.model.selected == row.object_id
    assert window.table.selected_id() == row.object_id
    # camera view: a click on nothing clears it, a click on the box's projected centre picks it
    view = window.camera.view
    qtbot.mouseClick(
        view,
        Qt.MouseButton.LeftButton,
        pos=view.image_rect().topLeft().toPoint() + QPointF(2, 2).toPoint(),
    )
    assert window.model.selected is None
    (uv,), _ = rect_to_image(centre[None], data.frame.calib.P2)
    rect = view.image_rect()
    scale = rect.width() / data.frame.image_shape[1]
    point = QPointF(rect.left() + (uv[0] + 0.5) * scale, rect.top() + (uv[1] + 0.5) * scale)
    qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=point.toPoint())
    assert window.model.selected == row.object_id
    # 3D view: a click on the box's projected centre
    window.model.select(None)
    settle(qtbot, window)
    scene = window.scene3d
    width, height = scene.render_size_px
    col, row_px = scene.camera.viewpoint().project(centre[None], width, height)[0]
    rect = scene.view.image_rect()
    point = QPointF(
        rect.left() + (col + 0.5) * rect.width() / width,
        rect.top() + (row_px + 0.5) * rect.height() / height,
    )
    qtbot.mouseClick(scene.view, Qt.MouseButton.LeftButton, pos=point.toPoint())
    assert window.model.selected == row.object_id


def test_the_keyboard_walks_objects_by_decision_margin_and_frames(qtbot, kitti_root, run_dir):
    """J visits the closest decision first (the run's review queue), whatever the table's
    sorting; K goes back."""
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    window.table.view.sortByColumn(0, Qt.SortOrder.AscendingOrder)
    calls = {c.object_id: c for c in recorded_calls(RecordedRun(RunFolder(run_dir)), "000008")}
    ids = window.frame.review_order
    assert sorted(ids) == sorted(r.object_id for r in window.frame.rows)
    queued = [i for i in ids if calls[i].closest is not None]
    assert len(queued) >= 2 and list(ids[: len(queued)]) == queued
    closeness = [calls[i].closest.normalised for i in queued]
    assert closeness == sorted(closeness)
    window.activateWindow()
    qtbot.keyClick(window, Qt.Key.Key_J)
    assert window.model.selected == ids[0]
    qtbot.keyClick(window, Qt.Key.Key_J)
    assert window.model.selected == ids[1]
    qtbot.keyClick(window, Qt.Key.Key_K)
    assert window.model.selected == ids[0]
    qtbot.keyClick(window, Qt.Key.Key_PageDown)
    settle(qtbot, window)
    assert window.frame.frame_id == "000010"
    assert window.navigator.current() == "000010"
    assert window.model.selected is None


def test_the_table_filters_by_rule_and_score(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    table = window.table
    rows = window.frame.rows
    table.rule_box.setCurrentIndex(table.rule_box.findData(Rule.MATCHED.value))
    assert table.proxy.rowCount() == sum(r.rule == Rule.MATCHED.value for r in rows)
    threshold = float(np.median([r.score for r in rows]))
    table.min_score.setValue(threshold)
    expected = sum(r.rule == Rule.MATCHED.value and r.score >= round(threshold, 2) for r in rows)
    assert table.proxy.rowCount() == expected


def test_a_frame_that_fails_to_load_is_reported_and_the_others_open(
    qtbot, kitti_root, run_dir, tmp_path
):
    broken = tmp_path / "run"
    shutil.copytree(run_dir, broken)
    record = broken / "frames" / "000010.json"
    record.write_text("{ not json", encoding="utf-8")
    window = open_window(qtbot, kitti_root, broken, frame_id="000008")
    window.open_frame("000010")
    settle(qtbot, window)
    assert window.frame is None
    assert str(record) in window.message_bar.text()
    assert "000010" in window.camera.view._placeholder
    window.open_frame("000008")
    settle(qtbot, window)
    assert window.frame.frame_id == "000008" and window.camera.view.has_image()


def test_a_bad_results_folder_is_reported_in_the_window(qtbot, kitti_root, tmp_path):
    window = open_window(qtbot, kitti_root, tmp_path)
    assert window.frame is None
    assert str(tmp_path) in window.message_bar.text()
    assert "fused/" in window.message_bar.text()


def test_screenshot_mode_saves_the_window_and_exits(kitti_root, run_dir, tmp_path):
    png = tmp_path / "shot.png"
    env = {**os.environ, "PYTHONPATH": str(PROJECT_ROOT)}
    env.pop("DISPLAY", None)
    env.pop("QT_QPA_PLATFORM", None)  # it must choose offscreen itself
    command = [
        sys.executable,
        "-m",
        "fusion_core.cli",
        "review",
        str(kitti_root),
        "--results",
        str(run_dir),
        "--frame",
        "8",
        "--select",
        "0",
        "--screenshot",
        str(png),
    ]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == 0, done.stderr
    image = cv2.imread(str(png))
    assert image is not None and image.shape[0] >= 600 and image.shape[1] >= 1000
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 1000  # views drawn, not a blank


def _wheel(widget, pos: QPointF, steps: int) -> None:
    """``steps`` notches of the mouse wheel at ``pos`` (widget pixels; > 0: away from the user)."""
    global_pos = widget.mapToGlobal(pos)
    event = QWheelEvent(
        pos,
        global_pos,
        QPoint(0, 0),
        QPoint(0, 120 * steps),
        Qt.MouseButton.NoButton,
        Qt.KeyboardModifier.NoModifier,
        Qt.ScrollPhase.NoScrollPhase,
        False,
    )
    QApplication.sendEvent(widget, event)


def test_the_wheel_zooms_the_bird_s_eye_view_about_the_cursor(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    bev = window.bev
    viewport = bev.viewport()
    for fraction in ((0.2, 0.25), (0.8, 0.7)):
        pos = QPointF(viewport.width() * fraction[0], viewport.height() * fraction[1])
        for steps in (2, 3, -4):
            under = bev.to_metres(bev.mapToScene(pos.toPoint()))
            scale = bev.transform().m11()
            _wheel(viewport, pos, steps)
            assert bev.transform().m11() == pytest.approx(scale * ZOOM_STEP**steps)
            metres_per_px = bev.bev_view.metres_per_pixel / bev.transform().m11()
            after = bev.to_metres(bev.mapToScene(pos.toPoint()))
            assert np.linalg.norm(after - under) <= 2 * metres_per_px


def _right_drag(widget, start: QPointF, end: QPointF, moves: int = 5) -> None:
    """A drag with the right button from ``start`` to ``end`` (widget pixels)."""
    right, none = Qt.MouseButton.RightButton, Qt.MouseButton.NoButton

    def send(kind, point, button, buttons):
        event = QMouseEvent(kind, point, widget.mapToGlobal(point), button, buttons, NO_KEYS)
        QApplication.sendEvent(widget, event)

    send(QMouseEvent.Type.MouseButtonPress, start, right, right)
    for t in np.linspace(0, 1, moves + 1)[1:]:
        send(QMouseEvent.Type.MouseMove, start + (end - start) * t, none, right)
    send(QMouseEvent.Type.MouseButtonRelease, end, right, none)


def test_the_camera_view_zooms_about_the_cursor_pans_and_shows_it_all_again(
    qtbot, kitti_root, run_dir
):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    view = window.camera.view
    height, width = view.image_shape()
    shown = view.image_rect()
    pos = QPointF(shown.left() + 0.3 * shown.width(), shown.top() + 0.4 * shown.height())
    under = view.to_image(pos)
    _wheel(view, pos, 3)
    c0, r0, c1, r1 = view.region()
    assert (c1 - c0, r1 - r0) == pytest.approx((width, height) / np.float64(1.25**3))
    assert view.to_image(pos) == pytest.approx(under, abs=0.5)  # it stayed under the cursor
    # a right-drag pans: what was under the cursor follows it; it selects nothing
    end = pos + QPointF(-80, -30)
    _right_drag(view, pos, end)
    assert view.to_image(end) == pytest.approx(under, abs=0.5)
    assert window.model.selected is None
    qtbot.mouseDClick(view, Qt.MouseButton.LeftButton, pos=pos.toPoint())
    assert view.region() is None
    _wheel(view, pos, 2)
    _wheel(view, pos, -3)  # out past the whole image: all of it
    assert view.region() is None


def test_an_orbit_shows_previews_as_the_mouse_moves_and_the_full_render_on_release(
    qtbot, kitti_root, run_dir
):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008", scene_3d=True)
    panel, view = window.scene3d, window.scene3d.view
    full_before = view.shown_image()
    shown: list[tuple[bool, np.ndarray]] = []
    panel.image_shown.connect(lambda coarse: shown.append((coarse, view.shown_image())))
    left, none = Qt.MouseButton.LeftButton, Qt.MouseButton.NoButton
    centre = QPointF(view.width() / 2, view.height() / 2)

    def send(kind, point, button, buttons):
        event = QMouseEvent(kind, point, view.mapToGlobal(point), button, buttons, NO_KEYS)
        QApplication.sendEvent(view, event)

    send(QMouseEvent.Type.MouseButtonPress, centre, left, left)
    for k in range(1, 4):
        send(QMouseEvent.Type.MouseMove, centre + QPointF(30 * k, 0), none, left)
        qtbot.waitUntil(lambda k=k: len(shown) >= k, timeout=SETTLE_MS)
    send(QMouseEvent.Type.MouseButtonRelease, centre + QPointF(90, 0), left, none)
    settle(qtbot, window)
    previews = [image for coarse, image in shown if coarse]
    assert len(previews) >= 3 and shown[-1][0] is False
    width, height = panel.render_size_px
    assert all(image.shape == (height, width, 3) for _, image in shown)  # scaled up
    full = shown[-1][1]
    assert not np.array_equal(full, previews[-1]) and not np.array_equal(full, full_before)


def test_keys_start_as_commands_and_esc_leaves_the_frame_id_box(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    window.activateWindow()
    qtbot.waitUntil(lambda: QApplication.focusWidget() is not None)
    jump = window.navigator.jump
    assert QApplication.focusWidget() is not jump
    ids = window.frame.review_order
    qtbot.keyClick(QApplication.focusWidget(), Qt.Key.Key_J)
    assert window.model.selected == ids[0]
    qtbot.mouseClick(jump, Qt.MouseButton.LeftButton)
    assert QApplication.focusWidget() is jump
    qtbot.keyClick(jump, Qt.Key.Key_J)
    assert jump.text() == "j" and window.model.selected == ids[0]  # typed, not a command
    qtbot.keyClick(jump, Qt.Key.Key_Escape)
    assert QApplication.focusWidget() is not jump and jump.text() == ""
    qtbot.keyClick(QApplication.focusWidget(), Qt.Key.Key_J)
    assert window.model.selected == ids[1]


def _review_command(dataset: Path, results: Path, *options: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "fusion_core.cli",
        "review",
        str(dataset),
        "--results",
        str(results),
        *options,
    ]


def _offscreen_env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(PROJECT_ROOT), "QT_QPA_PLATFORM": "offscreen"}


@pytest.mark.parametrize("which", ["dataset", "results"])
def test_a_folder_that_does_not_exist_is_refused_on_the_command_line(
    kitti_root, run_dir, tmp_path, which
):
    missing = tmp_path / "nowhere"
    dataset, results = (missing, run_dir) if which == "dataset" else (kitti_root, missing)
    command = _review_command(dataset, results, "--screenshot", str(tmp_path / "shot.png"))
    done = subprocess.run(command, env=_offscreen_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.startswith(f"fusion-review: error: {missing}")
    assert done.stderr.count("\n") == 1 and not (tmp_path / "shot.png").exists()


def test_sigterm_closes_the_window_as_quit_does(kitti_root, run_dir, tmp_path):
    """The review saved and its lock given back, one line, exit status 143."""
    run = Path(shutil.copytree(run_dir, tmp_path / "run"))
    lock = run / "review" / "000008.lock"
    process = subprocess.Popen(
        _review_command(kitti_root, run, "--frame", "8"),
        env=_offscreen_env(),
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not lock.exists() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert lock.exists(), "the window opened the frame's review"
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 128 + signal.SIGTERM, stderr
    assert "Traceback" not in stderr and "terminated" in stderr
    assert not lock.exists()


def _legend_lines(legend: QLabel, width_px: int) -> list[str]:
    """The lines the legend's text is broken into at ``width_px``, in the label's font."""
    document = QTextDocument()
    document.setDefaultFont(legend.font())
    document.setHtml(legend.text())
    document.setTextWidth(width_px)
    document.size()  # laid out
    block, lines = document.begin(), []
    while block.isValid():
        layout = block.layout()
        for k in range(layout.lineCount()):
            line = layout.lineAt(k)
            lines.append(block.text()[line.textStart() : line.textStart() + line.textLength()])
        block = block.next()
    return lines


def test_the_window_shows_a_legend_of_the_role_colours(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    legend = window.legend
    assert legend.isVisible()
    for b, g, r in ROLE_COLOURS.values():
        assert f"#{r:02x}{g:02x}{b:02x}" in legend.text()
    # at any width its longest entry fits in, a line breaks between entries (each starts with
    # its swatch), never inside a name
    for width in range(320, max(legend.width(), 1200), 20):
        lines = _legend_lines(legend, width)
        assert all(line.lstrip()[0] in "\u25a0\u2504" for line in lines), (width, lines)
        shown = " ".join(lines).replace("\xa0", " ").replace("\u2011", "-")
        assert all(role in shown for role in ROLE_COLOURS), (width, lines)


def test_the_frame_list_shows_each_state_whole_in_the_narrowest_window(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    window.resize(window.minimumSizeHint())  # the splitter gives the list no more than it must
    settle(qtbot, window)
    tree = window.navigator.tree
    metrics = tree.fontMetrics()
    for column, longest in enumerate(("000000", "unreadable", "in-progress")):
        assert metrics.horizontalAdvance(longest) < tree.columnWidth(column)
    shown = sum(tree.columnWidth(c) for c in range(tree.columnCount()))
    assert shown <= tree.viewport().width()


def test_a_chosen_dropped_candidate_is_highlighted_in_the_views(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008")
    data = window.frame.data
    proposal = next(c for c in window.frame.dropped if c.stream == "lidar")
    for candidate in (proposal, replace(proposal, stream="camera", index=0)):
        stream = candidate.stream
        plain_camera = window.camera.view.shown_image()
        plain_bev = window.bev.shown_image()
        window.dropped.chosen.emit(candidate)
        settle(qtbot, window)
        layers = {"candidate": (stream, candidate.index), "dimmed": window.frame.rejected_ids}
        camera = render_camera(
            data, CameraOptions(mask_colours="object", tag_scale=TAG_SCALE, **layers)
        )
        assert np.array_equal(window.camera.view.shown_image(), camera)
        assert not np.array_equal(camera, plain_camera)
        if stream == "lidar":
            bev = render_bev(data, window.loader.bev_view, BevOptions(**layers))
            assert np.array_equal(window.bev.shown_image(), bev)
            assert not np.array_equal(bev, plain_bev)


def test_with_the_3d_view_off_no_render_process_starts_and_f3_shows_it(qtbot, kitti_root, run_dir):
    window = open_window(qtbot, kitti_root, run_dir, frame_id="000008", scene_3d=False)
    toggle = window.actions["toggle_3d"]
    assert toggle.text() == "3D view: off" and not window.scene3d.isVisible()
    row = matched_row(window)
    click_table_row(qtbot, window, row.object_id)
    window.actions["next_frame"].trigger()
    qtbot.waitUntil(lambda: window.frame.frame_id == "000010", timeout=SETTLE_MS)
    settle(qtbot, window)
    assert window.bev.has_image() and not window.scene3d.view.has_image()
    assert not multiprocessing.active_children()  # no Open3D process started
    qtbot.keyClick(window, Qt.Key.Key_F3)
    assert toggle.text() == "3D view: shown"
    settle(qtbot, window)
    assert window.scene3d.isVisible() and window.scene3d.view.has_image()
    assert window.scene3d.title.text() == "3D — frame 000010"  # the frame shown, not the first
    rendered = window.scene3d.view.shown_image()
    assert rendered.std() > 0  # a scene, not a blank
    qtbot.keyClick(window, Qt.Key.Key_F3)
    assert toggle.text() == "3D view: off" and not window.scene3d.isVisible()
