"""Tracking a dataset's sequence: its ego poses put every frame's boxes in one world frame, and
the boxes to track, from a tracking result file or a folder of per-frame result files."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fusion_core.errors import DatasetError
from fusion_core.kitti import KittiDataset, SequenceBoxes, read_results, read_tracking_file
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


def read_sequence_boxes(
    path: str | Path, dataset: KittiDataset, frame_ids: Sequence[str]
) -> SequenceBoxes:
    """The boxes of ``frame_ids`` from ``path``: a tracking result file (``SSSS.txt``, one line
    a box), a folder holding the sequence's, or a folder of KITTI result files ``NNNNNN.txt``,
    one a frame (a run's exports); :class:`DatasetError` when a frame's file is missing."""
    path = Path(path)
    sequence_file = path / f"{dataset.sequence}.txt"
    if path.is_file() or sequence_file.is_file():
        boxes = read_tracking_file(path if path.is_file() else sequence_file)
        keep = np.isin(boxes.frame_index, [dataset.frame_index(f) for f in frame_ids])
        return SequenceBoxes(boxes.frame_index[keep], boxes.track_id[keep], boxes.boxes[keep])
    missing = [f for f in frame_ids if not (path / f"{f}.txt").is_file()]
    if missing:
        raise DatasetError(
            f"{path}: no {dataset.sequence}.txt and no result file {missing[0]}.txt "
            f"({len(missing)} of the {len(frame_ids)} frames missing)"
        )
    frames = [read_results(path / f"{f}.txt") for f in frame_ids]
    indices = [dataset.frame_index(f) for f in frame_ids]
    return SequenceBoxes(
        np.repeat(np.asarray(indices, np.int64), [len(b) for b in frames]),
        np.full(sum(len(b) for b in frames), -1, np.int64),
        Boxes3D.concatenate(frames),
    )
