"""``fusion-review report DATASET --results DIR [--gt LABELS] --out DIR``: the batch QA report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fusion_core.cli.backend import add_backend_arguments, backend_of
from fusion_core.evaluation import CRITERIA


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report",
        help="render a run's frames and write an offline HTML QA report",
        description="Render every frame of a `fusion-review run` output folder (camera, "
        "bird's-eye and 3D views), evaluate baseline and fusion against the labels, and write "
        "one offline HTML report: summary tables, plots, a failure gallery and a page per frame.",
    )
    parser.add_argument("dataset", help="KITTI root (training/, ImageSets/) or a data folder")
    parser.add_argument(
        "--results", required=True, type=Path, help="output folder of `fusion-review run`"
    )
    parser.add_argument(
        "--gt",
        type=Path,
        help="label_2 folder or tracking label file label_02/SSSS.txt (default: the "
        "dataset's own labels)",
    )
    parser.add_argument("--out", required=True, type=Path, help="report folder")
    parser.add_argument(
        "--workers", type=int, default=1, help="processes, or Ray actors (default 1)"
    )
    add_backend_arguments(parser)
    parser.add_argument("--force", action="store_true", help="render frames already rendered")
    parser.add_argument(
        "--fail-fast",
        action="store_true",
        help="stop at the first frame that cannot be read or rendered (default: report it, go "
        "on, exit with status 1)",
    )
    parser.add_argument(
        "--no-3d",
        dest="scene3d",
        action="store_false",
        help="leave out the Open3D 3D view (faster)",
    )
    parser.add_argument(
        "--criterion",
        default="iou_loose",
        choices=[c.name for c in CRITERIA],
        help="matching criterion of the plots (default iou_loose)",
    )
    parser.add_argument(
        "--gallery-limit",
        type=int,
        default=400,
        help="most severe findings shown in the gallery (default 400)",
    )
    parser.set_defaults(func=report)


def report(args: argparse.Namespace) -> int:
    from fusion_core.report import build_report

    backend = backend_of(args)
    written = build_report(
        args.dataset,
        args.results,
        args.out,
        labels_dir=args.gt,
        workers=args.workers,
        force=args.force,
        scene3d=args.scene3d,
        criterion=args.criterion,
        gallery_limit=args.gallery_limit,
        fail_fast=args.fail_fast,
        backend=backend,
    )
    print(f"report: {written.index}")
    for failure in written.failed:
        print(f"fusion-review: {failure.line()}", file=sys.stderr)
    return 1 if written.failed else 0
