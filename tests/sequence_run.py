"""A run over tracking sequence 0001 frames 31–50, made cheaply: PointRCNN's boxes
(pointrcnn.toml, calibrated scores) and empty camera detections (where the camera is not the
point: every box is LiDAR-only, rescued or dropped by its calibrated score)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tracking_scene import write_empty_camera

from fusion_core.cli import main
from fusion_core.config import PAPER_CONFIG
from fusion_core.kitti import read_tracking_file, write_label

POINTRCNN_CONFIG = PAPER_CONFIG.parent / "pointrcnn.toml"


def sequence_inputs(dataset, root: Path) -> dict[str, Path]:
    """Empty camera detections of every frame, and each frame's labels as a label_2 file."""
    write_empty_camera(dataset, root / "camera")
    for frame_id in dataset.frame_ids:
        write_label(root / "labels" / f"{frame_id}.txt", dataset.labels(frame_id))
    return {"camera": root / "camera", "labels": root / "labels"}


def run_sequence(dataset, inputs, out: Path, *settings: str) -> Path:
    """``fusion-review run`` of frames 31–50 into ``out``, with ``--set`` ``settings``."""
    pointrcnn = dataset.root / "detections" / "pointrcnn"
    sets = [arg for s in settings for arg in ("--set", s)]
    args = ["run", str(dataset.root), "--frames", "31-50", "--camera", f"file2d:{inputs['camera']}"]
    args += ["--lidar", f"file3d:tracking={pointrcnn}", "--config", str(POINTRCNN_CONFIG)]
    assert main([*args, *sets, "--out", str(out)]) == 0
    return out


def gt_box(dataset, object_id: int, frame: int) -> list[float]:
    """The label_02 box (7,) rect of object ``object_id`` in frame index ``frame``."""
    truth = read_tracking_file(dataset.layout.labels_path)
    (row,) = np.flatnonzero((truth.track_id == object_id) & (truth.frame_index == frame))
    return truth.boxes.array7[row].tolist()
