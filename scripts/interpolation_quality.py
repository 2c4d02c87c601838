"""How sparse keyframes may be: interpolation from ground-truth keyframes (docs/results.md).

On tracking 0001 frames 31–50, each ground-truth track (label_02, DontCare left out) keeps a
keyframe every k frames of its own (its first frame, then every k-th, and its last); the frames
between two keyframes get the box the track operation ``track_interpolate`` places
(:func:`fusion_core.annotation.tracks.interpolated` in the tracking frame, ego motion removed:
position at constant velocity, heading the shorter way round, the first keyframe's size). The
share of those in-between boxes at 3D IoU ≥ 0.7 and ≥ 0.5 with their own label is printed per k.

    python -m scripts.interpolation_quality [--k 2 5 10]
"""

from __future__ import annotations

import argparse

import numpy as np

from fusion_core.annotation.tracks import interpolated
from fusion_core.classes import DONTCARE, class_is
from fusion_core.geometry import iou_3d
from fusion_core.kitti import KittiDataset, read_tracking_file
from fusion_core.samples import sample_root
from fusion_core.tracking import world_from_rect
from fusion_core.tracking.world import to_rect, to_tracking, tracking_from_rect


def interpolation_ious(dataset: KittiDataset, k: int) -> np.ndarray:
    """(M,) the 3D IoU of each in-between box with its label, keyframes every ``k`` frames."""
    frame_ids = list(dataset.frame_ids)
    indices = [int(f) for f in frame_ids]
    poses = tracking_from_rect(world_from_rect(dataset, frame_ids))
    labels = read_tracking_file(dataset.layout.labels_path)
    keep = np.isin(labels.frame_index, indices) & ~class_is(labels.boxes.class_name, DONTCARE)
    ious = []
    for track in np.unique(labels.track_id[keep]):
        rows = np.flatnonzero(keep & (labels.track_id == track))
        rows = rows[np.argsort(labels.frame_index[rows])]
        frames = labels.frame_index[rows]
        boxes = labels.boxes.array7[rows]
        states = np.array(
            [to_tracking(b, poses[indices.index(f)])[0] for f, b in zip(frames, boxes, strict=True)]
        )
        keys = sorted({*range(0, len(rows), k), len(rows) - 1})
        for a, b in zip(keys, keys[1:], strict=False):
            for j in range(a + 1, b):
                t = (frames[j] - frames[a]) / (frames[b] - frames[a])
                state = interpolated(states[a], states[b], t)
                placed = to_rect(state[None], poses[indices.index(frames[j])])
                ious.append(iou_3d(placed, boxes[j : j + 1])[0, 0])
    return np.array(ious)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--k", type=int, nargs="+", default=[2, 5, 10])
    args = parser.parse_args()
    dataset = KittiDataset(sample_root() / "kitti_tracking")
    print("| k | in-between boxes | 3D IoU ≥ 0.7 | 3D IoU ≥ 0.5 | median IoU | lowest IoU |")
    print("|---|---|---|---|---|---|")
    for k in args.k:
        ious = interpolation_ious(dataset, k)
        print(
            f"| {k} | {len(ious)} | {np.mean(ious >= 0.7):.1%} | {np.mean(ious >= 0.5):.1%} | "
            f"{np.median(ious):.3f} | {ious.min():.3f} |"
        )


if __name__ == "__main__":
    main()
