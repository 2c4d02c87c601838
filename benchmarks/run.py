"""``fusion-review run`` throughput: live detections on 100 frames, or cached ones on the 33.

Live (the default): frames per second of YOLOv8n-seg 640 live + the clusters detector with
``--workers 1`` and with ``--workers 2`` (start-up included: model loading in each process) on
100 frames (the shared frames repeated), the peak memory of the process tree of each (PSS and
RSS summed, as ``benchmarks/report.py`` measures it), and the speed of 2 workers over 1 (target
≥ 1.0: the workers share the cores, :mod:`fusion_core.cpus`, instead of oversubscribing them).

``--cached``: ``fusion-review run`` of the 33 shared frames on cached camera detections
(``file2d:`` of a run's ``camera/`` folder: ``--camera-dir``, or one made first, untimed, by
YOLOv8n-seg 640 live) with ``--lidar clusters``, ``resources/configs/clusters.toml`` and
``--workers 1`` (``make demo``'s setup: the pipeline without the camera network, what fusion's
own cost moves), as a fresh process each time (start-up and imports included), ``--repeat``
times; the median and the best wall and CPU seconds (user + system, of the process) of each
source tree: this one, and each ``--compare`` tree (another checkout, e.g. a ``git worktree`` of
an older commit), their runs interleaved so that a shared machine's load falls on all alike.

    .venv/bin/python benchmarks/run.py [--frames 100] [--workers 1 2]
    .venv/bin/python benchmarks/run.py --cached [--camera-dir DIR] [--compare TREE] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from report import PeakMemory, linked_kitti

from fusion_core.cli import main as cli
from fusion_core.kitti import KittiDataset
from fusion_core.samples import sample_root

HERE = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--cached", action="store_true", help="the cached-detections case")
    parser.add_argument("--camera-dir", type=Path, help="a run's camera/ folder (--cached)")
    parser.add_argument("--compare", type=Path, nargs="*", default=[], help="other trees")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    if args.cached:
        cached(args.camera_dir, [HERE, *args.compare], args.repeat)
    else:
        live(args.frames, args.workers)


def live(frames: int, workers_counts: list[int]) -> None:
    """Frames per second and peak memory of YOLO live + clusters, per worker count."""
    shared = sample_root()
    model = shared / "models" / "yolov8n-seg-640.onnx"
    rates = {}
    with tempfile.TemporaryDirectory(prefix="run-bench-") as tmp:
        kitti = linked_kitti(shared / "kitti", Path(tmp) / "kitti", frames)
        for workers in workers_counts:
            out = Path(tmp) / f"run-{workers}"
            command = ["run", str(kitti), "--camera", f"yolo:{model}", "--lidar", "clusters"]
            command += ["--out", str(out), "--workers", str(workers)]
            with PeakMemory() as memory:
                start = time.perf_counter()
                if code := cli(command):
                    raise SystemExit(code)
                elapsed = time.perf_counter() - start
            rates[workers] = frames / elapsed
            print(
                f"run, {workers} workers: {rates[workers]:.2f} frames/s "
                f"({frames} frames in {elapsed:.1f} s); peak memory "
                f"{memory.peak_pss / 2**20:.2f} GB PSS, {memory.peak_rss / 2**20:.2f} GB RSS"
            )
    if len(rates) > 1:
        one, *more = workers_counts
        for workers in more:
            print(f"run, {workers} workers over {one}: {rates[workers] / rates[one]:.2f}x")


def cached(camera_dir: Path | None, trees: list[Path], repeats: int) -> None:
    """Median wall and CPU seconds of a run of the 33 frames on cached detections, per tree."""
    kitti = sample_root() / "kitti"
    frames = len(KittiDataset(kitti).frame_ids)
    with tempfile.TemporaryDirectory(prefix="run-bench-cached-") as tmp:
        if camera_dir is None:
            camera_dir = Path(tmp) / "live" / "camera"
            model = sample_root() / "models" / "yolov8n-seg-640.onnx"
            print("# camera detections: YOLOv8n-seg 640 live on the 33 frames (untimed)")
            _run(HERE, kitti, f"yolo:{model}", Path(tmp) / "live")
        times: dict[Path, list[tuple[float, float]]] = {tree: [] for tree in trees}
        for repeat in range(repeats):
            for tree in trees:
                out = Path(tmp) / f"run-{repeat}-{len(times[tree])}-{tree.name}"
                times[tree].append(_run(tree, kitti, f"file2d:{camera_dir.resolve()}", out))
        print(f"# {repeats} runs per tree, interleaved; camera detections {camera_dir}")
        for tree, runs in times.items():
            walls, cpus = [w for w, _ in runs], [c for _, c in runs]
            wall = statistics.median(walls)
            print(
                f"run, {frames} frames, cached detections, 1 worker, {tree}: median {wall:.2f} s "
                f"wall ({frames / wall:.1f} frames/s), {statistics.median(cpus):.2f} s CPU; best "
                f"{min(walls):.2f} s wall, {min(cpus):.2f} s CPU; wall up to {max(walls):.2f} s"
            )


def _run(tree: Path, kitti: Path, camera: str, out: Path) -> tuple[float, float]:
    """Wall and CPU seconds of ``fusion-review run`` with ``tree``'s code, in a new process."""
    command = [sys.executable, "-m", "fusion_core.cli", "run", str(kitti), "--camera", camera]
    command += ["--lidar", "clusters", "--config", "resources/configs/clusters.toml"]
    command += ["--out", str(out), "--workers", "1"]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode:
        raise SystemExit(f"{tree}: run failed ({done.returncode}): {done.stderr[-2000:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return wall, cpu


if __name__ == "__main__":
    main()
