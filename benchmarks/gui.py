"""The reviewer's responsiveness on real scans: frame switch, selection and 3D orbit.

Offscreen by default; ``--maximised`` shows a real window maximised (run it on an X server,
e.g. Xvfb with a window manager, with ``QT_QPA_PLATFORM=xcb``). Prints, each on its own line,
the median and the longest (wall ms):

* the switch to the next frame, then to the previous one: from asking for it to its camera and
  bird's-eye views drawn (its review opened, the frame and its views prepared in the background
  while the one before was shown; how many came from what was prepared), and this process's
  median CPU time;
* a selection (each object of a frame in turn): to the camera and bird's-eye views drawn, to
  the 3D view's first image of it (decimated cloud), and to its full image;
* the 3D update while orbiting: a left-drag on the 3D view, one mouse move every 16 ms, from a
  render's request (decimated cloud) to its image in the view, and the frames a second that
  makes; the full 3D render when the drag ends;
* the window's size and the machine's load average, as other jobs share its cores.

The run is made once with ``fusion-review run`` (YOLOv8n-seg 320 int8 live + the clusters
detector) on the first ``--frames`` shared frames, in a temporary folder (``--run DIR``: reuse
or make it there).

``--drive`` measures a drive instead: a sequence run of tracking 0001 frames 31–50 (YOLOv8n-seg
640 live + PointRCNN's boxes, ``pointrcnn.toml``; its sequence pass done), the longest track
selected so that its trail is drawn in the bird's-eye view and the timeline marks the frame:

* playback pressed as soon as the window shows the first frame (a window of its own, closed
  after: nothing prepared behind the first frame yet), as for the playback below, and how long
  after the window opened its first frame was shown;
* how long after the window opened the drive's frames are prepared behind the first one;
* playback (Play, at the drive's 10 Hz or as fast as frames are ready) from the first frame to
  the last: each step's wall ms from asking for the frame to its camera and bird's-eye views
  drawn (the 3D view follows as it can), how many steps opened a prepared frame, and the frames
  a second it made; then the drive played again;
* the timeline scrubbed with its → key, a frame at a time, each once the one before is drawn.

``--panels`` (with ``--drive``) also splits the window thread's CPU of the first play by panel:
the calls that fill each panel and its paint events, each without the calls and events within
it (the rest: the window's other work, its loader's answers among it); timing every event costs
the window a few ms a frame more.

    .venv/bin/python benchmarks/gui.py [--frames 8] [--switches 16] [--run DIR] [--maximised]
    .venv/bin/python benchmarks/gui.py --drive [--run DIR] [--maximised] [--panels]
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

from PySide6.QtCore import QEvent, QEventLoop, QObject, QPointF, Qt, QTimer  # noqa: E402
from PySide6.QtGui import QMouseEvent  # noqa: E402
from PySide6.QtTest import QTest  # noqa: E402
from PySide6.QtWidgets import QApplication  # noqa: E402

from fusion_core.cli import main as cli  # noqa: E402
from fusion_core.kitti import KittiDataset  # noqa: E402
from fusion_core.samples import sample_root  # noqa: E402
from reviewer.bev_editor import BevEditor  # noqa: E402
from reviewer.camera_panel import CameraPanel  # noqa: E402
from reviewer.decision_panel import DecisionPanel  # noqa: E402
from reviewer.main_window import MainWindow  # noqa: E402
from reviewer.navigator import FrameNavigator  # noqa: E402
from reviewer.object_table import ObjectTable  # noqa: E402
from reviewer.scene3d_panel import Scene3DPanel  # noqa: E402
from reviewer.side_views import BoxSidePanel  # noqa: E402
from reviewer.timeline import TimelineStrip, TrackPanel  # noqa: E402
from reviewer.track_actions import TrackActions  # noqa: E402

PROJECT_ROOT = Path(__file__).resolve().parents[1]
DRAG_STEP_MS, DRAG_MOVES, DRAG_STEP_PX = 16, 120, 4
#: ``--panels``: each panel by its widgets (a widget painted counts for the panel it lies in) and
#: the calls that fill it
PANEL_WIDGETS = {
    ObjectTable: "object table",
    TimelineStrip: "timeline and trail",
    TrackPanel: "timeline and trail",
    BevEditor: "bird's-eye view",
    CameraPanel: "camera view",
    BoxSidePanel: "side views",
    DecisionPanel: "decision panel",
    Scene3DPanel: "3D view",
    FrameNavigator: "frame list",
}
PANEL_CALLS = {
    "object table": ((ObjectTable, "set_rows"), (ObjectTable, "select")),
    "timeline and trail": ((TrackActions, "_model_changed"),),
    "bird's-eye view": ((BevEditor, "show_frame"), (BevEditor, "show_image")),
    "camera view": ((CameraPanel, "show_frame"), (CameraPanel, "show_image")),
    "side views": ((BoxSidePanel, "show_box"),),
    "decision panel": ((DecisionPanel, "show_sections"),),
    "3D view": ((Scene3DPanel, "show_frame"),),
    "actions (menus, toolbars)": ((MainWindow, "_update_actions"),),
}


class PanelClock:
    """The window thread's CPU ms by panel while :attr:`on`: each call or event timed under a
    name, without the timed calls and events within it."""

    def __init__(self):
        self.on = False
        self.ms: Counter[str] = Counter()
        self._within: list[float] = []  # the CPU s of what ran within each call or event open

    def timed(self, name: str, run):
        if not self.on or threading.current_thread() is not threading.main_thread():
            return run()
        start = time.thread_time()
        self._within.append(0.0)
        try:
            return run()
        finally:
            spent = time.thread_time() - start
            self.ms[name] += 1e3 * (spent - self._within.pop())
            if self._within:
                self._within[-1] += spent

    def time_panels(self) -> None:
        """Time :data:`PANEL_CALLS` (every window made from now on)."""
        for name, calls in PANEL_CALLS.items():
            for owner, method_name in calls:
                setattr(owner, method_name, self._timing(name, getattr(owner, method_name)))

    def _timing(self, name: str, method):
        @functools.wraps(method)
        def timed(*args, **kwargs):
            return self.timed(name, lambda: method(*args, **kwargs))

        return timed


class TimedApplication(QApplication):
    """The application, its events timed by :attr:`clock`: a paint under its panel's name, any
    other as the rest of the window's work."""

    clock = PanelClock()

    def notify(self, receiver: QObject, event: QEvent) -> bool:
        name = "the rest"
        if event.type() == QEvent.Type.Paint:
            name = next(
                (PANEL_WIDGETS[type(w)] for w in _lineage(receiver) if type(w) in PANEL_WIDGETS),
                "the rest",
            )
        return self.clock.timed(name, lambda: QApplication.notify(self, receiver, event))


