"""``fusion-review run`` on a drive against the same frames laid out as object frames.

A sequence adds work that object frames do not have (the sequence's calib read once, the frame
records' sequence and frame index, the run manifest's sequence; tracks where a run makes them),
and it must be nearly free: frames per second of ``run`` on a sequence at least 0.9× those on
the *same* frames as object frames — a twin of the drive in the object layout
(``training/{image_2,velodyne,calib}/NNNNNN``, symbolic links, each frame's calib the
sequence's), so that the scenes, and the fusion work they make, are identical. Both run the same
setup — camera detections cached from one YOLOv8n-seg 640 pass (``file2d:``, not timed), the
clusters detector and ``clusters.toml``, ``--workers 1`` — best of ``--repeat`` runs each
(``--force``), alternating, timed in CPU seconds of the process. Prints, for tracking
sequence 0001 (20 frames) and odometry sequence 04 (31 frames), frames per CPU second as a
sequence and as object frames, and their ratio.

    .venv/bin/python benchmarks/sequence.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from fusion_core.cli import main as cli
from fusion_core.kitti import KittiDataset
from fusion_core.samples import sample_root

PROJECT_ROOT = Path(__file__).resolve().parents[1]
CLUSTERS = PROJECT_ROOT / "resources" / "configs" / "clusters.toml"
SETUP = ["--lidar", "clusters", "--config", str(CLUSTERS), "--workers", "1"]


def object_twin(drive: KittiDataset, root: Path) -> Path:
    """The drive's frames as an object-layout dataset at ``root`` (symbolic links)."""
    for folder in ("image_2", "velodyne", "calib"):
        (root / "training" / folder).mkdir(parents=True)
    for frame_id in drive.frame_ids:
        for folder, path in (
            ("image_2", drive.image_path(frame_id)),
            ("velodyne", drive.velodyne_path(frame_id)),
            ("calib", drive.calib_path(frame_id)),
        ):
            os.symlink(path.resolve(), root / "training" / folder / f"{frame_id}{path.suffix}")
    return root


def timed_run(command: list[str]) -> float:
    """The CPU seconds of one in-process ``run`` (``--workers 1`` fuses in this process): less
    at the mercy of a shared machine's load than wall time."""
    start = time.process_time()
    if code := cli(command):
        raise SystemExit(code)
    return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    shared = sample_root()
    model = shared / "models" / "yolov8n-seg-640.onnx"
    drives = {"tracking 0001": "kitti_tracking", "odometry 04": "kitti_odometry"}
    with tempfile.TemporaryDirectory(prefix="sequence-bench-") as tmp:
        for name, folder in drives.items():
            drive = KittiDataset(shared / folder)
            work = Path(tmp) / folder
            live = work / "live"
            cli(["run", str(drive.root), "--camera", f"yolo:{model}", *SETUP, "--out", str(live)])
            camera = ["--camera", f"file2d:{live / 'camera'}", *SETUP, "--force"]
            datasets = {
                "sequence": [str(drive.root), "--sequence", drive.sequence],
                "object frames": [str(object_twin(drive, work / "object"))],
            }
            best = dict.fromkeys(datasets, float("inf"))
            for _ in range(args.repeat):
                for kind, dataset in datasets.items():
                    out = ["--out", str(work / kind.replace(" ", "_"))]
                    best[kind] = min(best[kind], timed_run(["run", *dataset, *camera, *out]))
            rates = {kind: len(drive) / seconds for kind, seconds in best.items()}
            for kind, rate in rates.items():
                print(
                    f"run on cached detections, {name} ({len(drive)} frames) as {kind}: "
                    f"{rate:.2f} frames per CPU second"
                )
            ratio = rates["sequence"] / rates["object frames"]
            print(f"run, {name} as a sequence over as object frames: {ratio:.2f}x")


if __name__ == "__main__":
    main()
