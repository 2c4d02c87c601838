"""A sequence's labels ⇄ a KITTI tracking label file (``label_02/SSSS.txt``), with track ids.

Each line is ``frame track_id`` then the label_2 columns (:func:`~fusion_core.kitti.
format_tracking_lines`); a label's line is its complete box (:func:`~fusion_core.annotation.
kitti_labels.complete_boxes`) and its track id: the one the sequence pass or a track operation
gave it, a label of no track an id of its own (on from the largest), DontCare -1. Reading the
file back gives each frame's labels with the same track ids, and writing those again the same
file.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from fusion_core.annotation.kitti_labels import complete_boxes
from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.annotation.openlabel.export import FrameLabels
from fusion_core.classes import DONTCARE, class_is
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import SequenceBoxes, format_tracking_lines, read_tracking_file
from fusion_core.model import Boxes3D


def tracked_boxes(frames: Iterable[FrameLabels]) -> SequenceBoxes:
    """The frames' exported labels (frames in order) as complete boxes with their track ids."""
    parts, pending = [], []
    for item in frames:
        exported = [label for label in item.labels if label.exported]
        boxes = complete_boxes(exported, item.frame, item.camera)
        pending.append(
            [-1 if class_is(lb.class_name, DONTCARE) else lb.track_id for lb in exported]
        )
        parts.append((int(item.frame.frame_id), boxes))
    next_id = 1 + max((i for ids in pending for i in ids if i is not None), default=-1)
    track_ids = []
    for ids in pending:
        for i in ids:
            track_ids.append(next_id if i is None else i)
            next_id += i is None
    return SequenceBoxes(
        np.repeat([f for f, _ in parts], [len(b) for _, b in parts]).astype(np.int64),
        np.array(track_ids, np.int64),
        Boxes3D.concatenate([b for _, b in parts]),
    )


def write_tracking_labels(path: str | Path, frames: Iterable[FrameLabels]) -> Path:
    """Write the frames' exported labels as a tracking label file, atomically."""
    return atomic_write_text(path, format_tracking_lines(tracked_boxes(frames), False))


def read_tracking_labels(
    path: str | Path, state: ReviewState = ReviewState.ADDED
) -> dict[str, tuple[Label, ...]]:
    """Each frame's labels of a tracking label file, frame id → labels in file order (ids 0,
    1, ...; in ``state``, no provenance; track id None for -1). Raises
    :class:`~fusion_core.errors.LabelError` naming the file, line and field of a bad line."""
    lines = read_tracking_file(path)
    frames: dict[str, list[Label]] = {}
    for row in np.argsort(lines.frame_index, kind="stable"):
        labels = frames.setdefault(f"{int(lines.frame_index[row]):06d}", [])
        track = int(lines.track_id[row])
        box = lines.boxes[np.array([row])]
        labels.append(Label(len(labels), box, state, None, None if track < 0 else track))
    return {frame_id: tuple(labels) for frame_id, labels in frames.items()}
