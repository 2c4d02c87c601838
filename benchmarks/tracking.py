"""Tracking time per frame on KITTI tracking 0001, frames 31-50, PointRCNN's detections.

Run: ``.venv/bin/python benchmarks/tracking.py [--repeats N]``. Tracks the sequence's 20 frames
(``fusion_core.tracking.track``: predict, associate, update, birth and death) from boxes and
poses already read, ``--repeats`` times, and prints ``tracking_ms_per_frame_median: X`` (wall)
and its CPU time. Target: ≤ 2 ms per frame.
"""

from __future__ import annotations

import argparse

from timing import median_ms

from fusion_core.kitti import KittiDataset, read_tracking_file
from fusion_core.samples import sample_root
from fusion_core.tracking import track, world_from_rect

FRAMES = range(31, 51)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    root = sample_root() / "kitti_tracking"
    dataset = KittiDataset(root, sequence="0001")
    detections = read_tracking_file(root / "detections" / "pointrcnn" / "0001.txt")
    frame_ids = [f"{i:06d}" for i in FRAMES]
    frames = [detections.frame(i)[0] for i in FRAMES]
    poses = world_from_rect(dataset, frame_ids)
    wall, cpu = median_ms(
        lambda _: track(frames, poses, frame_ids=list(FRAMES)), range(args.repeats)
    )
    boxes = sum(len(b) for b in frames)
    print(f"# {len(frames)} frames, {boxes} boxes")
    print(f"tracking_ms_per_frame_median: {wall / len(frames):.3f}")
    print(f"tracking_cpu_ms_per_frame_median: {cpu / len(frames):.3f}")


if __name__ == "__main__":
    main()
