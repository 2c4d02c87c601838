"""Settings x frames per second: deciding a run again from its records vs rerunning fusion.

Run: ``.venv/bin/python benchmarks/whatif.py [--run DIR] [--settings N]``. Untimed setup: the 33
shared frames fused (YOLOv8n-seg-640 + clusters, ``clusters.toml``, as ``make demo``) into a
temporary run folder, unless ``--run`` names one. Then, in this one process:

* *re-decide*: per frame, its record and camera masks read and the frame decided again
  (:mod:`fusion_core.whatif.redecide`) under each of N settings (a grid of match distances,
  override thresholds and the rescue switch);
* *rerun fusion*: per frame, its cached detections (the run's ``camera/`` and LiDAR boxes)
  read and :func:`fusion_core.fusion.fuse` run under the first two of those settings.

Prints settings x frames per second of each (wall clock) and their ratio (target >= 20).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
from pathlib import Path

from fusion_core.cli import main as cli
from fusion_core.config import RESOURCES
from fusion_core.fusion import fuse
from fusion_core.runs import RunFolder
from fusion_core.samples import sample_root
from fusion_core.whatif.redecide import RecordedRun
from fusion_core.whatif.sweep import Sweep, grid

SWEEPS = (
    "matching.match_distance_m=1:3.5:0.5",
    "decisions.override_min_score=0.4,0.6,0.8",
    "decisions.rescue=true,false",
)
RERUN_SETTINGS = 2


def fused_run(out: Path) -> Path:
    root = sample_root()
    arguments = ["run", str(root / "kitti"), "--lidar", "clusters", "--out", str(out)]
    arguments += ["--camera", f"yolo:{root / 'models' / 'yolov8n-seg-640.onnx'}"]
    arguments += ["--config", str(RESOURCES / "configs" / "clusters.toml")]
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert cli(arguments) == 0
    return out


def redecide_rates(run: RecordedRun, frame_ids: list[str], configs: list) -> tuple[float, float]:
    """Settings x frames per second of wall and of this process's CPU time."""
    start, start_cpu = time.perf_counter(), time.process_time()
    for frame_id in frame_ids:
        run.decide(frame_id, configs)
    return _rates(len(configs) * len(frame_ids), start, start_cpu)


def rerun_rates(run: RecordedRun, frame_ids: list[str], configs: list) -> tuple[float, float]:
    start, start_cpu = time.perf_counter(), time.process_time()
    for frame_id in frame_ids:
        frame = run.dataset.frame(frame_id)
        detections = run.folder.read_camera(frame)
        lidar = run.folder.read_record(frame_id).lidar
        for config in configs:
            fuse(frame, detections, lidar, config)
    return _rates(len(configs) * len(frame_ids), start, start_cpu)


def _rates(count: int, start: float, start_cpu: float) -> tuple[float, float]:
    return count / (time.perf_counter() - start), count / (time.process_time() - start_cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", type=Path, help="a run folder to use (default: made here)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="whatif-bench-") as tmp:
        run = RecordedRun(RunFolder(args.run or fused_run(Path(tmp) / "run")))
        frame_ids = run.folder.frame_ids()
        configs = [s.config for s in grid(run.config, [Sweep.parse(s) for s in SWEEPS])]
        redecide = redecide_rates(run, frame_ids, configs)
        rerun = rerun_rates(run, frame_ids, configs[:RERUN_SETTINGS])
    for name, (wall, cpu), settings in (
        ("re-decide", redecide, len(configs)),
        ("rerun fusion", rerun, RERUN_SETTINGS),
    ):
        print(
            f"{name}: {wall:.2f} settings x frames/s wall, {cpu:.2f} CPU "
            f"({settings} settings x {len(frame_ids)} frames)"
        )
    print(
        f"re-deciding is {redecide[0] / rerun[0]:.0f}x faster wall, "
        f"{redecide[1] / rerun[1]:.0f}x CPU (target >= 20x)"
    )


if __name__ == "__main__":
    main()
