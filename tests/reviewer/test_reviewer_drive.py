"""Stepping through a drive in the reviewer window, on a sequence run (0001 frames 31–50): the
3D camera following the ego vehicle, or fixed in the world; playback."""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Callable
from functools import cached_property
from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import Qt, QTimer
from reviewer_window import SETTLE_MS, open_window, settle
from waiting import TIMEOUT_S

from fusion_core.render import BevOptions, CameraOptions, Layers, render_bev, render_camera
from reviewer import box_sides, explain, frame_source, loader, main_window, playback, track_view
from reviewer.decision_panel import DecisionPanel
from reviewer.main_window import MainWindow
from reviewer.object_table import HEADERS


def drive_window(qtbot, sequence_run, dataset_root: Path, tmp_path, scene_3d: bool):
    run = Path(shutil.copytree(sequence_run, tmp_path / "run"))
    return open_window(
        qtbot, dataset_root, run, frame_id="35", annotator="tester", scene_3d=scene_3d
    )


@pytest.fixture
def window(qtbot, sequence_run, tracking_dataset, tmp_path):
    """A window on frame 35 of the drive, its 3D view off."""
    return drive_window(qtbot, sequence_run, tracking_dataset.root, tmp_path, scene_3d=False)


@pytest.fixture
def window_3d(qtbot, sequence_run, tracking_dataset, tmp_path):
    """The same with its 3D view."""
    return drive_window(qtbot, sequence_run, tracking_dataset.root, tmp_path, scene_3d=True)


def calls_recorded(monkeypatch, owner, name: str, what: Callable) -> list:
    """``owner.name`` (a function of a module, or of a class) made to record ``what`` of the
    arguments of each call, then to make it: the list it records into."""
    calls, original = [], getattr(owner, name)

    def recording(*args, **kwargs):
        calls.append(what(*args, **kwargs))
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, recording)
    return calls


def calls_recorded_cached(monkeypatch, owner, name: str, what: Callable) -> list:
    """:func:`calls_recorded` of a cached property ``owner.name``: ``what`` of each time it is
    computed."""
    calls, original = [], getattr(owner, name).func

    def recording(instance):
        calls.append(what(instance))
        return original(instance)

    made = cached_property(recording)
    made.__set_name__(owner, name)
    monkeypatch.setattr(owner, name, made)
    return calls


def in_window_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def camera_frame(data, _options) -> str:
    """The frame id of a camera view drawn (``render_camera``'s arguments)."""
    return data.frame.frame_id


def next_frame(qtbot, window, frame_id: str) -> None:
    window.actions["next_frame"].trigger()
    qtbot.waitUntil(lambda: window.frame.frame_id == frame_id, timeout=60_000)
    settle(qtbot, window)


def drawn_now(window) -> tuple[np.ndarray, np.ndarray]:
    """The camera and bird's-eye views of the frame shown, drawn afresh from its labels as they
    stand with the model's selection."""
    frame = window.frame
    shown = dict(selected=window.model.selected, dimmed=frame.rejected_ids)
    camera = Layers().options(
        CameraOptions, mask_colours="object", tag_scale=loader.TAG_SCALE, **shown
    )
    bev = render_bev(frame.data, window.loader.bev_view, BevOptions(**shown))
    return render_camera(frame.data, camera), bev


def in_world(window) -> np.ndarray:
    """(2, 3) the 3D camera's eye and target in the drive's world frame."""
    view = window.scene3d.camera.viewpoint()
    points = np.array([[*view.eye_m, 1.0], [*view.target_m, 1.0]])
    return (points @ window.frame.world_from_rect.T)[:, :3]


def test_the_3d_camera_stays_put_in_the_world_unless_it_follows_the_ego(qtbot, window_3d):
    window = window_3d
    follow = window.actions["follow_ego"]
    assert follow.text() == "3D camera: follows the ego vehicle"  # as it starts
    follow.trigger()
    assert follow.text() == "3D camera: fixed in the world"
    before, world = window.scene3d.camera, in_world(window)
    next_frame(qtbot, window, "000036")
    assert window.scene3d.camera != before  # moved in the frame's rect ...
    assert in_world(window) == pytest.approx(world, abs=1e-6)  # ... to stay where it was
    follow.trigger()
    assert follow.text() == "3D camera: follows the ego vehicle"
    before, world = window.scene3d.camera, in_world(window)
    next_frame(qtbot, window, "000037")
    assert window.scene3d.camera == before  # the same place relative to the ego vehicle
    assert np.linalg.norm(in_world(window) - world, axis=1).min() > 0.1  # which drove on