def _lineage(widget: QObject):
    """``widget`` and its parents."""
    while widget is not None:
        yield widget
        widget = widget.parent()


def fuse(dataset: Path, out: Path, frames: str, camera: str, lidar: str, config: str) -> None:
    """``fusion-review run`` of ``frames`` into ``out`` (a run already there is reused)."""
    if (out / "run.json").is_file():
        return
    config_path = PROJECT_ROOT / "resources" / "configs" / config
    args = ["run", str(dataset), "--frames", frames, "--camera", camera, "--lidar", lidar]
    status = cli([*args, "--config", str(config_path), "--out", str(out)])
    if status != 0:
        raise SystemExit(f"fusion-review run failed ({status})")


def make_run(kitti: Path, out: Path, frames: int) -> None:
    ids = ",".join(KittiDataset(kitti).frame_ids[:frames])
    model = sample_root() / "models" / "yolov8n-seg-320-int8.onnx"
    fuse(kitti, out, ids, f"yolo:{model}", "clusters", "clusters.toml")


def make_drive_run(tracking: Path, out: Path) -> None:
    model = sample_root() / "models" / "yolov8n-seg-640.onnx"
    pointrcnn = f"file3d:tracking={tracking / 'detections' / 'pointrcnn'}"
    fuse(tracking, out, "31-50", f"yolo:{model}", pointrcnn, "pointrcnn.toml")


