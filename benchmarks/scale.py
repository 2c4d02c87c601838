"""``fusion-review run`` on the local backend and on Ray, on the same cores.

The run is YOLOv8n-seg 640 live + the weight-free clusters detector (the demo's), on a dataset of
``--frames`` frames made from the shared frames (frame k is shared frame k mod 33, through
symbolic links in a temporary folder). Each backend runs ``--workers`` workers (local: spawned
processes; Ray: actors on a Ray instance the command starts, of ``--workers`` CPUs); each
command is timed whole, Ray's start included. Prints, one figure a line: frames per second of
each backend (median of ``--repeats``) and Ray's over local's (target ≥ 0.85), and the peak
memory of the process tree (the command's process, its workers, Ray's own processes) for each:
the sum of resident set sizes, and of proportional set sizes (shared pages split). Memory must
not grow with the frames: the same, at ``--small`` frames.

    .venv/bin/python benchmarks/scale.py [--frames 300] [--small 100] [--workers 2] [--repeats 1]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import statistics
import tempfile
import time
from pathlib import Path

from report import PeakMemory, linked_kitti

from fusion_core.cli import main as cli
from fusion_core.samples import sample_root

BACKENDS = ("local", "ray")


def timed_run(kitti: Path, out: Path, workers: int, backend: str) -> tuple[float, PeakMemory]:
    """Seconds and peak memory of one ``fusion-review run`` into the new folder ``out``."""
    shared = sample_root()
    args = [
        "run",
        str(kitti),
        "--camera",
        f"yolo:{shared / 'models' / 'yolov8n-seg-640.onnx'}",
        "--lidar",
        "clusters",
        "--config",
        str(Path(__file__).resolve().parents[1] / "resources" / "configs" / "clusters.toml"),
        "--out",
        str(out),
        "--workers",
        str(workers),
        "--backend",
        backend,
    ]
    with PeakMemory() as memory, contextlib.redirect_stderr(io.StringIO()):  # the progress bar
        start = time.perf_counter()
        code = cli(args)
        elapsed = time.perf_counter() - start
    if code:
        raise SystemExit(f"run --backend {backend} failed with status {code}")
    return elapsed, memory


def _largest(runs: list[tuple[float, PeakMemory]]) -> PeakMemory:
    return max((memory for _, memory in runs), key=lambda memory: memory.peak_rss)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--small", type=int, default=100, help="frames of the memory check")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    source = sample_root() / "kitti"
    print(f"load average at the start: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    with tempfile.TemporaryDirectory(prefix="scale-bench-") as tmp:
        tmp = Path(tmp)
        big = linked_kitti(source, tmp / "kitti-big", args.frames)
        runs: dict[str, list[tuple[float, PeakMemory]]] = {b: [] for b in BACKENDS}
        for k in range(args.repeats):  # interleaved: a change of load hits both backends
            for backend in BACKENDS:
                out = tmp / f"out-{backend}-{k}"
                runs[backend].append(timed_run(big, out, args.workers, backend))
        rates = {}
        for backend in BACKENDS:
            elapsed = statistics.median(seconds for seconds, _ in runs[backend])
            rates[backend] = args.frames / elapsed
            print(
                f"run, {backend}, {args.workers} workers, {args.frames} frames: "
                f"{rates[backend]:.2f} frames/s ({elapsed:.1f} s, median of {args.repeats})"
            )
        print(f"Ray over local: {rates['ray'] / rates['local']:.2f}x (target >= 0.85)")
        small = linked_kitti(source, tmp / "kitti-small", args.small)
        for backend in BACKENDS:
            _, memory = timed_run(small, tmp / f"out-{backend}-small", args.workers, backend)
            for count, peak in ((args.small, memory), (args.frames, _largest(runs[backend]))):
                print(
                    f"run, {backend}, {count} frames: peak memory {peak.peak_rss / 2**20:.2f} GB "
                    f"RSS, {peak.peak_pss / 2**20:.2f} GB PSS (process tree)"
                )
    print(f"load average at the end: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
