"""``fusion-review adapt RUN [--min-reviewed N] [--dry-run]``: decide the frames not yet
reviewed under the setting the reviewed frames would have needed the fewest corrections under.

The labels of the frames marked reviewed are the truth. Every setting of a bounded grid (rescue
on or off, the rescue and override score thresholds, each with the run's own value), under the
run's LiDAR score calibration and under the one re-estimated from the reviewed frames, decides
them again from their records; the setting of fewest decision corrections (false positives and
negatives at BEV centre distance ≤ 2 m) is learnt. Its expected gain, by leave-one-out on the
reviewed frames (in a sequence run, by windows of consecutive frames), is printed first; only
when it is positive are the frames without a review file decided again and written, with the
streams' confirmation rates re-estimated too, each object's provenance saying "adapted: setting
S from N reviewed frames", and RUN/adapted.json says what changed. Review files are never
touched.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fusion_core.cli.dataset import add_dataset_argument
from fusion_core.cli.eval import positive_int
from fusion_core.report.reviews import reviewed_labels
from fusion_core.runs import RunFolder
from fusion_core.whatif.adapt import MIN_REVIEWED, learn, unreviewed, write_adapted
from fusion_core.whatif.redecide import RecordedRun


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "adapt",
        help="decide the unreviewed frames under the setting the reviewed ones teach",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    parser.add_argument("run", type=Path, help="a `fusion-review run` output folder")
    parser.add_argument(
        "--min-reviewed",
        type=positive_int,
        default=MIN_REVIEWED,
        metavar="N",
        help=f"fewest reviewed frames to learn from ({MIN_REVIEWED})",
    )
    parser.add_argument(
        "--dry-run", action="store_true", help="print what it learns, write nothing"
    )
    add_dataset_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    folder = RunFolder(args.run)
    recorded = RecordedRun(folder, folder.manifest().open_dataset(args.dataset))
    adaptation = learn(
        recorded, reviewed_labels(folder, recorded.dataset), min_reviewed=args.min_reviewed
    )
    print(adaptation.summary())
    if not adaptation.changes or args.dry_run:
        return 0
    written = write_adapted(recorded, adaptation, unreviewed(folder))
    print(f"{len(written)} unreviewed frames decided again: {adaptation.note}")
    return 0