def test_play_steps_through_the_drive_to_its_end_and_another_frame_asked_for_pauses(
    qtbot, window, monkeypatch
):
    monkeypatch.setattr(playback, "MAX_WAIT_MS", SETTLE_MS)  # each step waits for its frame
    window.open_frame("000046")
    qtbot.waitUntil(lambda: window.frame.frame_id == "000046", timeout=60_000)
    settle(qtbot, window)
    shown: list[tuple[str, float]] = []
    window.views_shown.connect(lambda frame_id: shown.append((frame_id, time.perf_counter())))
    prepared = window.loader.prepared_opens
    window.actions["play"].trigger()
    assert window.playback.playing
    qtbot.waitUntil(lambda: not window.playback.playing, timeout=60_000)
    assert window.frame.frame_id == "000050"  # the run's last frame: it stopped there
    assert [frame_id for frame_id, _ in shown] == ["000047", "000048", "000049", "000050"]
    assert len(window.playback.step_ms) == 4
    assert window.loader.prepared_opens - prepared == 4  # each step waited for its frame prepared
    asked = [at - ms / 1e3 for (_, at), ms in zip(shown, window.playback.step_ms, strict=True)]
    # never ahead of the drive's 10 Hz clock (1 ms: the timer's resolution)
    assert (np.subtract(asked, asked[0]) >= 0.1 * np.arange(len(asked)) - 0.001).all()
    window.actions["play"].trigger()  # at the last frame: from the first
    qtbot.waitUntil(lambda: window.frame.frame_id == "000031", timeout=60_000)
    window.actions["next_frame"].trigger()  # another frame asked for: pause
    assert not window.playback.playing


def test_the_timeline_steps_to_a_frame_prepared_with_the_tracks_object_selected(
    qtbot, window, monkeypatch
):
    track3 = window.tracks.timeline.row(3)
    window.tracks.go_to("000035", 3)
    settle(qtbot, window)
    qtbot.waitUntil(lambda: window.loader.is_prepared("000036"), timeout=SETTLE_MS)
    drawn = calls_recorded(monkeypatch, loader, "render_camera", camera_frame)
    opened = window.loader.prepared_opens
    qtbot.keyClick(window.tracks.strip, Qt.Key.Key_Right)
    qtbot.waitUntil(lambda: window.frame.frame_id == "000036", timeout=SETTLE_MS)
    settle(qtbot, window)
    assert window.model.selected == track3.labels["000036"]
    assert window.loader.prepared_opens == opened + 1
    assert "000036" not in drawn  # its views were drawn, with the object selected, beforehand


def test_a_replay_shows_each_frame_kept_with_its_tracks_object_and_3d_previews_while_playing(
    qtbot, window_3d, monkeypatch
):
    window = window_3d
    monkeypatch.setattr(playback, "MAX_WAIT_MS", SETTLE_MS)  # each step waits for its frame
    track3 = window.tracks.timeline.row(3)
    window.tracks.go_to("000046", 3)
    settle(qtbot, window)  # the drive's frames prepared around it meanwhile
    read = calls_recorded(
        monkeypatch, frame_source.FrameSource, "assemble", lambda _source, frame, *_: frame.frame_id
    )
    drawn = calls_recorded(monkeypatch, loader, "render_camera", camera_frame)
    builds = calls_recorded(
        monkeypatch,
        loader.FrameLoader,
        "build_scene",
        lambda _loader, _frame, _options, full=True: (window.playback.playing, full),
    )
    shown, scenes = [], []

    def views_shown(frame_id: str) -> None:
        camera, bev = drawn_now(window)
        same = np.array_equal(window.camera.view.shown_image(), camera) and np.array_equal(
            window.bev.shown_image(), bev
        )
        shown.append((frame_id, window.frame.frame_id, window.model.selected, same))

    window.views_shown.connect(views_shown)
    window.scene3d.image_shown.connect(
        lambda coarse: scenes.append((window.playback.playing, coarse))
    )
    window.actions["play"].trigger()
    qtbot.waitUntil(lambda: not window.playback.playing, timeout=SETTLE_MS)
    settle(qtbot, window)
    frames = ["000047", "000048", "000049", "000050"]
    assert shown == [(f, f, track3.labels[f], True) for f in frames]  # its boxes, its selection
    assert read == [] and drawn == []  # each frame as prepared: nothing read or drawn again
    # while playing each scene is built decimated only, and only previews are shown (a loaded
    # machine may show none before the drive ends: the renders come when the cores allow)
    assert {full for playing, full in builds if playing} == {False}
    assert {coarse for playing, coarse in scenes if playing} <= {True}
    assert scenes[-1] == (False, False)  # the full render once it stopped
    window.tracks.go_to("000048", 3)  # a step back: the frame as kept
    settle(qtbot, window)
    assert read == [] and drawn == []
    assert np.array_equal(window.bev.shown_image(), drawn_now(window)[1])


