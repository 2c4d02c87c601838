"""Median wall time to evaluate Point-GNN's Car results on the full KITTI val split.

Run: ``.venv/bin/python benchmarks/evaluation.py [--repeats N] [--workers N]``. Reads the 3769
result and label files, computes every overlap, the KITTI AP (2D, BEV, 3D, AOS at 11 and 40
points, three classes) and the paper's metrics under the three criteria; prints
``eval_full_val_s_median: X`` and the stages of the last run. Target: ≤ 60 s on 2 cores.
"""

from __future__ import annotations

import argparse
import statistics
import time

from fusion_core.evaluation.evaluate import load_frame_overlaps
from fusion_core.evaluation.kitti_ap import kitti_ap
from fusion_core.evaluation.paper_metrics import paper_metrics
from fusion_core.kitti import read_split
from fusion_core.samples import sample_root


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    kitti = sample_root() / "kitti"
    frame_ids = read_split(kitti / "ImageSets" / "val.txt")
    totals = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        frames = load_frame_overlaps(
            kitti / "detections" / "pointgnn_car_val",
            kitti / "labels_full" / "label_2",
            frame_ids,
            workers=args.workers,
        )
        loaded = time.perf_counter()
        kitti_ap(frames)
        ap_done = time.perf_counter()
        paper_metrics(frames)
        done = time.perf_counter()
        totals.append(done - start)
    print(f"frames: {len(frame_ids)}, workers: {args.workers}")
    print(
        f"last run: read + overlaps {loaded - start:.2f} s, KITTI AP {ap_done - loaded:.2f} s, "
        f"paper metrics {done - ap_done:.2f} s"
    )
    print(f"eval_full_val_s_median: {statistics.median(totals):.2f}")


if __name__ == "__main__":
    main()
