"""``fusion-review run`` throughput on 100 frames (the shared frames repeated), 1 and 2 workers.

Prints, each on its own line: frames per second of YOLOv8n-seg 640 live + the clusters detector
with ``--workers 1`` and with ``--workers 2`` (start-up included: model loading in each
process), the peak memory of the process tree of each (PSS and RSS summed, as
``benchmarks/report.py`` measures it), and the speed of 2 workers over 1 (target ≥ 1.0: the
workers share the cores, :mod:`fusion_core.cpus`, instead of oversubscribing them).

``--cached``: instead, the 33 shared frames on cached camera detections (``file2d:`` of one
live pass's ``camera/``, not timed), ``--lidar clusters``, ``clusters.toml``, ``--workers 1``
(``make demo``'s setup): the wall and CPU seconds of each of ``--repeat`` runs (``--force``),
and the best — the pipeline without the camera network, what fusion's own cost moves.

    .venv/bin/python benchmarks/run.py [--frames 100] [--workers 1 2]
    .venv/bin/python benchmarks/run.py --cached [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from report import PeakMemory, linked_kitti

from fusion_core.cli import main as cli
from fusion_core.samples import sample_root

CLUSTERS = Path(__file__).resolve().parents[1] / "resources" / "configs" / "clusters.toml"


def cached(shared: Path, model: Path, repeat: int) -> None:
    """The ``--cached`` case: print each run's wall and CPU seconds, then the best."""
    kitti = shared / "kitti"
    setup = ["--lidar", "clusters", "--config", str(CLUSTERS), "--workers", "1"]
    with tempfile.TemporaryDirectory(prefix="run-bench-") as tmp:
        live = Path(tmp) / "live"
        if code := cli(
            ["run", str(kitti), "--camera", f"yolo:{model}", *setup, "--out", str(live)]
        ):
            raise SystemExit(code)
        command = ["run", str(kitti), "--camera", f"file2d:{live / 'camera'}", *setup]
        command += ["--out", str(Path(tmp) / "cached"), "--force"]
        walls, cpus = [], []
        for _ in range(repeat):
            wall, cpu = time.perf_counter(), time.process_time()
            if code := cli(command):
                raise SystemExit(code)
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
            print(
                f"run on cached detections, 33 frames: {walls[-1]:.2f} s wall, {cpus[-1]:.2f} s CPU"
            )
        print(
            f"run on cached detections, 33 frames, best: {min(walls):.2f} s wall, "
            f"{min(cpus):.2f} s CPU"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--cached", action="store_true", help="the cached-detections case")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    shared = sample_root()
    model = shared / "models" / "yolov8n-seg-640.onnx"
    if args.cached:
        cached(shared, model, args.repeat)
        return
    rates = {}
    with tempfile.TemporaryDirectory(prefix="run-bench-") as tmp:
        kitti = linked_kitti(shared / "kitti", Path(tmp) / "kitti", args.frames)
        for workers in args.workers:
            out = Path(tmp) / f"run-{workers}"
            command = ["run", str(kitti), "--camera", f"yolo:{model}", "--lidar", "clusters"]
            command += ["--out", str(out), "--workers", str(workers)]
            with PeakMemory() as memory:
                start = time.perf_counter()
                if code := cli(command):
                    raise SystemExit(code)
                elapsed = time.perf_counter() - start
            rates[workers] = args.frames / elapsed
            print(
                f"run, {workers} workers: {rates[workers]:.2f} frames/s "
                f"({args.frames} frames in {elapsed:.1f} s); peak memory "
                f"{memory.peak_pss / 2**20:.2f} GB PSS, {memory.peak_rss / 2**20:.2f} GB RSS"
            )
    if len(rates) > 1:
        one, *more = args.workers
        for workers in more:
            print(f"run, {workers} workers over {one}: {rates[workers] / rates[one]:.2f}x")


if __name__ == "__main__":
    main()
