"""KITTI label_2 files of a frame's labels: complete 15-field lines out, labels back in.

Every label but the rejected ones becomes one line (no score column) whose image fields are
derived from its 3D box and the frame, as KITTI derives its own (docs/formats.md, "Exported
KITTI labels"):

* 2D box: the projection of the box's 8 corners (cut at z = 0.1 m where the box reaches
  behind the camera), clipped to the image;
* truncation: the fraction of that projection's area outside the image, 1 for a box with no
  part in the image (wholly behind the camera, or beside the image);
* occlusion: the fraction of the clipped 2D box covered by nearer labels, each seen as its
  camera mask where one fits it, else as its 2D box, and mapped to KITTI's levels by
  :data:`PARTLY_OCCLUDED_MIN_FRACTION` and :data:`LARGELY_OCCLUDED_MIN_FRACTION`;
  3 (unknown) for a box with no part in the image;
* alpha: rotation_y − atan2(x, z).

The geometry is first rounded to the decimals it is written with, and the image fields are
derived from the rounded box: a file read back and exported again is the same file. DontCare
labels are image regions, written as they are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from fusion_core.annotation.labels import Label, ReviewState, exported_boxes
from fusion_core.classes import DONTCARE, class_is
from fusion_core.errors import OutputFileError
from fusion_core.geometry import (
    alpha_from_rotation_y,
    clip_boxes_to_image,
    iou_2d,
    project_boxes_extent,
)
from fusion_core.kitti import read_label, write_label
from fusion_core.model import Boxes3D, Detections2D, Frame

#: Decimals of the label_2 geometry (KITTI's own files have 2).
LABEL_DECIMALS = 2
#: Occluded fractions from which a label is partly (1) and largely (2) occluded. An occluder
#: without a mask is its whole 2D box, which covers about a fifth more than its silhouette
#: (the box's corners are empty): 0.15 keeps a label that only such a corner touches fully
#: visible. "Largely" is the plain meaning: at least half of the label is hidden.
PARTLY_OCCLUDED_MIN_FRACTION = 0.15
LARGELY_OCCLUDED_MIN_FRACTION = 0.5
#: A camera detection lends its mask to the label whose 2D box its own box overlaps by at least
#: this IoU (one detection per label, best overlaps first).
MASK_MIN_IOU = 0.5


def complete_boxes(
    labels: Sequence[Label],
    frame: Frame,
    camera: Detections2D | None = None,
    decimals: int = LABEL_DECIMALS,
) -> Boxes3D:
    """The exported labels (all but the rejected, in order) as complete KITTI boxes.

    Location, dimensions and rotation_y are rounded to ``decimals``; the 2D box (NaN where no
    part is in the image), truncation, occlusion and alpha are derived from the rounded box, the
    frame's P2 and image size, and the masks of ``camera`` (image_2 detections), if given.
    DontCare rows keep their fields, their 2D box rounded to ``decimals``.
    """
    boxes = exported_boxes(labels)
    regions = class_is(boxes.class_name, DONTCARE)
    boxes = replace(
        boxes,
        location=np.round(boxes.location, decimals),
        dimensions=np.round(boxes.dimensions, decimals),
        rotation_y=np.round(boxes.rotation_y, decimals),
        box2d=np.where(regions[:, None], np.round(boxes.box2d, decimals), boxes.box2d),
    )
    objects = np.flatnonzero(~regions)
    if not len(objects):
        return boxes
    solid = boxes[objects]
    extent = project_boxes_extent(solid.array7, frame.calib.P2)
    box2d = clip_boxes_to_image(extent, frame.image_shape)
    masks = camera_masks(box2d, camera)
    derived = {
        "box2d": box2d,
        "truncated": truncation(extent, box2d),
        "occluded": occlusion_levels(occluded_fractions(solid, box2d, masks)),
        "alpha": alpha_from_rotation_y(solid.rotation_y, solid.location),
    }
    columns = {f.name: getattr(boxes, f.name).copy() for f in fields(Boxes3D)}
    for name, values in derived.items():
        columns[name][objects] = values
    return Boxes3D(**columns)


def truncation(extent: np.ndarray, box2d: np.ndarray) -> np.ndarray:
    """(N,) fraction of each projected box's area (``extent``, (N, 4), unclipped) outside the
    image: 1 − area(``box2d``, its clip to the image) / area(extent); 1 where nothing of it is
    in the image or it lies wholly behind the camera (NaN rows)."""
    full, inside = _area(extent), _area(box2d)
    with np.errstate(invalid="ignore"):
        seen = full > 0
    fraction = np.divide(inside, full, out=np.zeros_like(full), where=seen)
    return np.clip(1.0 - fraction, 0.0, 1.0)


def camera_masks(box2d: np.ndarray, camera: Detections2D | None) -> list[np.ndarray | None]:
    """For each (N, 4) 2D box, the (H, W) mask of the camera detection that fits it, or None.

    A detection fits a box when their boxes overlap by at least :data:`MASK_MIN_IOU`; pairs are
    taken best IoU first, each detection and box once.
    """
    masks: list[np.ndarray | None] = [None] * len(box2d)
    if camera is None or camera.mask is None or not len(camera):
        return masks
    iou = iou_2d(np.nan_to_num(box2d, nan=0.0), camera.xyxy)
    taken = set()
    for flat in np.argsort(-iou, axis=None, kind="stable"):
        i, k = np.unravel_index(flat, iou.shape)
        if iou[i, k] < MASK_MIN_IOU:
            break
        if masks[i] is None and k not in taken:
            masks[i] = camera.mask[k]
            taken.add(k)
    return masks


def occluded_fractions(
    boxes: Boxes3D, box2d: np.ndarray, masks: Sequence[np.ndarray | None]
) -> np.ndarray:
    """(N,) fraction of each label's 2D box covered by labels nearer to the camera.

    ``boxes``: N labels (rect), ``box2d``: their (N, 4) clipped 2D boxes, ``masks``: each one's
    (H, W) silhouette or None. Nearer means a smaller distance from the camera to the box centre.
    An occluder covers the pixels of its mask, or of its 2D box when it has none; pixels of the
    label's own mask are seen, so never covered. NaN for a box with no part in the image.
    """
    distance = np.linalg.norm(boxes.center, axis=1)
    regions = [_pixel_region(box) for box in box2d]
    fractions = np.full(len(boxes), np.nan)
    for i, region in enumerate(regions):
        if region is None:
            continue
        rows, cols = region
        covered = np.zeros((rows.stop - rows.start, cols.stop - cols.start), bool)
        for j, other in enumerate(regions):
            if other is None or distance[j] >= distance[i]:
                continue
            if masks[j] is not None:
                covered |= masks[j][rows, cols]
                continue
            top, bottom = max(other[0].start, rows.start), min(other[0].stop, rows.stop)
            left, right = max(other[1].start, cols.start), min(other[1].stop, cols.stop)
            if top < bottom and left < right:
                top, bottom = top - rows.start, bottom - rows.start
                covered[top:bottom, left - cols.start : right - cols.start] = True
        if masks[i] is not None:
            covered &= ~masks[i][rows, cols]
        fractions[i] = covered.mean()
    return fractions


def occlusion_levels(fractions: np.ndarray) -> np.ndarray:
    """(N,) KITTI occlusion levels of occluded fractions: 0 fully visible, 1 partly occluded,
    2 largely occluded, 3 unknown (NaN: no part of the box in the image)."""
    fractions = np.asarray(fractions, np.float64)
    with np.errstate(invalid="ignore"):
        return np.select(
            [
                np.isnan(fractions),
                fractions >= LARGELY_OCCLUDED_MIN_FRACTION,
                fractions >= PARTLY_OCCLUDED_MIN_FRACTION,
            ],
            [3, 2, 1],
            0,
        ).astype(np.int64)


def write_kitti_labels(
    path: str | Path,
    labels: Sequence[Label],
    frame: Frame,
    camera: Detections2D | None = None,
) -> Path:
    """Write the frame's exported labels as a label_2 file (15 fields, no score), atomically.

    :class:`OutputFileError` naming ``path`` for a class name a label_2 line cannot hold
    (empty, or with white space), before anything is written.
    """
    for label in labels:
        if label.exported and label.class_name.split() != [label.class_name]:
            raise OutputFileError(
                path,
                f"label {label.label_id}: class {label.class_name!r} cannot be a label_2 "
                "type (it must be one word)",
            )
    return write_label(path, complete_boxes(labels, frame, camera))


def read_kitti_labels(
    path: str | Path, state: ReviewState = ReviewState.ADDED
) -> tuple[Label, ...]:
    """The labels of a label_2 file (15 or 16 fields a line): ids 0, 1, ... in file order, all
    in ``state``, no provenance. Raises :class:`~fusion_core.errors.LabelError` naming the file,
    line and field on a malformed line."""
    boxes = read_label(path)
    return tuple(Label(i, boxes[i], state, None) for i in range(len(boxes)))


def _area(box2d: np.ndarray) -> np.ndarray:
    """(N,) areas of (N, 4) boxes (x1, y1, x2, y2); NaN rows stay NaN."""
    return np.clip(box2d[:, 2] - box2d[:, 0], 0, None) * np.clip(box2d[:, 3] - box2d[:, 1], 0, None)


def _pixel_region(box: np.ndarray) -> tuple[slice, slice] | None:
    """The (rows, columns) of the pixels a clipped 2D box spans, its corners rounded to pixel
    indices; None for a NaN box or one without area (a box beside the image clips to a line)."""
    if not np.all(np.isfinite(box)) or box[2] <= box[0] or box[3] <= box[1]:
        return None
    x1, y1, x2, y2 = np.rint(box).astype(int)
    return slice(y1, y2 + 1), slice(x1, x2 + 1)
