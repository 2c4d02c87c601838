"""Print a LiDAR detector's score calibration: raw score → probability that the box is right.

Fusion combines a camera probability with a LiDAR score, so the LiDAR score must be a
probability too; some detectors' are not (Point-GNN's run from about 1 to 190). On the val
frames of the full KITTI labels, *leaving out the frames of the sample pack* (those are what
docs/results.md evaluates), each detection is right when its 3D IoU with a label of its class
is ≥ 0.5 (KITTI's loose criterion for cars), ignored when it overlaps a Van (3D IoU ≥ 0.5) or a
DontCare region (2D IoU ≥ 0.5), wrong otherwise; isotonic regression of right/wrong on the
score gives the calibration, printed at the score deciles as ``lidar_score_calibration`` for a
fusion config's ``[decisions]`` table, or written with ``--out`` as a score calibration file
that a config names (``lidar_score_calibration = "../calibration/FILE.toml"``).

``--tracking-labels LABEL_02_DIR``: the detections are KITTI tracking results, one file per
sequence (``DETECTIONS_DIR/SSSS.txt``), judged against the sequences' ``label_02`` files, frame
by frame, the same way; ``--held-out SSSS`` (repeatable) names sequences never used (those
evaluated), refused if the folders hold them.

    python scripts/calibrate_lidar_scores.py DETECTIONS_DIR [--class Car]
    python scripts/calibrate_lidar_scores.py ../shared/kitti_tracking/score_calibration/pointrcnn \
        --tracking-labels ../shared/kitti_tracking/score_calibration/label_02 --held-out 0001 \
        --out resources/calibration/lidar_pointrcnn_car_tracking.toml
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from sklearn.isotonic import IsotonicRegression

from fusion_core.geometry import iou_2d, iou_3d
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import (
    KittiDataset,
    frame_ids_in,
    read_label,
    read_results,
    read_split,
    read_tracking_file,
)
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


def tracking_outcomes(
    detections_dir: Path, labels_dir: Path, class_name: str, held_out: set[str]
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(scores, right, sequences) of every counted detection of ``class_name`` in the tracking
    result files ``detections_dir/SSSS.txt``, judged frame by frame against
    ``labels_dir/SSSS.txt``; a sequence of ``held_out`` in either folder is refused."""
    sequences = frame_ids_in(detections_dir, ".txt")
    leaked = held_out & (set(sequences) | set(frame_ids_in(labels_dir, ".txt")))
    if leaked:
        raise SystemExit(f"held-out sequences {sorted(leaked)} are in the calibration folders")
    scores, right = [], []
    for sequence in sequences:
        found_all = read_tracking_file(detections_dir / f"{sequence}.txt")
        labels_all = read_tracking_file(labels_dir / f"{sequence}.txt")
        for index in np.unique(found_all.frame_index):
            found = found_all.frame(index)[0]
            found = found[found.class_name == class_name]
            if not len(found):
                continue
            counted, is_right = judged(found, labels_all.frame(index)[0], class_name)
            scores.append(found.score[counted])
            right.append(is_right[counted])
    return np.concatenate(scores), np.concatenate(right).astype(float), sequences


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
    parser.add_argument("--tracking-labels", type=Path, help="label_02 folder (tracking mode)")
    parser.add_argument("--held-out", action="append", default=[], metavar="SSSS")
    parser.add_argument("--out", type=Path, help="write a score calibration file (TOML)")
    args = parser.parse_args()
    if args.tracking_labels is None:
        scores, right = scored_outcomes(args.detections_dir, args.class_name)
        source = f"{args.detections_dir}"
    else:
        scores, right, sequences = tracking_outcomes(
            args.detections_dir, args.tracking_labels, args.class_name, set(args.held_out)
        )
        source = (
            f"{args.detections_dir} (tracking sequences {' '.join(sequences)}; held out: "
            f"{', '.join(args.held_out) or 'none'})"
        )
    # capped below 1: no detector is certain, and a probability of 1 would erase the camera's say
    model = IsotonicRegression(y_min=0.0, y_max=MAX_PROBABILITY, out_of_bounds="clip")
    model.fit(scores, right)
    knots = np.unique(np.quantile(scores, np.linspace(0, 1, 11)))
    probability = model.predict(knots)
    pairs = ", ".join(f"[{s:.4g}, {p:.3f}]" for s, p in zip(knots, probability, strict=True))
    text = (
        f"# {len(scores)} {args.class_name} detections of {source}, "
        f"{int(right.sum())} right (3D IoU >= {RIGHT_IOU})\n"
        f"lidar_score_calibration = [{pairs}]\n"
    )
    if args.out is None:
        print(text, end="")
        return
    command = " ".join(["python scripts/calibrate_lidar_scores.py", *sys.argv[1:]])
    header = f"# Written by: {command}\n# (do not edit by hand)\n"
    atomic_write_text(args.out, header + text)
    print(text, end="")


if __name__ == "__main__":
    main()
