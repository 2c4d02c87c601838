"""``fusion-review apply RUN SCRIPT.json``: apply a script of corrections to a run's reviews.

The operations are those of an interactive review session (docs/formats.md, "Corrections
script"), validated and journalled the same way, under ``--annotator`` (default ``$USER``).
Nothing is written unless every operation applies; a bad one is named by its index. The frames
are written as one batch: after a failed write or a crash, every frame has the script or none.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fusion_core.annotation.review_file import review_path
from fusion_core.annotation.script import apply_script, read_script


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "apply",
        help="apply a script of corrections to a run's review files",
        description="Apply a JSON list of review operations (accept, reject, set_box, ...) to "
        "the frames of a `fusion-review run` folder, headless; all or nothing.",
    )
    parser.add_argument("run", type=Path, help="the output folder of `fusion-review run`")
    parser.add_argument("script", type=Path, help="the corrections script (JSON)")
    parser.add_argument("--annotator", help="who made the corrections (default $USER)")
    parser.add_argument(
        "--dataset", type=Path, help="the run's KITTI dataset, where it has moved since the run"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    steps = read_script(args.script)
    counts = apply_script(args.run, steps, args.annotator, args.dataset, script=args.script)
    for frame_id, count in counts.items():
        print(f"{review_path(args.run, frame_id)}: {count} operations")
    print(f"applied {len(steps)} operations to {len(counts)} frames")
    return 0
