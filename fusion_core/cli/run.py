"""``fusion-review run DATASET --camera SPEC --lidar SPEC --out DIR``: fuse a dataset's frames.

It writes a run folder (:mod:`fusion_core.runs.folder`): per frame NNNNNN the frame record
``frames/NNNNNN.json`` (the FusionResult with provenance and dropped candidates, the LiDAR
boxes), its KITTI exports ``fused/NNNNNN.txt`` and ``baseline/NNNNNN.txt`` and the camera
detections ``camera/NNNNNN.json`` (the spec ``file2d:DIR/camera`` reads them back), each file
atomically; and the run manifest ``run.json``: the config (``--config``, default
``resources/configs/paper.toml``, with any ``--set SECTION.KEY=VALUE`` applied), the source
specs, the sequence, the frame ids and the frames that failed. A tracking or odometry dataset
is one sequence (``--sequence 0001``, its only one by default) and ``--frames`` takes ranges
(``--frames 31-50``, :mod:`fusion_core.cli.frames`); each frame record names its sequence and
frame index.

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
from fusion_core.cli.frames import add_frame_arguments, dataset_of, selected_ids
from fusion_core.config import PAPER_CONFIG, load_config, with_settings
from fusion_core.fusion.engine import class_priors
from fusion_core.runs import RunSetup, fuse_frames
from fusion_core.runs.pipeline import REVIEW_CHOICES


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "run",
        help="fuse camera and LiDAR detections over a dataset's frames",
        description="Fuse a camera source with a LiDAR source frame by frame; write fused and "
        "baseline KITTI result files, the camera detections and every frame's provenance.",
    )
    parser.add_argument(
        "dataset",
        help="KITTI root: object (training/, ImageSets/, or a data folder), tracking "
        "(training/image_02/SSSS/) or odometry (sequences/SS/)",
    )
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
    add_frame_arguments(parser, "a split name in ImageSets/ or a split file")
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
    dataset = dataset_of(args)
    frame_ids = selected_ids(dataset, args.frames)
    root, out = backend.shared_path(dataset.root), backend.shared_path(args.out)
    setup = RunSetup(str(root), args.split, args.camera, args.lidar, config, out, dataset.sequence)
    force, reviews = args.force, args.reviews
    outcome = fuse_frames(
        setup, frame_ids, args.workers, force, args.fail_fast, backend=backend, reviews=reviews
    )
    print(f"fused {outcome.fused} frames into {args.out} ({outcome.skipped} already done)")
    for failure in outcome.failed:
        print(f"fusion-review: {failure.line()}", file=sys.stderr)
    return 1 if outcome.failed else 0
