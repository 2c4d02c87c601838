"""``fusion-review queue RUN [--limit N] [--json PATH]``: a run's closest calls first.

Every fused object and every dropped candidate of a fused class gets its decision margins: how
far the quantity that decided it was from its threshold (centre distance against
``match_distance_m``, score against the rescue or override threshold, hidden fraction against
``hidden_min_fraction``), in the threshold's unit and as a fraction of it. The queue lists them
by their closest margin, the calls a reviewer should check first. ``--frames ORDER`` prints the
run's frames in the order to review them: ``margin`` (the queue's order) or ``expected`` (most
expected corrections first: per candidate 1 − p kept, p dropped, from the fused probabilities),
the frames that teach ``fusion-review adapt`` first.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from fusion_core.cli.dataset import add_dataset_argument
from fusion_core.io_utils import atomic_write_text
from fusion_core.runs import RunFolder
from fusion_core.whatif.margins import (
    frames_by_expected_corrections,
    frames_by_margin,
    review_queue,
    run_calls,
)
from fusion_core.whatif.redecide import RecordedRun


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "queue",
        help="a run's objects and dropped candidates by decision margin, closest calls first",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    parser.add_argument("run", type=Path, help="a `fusion-review run` output folder")
    parser.add_argument("--limit", type=int, default=20, metavar="N", help="calls shown (20)")
    parser.add_argument("--json", type=Path, metavar="PATH", help="write the whole queue here")
    parser.add_argument(
        "--frames",
        choices=("margin", "expected"),
        metavar="ORDER",
        help="also print the frames in review order: margin or expected (corrections)",
    )
    add_dataset_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    folder = RunFolder(args.run)
    dataset = folder.manifest().open_dataset(args.dataset)
    recorded = RecordedRun(folder, dataset)
    calls = run_calls(recorded)
    queue = review_queue(calls)
    print(f"{len(queue)} calls in {args.run}, closest first:")
    for call in queue[: args.limit]:
        print(
            f"  {call.frame_id} {call.name} {call.class_name} {call.outcome}: "
            f"{call.closest.describe()}"
        )
    if args.frames:
        frame_ids = recorded.folder.frame_ids()
        if args.frames == "margin":
            order = frames_by_margin(calls, frame_ids)
        else:
            results = {f: recorded.folder.read_record(f).result for f in frame_ids}
            order = frames_by_expected_corrections(results)
        print(f"frames by {args.frames}, first to review first: {' '.join(order)}")
    if args.json:
        atomic_write_text(args.json, json.dumps([c.to_json() for c in queue], indent=1) + "\n")
    return 0
