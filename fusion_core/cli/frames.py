"""The frame selection the commands share.

``--sequence SSSS`` names the sequence of a tracking or odometry root (its only one by default);
``--frames`` lists frame ids and ranges, comma-separated: ``31-50``, ``0,5,10-12``,
``000134,7`` (a range includes both ends; in a sequence a frame id is the frame's index);
``--split`` a split file instead of ``--frames``. ``run`` and ``info`` select a dataset's frames
(:func:`add_frame_arguments`); ``eval``, ``compare`` and ``whatif`` the frames of result files
(:func:`add_evaluated_frames`).
"""

from __future__ import annotations

import argparse

from fusion_core.errors import ConfigError, DatasetError
from fusion_core.kitti import KittiDataset, is_frame_id


def add_frame_arguments(parser: argparse.ArgumentParser, split_help: str) -> None:
    """Add ``--sequence`` and ``--frames``, or ``--split``, to ``parser``."""
    parser.add_argument(
        "--sequence",
        help="the sequence of a tracking or odometry dataset, e.g. 0001 or 4 (default: its "
        "only one)",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--frames",
        help="frame ids and ranges, comma-separated: 31-50, 0,5,10-12, 000134,7 (in a "
        "sequence a frame's id is its index)",
    )
    which.add_argument("--split", help=split_help)


def dataset_of(args: argparse.Namespace) -> KittiDataset:
    """The dataset ``args.dataset`` with ``--split`` or ``--sequence``."""
    return KittiDataset(args.dataset, split=args.split, sequence=args.sequence)


def selected_ids(dataset: KittiDataset, frames: str | None) -> list[str]:
    """The frames ``frames`` selects (:func:`parse_frames`), else all the dataset's (its split's
    or sequence's); :class:`DatasetError` when that is none."""
    if frames is not None:
        return parse_frames(dataset, frames)
    if dataset.split_path is not None and not dataset.frame_ids:
        raise DatasetError(
            f"{dataset.split_path}: lists {len(dataset.missing_ids)} frames, none of them "
            f"in {dataset.root}: no frames"
        )
    if not dataset.frame_ids:
        raise DatasetError(f"{dataset.root}: no frames (velodyne/NNNNNN.bin)")
    return list(dataset.frame_ids)


def parse_frames(dataset: KittiDataset, frames: str) -> list[str]:
    """The frame ids of ``--frames`` (:func:`frame_list`), each in the dataset:
    :class:`DatasetError` otherwise."""
    ids = frame_list(frames)
    for frame_id in ids:
        if frame_id not in dataset:
            where = "" if dataset.sequence is None else f" sequence {dataset.sequence} of"
            raise DatasetError(f"--frames: frame {frame_id} is not in{where} {dataset.root}")
    return ids


def frame_list(frames: str) -> list[str]:
    """The frame ids of ``--frames``, ids and ``FIRST-LAST`` ranges, in the order given, each
    given once (six digits); :class:`ConfigError` otherwise."""
    ids: list[str] = []
    for text in frames.replace(" ", ",").split(","):
        if not text:
            continue
        first, dash, last = text.partition("-")
        if not is_frame_id(first) or (dash and not is_frame_id(last)):
            raise ConfigError(
                f"--frames: expected frame ids (digits) or ranges (31-50), got {text!r}"
            )
        stop = int(last) if dash else int(first)
        if stop < int(first):
            raise ConfigError(f"--frames: range {text!r} ends before it starts")
        for index in range(int(first), stop + 1):
            frame_id = f"{index:06d}"
            if frame_id in ids:
                raise ConfigError(f"--frames: frame {frame_id} is given twice")
            ids.append(frame_id)
    if not ids:
        raise ConfigError(f"--frames: expected comma-separated frame ids, got {frames!r}")
    return ids


def add_evaluated_frames(parser: argparse.ArgumentParser) -> None:
    """Add ``--split FILE`` or ``--frames`` (ids and ranges) of the frames to evaluate."""
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--split",
        metavar="FILE",
        help="ImageSets file of the frames to evaluate (default: every result file)",
    )
    which.add_argument(
        "--frames", help="frame ids and ranges to evaluate, comma-separated: 31-50, 0,5,10-12"
    )


def evaluated_frames(args: argparse.Namespace) -> str | list[str] | None:
    """What ``--split`` or ``--frames`` chose: a split file, frame ids, or None (all)."""
    return args.split if args.frames is None else frame_list(args.frames)
