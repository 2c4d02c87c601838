"""Measure where a camera mask's left and right edges lie against its object's projected box:
``fit.MASK_COLUMNS``.

For every labelled car of a labelled drive and the instance mask of the same class that pairs
with it (the mask's bounding box and the label's projected 3D box at 2D IoU ≥ 0.5, each the
other's best), the mask's outermost column minus the box's projected edge on each side
(positive: the mask reaches past the box), pixels; a side the image border cuts (either within
``BORDER_PX`` of it) is left out. Prints the count, the median and the robust spread (1.4826 ×
the median absolute deviation) of those excesses, and the share of them more than
``fit.CUT_SPREADS`` spreads from the median (a side an occluder cuts short, or a mask that
bleeds onto a neighbour).

    python scripts/measure_mask_edges.py [ROOT] [--sequence 0001] [--camera SPEC]

ROOT defaults to the sample pack's kitti_tracking (sequence 0001, frames 31–50), a drive the
fit's figures (the 33 object frames of kitti/training) are not measured on; the camera defaults
to the YOLOv8n-seg model the dev and val runs use.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from fusion_core.fusion.fit import CUT_SPREADS
from fusion_core.geometry import iou_2d, project_boxes_extent
from fusion_core.kitti import KittiDataset
from fusion_core.samples import sample_root
from fusion_core.sources import camera_source

MAD_TO_SIGMA = 1.4826
BORDER_PX = 3.0
MIN_IOU = 0.5


def mask_boxes(masks: np.ndarray) -> np.ndarray:
    """(N, 4) pixel boxes (x1, y1, x2, y2) of (N, H, W) bool masks (x2, y2 past the last
    pixel), NaN for an empty one."""
    boxes = np.full((len(masks), 4), np.nan)
    for i, mask in enumerate(masks):
        columns, rows = np.flatnonzero(mask.any(axis=0)), np.flatnonzero(mask.any(axis=1))
        if len(columns):
            boxes[i] = columns[0], rows[0], columns[-1] + 1, rows[-1] + 1
    return boxes


def excesses(dataset: KittiDataset, camera, class_name: str) -> list[float]:
    """How far each paired mask reaches past its label's projected box, per side (pixels)."""
    found: list[float] = []
    for frame_id in dataset.available_ids:
        frame = dataset.frame(frame_id)
        labels = dataset.labels(frame_id)
        detections = camera(frame)
        cars = np.flatnonzero(labels.class_name == class_name)
        masks = np.flatnonzero(detections.class_name == class_name)
        if not len(cars) or not len(masks) or detections.mask is None:
            continue
        width = detections.mask.shape[2]
        projected = project_boxes_extent(labels.array7[cars], frame.calib.P2)
        seen = mask_boxes(detections.mask[masks])
        overlap = np.nan_to_num(iou_2d(projected, seen))
        for j, i in enumerate(np.argmax(overlap, axis=1)):
            if overlap[j, i] < MIN_IOU or int(np.argmax(overlap[:, i])) != j:
                continue
            (box_left, _, box_right, _), (mask_left, _, mask_right, _) = projected[j], seen[i]
            if min(box_left, mask_left) > BORDER_PX:
                found.append(float(box_left - mask_left))
            if max(box_right, mask_right) < width - BORDER_PX:
                found.append(float(mask_right - box_right))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", type=Path)
    parser.add_argument("--sequence", default="0001")
    parser.add_argument("--camera")
    parser.add_argument("--class-name", default="Car")
    args = parser.parse_args()
    root = args.root or sample_root() / "kitti_tracking"
    spec = args.camera or f"yolo:{sample_root() / 'models' / 'yolov8n-seg-640.onnx'}"
    dataset = KittiDataset(root, sequence=args.sequence)
    v = np.array(excesses(dataset, camera_source(spec), args.class_name))
    median = np.median(v)
    spread = MAD_TO_SIGMA * np.median(np.abs(v - median))
    outside = np.mean(np.abs(v - median) > CUT_SPREADS * spread)
    print(
        f"{args.class_name} mask sides: {len(v)}, excess {median:+.1f} px, "
        f"spread {spread:.1f} px, outliers {outside:.3f}"
    )


if __name__ == "__main__":
    main()
