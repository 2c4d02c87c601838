"""Print a LiDAR detector's score calibration: raw score → probability that the box is right.

Fusion combines a camera probability with a LiDAR score, so the LiDAR score must be a
probability too; some detectors' are not (Point-GNN's run from about 1 to 190). On the val
frames of the full KITTI labels, *leaving out the frames of the sample pack* (those are what
docs/results.md evaluates), each detection is right when its 3D IoU with a label of its class
is ≥ 0.5 (KITTI's loose criterion for cars), ignored when it overlaps a Van (3D IoU ≥ 0.5) or a
DontCare region (2D IoU ≥ 0.5), wrong otherwise; isotonic regression of right/wrong on the
score gives the calibration, printed at the score deciles as ``lidar_score_calibration`` for a
fusion config's ``[decisions]`` table.

    python scripts/calibrate_lidar_scores.py DETECTIONS_DIR [--class Car]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from sklearn.isotonic import IsotonicRegression

from fusion_core.geometry import iou_2d, iou_3d
from fusion_core.kitti import KittiDataset, read_label, read_results, read_split
from fusion_core.model import Boxes3D
from fusion_core.samples import sample_root

RIGHT_IOU, IGNORE_IOU = 0.5, 0.5
MAX_PROBABILITY = 0.99


def scored_outcomes(detections_dir: Path, class_name: str) -> tuple[np.ndarray, np.ndarray]:
    """(scores, right) of every counted detection of ``class_name``; right is 0/1."""
    kitti = sample_root() / "kitti"
    held_out = set(KittiDataset(kitti).frame_ids)
    frame_ids = [i for i in read_split(kitti / "ImageSets" / "val.txt") if i not in held_out]
    scores, right = [], []
    for frame_id in frame_ids:
        path = detections_dir / f"{frame_id}.txt"
        if not path.is_file():
            continue
        found = read_results(path)
        found = found[found.class_name == class_name]
        if not len(found):
            continue
        labels = read_label(kitti / "labels_full" / "label_2" / f"{frame_id}.txt")
        counted, is_right = judged(found, labels, class_name)
        scores.append(found.score[counted])
        right.append(is_right[counted])
    return np.concatenate(scores), np.concatenate(right).astype(float)


def judged(
    found: Boxes3D, labels: Boxes3D, class_name: str, right_iou: float = RIGHT_IOU
) -> tuple[np.ndarray, np.ndarray]:
    """(counted, right) (N,) bool of detections ``found`` of ``class_name`` against a frame's
    ``labels``: right at 3D IoU ≥ ``right_iou`` with a label of the class; a wrong one on a Van
    or a DontCare region is not counted."""
    best = _best_iou(found, labels[labels.class_name == class_name])
    van = _best_iou(found, labels[labels.class_name == "Van"])
    dontcare = labels[labels.class_name == "DontCare"]
    near_dontcare = (
        iou_2d(found.box2d, dontcare.box2d).max(axis=1) if len(dontcare) else np.zeros(len(found))
    )
    right = best >= right_iou
    return right | ((van < IGNORE_IOU) & (near_dontcare < IGNORE_IOU)), right


def _best_iou(found, labels) -> np.ndarray:
    if not len(labels):
        return np.zeros(len(found))
    return iou_3d(found.array7, labels.array7).max(axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("detections_dir", type=Path)
    parser.add_argument("--class", dest="class_name", default="Car")
    args = parser.parse_args()
    scores, right = scored_outcomes(args.detections_dir, args.class_name)
    # capped below 1: no detector is certain, and a probability of 1 would erase the camera's say
    model = IsotonicRegression(y_min=0.0, y_max=MAX_PROBABILITY, out_of_bounds="clip")
    model.fit(scores, right)
    knots = np.unique(np.quantile(scores, np.linspace(0, 1, 11)))
    probability = model.predict(knots)
    pairs = ", ".join(f"[{s:.4g}, {p:.3f}]" for s, p in zip(knots, probability, strict=True))
    print(
        f"# {len(scores)} {args.class_name} detections of {args.detections_dir}, "
        f"{int(right.sum())} right (3D IoU >= {RIGHT_IOU})"
    )
    print(f"lidar_score_calibration = [{pairs}]")


if __name__ == "__main__":
    main()
