"""Median time of ``fuse`` (sync, lifting, matching, decisions, refinement) per frame.

Detections are computed first and not timed: YOLOv8n-seg-640 on every frame, with the real
PointPillars outputs on frame 000134 and Point-GNN's cars on the 16 val frames of the sample
pack. Each frame is fused REPEATS times, each time on a fresh Frame over the same arrays, so
the projection of the scan (step 1) is timed too. BLAS runs single-threaded: fusion's matrices
are tiny and thread hand-offs only cost time. Target: ≤ 20 ms. A second line times what a run
does per frame: the same fusion and its decision inputs recorded
(:func:`~fusion_core.fusion.recorded.capture`: every possible override box, every draft box
refined).

    .venv/bin/python benchmarks/fusion.py
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits
from timing import median_ms

from fusion_core.config import FusionConfig
from fusion_core.fusion import FrameFusion, fuse
from fusion_core.fusion.engine import decide
from fusion_core.fusion.recorded import capture
from fusion_core.kitti import KittiDataset
from fusion_core.model import Frame
from fusion_core.samples import sample_root
from fusion_core.sources import camera_source, lidar_source

REPEATS = 7


def cases():
    """(frame, detections2d, boxes3d) of every benchmark frame, detections computed once."""
    root = sample_root()
    kitti = root / "kitti"
    camera = camera_source(f"yolo:{root / 'models' / 'yolov8n-seg-640.onnx'}")
    runs = [
        (
            KittiDataset(kitti / "reduced" / "training"),
            lidar_source(f"file3d:zhulf0804={kitti / 'detections' / 'pointpillars_zhulf0804'}"),
        ),
        (
            KittiDataset(kitti, split="val"),
            lidar_source(f"file3d:{kitti / 'detections' / 'pointgnn_car_val'}"),
        ),
    ]
    for dataset, lidar in runs:
        for frame in dataset:
            arrays = Frame.from_arrays(
                frame.frame_id, frame.calib, frame.image, np.asarray(frame.points_velo)
            )
            yield arrays, camera(frame), lidar(frame)


def fuse_fresh(case) -> None:
    """Fuse one case on a fresh Frame over its arrays, so its projection is not cached."""
    frame, dets, boxes = case
    fuse(
        Frame.from_arrays(frame.frame_id, frame.calib, frame.image, frame.points_velo), dets, boxes
    )


def fuse_and_record(case) -> None:
    """Fuse one case as :func:`fuse_fresh` does, and record its decision inputs, as a run does."""
    frame, dets, boxes = case
    fresh = Frame.from_arrays(frame.frame_id, frame.calib, frame.image, frame.points_velo)
    fusion = FrameFusion(fresh, dets, boxes, FusionConfig())
    decide(fusion)
    capture(fusion)


def main() -> None:
    frames = list(cases())
    with threadpool_limits(1):
        wall, cpu = median_ms(fuse_fresh, frames * REPEATS)
        recorded_wall, recorded_cpu = median_ms(fuse_and_record, frames * REPEATS)
    print(f"frames: {len(frames)}, repeats: {REPEATS}")
    print(
        f"median fusion + refinement time per frame: {wall:.1f} ms wall, {cpu:.1f} ms CPU "
        "(target <= 20 ms)"
    )
    print(
        f"median fusion + decision inputs recorded per frame: {recorded_wall:.1f} ms wall, "
        f"{recorded_cpu:.1f} ms CPU"
    )


if __name__ == "__main__":
    main()
