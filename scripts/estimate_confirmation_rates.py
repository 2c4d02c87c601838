"""Write a stream's confirmation rates file: how often it matches right and wrong candidates.

The fused probability of an unmatched candidate (``fusion_core/fusion/probability.py``) weighs the
other stream's silence by that stream's rates, per class: ``detection_rate`` P(match | the
candidate is a true object), ``false_alarm_rate`` P(match | it is none), each the posterior mean
(k + 1) / (n + 2) of k matches in n candidates. Pedestrian and Cyclist are pooled (a camera
Pedestrian may match a LiDAR Cyclist, and the sample frames hold few of either). Right is the
loose criterion (3D IoU ≥ 0.5 Car, 0.25 Pedestrian / Cyclist with a label of the class), wrong
the rest; a wrong box on a Van or a DontCare region is not counted
(``calibrate_lidar_scores.judged``). No evaluation frame is used:

* ``camera SPEC``: the camera stream confirming LiDAR boxes, on the *train* frames of the sample
  pack (ImageSets/train.txt; the val frames are what docs/results.md evaluates). Right boxes are
  the frames' labels of the three classes given to fusion as the LiDAR stream, wrong ones the
  wrong boxes of the weight-free ``clusters`` detector; a box counts where the camera could see
  it (``fusion_core.fusion.decisions.camera_could_see``), as fusion's own ranking says.
* ``lidar DETECTIONS_DIR``: a LiDAR detector confirming camera objects, on the KITTI val frames
  *outside* the sample pack (labels ``labels_full``, as ``calibrate_lidar_scores.py``), which
  have no images. A true camera object is a label the camera can detect (KITTI's hard level:
  2D height ≥ 25 px, occlusion ≤ 2, truncation ≤ 0.5), confirmed when a detection of a
  compatible class has its centre within ``match_distance_m``. A false camera object lies
  anywhere in the camera's view: it is confirmed when a wrong detection falls within
  ``match_distance_m`` of it, for wrong detections scattered uniformly over the view up to
  ``VIEW_RANGE_M`` (1 − exp(−density · π r²)). Classes the detector never outputs get no rates.

    python scripts/estimate_confirmation_rates.py camera yolo:MODEL.onnx --out FILE.toml
    python scripts/estimate_confirmation_rates.py lidar DETECTIONS_DIR --out FILE.toml
"""

from __future__ import annotations

import argparse
import math
from collections import Counter
from pathlib import Path

import numpy as np
from calibrate_lidar_scores import judged

from fusion_core.config import FusionConfig
from fusion_core.evaluation.rules import too_hard
from fusion_core.fusion import fuse
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import KittiDataset, read_label, read_results, read_split
from fusion_core.model import Boxes3D
from fusion_core.samples import sample_root
from fusion_core.sources import camera_source, lidar_source

CLASSES = ("Car", "Pedestrian", "Cyclist")
#: rates are pooled over these groups of classes
GROUPS = {"Car": "Car", "Pedestrian": "person", "Cyclist": "person"}
RIGHT_IOU = {"Car": 0.5, "Pedestrian": 0.25, "Cyclist": 0.25}
#: how far from the camera a false camera object may lie (KITTI labels reach ~70 m)
VIEW_RANGE_M = 80.0


def camera_counts(camera_spec: str) -> tuple[Counter, Counter, list[str]]:
    """(matched, seen) counts by (group, right) of LiDAR boxes the camera could see, and the
    frame ids used."""
    dataset = KittiDataset(sample_root() / "kitti", split="train")
    camera, clusters = camera_source(camera_spec), lidar_source("clusters")
    config = FusionConfig(camera_rates="", lidar_rates="")
    matched, seen = Counter(), Counter()
    for frame_id in dataset.frame_ids:
        frame, labels = dataset.frame(frame_id), dataset.labels(frame_id)
        detections = camera(frame)
        truth = labels[np.isin(labels.class_name, CLASSES) & (labels.location[:, 2] > 0)]
        boxes = clusters(frame)
        wrong = np.zeros(len(boxes), bool)
        for name in CLASSES:
            rows = np.flatnonzero(boxes.class_name == name)
            counted, right = judged(boxes[rows], labels, name, RIGHT_IOU[name])
            wrong[rows[counted & ~right]] = True
        for lidar, is_right, keep in ((truth, True, None), (boxes, False, wrong)):
            for entry in fuse(frame, detections, lidar, config).ranked:
                j = entry.lidar_index
                if j is None or not entry.camera_view or (keep is not None and not keep[j]):
                    continue
                key = (GROUPS[str(lidar.class_name[j])], is_right)
                seen[key] += 1
                matched[key] += entry.camera_index is not None
    return matched, seen, dataset.frame_ids