def wait_for(signal, timeout_ms: int = 120_000) -> None:
    loop = QEventLoop()
    signal.connect(loop.quit)
    QTimer.singleShot(timeout_ms, loop.quit)
    loop.exec()
    signal.disconnect(loop.quit)


def settle(window: MainWindow) -> None:
    while not window.is_settled():
        wait_for(window.settled)


def frame_switches(
    window: MainWindow, frame_ids: list[str], switches: int, step: int = 1
) -> tuple[list, list]:
    """Wall and CPU ms of each switch to the next frame (``step`` -1: the previous), each after
    the last has settled (the adjacent frames prepared meanwhile, as while the annotator
    looks)."""
    wall, cpu = [], []
    start_at = frame_ids.index(window.frame.frame_id)
    for k in range(switches):
        frame_id = frame_ids[(start_at + step * (k + 1)) % len(frame_ids)]
        shown: list[str] = []
        window.views_shown.connect(shown.append)
        start, start_cpu = time.perf_counter(), time.process_time()
        window.open_frame(frame_id)
        while frame_id not in shown:
            QApplication.processEvents(QEventLoop.ProcessEventsFlag.WaitForMoreEvents)
        wall.append(1e3 * (time.perf_counter() - start))
        cpu.append(1e3 * (time.process_time() - start_cpu))
        window.views_shown.disconnect(shown.append)
        settle(window)
    return wall, cpu


def selections(window: MainWindow, count: int) -> dict[str, list[float]]:
    """Wall ms of ``count`` selections, each object of a frame in turn (then of the next
    frame, and round the frames again until there are ``count``): to its camera and bird's-eye
    views drawn, to its 3D view's first image (decimated) and to its full one."""
    times: dict[str, list[float]] = {"views": [], "3D first": [], "3D full": []}
    frame_ids = window.source.frame_ids
    start = frame_ids.index(window.frame.frame_id)
    for frame_id in (frame_ids[start:] + frame_ids[:start]) * count:  # round again if need be
        if window.frame.frame_id != frame_id:
            window.open_frame(frame_id)
            while window.frame.frame_id != frame_id or not window.is_settled():
                wait_for(window.settled)
        for row in window.frame.rows[: count - len(times["views"])]:
            shown: list = []
            window.views_shown.connect(shown.append)
            window.scene3d.image_shown.connect(shown.append)
            start = time.perf_counter()
            window.model.select(row.object_id)
            for stage, wanted in (("views", 1), ("3D first", 2)):
                while len(shown) < wanted:
                    QApplication.processEvents(QEventLoop.ProcessEventsFlag.WaitForMoreEvents)
                times[stage].append(1e3 * (time.perf_counter() - start))
            window.views_shown.disconnect(shown.append)
            window.scene3d.image_shown.disconnect(shown.append)
            settle(window)
            times["3D full"].append(1e3 * (time.perf_counter() - start))
        if len(times["views"]) == count:
            break
    return times


def select_longest_track(window: MainWindow, frame_id: str) -> int:
    """Show ``frame_id`` with the run's longest track selected (its trail drawn); its id."""
    rows = window.tracks.timeline.rows
    if not rows:
        raise SystemExit(f"{window.source.results}: no tracks to play along")
    track = max(rows, key=lambda row: len(row.frames))
    window.tracks.go_to(frame_id, track.track_id)
    while window.frame.frame_id != frame_id or not window.is_settled():
        wait_for(window.settled)
    window.tracks.go_to(frame_id, track.track_id)  # its label there selected
    settle(window)
    return track.track_id


@dataclass(frozen=True)
class Played:
    """A drive played: each step's wall ms, how many opened a prepared frame, the frames a
    second (from the first frame played drawn to the last) and this process's CPU ms a frame
    (the 3D view's processes not counted)."""

    steps: list[float]
    prepared: int
    rate: float
    cpu_ms: float

    def __str__(self) -> str:
        return (
            f"({len(self.steps)} steps, {self.prepared} prepared): {spread(self.steps)} per "
            f"frame, {self.rate:.1f} frames/s, {self.cpu_ms:.0f} ms CPU a frame"
        )


