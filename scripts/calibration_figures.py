"""Print how well a run's scores work as probabilities: the expected calibration error of the
LiDAR stream's scores (raw, and calibrated as fusion uses them) and of the fused probabilities.

Over the run's labelled frames (``fusion_core.evaluation.calibration``: right at 3D IoU ≥ 0.5 /
0.25 / 0.25, scores clipped to [0, 1], 10 bins). The fused probabilities are shown over the whole
ranking and over its candidates with a LiDAR box (the same boxes as the LiDAR rows, with the
camera's say). The run's rates and calibration must come from other frames for this to be a
held-out figure.

    python scripts/calibration_figures.py RUN --gt LABELS [--classes Car]
"""

from __future__ import annotations

import argparse

import numpy as np

from fusion_core.evaluation import frame_overlaps
from fusion_core.evaluation.calibration import reliability, scored_outcomes
from fusion_core.evaluation.evaluate import resolve_labels_dir
from fusion_core.fusion.engine import calibrated
from fusion_core.kitti import read_label
from fusion_core.model import Boxes3D
from fusion_core.runs import RunFolder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run")
    parser.add_argument("--gt", required=True)
    parser.add_argument("--classes", default="Car,Pedestrian,Cyclist")
    args = parser.parse_args()
    run, labels_dir = RunFolder(args.run), resolve_labels_dir(args.gt)
    config = run.manifest().fusion_config()
    classes = tuple(args.classes.split(","))

    def lidar_boxes_ranked(frame_id: str) -> Boxes3D:
        ranked = run.read_record(frame_id).result.ranked
        return Boxes3D.concatenate([r.box for r in ranked if r.lidar_index is not None])

    scores = {
        "LiDAR score as the source gives it": lambda i: run.exported_boxes(i, "baseline"),
        "LiDAR score calibrated": lambda i: calibrated(run.exported_boxes(i, "baseline"), config),
        "fused probability, every candidate": lambda i: run.exported_boxes(i, "ranked"),
        "fused probability, candidates with a LiDAR box": lidar_boxes_ranked,
    }
    print("| scores | detections | right | ECE |\n|---|---|---|---|")
    for name, boxes_of in scores.items():
        frames = [
            frame_overlaps(i, read_label(labels_dir / f"{i}.txt"), boxes_of(i))
            for i in run.frame_ids()
        ]
        score, right = scored_outcomes(frames, classes)
        r = reliability(score, right)
        print(f"| {name} | {r.count} | {int(np.sum(right))} | {r.ece:.3f} |")


if __name__ == "__main__":
    main()
