"""Print how well each candidate 2D box of a fused object fits its label, to choose between them.

A fused object with a LiDAR box can take the camera's box or the projection of its 3D box
clipped to the image. On the *train* frames of the sample pack (the val frames are what
docs/results.md evaluates), for every matched pair of YOLOv8n-seg-640 with a LiDAR stream whose
3D box lies within 2 m (BEV centre) of a label of its class, the 2D IoU of each box with that
label's 2D box; grouped by class and by how much of the projection the image clips. The LiDAR
streams: the weight-free ``clusters`` detector, and the labels themselves (an ideal 3D box).

    python scripts/measure_box2d.py [--camera SPEC]
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.fusion import fuse
from fusion_core.geometry import iou_2d, project_boxes_extent, project_boxes_to_image
from fusion_core.kitti import KittiDataset
from fusion_core.model import Rule
from fusion_core.samples import sample_root
from fusion_core.sources import camera_source, lidar_source

CLASSES = ("Car", "Pedestrian", "Cyclist")
NEAR_M = 2.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--camera", default="yolo:" + str(sample_root() / "models" / "yolov8n-seg-640.onnx")
    )
    args = parser.parse_args()
    dataset = KittiDataset(sample_root() / "kitti", split="train")
    camera, clusters = camera_source(args.camera), lidar_source("clusters")
    config = FusionConfig()
    rows: dict[tuple[str, str, str], list[tuple[float, float]]] = defaultdict(list)
    refined: dict[tuple[str, str], list[tuple[float, float]]] = defaultdict(list)
    for frame_id in dataset.frame_ids:
        frame, labels = dataset.frame(frame_id), dataset.labels(frame_id)
        detections = camera(frame)
        truth = labels[np.isin(labels.class_name, CLASSES) & (labels.location[:, 2] > 0)]
        for stream, lidar in (("clusters", clusters(frame)), ("labels", truth)):
            for obj in fuse(frame, detections, lidar, config).objects:
                if obj.provenance.rule != Rule.MATCHED:
                    continue
                same = truth[truth.class_name == obj.class_name]
                if not len(same):
                    continue
                gap = np.hypot(*(same.location[:, [0, 2]] - obj.box.location[:, [0, 2]]).T)
                k = int(np.argmin(gap))
                if gap[k] > NEAR_M:
                    continue
                label2d = same.box2d[k : k + 1]
                box7 = obj.box.array7
                projected = project_boxes_to_image(box7, frame.calib.P2, frame.image_shape)
                extent = project_boxes_extent(box7, frame.calib.P2)[0]
                clipped = 1.0 - _area(projected[0]) / max(_area(extent), 1.0)
                band = "clipped < 0.1" if clipped < 0.1 else "clipped >= 0.1"
                camera_box = detections.xyxy[obj.provenance.camera_index][None]
                rows[stream, obj.class_name, band].append(
                    (
                        float(iou_2d(camera_box, label2d)[0, 0]),
                        float(iou_2d(projected, label2d)[0, 0]),
                    )
                )
                source = lidar.box2d[obj.provenance.lidar_index][None]
                if obj.provenance.refinement.applied and np.isfinite(source).all():
                    refined[stream, obj.class_name].append(
                        (
                            float(iou_2d(source, label2d)[0, 0]),
                            float(iou_2d(projected, label2d)[0, 0]),
                        )
                    )
    print(
        "| LiDAR stream | class | projection clipped | pairs | camera box IoU (median) "
        "| projection IoU (median) | projection better | camera ≥ 0.7 | projection ≥ 0.7 |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for (stream, name, band), pairs in sorted(rows.items()):
        a = np.array(pairs)
        print(
            f"| {stream} | {name} | {band} | {len(a)} | {np.median(a[:, 0]):.3f} | "
            f"{np.median(a[:, 1]):.3f} | {(a[:, 1] > a[:, 0]).sum()} | {(a[:, 0] >= 0.7).sum()} | "
            f"{(a[:, 1] >= 0.7).sum()} |"
        )
    _print_refined(refined)


def _print_refined(refined) -> None:
    print(
        "\n| LiDAR stream | class | refined pairs | source 2D box IoU (median) "
        "| refined projection IoU (median) | projection better |"
    )
    print("|---|---|---|---|---|---|")
    for (stream, name), pairs in sorted(refined.items()):
        a = np.array(pairs)
        print(
            f"| {stream} | {name} | {len(a)} | {np.median(a[:, 0]):.3f} | "
            f"{np.median(a[:, 1]):.3f} | {(a[:, 1] > a[:, 0]).sum()} |"
        )


def _area(box: np.ndarray) -> float:
    return float(max(box[2] - box[0], 0.0) * max(box[3] - box[1], 0.0))


if __name__ == "__main__":
    main()
