"""``fusion-review run DATASET --camera SPEC --lidar SPEC --out DIR``: fuse a dataset's frames.

It writes a run folder (:mod:`fusion_core.runs.folder`): per frame NNNNNN the frame record
``frames/NNNNNN.json`` (the FusionResult with provenance and dropped candidates, the LiDAR
boxes), its KITTI exports ``fused/NNNNNN.txt`` and ``baseline/NNNNNN.txt`` and the camera
detections ``camera/NNNNNN.json`` (the spec ``file2d:DIR/camera`` reads them back), each file
atomically; and the run manifest ``run.json``: the config (``--config``, default
``resources/configs/paper.toml``, with any ``--set SECTION.KEY=VALUE`` applied), the source
specs, the frame ids and the frames that failed.

A rerun skips the frames done (their completion marker ``done/NNNNNN.json`` matches every one
of their files) and tries the failed ones again (``--force`` redoes all); it refuses an output
folder made with another config or other sources, which would mix two setups in one result set,
and one that another run of another setup is writing (its lock ``run.lock``). ``--force`` with
another setup in a folder with reviews is refused, naming the reviewed frames, unless
``--reviews keep-aside`` or ``--reviews discard`` says what to do with them. A frame that
cannot be read or processed is reported and the run goes on, ending with exit status 1;
``--fail-fast`` stops at it (exit status 2).
``--backend ray`` does the frames in Ray actors, locally or on a cluster (docs/scale.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fusion_core.cli.backend import add_backend_arguments, backend_of
from fusion_core.config import PAPER_CONFIG, load_config, with_settings
from fusion_core.errors import ConfigError, DatasetError
from fusion_core.fusion.engine import class_priors
from fusion_core.kitti import KittiDataset, is_frame_id
from fusion_core.runs import RunSetup, fuse_frames
from fusion_core.runs.pipeline import REVIEW_CHOICES


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="fuse camera and LiDAR detections over a dataset's frames",
        description="Fuse a camera source with a LiDAR source frame by frame; write fused and "
        "baseline KITTI result files, the camera detections and every frame's provenance.",
    )
    parser.add_argument("dataset", help="KITTI root (training/, ImageSets/) or a data folder")
    parser.add_argument("--camera", required=True, help="camera source spec, e.g. yolo:M.onnx")
    parser.add_argument("--lidar", required=True, help="LiDAR source spec, e.g. file3d:DIR")
    parser.add_argument(
        "--config", type=Path, help=f"fusion config TOML (default {PAPER_CONFIG.name})"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one config value (a TOML value), e.g. decisions.rescue=false; repeatable",
    )
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--frames", help="frame ids, comma-separated (e.g. 000134,7)")
    which.add_argument("--split", help="a split name in ImageSets/ or a split file")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    parser.add_argument(
        "--workers", type=int, default=1, help="processes, or Ray actors (default 1)"
    )
    add_backend_arguments(parser)
    parser.add_argument("--force", action="store_true", help="redo frames already written")
    parser.add_argument(
        "--reviews",
        choices=REVIEW_CHOICES,
        help="with --force and another setup: rename the folder's reviews aside "
        "(review-aside-STAMP/) or discard them (default: refuse when frames are reviewed)",
    )
    parser.add_argument(
        "--fail-fast",
        action="store_true",
        help="stop at the first frame that cannot be read or processed (default: record it in "
        "run.json, go on, exit with status 1)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    backend = backend_of(args)
    config = with_settings(load_config(args.config or PAPER_CONFIG), args.set)
    class_priors(config)  # a missing or incomplete priors file fails before anything is written
    dataset = KittiDataset(args.dataset, split=args.split)
    frame_ids = _selected_ids(dataset, args.frames)
    root, out = backend.shared_path(dataset.root), backend.shared_path(args.out)
    setup = RunSetup(str(root), args.split, args.camera, args.lidar, config, out)
    force, reviews = args.force, args.reviews
    outcome = fuse_frames(
        setup, frame_ids, args.workers, force, args.fail_fast, backend=backend, reviews=reviews
    )
    print(f"fused {outcome.fused} frames into {args.out} ({outcome.skipped} already done)")
    for failure in outcome.failed:
        print(f"fusion-review: {failure.line()}", file=sys.stderr)
    return 1 if outcome.failed else 0


def _selected_ids(dataset: KittiDataset, frames: str | None) -> list[str]:
    """The frames to fuse: those of ``--frames``, each once, else the dataset's (its split's);
    :class:`DatasetError` when that is none."""
    if frames is None:
        if dataset.split_path is not None and not dataset.frame_ids:
            raise DatasetError(
                f"{dataset.split_path}: lists {len(dataset.missing_ids)} frames, none of them "
                f"in {dataset.root}: no frames to fuse"
            )
        if not dataset.frame_ids:
            raise DatasetError(f"{dataset.root}: no frames (velodyne/NNNNNN.bin) to fuse")
        return list(dataset.frame_ids)
    ids = []
    for text in frames.replace(" ", ",").split(","):
        if not text:
            continue
        if not is_frame_id(text):
            raise ConfigError(f"--frames: expected frame ids (digits), got {text!r}")
        frame_id = f"{int(text):06d}"
        if frame_id not in dataset:
            raise DatasetError(f"--frames: frame {frame_id} is not in {dataset.root}")
        if frame_id in ids:
            raise ConfigError(f"--frames: frame {frame_id} is given twice")
        ids.append(frame_id)
    if not ids:
        raise ConfigError(f"--frames: expected comma-separated frame ids, got {frames!r}")
    return ids