def lidar_counts(detections_dir: Path, match_distance_m: float) -> tuple[Counter, Counter, dict]:
    """(matched, seen) counts by (group, True) of the labels a camera detects, and by group the
    mean number of wrong detections per frame (``"wrong_per_frame"``) and the frames used."""
    kitti = sample_root() / "kitti"
    held_out = set(KittiDataset(kitti).frame_ids)
    frame_ids = [i for i in read_split(kitti / "ImageSets" / "val.txt") if i not in held_out]
    matched, seen, wrong = Counter(), Counter(), Counter()
    outputs: set[str] = set()
    used = 0
    for frame_id in frame_ids:
        path = detections_dir / f"{frame_id}.txt"
        if not path.is_file():
            continue
        used += 1
        found = read_results(path)
        labels = read_label(kitti / "labels_full" / "label_2" / f"{frame_id}.txt")
        hard = ~too_hard(labels, 2)
        for name in CLASSES:
            mine = found[found.class_name == name]
            outputs.update([name] if len(mine) else [])
            counted, right = judged(mine, labels, name, RIGHT_IOU[name])
            wrong[GROUPS[name]] += int((counted & ~right).sum())
        for k in np.flatnonzero(hard & np.isin(labels.class_name, CLASSES)):
            group = GROUPS[str(labels.class_name[k])]
            compatible = np.array([GROUPS.get(str(c)) == group for c in found.class_name], bool)
            near = _centre_distance(labels[[k]], found[compatible]) <= match_distance_m
            seen[group, True] += 1
            matched[group, True] += bool(near.any())
    groups = {GROUPS[name] for name in outputs}
    return matched, seen, {g: wrong[g] / max(used, 1) for g in groups} | {"frames": used}


def _centre_distance(one: Boxes3D, many: Boxes3D) -> np.ndarray:
    return np.linalg.norm(many.center - one.center, axis=1)


def _rate(k: int, n: int) -> float:
    return (k + 1) / (n + 2)


def _table(name: str, detection: tuple[int, int], false_alarm: float, wrong: int) -> str:
    k, n = detection
    return (
        f"[{name}]\ndetection_rate = {_rate(k, n):.4f}   # {k} of {n} right candidates matched\n"
        f"false_alarm_rate = {false_alarm:.4f}\nright = {n}\nwrong = {wrong}\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stream", choices=("camera", "lidar"))
    parser.add_argument("source", help="camera source spec, or a LiDAR detections folder")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    tables = []
    if args.stream == "camera":
        matched, seen, frame_ids = camera_counts(args.source)
        head = (
            f"# How {args.source} confirms LiDAR boxes it could see, on the {len(frame_ids)} "
            "train frames of the sample pack"
        )
        for name in CLASSES:
            group = GROUPS[name]
            k_wrong, n_wrong = matched[group, False], seen[group, False]
            tables.append(
                _table(
                    name,
                    (matched[group, True], seen[group, True]),
                    _rate(k_wrong, n_wrong),
                    n_wrong,
                )
                + f"# false alarms: {k_wrong} of {n_wrong} wrong clusters boxes matched\n"
            )
    else:
        match_distance_m = FusionConfig().matching.match_distance_m
        matched, seen, wrong = lidar_counts(Path(args.source), match_distance_m)
        frames = wrong.pop("frames")
        half_angle = math.atan2(1242 / 2, 721.5)  # KITTI image_2: 1242 px wide, fx ≈ 721.5 px
        view_area_m2 = half_angle * VIEW_RANGE_M**2
        head = (
            f"# How {args.source} confirms camera objects, on {frames} KITTI val frames outside "
            f"the sample pack (match_distance_m {match_distance_m})"
        )
        for name in CLASSES:
            group = GROUPS[name]
            if group not in wrong:
                continue
            density = wrong[group] / view_area_m2
            false_alarm = 1.0 - math.exp(-density * math.pi * match_distance_m**2)
            tables.append(
                _table(name, (matched[group, True], seen[group, True]), false_alarm, 0)
                + f"# false alarms: {wrong[group]:.2f} wrong detections a frame over "
                f"{view_area_m2:.0f} m2 of view\n"
            )
    text = (
        f"{head};\n# written by scripts/estimate_confirmation_rates.py (do not edit by hand).\n"
        "# Pedestrian and Cyclist are pooled.\n\n" + "\n".join(tables)
    )
    atomic_write_text(args.out, text)
    print(text, end="")


if __name__ == "__main__":
    main()