def test_while_a_drive_plays_the_details_wait_and_the_tracks_follow_then_every_panel_is_current(
    qtbot, window, monkeypatch
):
    """While a drive plays, the side views and the decision panel (the slowest panels to fill)
    say they wait and are not filled, and the timeline is not made again (no label changed);
    each frame shown has its own rows in the table, its column marked in the timeline and its
    trail. Once the drive stops, every panel shows the frame it stopped on."""
    monkeypatch.setattr(playback, "MAX_WAIT_MS", SETTLE_MS)  # each step waits for its frame
    track3 = window.tracks.timeline.row(3)
    window.tracks.go_to("000046", 3)
    settle(qtbot, window)
    playing = window.playback
    projected = calls_recorded(monkeypatch, box_sides, "project", lambda *_: playing.playing)
    timelines = calls_recorded(monkeypatch, track_view.TrackTimeline, "of", lambda *_: True)
    rows_counted_by_window = calls_recorded_cached(
        monkeypatch, frame_source.LoadedFrame, "rows", lambda _frame: in_window_thread()
    )
    shown = []

    def views_shown(frame_id: str) -> None:
        table = window.table.model
        here = window.source.frame_ids.index(frame_id)
        shown.append(
            (
                frame_id,
                [table.row_data(k).object_id for k in range(table.rowCount())],
                window.tracks.strip.current,
                [offset for offset, _ in window.tracks.trail.footprints],
                window.sides.side.shown_box(),
                window.decision.text_shown(),
            )
        )
        assert [offset + here for offset, _ in window.tracks.trail.footprints] == [
            k for k in range(len(window.source.frame_ids)) if k != here
        ]  # track 3 holds all 20 frames: its trail, the 19 others, as seen from this one

    window.views_shown.connect(views_shown)
    window.actions["play"].trigger()
    qtbot.waitUntil(lambda: not playing.playing, timeout=SETTLE_MS)
    settle(qtbot, window)
    frames = ["000047", "000048", "000049", "000050"]
    assert [step[0] for step in shown] == frames
    assert True not in rows_counted_by_window  # the table's rows: counted on the workers
    for frame_id, rows, current, _trail, side_box, decision in shown:
        assert rows == [r.object_id for r in window.source.load(frame_id).rows]
        assert current == frame_id
        assert side_box is None and decision == main_window.WHILE_PLAYING
    assert True not in projected  # nothing drawn in the side views while it played
    assert timelines == []
    label = window.frame.label(track3.labels["000050"])  # stopped there: every panel on it
    assert window.model.selected == label.label_id
    assert np.array_equal(window.sides.side.shown_box(), label.box.array7[0])
    assert np.array_equal(window.sides.front.shown_box(), label.box.array7[0])
    explained = DecisionPanel()
    explained.show_sections(explain.explain_label(window.frame, label))
    assert window.decision.text_shown() == explained.text_shown()


def lint_shown(window, object_id: int) -> str:
    """The object table's lint column for ``object_id``, as the window shows it."""
    model, column = window.table.model, HEADERS.index("lint")
    row = next(k for k in range(model.rowCount()) if model.row_data(k).object_id == object_id)
    return model.index(row, column).data(Qt.ItemDataRole.DisplayRole)


def playing_window(qtbot, dataset_root: Path, run: Path) -> MainWindow:
    """A window on frame 35 that prepares frames as while a drive plays (the frames onwards,
    unlinted) from its start."""
    window = MainWindow(dataset_root, run, frame_id="35", annotator="tester", scene_3d=False)
    qtbot.addWidget(window)
    window.show()
    window.loader.onwards_only = True
    return window


