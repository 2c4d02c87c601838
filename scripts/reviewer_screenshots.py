"""The reviewer's screenshots in docs/: the real window on an X server of its own (Xvfb).

* ``docs/reviewer-000134.png``: val frame 000134 (its reduced scan), YOLOv8n-seg 640 live fused
  with the real PointPillars outputs, its first rescued object selected;
* ``docs/reviewer-000008.png``: frame 000008, YOLOv8n-seg 640 live fused with the weight-free
  clusters detector, its first overridden object selected.

Each run is made with ``fusion-review run`` (skipped when already there), then
``fusion-review review ... --frame ID --select OBJECT --screenshot PNG`` draws the window with
``DISPLAY`` on the Xvfb server. The PNGs are then stored with a 256-colour palette
(ordered dithering), which keeps each under 400 KB.

    .venv/bin/python scripts/reviewer_screenshots.py [--data ../shared] [--work out/screenshots]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
SCREEN = "1920x1200x24"


def shots(data: Path) -> list[dict]:
    """What each screenshot shows: the dataset, the run's sources, the frame, the rule whose
    first object is selected."""
    yolo = f"yolo:{data / 'models' / 'yolov8n-seg-640.onnx'}"
    return [
        {
            "name": "000134",
            "dataset": data / "kitti" / "reduced" / "training",
            "run": [
                "--camera",
                yolo,
                "--lidar",
                f"file3d:zhulf0804={data / 'kitti' / 'detections' / 'pointpillars_zhulf0804'}",
            ],
            "rule": "rescued",
        },
        {
            "name": "000008",
            "dataset": data / "kitti",
            "run": [
                "--camera",
                yolo,
                "--lidar",
                "clusters",
                "--config",
                str(PROJECT_ROOT / "resources" / "configs" / "clusters.toml"),
            ],
            "rule": "override-cluster",
        },
    ]


def fusion_review(*args: str, env: dict | None = None) -> None:
    command = [sys.executable, "-m", "fusion_core.cli", *args]
    subprocess.run(command, check=True, cwd=PROJECT_ROOT, env=env)


def first_object(run: Path, frame_id: str, rule: str) -> int:
    record = json.loads((run / "frames" / f"{frame_id}.json").read_text(encoding="utf-8"))
    ids = [o["object_id"] for o in record["objects"] if o["provenance"]["rule"] == rule]
    if not ids:
        raise SystemExit(f"{run}: frame {frame_id} has no {rule} object to select")
    return ids[0]


def start_xvfb() -> tuple[subprocess.Popen, str]:
    """An Xvfb server on a free display number, and that display."""
    if shutil.which("Xvfb") is None:
        raise SystemExit("Xvfb is not installed (Debian: xvfb; `make test` installs it)")
    for number in range(90, 110):
        if not Path(f"/tmp/.X11-unix/X{number}").exists():
            display = f":{number}"
            server = subprocess.Popen(["Xvfb", display, "-screen", "0", SCREEN, "-nolisten", "tcp"])
            for _ in range(50):
                if Path(f"/tmp/.X11-unix/X{number}").exists():
                    return server, display
                time.sleep(0.1)
            server.kill()
    raise SystemExit("no free X display for Xvfb")


def to_palette(path: Path) -> None:
    """Store the PNG with a 256-colour dithered palette, in place."""
    from PySide6.QtCore import Qt
    from PySide6.QtGui import QGuiApplication, QImage

    os.environ["QT_QPA_PLATFORM"] = "offscreen"  # this process has no display of its own
    _ = QGuiApplication.instance() or QGuiApplication(["reviewer_screenshots"])
    image = QImage(str(path)).convertToFormat(
        QImage.Format.Format_Indexed8, Qt.ImageConversionFlag.OrderedDither
    )
    if not image.save(str(path), "PNG", 0):
        raise SystemExit(f"{path}: cannot write it")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=PROJECT_ROOT.parent / "shared")
    parser.add_argument("--work", type=Path, default=PROJECT_ROOT / "out" / "screenshots")
    args = parser.parse_args()
    server, display = start_xvfb()
    try:
        env = {**os.environ, "DISPLAY": display}
        env.pop("QT_QPA_PLATFORM", None)  # the real X11 window, not offscreen
        for shot in shots(args.data.resolve()):
            name, run = shot["name"], args.work.resolve() / f"run-{shot['name']}"
            fusion_review(
                "run", str(shot["dataset"]), "--frames", name, *shot["run"], "--out", str(run)
            )
            png = PROJECT_ROOT / "docs" / f"reviewer-{name}.png"
            select = first_object(run, name, shot["rule"])
            fusion_review(
                "review",
                str(shot["dataset"]),
                "--results",
                str(run),
                "--frame",
                name,
                "--select",
                str(select),
                "--screenshot",
                str(png),
                env=env,
            )
            to_palette(png)
            print(f"{png}: {png.stat().st_size / 1e3:.0f} KB")
    finally:
        server.terminate()
        server.wait()


if __name__ == "__main__":
    main()
