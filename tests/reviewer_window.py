"""Helpers of the reviewer tests: a run folder made from shared frames, a window opened on it
and waited on until nothing is loading or rendering."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt
from waiting import TIMEOUT_S

from fusion_core.cli import main
from fusion_core.model import Rule
from reviewer.main_window import MainWindow
from reviewer.object_table import ID_ROLE

PROJECT_ROOT = Path(__file__).resolve().parents[1]
FRAMES = ("000008", "000010")
SETTLE_MS = int(TIMEOUT_S * 1000)


def make_run(kitti_root: Path, models_dir: Path, out: Path, *options: str) -> Path:
    """``fusion-review run`` on :data:`FRAMES`: YOLOv8n-seg 320 int8 live + the clusters
    detector, the clusters config (``options`` added, e.g. ``--set``)."""
    status = main(
        [
            "run",
            str(kitti_root),
            "--frames",
            ",".join(FRAMES),
            "--camera",
            f"yolo:{models_dir / 'yolov8n-seg-320-int8.onnx'}",
            "--lidar",
            "clusters",
            "--config",
            str(PROJECT_ROOT / "resources" / "configs" / "clusters.toml"),
            *options,
            "--out",
            str(out),
        ]
    )
    assert status == 0
    return out


def open_window(qtbot, kitti_root: Path, results: Path, **kwargs) -> MainWindow:
    """The window on a run, shown and settled; its 3D view off unless ``scene_3d=True`` (the
    tests of the 3D view and of what every view shows ask for it: the others spare the two
    Open3D processes a window with a 3D view starts and feeds)."""
    kwargs.setdefault("scene_3d", False)
    window = MainWindow(kitti_root, results, **kwargs)
    qtbot.addWidget(window)
    window.show()
    qtbot.waitUntil(window.is_settled, timeout=SETTLE_MS)
    return window


def settle(qtbot, window: MainWindow) -> None:
    qtbot.wait(10)  # let the requests just made be queued
    qtbot.waitUntil(window.is_settled, timeout=SETTLE_MS)


def matched_row(window: MainWindow):
    """A matched object of the open frame (its row) with its provenance."""
    rows = [r for r in window.frame.rows if r.rule == Rule.MATCHED.value]
    assert rows, "the scenario needs a matched pair"
    return rows[len(rows) // 2]


def click_table_row(qtbot, window: MainWindow, object_id: int) -> None:
    view = window.table.view
    for row in range(window.table.proxy.rowCount()):
        index = window.table.proxy.index(row, 0)
        if index.data(ID_ROLE) == object_id:
            qtbot.mouseClick(
                view.viewport(), Qt.MouseButton.LeftButton, pos=view.visualRect(index).center()
            )
            return
    raise AssertionError(f"object {object_id} is not in the table")
