"""``fusion-review info [DATASET] [--sequence S] [--frames F|--split NAME|FILE] [--deep]``: what
a KITTI dataset holds.

Prints frames, the ImageSets splits' counts among those frames (object layout), or the
sequence's time span, the distance driven and the labelled tracks (tracking and odometry
layouts, from the ego poses and label_02), ground-truth objects per class,
image sizes (from the PNG headers) and points per scan (min / median / max, from the velodyne
file sizes alone). Every calib and label file is read, so a malformed one is reported as one
line; images and scans are only checked by their headers and sizes unless ``--deep``, which
decodes every image and reads every scan in full.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from fusion_core.cli.frames import add_frame_arguments, dataset_of, selected_ids
from fusion_core.kitti import (
    KittiDataset,
    read_image,
    read_split,
    read_velodyne,
    velodyne_point_count,
)

#: the ``checked`` row: what was read to check the files
HEADER_CHECK = "calib and label files; images by PNG header, scans by size (--deep: all in full)"
DEEP_CHECK = "calib, label, image and scan files, all read in full"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "info",
        help="summarise a KITTI dataset (the sample data by default)",
        description="Summarise a KITTI dataset: frames, splits, objects per class, points a scan.",
    )
    parser.add_argument(
        "dataset",
        nargs="?",
        help="KITTI root with training/ and ImageSets/, or a folder with calib/ velodyne/ ...",
    )
    add_frame_arguments(parser, "restrict to a split: a name in ImageSets/ or a file")
    parser.add_argument(
        "--deep",
        action="store_true",
        help="also decode every image and read every scan in full (by default only the image "
        "headers and the scan sizes are checked)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.dataset is None:
        from fusion_core.samples import sample_dataset

        dataset = sample_dataset(args.split)
    else:
        dataset = dataset_of(args)
    frame_ids = None if args.frames is None else selected_ids(dataset, args.frames)
    print(format_table(info_rows(dataset, args.deep, frame_ids)))
    return 0


def info_rows(
    dataset: KittiDataset, deep: bool = False, frame_ids: list[str] | None = None
) -> list[tuple[str, str]]:
    """(label, value) rows describing ``frame_ids`` (default: the dataset's selected frames);
    ``deep``: every image decoded and every scan read (a file that fails raises its reader's
    error)."""
    frame_ids = list(dataset.frame_ids if frame_ids is None else frame_ids)
    frames = set(frame_ids)
    rows = [("dataset", str(dataset.root))]
    if dataset.split_path is not None:
        rows.append(
            ("split", f"{dataset.split_path} ({len(dataset.missing_ids)} listed not on disk)")
        )
    if dataset.sequence is None:
        rows.append(("frames", str(len(frames))))
    else:
        rows.extend(sequence_rows(dataset, frame_ids))
    for name, path in dataset.split_files.items():
        listed = read_split(path)
        rows.append(
            (f"  in {name}", f"{len(frames.intersection(listed))} (of {len(listed)} listed)")
        )
    labelled = [i for i in frame_ids if dataset.has_labels(i)]
    rows.append(("labelled frames", str(len(labelled))))
    objects = Counter()
    for frame_id in labelled:
        objects.update(dataset.labels(frame_id).class_name.tolist())
    for name, count in sorted(objects.items(), key=lambda item: (-item[1], item[0])):
        rows.append((f"  {name}", str(count)))
    frames_read = [dataset.frame(i) for i in frame_ids]  # reads (checks) each calib
    if frames_read and dataset.image_path(frame_ids[0]).parent.is_dir():
        sizes = Counter(frame.image_shape for frame in frames_read)
        rows.append(
            (
                "image sizes",
                ", ".join(f"{w}x{h} ({n})" for (h, w), n in sorted(sizes.items())),
            )
        )
    if frame_ids and dataset.velodyne_path(frame_ids[0]).parent.is_dir():
        counts = [velodyne_point_count(dataset.velodyne_path(i)) for i in frame_ids]
        rows.append(
            (
                "points per frame",
                f"min {min(counts)}, median {int(np.median(counts))}, max {max(counts)}",
            )
        )
    if deep:
        for frame_id in frame_ids:
            images = dataset.image_path(frame_id).parent.is_dir()
            scans = dataset.velodyne_path(frame_id).parent.is_dir()
            if images:
                read_image(dataset.image_path(frame_id))
            if scans:
                read_velodyne(dataset.velodyne_path(frame_id))
    rows.append(("checked", DEEP_CHECK if deep else HEADER_CHECK))
    return rows


def sequence_rows(dataset: KittiDataset, frame_ids: list[str]) -> list[tuple[str, str]]:
    """The rows of a sequence's frames ``frame_ids``: the sequence, the frames (count and
    range), their time span and distance driven (from the ego poses), the labelled tracks."""
    indices = [dataset.frame_index(i) for i in frame_ids]
    first, last = min(indices, default=0), max(indices, default=0)
    rows = [
        ("sequence", f"{dataset.sequence} ({dataset.layout.kind})"),
        ("frames", f"{len(indices)} ({first}–{last})" if indices else "0"),
    ]
    poses = dataset.ego_poses()
    if poses is not None and indices and first in poses and last in poses:
        rows.append(("time span", f"{poses.time(last) - poses.time(first):.1f} s"))
        rows.append(("distance driven", f"{poses.distance_m(first, last):.1f} m"))
    if indices and dataset.has_labels(frame_ids[0]):
        labels = dataset.sequence_labels
        chosen = np.isin(labels.frame_index, indices) & (labels.track_id >= 0)
        tracks = dict(zip(labels.track_id[chosen], labels.boxes.class_name[chosen], strict=True))
        classes = Counter(tracks.values())
        by_class = ", ".join(f"{name} {n}" for name, n in sorted(classes.items()))
        rows.append(("labelled tracks", f"{len(tracks)} ({by_class})"))
    return rows


def format_table(rows: list[tuple[str, str]]) -> str:
    width = max(len(label) for label, _ in rows)
    return "\n".join(f"{label:<{width}}  {value}" for label, value in rows)