def test_a_frame_shown_before_its_lint_shows_the_lint_of_its_labels_as_they_stand(
    qtbot, sequence_run, tracking_dataset, tmp_path, monkeypatch
):
    """While a drive plays the frames onwards are prepared unlinted, and the frame it stops on
    is linted then: its table says so until the lint comes. A correction made meanwhile is
    linted with it, and the late lint of the labels before it is shown nowhere: not in the
    window, not when the frame is opened again."""
    run = Path(shutil.copytree(sequence_run, tmp_path / "run"))
    entered, release = threading.Event(), threading.Event()
    completed = frame_source.FrameSource.completed

    def held(source, frame):  # the lint of a frame shown unlinted, held back until released
        entered.set()
        release.wait(timeout=TIMEOUT_S)
        return completed(source, frame)

    monkeypatch.setattr(frame_source.FrameSource, "completed", held)
    window = playing_window(qtbot, tracking_dataset.root, run)
    qtbot.waitUntil(lambda: window.loader.is_prepared("000036"), timeout=SETTLE_MS)
    window.open_frame("000036")
    qtbot.waitUntil(lambda: window.frame.frame_id == "000036", timeout=SETTLE_MS)
    shown = window.frame
    assert shown.lint is None
    object_id = shown.rows[0].object_id
    assert lint_shown(window, object_id) == frame_source.LINT_PENDING
    window.loader.onwards_only = False  # the drive stops here
    qtbot.waitUntil(entered.is_set, timeout=SETTLE_MS)  # its lint on the way, held
    raised = window.model.review.label(object_id).box.array7[0].copy()
    raised[1] -= 1.0  # 1 m up (rect y points down): off the ground
    with qtbot.waitSignal(window.loader.frame_relabelled, timeout=SETTLE_MS):
        window.review_actions.set_box(object_id, raised)
    corrected = window.frame
    expected = completed(window.source, corrected).lint
    assert corrected.lint == expected
    assert "off-ground" in lint_shown(window, object_id)
    with qtbot.waitSignal(window.loader.frame_completed, timeout=SETTLE_MS) as late:
        release.set()
    assert late.args[0].data is shown.data  # the lint of the labels before the correction ...
    assert window.frame is corrected  # ... not shown
    assert "off-ground" in lint_shown(window, object_id)
    for frame_id in ("000037", "000036"):  # away and back: the frame as kept
        window.open_frame(frame_id)
        qtbot.waitUntil(lambda frame_id=frame_id: window.frame.frame_id == frame_id)
    settle(qtbot, window)
    assert window.frame.lint == expected
    assert "off-ground" in lint_shown(window, object_id)


def test_a_frame_played_unlinted_gets_its_lint_when_the_drive_stops_there(
    qtbot, sequence_run, tracking_dataset, tmp_path
):
    """No lint is made while the drive plays, nor the review's fusion state (for corrections);
    the lint that follows the frame it stops on is the lint its labels get read afresh (and its
    review queue comes with it), and its review is prepared."""
    run = Path(shutil.copytree(sequence_run, tmp_path / "run"))
    window = playing_window(qtbot, tracking_dataset.root, run)
    settle(qtbot, window)  # the frames onwards prepared, unlinted
    assert window.loader.is_prepared("000037")
    window.open_frame("000037")
    qtbot.waitUntil(lambda: window.frame.frame_id == "000037", timeout=SETTLE_MS)
    settle(qtbot, window)
    assert window.frame.lint is None  # none while it plays
    inputs = window.model.review.inputs
    assert "fusion" not in vars(inputs)  # its cached fusion state: not made while it plays
    with qtbot.waitSignal(window.loader.frame_completed, timeout=SETTLE_MS):
        window.loader.onwards_only = False  # the drive stops here
    qtbot.waitUntil(lambda: "fusion" in vars(inputs), timeout=SETTLE_MS)
    fresh = window.source.load("000037")  # no review yet: the labels are the fusion's
    assert window.frame.lint == fresh.lint and window.frame.queue == fresh.queue
    assert {f.rule.value for f in fresh.lint} >= {"off-ground", "size-changes"}  # and temporal
    assert all(not row.lint_pending for row in window.frame.rows)


def test_a_step_shown_late_does_not_delay_the_steps_after_it(qtbot):
    frames, asked = ["a", "b", "c", "d", "e"], []
    shown_after_ms = {"b": 280}  # b's views drawn 80 ms after c was due
    current = [frames[0]]
    player: playback.Playback

    def open_frame(frame_id: str) -> None:
        asked.append(time.perf_counter())
        current[0] = frame_id
        delay = shown_after_ms.get(frame_id, 0)
        QTimer.singleShot(delay, lambda: player.shown(frame_id))

    player = playback.Playback(
        lambda: frames, lambda: current[0], open_frame, lambda _id: True, period_s=0.2
    )
    player.toggle()
    qtbot.waitUntil(lambda: not player.playing, timeout=SETTLE_MS)
    # b asked at 0, c at 0.28 (b's views late), d and e on the beat again at 0.4 and 0.6
    assert len(asked) == 4
    assert asked[-1] - asked[0] < 0.64  # 0.28 + 2 × 0.2 = 0.68 had the lateness carried on
