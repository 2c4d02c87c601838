"""``fusion-review eval RESULTS --gt LABELS [--split FILE|--frames F] [--json PATH] [--workers N]``.

Evaluates a folder of KITTI result files against label_2 ground truth: the official KITTI AP
(2D, BEV, 3D, AOS; easy / moderate / hard; 11 and 40 recall points) and the paper's per-class
precision, recall, F1 and mean IoU under each matching criterion. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from fusion_core.cli.frames import add_evaluated_frames, evaluated_frames
from fusion_core.evaluation.evaluate import evaluate_folder
from fusion_core.evaluation.results import Evaluation, write_json
from fusion_core.evaluation.rules import EVALUATED_CLASSES
from fusion_core.evaluation.tables import evaluation_markdown
from fusion_core.runs import recorded_boxes


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "eval",
        help="KITTI AP and the paper's P/R/F1/mIoU of a folder of result files",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    parser.add_argument("results", help="folder of KITTI result files NNNNNN.txt")
    add_common_arguments(parser)
    parser.set_defaults(func=run)


def class_list(text: str) -> tuple[str, ...]:
    """The class names of a ``--classes`` value: comma-separated, blanks dropped, at least one."""
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"expected comma-separated class names, got {text!r}")
    return names


def positive_int(text: str) -> int:
    """A ``--workers`` value: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value


def probability(text: str) -> float:
    """A score threshold such as ``--min-score``: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= 1.0:  # NaN fails too
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}")
    return value


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """The options ``eval`` and ``compare`` share."""
    parser.add_argument(
        "--gt",
        required=True,
        metavar="LABELS",
        help="label_2 folder (or a folder holding label_2/ or training/label_2/), or a "
        "tracking label file label_02/SSSS.txt",
    )
    add_evaluated_frames(parser)
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON here")
    parser.add_argument(
        "--min-score",
        type=probability,
        default=0.0,
        metavar="S",
        help="leave detections scoring below S out of the paper's metrics (default 0: all; "
        "the KITTI AP always uses all)",
    )
    parser.add_argument(
        "--classes",
        type=class_list,
        default=EVALUATED_CLASSES,
        metavar="LIST",
        help="comma-separated classes to evaluate (default: Car,Pedestrian,Cyclist)",
    )
    parser.add_argument(
        "--workers", type=positive_int, default=1, metavar="N", help="processes (default 1)"
    )


def evaluate_results(args: argparse.Namespace, results_dir: str | Path) -> Evaluation:
    """The evaluation of one results folder under the shared options; a run folder's ``fused/``
    or ``baseline/`` is evaluated on its frame records' full-precision boxes."""
    return evaluate_folder(
        results_dir,
        args.gt,
        evaluated_frames(args),
        args.workers,
        progress=True,
        min_score=args.min_score,
        classes=args.classes,
        read_detections=recorded_boxes(results_dir),
    )


def run(args: argparse.Namespace) -> int:
    evaluation = evaluate_results(args, args.results)
    print(evaluation_markdown({str(args.results): evaluation}), end="")
    if args.json:
        write_json(args.json, evaluation)
    return 0
