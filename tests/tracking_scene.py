"""Synthetic drives for the tracking tests: an ego vehicle driving straight ahead at 10 m/s past
objects given in the world; and empty camera detections for a run of a real sequence."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fusion_core.kitti import KittiDataset
from fusion_core.model import Boxes3D, Detections2D
from fusion_core.sources.coco_json import detections_path, write_detections

#: a car's size (h, w, l), metres
CAR = (1.5, 1.6, 4.0)
EGO_SPEED_MPS = 10.0
PERIOD_S = 0.1


def ego_poses(frames: int) -> np.ndarray:
    """(T, 4, 4) rect → world of an ego vehicle driving straight ahead (rect z) at 10 m/s."""
    poses = np.repeat(np.eye(4)[None], frames, axis=0)
    poses[:, 2, 3] = EGO_SPEED_MPS * PERIOD_S * np.arange(frames)
    return poses


def frame_boxes(objects: list[tuple[str, float, float, float]], ego_z: float) -> Boxes3D:
    """Boxes of (class, world x, world z, heading) objects as seen by the ego at ``ego_z``."""
    if not objects:
        return Boxes3D.empty()
    names = [o[0] for o in objects]
    location = np.array([[o[1], 1.7, o[2] - ego_z] for o in objects])
    return Boxes3D.create(names, location, np.tile(CAR, (len(objects), 1)), [o[3] for o in objects])


def drive(scene, frames: int):
    """``scene(t) → objects`` at each frame, seen from the moving ego: (frames, poses)."""
    poses = ego_poses(frames)
    return [frame_boxes(scene(t), poses[t, 2, 3]) for t in range(frames)], poses


def write_empty_camera(dataset: KittiDataset, folder: Path) -> Path:
    """``folder`` holding no camera detection for each frame of ``dataset`` (a ``file2d:``
    stream: a run whose every box is LiDAR-only)."""
    for frame_id in dataset.frame_ids:
        frame = dataset.frame(frame_id)
        empty = Detections2D.empty(frame.image_shape)
        write_detections(detections_path(folder, frame_id), empty, frame.image_shape, frame_id)
    return folder