def play(window: MainWindow) -> Played:
    """Play from the frame shown to the last."""
    playback, before = window.playback, window.loader.prepared_opens
    playback.step_ms.clear()
    shown: list[float] = []

    def drawn(_frame_id: str) -> None:
        shown.append(time.perf_counter())

    window.views_shown.connect(drawn)
    start_cpu = time.process_time()
    window.actions["play"].trigger()
    while playback.playing:
        QApplication.processEvents(QEventLoop.ProcessEventsFlag.WaitForMoreEvents)
    cpu_ms = 1e3 * (time.process_time() - start_cpu) / len(shown)
    window.views_shown.disconnect(drawn)
    rate = (len(shown) - 1) / (shown[-1] - shown[0])
    return Played(list(playback.step_ms), window.loader.prepared_opens - before, rate, cpu_ms)


def scrub(window: MainWindow) -> tuple[list[float], int]:
    """The timeline's → key from the frame shown to the last, each press once the frame before
    is drawn: the wall ms of each to its views drawn, and how many opened a prepared frame."""
    strip, before = window.tracks.strip, window.loader.prepared_opens
    frame_ids = window.source.frame_ids
    wall = []
    for frame_id in frame_ids[frame_ids.index(window.frame.frame_id) + 1 :]:
        shown: list[str] = []
        window.views_shown.connect(shown.append)
        start = time.perf_counter()
        QTest.keyClick(strip, Qt.Key.Key_Right)
        while frame_id not in shown:
            QApplication.processEvents(QEventLoop.ProcessEventsFlag.WaitForMoreEvents)
        wall.append(1e3 * (time.perf_counter() - start))
        window.views_shown.disconnect(shown.append)
        settle(window)
    return wall, window.loader.prepared_opens - before


def cold_play(window: MainWindow, opened_at: float, clock: PanelClock | None = None) -> None:
    """Play pressed as soon as ``window``, opened at ``opened_at``, shows its first frame (the
    longest track selected at once), printed; ``clock``: the window thread's CPU by panel too."""
    first = window.source.frame_ids[0]
    shown: list[str] = []
    window.views_shown.connect(shown.append)
    while first not in shown:
        QApplication.processEvents(QEventLoop.ProcessEventsFlag.WaitForMoreEvents)
    window.views_shown.disconnect(shown.append)
    shown_s = time.perf_counter() - opened_at
    rows = window.tracks.timeline.rows
    track = max(rows, key=lambda row: len(row.frames))
    window.tracks.go_to(first, track.track_id)
    if clock is not None:
        clock.ms.clear()
        clock.on, start_cpu = True, time.thread_time()
    played = play(window)
    print(
        f"cold playback, pressed as the first frame was shown {shown_s:.1f} s after opening, "
        f"track {track.track_id} selected {played}"
    )
    if clock is not None:
        clock.on, frames = False, len(played.steps) + 1
        total = 1e3 * (time.thread_time() - start_cpu) / frames
        parts = ", ".join(f"{name} {ms / frames:.1f}" for name, ms in clock.ms.most_common())
        print(f"cold playback, the window's thread: {total:.0f} ms CPU a frame: {parts}")


def drive(window: MainWindow) -> None:
    """The ``--drive`` measures, printed."""
    first = window.source.frame_ids[0]
    for name in ("playback", "played again"):
        track_id = select_longest_track(window, first)
        print(f"{name}, track {track_id} selected {play(window)}")
    select_longest_track(window, first)
    wall, prepared = scrub(window)
    print(f"timeline scrubbed with → ({len(wall)}, {prepared} prepared): {spread(wall)}")


def spread(values: list[float]) -> str:
    """``median, max`` of wall ms."""
    return f"median {statistics.median(values):.0f} ms, max {max(values):.0f} ms"


