"""Tracking a dataset's sequence: its ego poses put every frame's boxes in one world frame."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fusion_core.errors import DatasetError
from fusion_core.kitti import KittiDataset, SequenceBoxes
from fusion_core.model import Boxes3D
from fusion_core.tracking.config import TrackerConfig
from fusion_core.tracking.tracker import TrackSet, track


def world_from_rect(dataset: KittiDataset, frame_ids: Sequence[str]) -> np.ndarray:
    """(T, 4, 4) each frame's rect → the sequence's world frame (ego pose ∘ calibration);
    :class:`DatasetError` when the sequence has no ego poses."""
    poses = dataset.ego_poses()
    if poses is None:
        raise DatasetError(
            f"{dataset.root}: no ego poses for sequence {dataset.sequence} (oxts/SSSS.txt of a "
            "tracking layout, poses/SS.txt of an odometry one): tracks need them"
        )
    missing = [f for f in frame_ids if dataset.frame_index(f) not in poses]
    if missing:
        raise DatasetError(f"{dataset.root}: frame {missing[0]} has no ego pose")
    return np.array(
        [
            poses.world_from_rect(dataset.frame_index(f), dataset.frame(f).calib.rect_to_velo)
            for f in frame_ids
        ]
    )


def track_sequence(
    dataset: KittiDataset,
    frame_ids: Sequence[str],
    boxes: SequenceBoxes,
    config: TrackerConfig | None = None,
) -> tuple[TrackSet, list[Boxes3D]]:
    """Track ``boxes`` (a tracking result file's detections, their track ids ignored) over
    ``frame_ids`` of the dataset's sequence: the tracks, and each frame's boxes they index."""
    indices = [dataset.frame_index(f) for f in frame_ids]
    frames = [boxes.frame(i)[0] for i in indices]
    tracks = track(frames, world_from_rect(dataset, frame_ids), config, frame_ids=indices)
    return tracks, frames
