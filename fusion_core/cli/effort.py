"""``fusion-review effort RUN --gt LABELS``: how many corrections turn a run's labels into the
ground truth, for the LiDAR-only baseline and the fused output side by side.

Finds, per frame, the shortest corrections script (reject each false positive, fix the class,
fit or set the geometry of boxes short of the strictest criterion, add each missed object),
applies it through review sessions on copies of the run, and prints the corrections per frame
by kind. The run is left as it is unless ``--apply``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from fusion_core.annotation.effort import (
    EFFORT_ANNOTATOR,
    FrameEffort,
    RunEffort,
    effort_steps,
    measure_effort,
    total,
)
from fusion_core.annotation.script import apply_script, write_script
from fusion_core.annotation.track_effort import measure_track_effort
from fusion_core.cli.dataset import add_dataset_argument
from fusion_core.cli.eval import class_list, positive_int
from fusion_core.errors import FusionReviewError
from fusion_core.evaluation.evaluate import resolve_labels_dir
from fusion_core.io_utils import atomic_write_text
from fusion_core.runs import RunFolder


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "effort",
        help="count the corrections that turn a run's labels into the ground truth, "
        "LiDAR-only baseline vs fused",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    parser.add_argument("run", type=Path, help="output folder of `fusion-review run`")
    parser.add_argument(
        "--gt",
        required=True,
        metavar="LABELS",
        help="label_2 folder (or a folder holding label_2/ or training/label_2/), or a "
        "tracking label file label_02/SSSS.txt",
    )
    parser.add_argument(
        "--classes",
        type=class_list,
        metavar="LIST",
        help="comma-separated classes to correct (default: those of Car,Pedestrian,Cyclist "
        "the run fuses)",
    )
    parser.add_argument(
        "--script",
        type=Path,
        metavar="PATH",
        help="write the fused output's corrections script here (`fusion-review apply RUN PATH`)",
    )
    parser.add_argument(
        "--baseline-script",
        type=Path,
        metavar="PATH",
        help="write the baseline's corrections script here (it applies to OUT/baseline)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="keep the corrected copies in this new or empty folder: DIR/fused/ and "
        "DIR/baseline/, run folders with their reviews (default: a temporary folder)",
    )
    parser.add_argument(
        "--apply",
        action="store_true",
        help="also apply the fused output's script to RUN's own reviews (all or nothing)",
    )
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON here")
    parser.add_argument(
        "--annotator",
        default=EFFORT_ANNOTATOR,
        help=f"whom the corrections are journalled under (default {EFFORT_ANNOTATOR!r})",
    )
    add_dataset_argument(parser)
    parser.add_argument(
        "--workers", type=positive_int, default=1, metavar="N", help="processes (default 1)"
    )
    parser.add_argument(
        "--tracks",
        action="store_true",
        help="also the effort with track operations first (a sequence run; --gt its "
        "label_02/SSSS.txt)",
    )
    parser.add_argument(
        "--track-script",
        type=Path,
        metavar="PATH",
        help="with --tracks: write the correction with track operations here, as one "
        "corrections script (`fusion-review apply RUN PATH`)",
    )
    parser.set_defaults(func=run)


def _ids(count: int) -> str:
    return f"{count} box track id{'s' * (count != 1)} set"


def run(args: argparse.Namespace) -> int:
    if args.track_script and not args.tracks:
        raise FusionReviewError("--track-script: needs --tracks")
    if args.tracks and not Path(args.gt).is_file():
        raise FusionReviewError(f"--tracks: --gt {args.gt}: expected a label_02/SSSS.txt file")
    if args.tracks and RunFolder(args.run).manifest().sequence is None:
        raise FusionReviewError(f"--tracks: {args.run} is a run over object frames, no sequence")
    labels_dir = resolve_labels_dir(args.gt)
    with tempfile.TemporaryDirectory(prefix="fusion-review-effort-") as scratch:
        effort = measure_effort(
            args.run,
            labels_dir,
            args.out or scratch,
            args.classes,
            args.annotator,
            args.dataset,
            args.workers,
            progress=True,
        )
    print(effort_markdown(effort), end="")
    if args.tracks:
        with tempfile.TemporaryDirectory(prefix="fusion-review-effort-") as scratch:
            tracked = measure_track_effort(args.run, labels_dir, scratch, args.dataset)
        print(
            f"With track operations: {tracked.with_tracks} corrections "
            f"({len(tracked.track_script)} track operations costing "
            f"{tracked.track_corrections}: "
            f"{'; '.join(op.describe() for op in tracked.track_script) or 'none'}; then "
            f"{tracked.frame_operations_after} frame operations and "
            f"{_ids(len(tracked.track_ids))}), frame by frame {tracked.without_tracks} "
            f"({tracked.frame_by_frame_operations} frame operations and "
            f"{_ids(len(tracked.frame_by_frame_ids))})."
        )
        if args.track_script:
            write_script(args.track_script, tracked.steps())
            print(f"wrote {args.track_script}")
    steps = effort_steps(effort.fused)
    for path, frames in ((args.script, effort.fused), (args.baseline_script, effort.baseline)):
        if path:
            write_script(path, effort_steps(frames))
            print(f"wrote {path}")
    if args.json:
        figures = {"run": str(args.run), "gt": str(labels_dir), **effort.to_dict()}
        if args.tracks:
            figures["tracks"] = tracked.to_dict()
        atomic_write_text(args.json, json.dumps(figures, indent=2) + "\n")
    if args.apply:
        script = args.script or "the effort script"
        counts = apply_script(args.run, steps, args.annotator, args.dataset, script=script)
        print(f"applied {len(steps)} operations to {len(counts)} frames of {args.run}")
    short = [
        f"{side} {frame.frame_id}"
        for side, frames in effort.sides().items()
        for frame in frames
        if not frame.exact
    ]
    if short:
        print(
            f"fusion-review: warning: {len(short)} frames do not reach the ground truth at "
            f"every criterion: {', '.join(short)}",
            file=sys.stderr,
        )
        return 1
    return 0


def effort_markdown(effort: RunEffort) -> str:
    """The corrections per frame, baseline and fused side by side, and the totals."""
    header = (
        "| Frame | Objects | Baseline labels | reject / class / geometry / add / accept "
        "| Corrections | Fused labels | reject / class / geometry / add / accept | Corrections |\n"
        "|---|---|---|---|---|---|---|---|\n"
    )
    rows = [
        _row(baseline.frame_id, baseline.to_dict(), fused.to_dict())
        for baseline, fused in zip(effort.baseline, effort.fused, strict=True)
    ]
    rows.append(_row("**total**", total(effort.baseline), total(effort.fused)))
    before, after = total(effort.baseline)["corrections"], total(effort.fused)["corrections"]
    saved = f" ({(before - after) / before:.0%} fewer)" if before else ""
    summary = (
        f"\nClasses {', '.join(effort.classes)}. Corrections: baseline {before}, fused {after}"
        f"{saved}; geometry fitted to points: {_fitted(effort.baseline)} (baseline), "
        f"{_fitted(effort.fused)} (fused).\n"
    )
    return header + "".join(rows) + summary


def _row(frame: str, baseline: dict, fused: dict) -> str:
    cells = [frame, str(baseline["objects"])]
    for side in (baseline, fused):
        kinds = " / ".join(str(side[kind]) for kind in ("reject", "class", "geometry", "add"))
        cells += [str(side["labels"]), f"{kinds} / {side['accept']}", str(side["corrections"])]
    return "| " + " | ".join(cells) + " |\n"


def _fitted(frames: tuple[FrameEffort, ...]) -> str:
    counts = total(frames)
    return f"{counts['fitted']} of {counts['geometry']}"