def orbit(window: MainWindow) -> tuple[list[float], float]:
    """A left-drag across the 3D view: the ms of each decimated update, then of the full
    render on release."""
    view = window.scene3d.view
    window.scene3d.update_ms.clear()
    centre = QPointF(view.width() / 2, view.height() / 2)

    def send(kind, point, buttons):
        event = QMouseEvent(
            kind, point, point, Qt.MouseButton.LeftButton, buttons, Qt.KeyboardModifier.NoModifier
        )
        QApplication.sendEvent(view, event)

    left = Qt.MouseButton.LeftButton
    send(QMouseEvent.Type.MouseButtonPress, centre, left)
    for k in range(1, DRAG_MOVES + 1):
        send(QMouseEvent.Type.MouseMove, centre + QPointF(DRAG_STEP_PX * k, 0), left)
        deadline = time.perf_counter() + DRAG_STEP_MS / 1e3
        while time.perf_counter() < deadline:
            QApplication.processEvents(QEventLoop.ProcessEventsFlag.AllEvents, DRAG_STEP_MS)
    coarse = list(window.scene3d.update_ms)
    start = time.perf_counter()
    send(
        QMouseEvent.Type.MouseButtonRelease,
        centre + QPointF(DRAG_STEP_PX * DRAG_MOVES, 0),
        Qt.MouseButton.NoButton,
    )
    settle(window)
    return coarse, 1e3 * (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--switches", type=int, default=16)
    parser.add_argument("--selections", type=int, default=8)
    parser.add_argument("--run", type=Path, help="run folder to reuse or make")
    parser.add_argument("--maximised", action="store_true", help="a real window, maximised")
    parser.add_argument("--drive", action="store_true", help="playback of tracking 0001 31–50")
    parser.add_argument("--panels", action="store_true", help="the first play's CPU by panel")
    args = parser.parse_args()
    kitti = sample_root() / ("kitti_tracking" if args.drive else "kitti")
    with tempfile.TemporaryDirectory(prefix="gui-bench-") as scratch:
        run = args.run or Path(scratch) / "run"
        if args.drive:
            make_drive_run(kitti, run)
        else:
            make_run(kitti, run, args.frames)
        clock = TimedApplication.clock if args.panels else None
        if clock is not None:
            clock.time_panels()
        app = QApplication.instance() or (TimedApplication if clock else QApplication)([])
        if args.drive:
            opened_at = time.perf_counter()
            cold = open_window(kitti, run, args.maximised)
            cold_play(cold, opened_at, clock)
            settle(cold)
            cold.close()
            app.processEvents()
        start = time.perf_counter()
        window = open_window(kitti, run, args.maximised)
        settle(window)
        if args.drive:
            print(f"the drive prepared {time.perf_counter() - start:.1f} s after opening")
            drive(window)
            report(window, app)
            return
        frame_ids = window.source.frame_ids
        for name, step in (("next", 1), ("previous", -1)):
            before = window.loader.prepared_opens
            wall, cpu = frame_switches(window, frame_ids, args.switches, step)
            prepared = window.loader.prepared_opens - before
            print(
                f"{name} frame, camera + bird's-eye drawn ({len(wall)}, {prepared} prepared): "
                f"{spread(wall)} wall, median {statistics.median(cpu):.0f} ms CPU"
            )
        for stage, wall in selections(window, args.selections).items():
            print(f"selection, {stage} drawn ({len(wall)}): {spread(wall)}")
        coarse, full_ms = orbit(window)
        print(
            f"3D update while orbiting, decimated cloud ({len(coarse)}): {spread(coarse)}, "
            f"{1e3 / statistics.median(coarse):.1f} frames/s"
        )
        print(f"3D full render on release: {full_ms:.0f} ms")
        report(window, app)


def open_window(kitti: Path, run: Path, maximised: bool) -> MainWindow:
    """The reviewer's window on ``run``, shown (``maximised``: maximised)."""
    window = MainWindow(kitti, run)
    window.showMaximized() if maximised else window.show()
    return window


def report(window: MainWindow, app: QApplication) -> None:
    """The window's size and the machine's load, printed; the window closed."""
    size = window.size()
    print(
        f"window {size.width()} × {size.height()} ({app.platformName()}), 3D render "
        f"{' × '.join(map(str, window.scene3d.render_size_px))}; load average (1 min) at the "
        f"end: {os.getloadavg()[0]:.1f}"
    )
    window.close()
    app.processEvents()


if __name__ == "__main__":
    main()
