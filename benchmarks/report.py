"""Report throughput and memory on 200 frames (the shared frames repeated), 2 workers.

Prints, each on its own line: frames per second with the camera and bird's-eye views
(target ≥ 4), frames per second with the 3D view as well (reported), and the peak memory of
the whole process tree (report process + workers) for each (target ≤ 1.5 GB): the sum of
proportional set sizes (shared library pages split between the processes) and, more
pessimistic, the sum of resident set sizes.

The run folder is made once with ``fusion-review run`` (YOLOv8n-seg 640 live + the weight-free
clusters detector) on the shared frames; frame k of the 200 is shared frame k mod 33, reached
through symbolic links, with its run outputs copied under the new id.

    .venv/bin/python benchmarks/report.py [--frames 200] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import threading
import time
from pathlib import Path

from fusion_core.cli import main as cli
from fusion_core.report import build_report
from fusion_core.runs import RunFolder
from fusion_core.samples import sample_root

KITTI_PARTS = (("image_2", ".png"), ("velodyne", ".bin"), ("calib", ".txt"), ("label_2", ".txt"))


def repeated_dataset(source: Path, run: Path, root: Path, count: int) -> tuple[Path, Path]:
    """A KITTI root and a run folder of ``count`` frames cycling through ``source``'s frames."""
    ids = linked_ids(source, count)
    kitti, results = linked_kitti(source, root / "kitti", count), root / "run"
    run, copy = RunFolder(run), RunFolder.create(results)
    for k, old in enumerate(ids):
        new = f"{k:06d}"
        for path, target in zip(run.written_paths(old), copy.written_paths(new), strict=True):
            text = path.read_text()
            if path.suffix == ".json":
                text = _renamed(json.loads(text), old, new)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(text)
        copy.mark_done(new)
    return kitti, results


def linked_ids(source: Path, count: int) -> list[str]:
    """The ids of ``source``'s frames, cycled to ``count``: frame k is the k-th of them."""
    ids = sorted(p.stem for p in (source / "training" / "velodyne").glob("*.bin"))
    return [ids[k % len(ids)] for k in range(count)]


def linked_kitti(source: Path, kitti: Path, count: int) -> Path:
    """A KITTI root at ``kitti`` of ``count`` frames: frame k (id ``k:06d``) is a symbolic link
    to each file of ``source``'s frame ``linked_ids(source, count)[k]``."""
    for folder, _ in KITTI_PARTS:
        (kitti / "training" / folder).mkdir(parents=True)
    for k, old in enumerate(linked_ids(source, count)):
        for folder, suffix in KITTI_PARTS:
            target = source / "training" / folder / f"{old}{suffix}"
            os.symlink(target, kitti / "training" / folder / f"{k:06d}{suffix}")
    return kitti


def _renamed(document: dict, old: str, new: str) -> str:
    """The JSON of a frame record or COCO file with its frame id changed."""
    if "frame_id" in document:
        document["frame_id"] = new
    if "info" in document and document["info"].get("frame_id") == old:
        document["info"]["frame_id"] = new
    return json.dumps(document)


class PeakMemory:
    """Samples this process and its descendants every ``interval_s``: peak summed PSS and RSS."""

    def __init__(self, interval_s: float = 0.05):
        self.interval_s = interval_s
        self.peak_pss = self.peak_rss = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def _run(self):
        while not self._stop.is_set():
            pss = rss = 0
            for pid in _tree(os.getpid()):
                pss += _kib(pid, "smaps_rollup", "Pss:")
                rss += _kib(pid, "status", "VmRSS:")
            self.peak_pss, self.peak_rss = max(self.peak_pss, pss), max(self.peak_rss, rss)
            self._stop.wait(self.interval_s)


def _tree(root: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parent = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(parent, []).append(int(entry))
    found, todo = [], [root]
    while todo:
        pid = todo.pop()
        found.append(pid)
        todo += children.get(pid, [])
    return found


def _kib(pid: int, name: str, key: str) -> int:
    try:
        for line in Path(f"/proc/{pid}/{name}").read_text().splitlines():
            if line.startswith(key):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def measure(kitti: Path, results: Path, out: Path, workers: int, scene3d: bool):
    with PeakMemory() as memory:
        start = time.perf_counter()
        build_report(
            kitti, results, out, workers=workers, scene3d=scene3d, force=True, progress=False
        )
        elapsed = time.perf_counter() - start
    return elapsed, memory


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    shared = sample_root()
    with tempfile.TemporaryDirectory(prefix="report-bench-") as tmp:
        tmp = Path(tmp)
        code = cli(
            [
                "run",
                str(shared / "kitti"),
                "--camera",
                f"yolo:{shared / 'models' / 'yolov8n-seg-640.onnx'}",
                "--lidar",
                "clusters",
                "--out",
                str(tmp / "run33"),
            ]
        )  # in one process: the run is not what is timed
        if code:
            raise SystemExit(code)
        kitti, results = repeated_dataset(shared / "kitti", tmp / "run33", tmp, args.frames)
        for scene3d, label in ((False, "camera + BEV"), (True, "camera + BEV + 3D")):
            elapsed, memory = measure(kitti, results, tmp / "out", args.workers, scene3d)
            print(
                f"report, {label}, {args.workers} workers: {args.frames / elapsed:.2f} frames/s "
                f"({args.frames} frames in {elapsed:.1f} s)"
            )
            print(
                f"report, {label}: peak memory {memory.peak_pss / 2**20:.2f} GB PSS, "
                f"{memory.peak_rss / 2**20:.2f} GB RSS (process tree)"
            )
            shutil.rmtree(tmp / "out")


if __name__ == "__main__":
    main()
