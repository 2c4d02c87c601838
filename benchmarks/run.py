"""``fusion-review run`` throughput on 100 frames (the shared frames repeated), 1 and 2 workers.

Prints, each on its own line: frames per second of YOLOv8n-seg 640 live + the clusters detector
with ``--workers 1`` and with ``--workers 2`` (start-up included: model loading in each
process), the peak memory of the process tree of each (PSS and RSS summed, as
``benchmarks/report.py`` measures it), and the speed of 2 workers over 1 (target ≥ 1.0: the
workers share the cores, :mod:`fusion_core.cpus`, instead of oversubscribing them).

    .venv/bin/python benchmarks/run.py [--frames 100] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from report import PeakMemory, linked_kitti

from fusion_core.cli import main as cli
from fusion_core.samples import sample_root


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    shared = sample_root()
    model = shared / "models" / "yolov8n-seg-640.onnx"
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
