"""Measure where a camera mask's top and sides lie against its object's projected box:
``fit.MASK_EDGES``.

For every labelled car of a labelled drive and the instance mask of the same class that pairs
with it (the mask's bounding box and the label's projected 3D box at 2D IoU ≥ 0.5, each the
other's best), how far the mask's highest row and its outermost column on each side reach past
the box's projected edge there (positive: past the box), pixels; an edge the image border cuts
(either within ``BORDER_PX`` of it) is left out. For the top and for the sides, the
:class:`~fusion_core.fusion.fit.MaskEdge` of greatest likelihood: a median reach in pixels, a
spread of a pixel part (the mask's resolution) and a metric part (the body's rounded outline,
``f σ_m / depth`` pixels), and a share of outliers anywhere over the box's projection (an edge
an occluder cuts short, a mask that bleeds onto a neighbour).

    python scripts/measure_mask_edges.py [ROOT] [--sequence 0001] [--camera SPEC]

ROOT defaults to the sample pack's kitti_tracking (sequence 0001, frames 31–50), a drive the
fit's figures (the 33 object frames of kitti/training) are not measured on; the camera defaults
to the YOLOv8n-seg model the dev and val runs use.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from fusion_core.fusion.fit import MaskEdge
from fusion_core.geometry import iou_2d, mask_bounds, project_boxes_extent
from fusion_core.kitti import KittiDataset
from fusion_core.samples import sample_root
from fusion_core.sources import camera_source

BORDER_PX = 3.0
MIN_IOU = 0.5


def mask_boxes(masks: np.ndarray) -> np.ndarray:
    """(N, 4) pixel boxes (x1, y1, x2, y2) of (N, H, W) bool masks (x2, y2 past the last
    pixel), NaN for an empty one."""
    empty = np.full(4, np.nan)
    return np.array([b if (b := mask_bounds(m)) is not None else empty for m in masks])


def reaches(dataset: KittiDataset, camera, class_name: str) -> dict[str, np.ndarray]:
    """Per edge ("top", "sides"): (K, 3) rows of how far a paired mask reaches past its label's
    projected box there (pixels), the label's depth (rect z, metres) and the projection's
    extent across that edge (its height for the top, its width for a side, pixels)."""
    found: dict[str, list] = {"top": [], "sides": []}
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
            box_left, box_top, box_right, box_bottom = projected[j]
            mask_left, mask_top, mask_right, _ = seen[i]
            depth = labels.array7[cars[j], 2]
            across, up = box_right - box_left, box_bottom - box_top
            if min(box_top, mask_top) > BORDER_PX:
                found["top"].append((box_top - mask_top, depth, up))
            if min(box_left, mask_left) > BORDER_PX:
                found["sides"].append((box_left - mask_left, depth, across))
            if max(box_right, mask_right) < width - BORDER_PX:
                found["sides"].append((mask_right - box_right, depth, across))
    return {edge: np.array(rows).reshape(-1, 3) for edge, rows in found.items()}


def most_likely(rows: np.ndarray, focal_px: float) -> MaskEdge:
    """The :class:`MaskEdge` of greatest likelihood for the (K, 3) rows of :func:`reaches`."""
    reach, depth, span = rows.T

    def edge(params: np.ndarray) -> MaskEdge:
        """The model of unbounded ``params``: its excess, log pixel spread, metric spread (its
        magnitude) and the logit of its outlier share."""
        excess, log_sigma, sigma_m, logit = params
        return MaskEdge(excess, float(np.exp(log_sigma)), abs(sigma_m), 1 / (1 + np.exp(-logit)))

    def cost(params: np.ndarray) -> float:
        return -float(np.log(edge(params).density(reach, depth, focal_px, span)).sum())

    start = np.array([np.median(reach), np.log(3.0), 0.05, -2.0])
    return edge(minimize(cost, start, method="Nelder-Mead", options={"maxiter": 4000}).x)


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
    focal = float(dataset.frame(dataset.available_ids[0]).calib.P2[0, 0])
    for edge, rows in reaches(dataset, camera_source(spec), args.class_name).items():
        model = most_likely(rows, focal)
        print(
            f"{args.class_name} mask {edge}: {len(rows)}, excess {model.excess_px:+.1f} px, "
            f"spread {model.sigma_px:.1f} px and {model.sigma_m:.3f} m, "
            f"outliers {model.outlier_share:.3f}"
        )


if __name__ == "__main__":
    main()
