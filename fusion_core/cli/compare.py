"""``fusion-review compare BASELINE FUSED --gt LABELS [--split FILE] [--json P] [--markdown P]``.

Evaluates two folders of KITTI result files (e.g. a run's baseline/ and fused/) on the same
frames and prints the paper's Table 1 (method × class × P, R, F1, mIoU) beside the KITTI AP.
When FUSED is a run's fused/ (its decisions), the fusion's KITTI AP is that of the run's ranked/
output beside it: every candidate scored by its fused probability.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fusion_core.cli.eval import add_common_arguments, evaluate_results
from fusion_core.cli.frames import evaluated_frames
from fusion_core.errors import DatasetError
from fusion_core.evaluation.evaluate import evaluation_frame_ids
from fusion_core.evaluation.results import Comparison, write_json
from fusion_core.evaluation.tables import evaluation_markdown
from fusion_core.io_utils import atomic_write_text
from fusion_core.runs.folder import FUSED, RANKED, RunFolder


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "compare",
        help="baseline vs fused result folders: the paper's Table 1 and the KITTI AP",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    parser.add_argument("baseline", help="folder of the baseline's KITTI result files")
    parser.add_argument("fused", help="folder of the fused KITTI result files")
    add_common_arguments(parser)
    parser.add_argument("--markdown", metavar="PATH", help="also write the tables here")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    baseline_dir, fused_dir = Path(args.baseline), Path(args.fused)
    frames = evaluated_frames(args)
    frame_ids = evaluation_frame_ids(baseline_dir, frames)
    fused_ids = evaluation_frame_ids(fused_dir, frames)
    if fused_ids != frame_ids:
        only = sorted(set(frame_ids) ^ set(fused_ids))
        raise DatasetError(
            f"{baseline_dir} and {fused_dir} hold results for different frames "
            f"({len(only)} in only one, first: {only[0]}); pass --split or --frames to choose "
            "the frames"
        )
    ranked_dir = _ranked_dir(fused_dir)
    comparison = Comparison(
        baseline=evaluate_results(args, baseline_dir),
        fused=evaluate_results(args, fused_dir),
        ranked=None if ranked_dir is None else evaluate_results(args, ranked_dir),
    )
    markdown = evaluation_markdown(
        {"Baseline": comparison.baseline, "Fusion": comparison.fused}, comparison.ap_methods()
    )
    print(markdown, end="")
    if args.markdown:
        atomic_write_text(args.markdown, markdown)
    if args.json:
        write_json(args.json, comparison)
    return 0


def _ranked_dir(fused_dir: Path) -> Path | None:
    """The ranked output beside ``fused_dir`` when it is a run folder's decisions and the run
    has one (runs made before rankings existed have none)."""
    export = RunFolder.of_export(fused_dir)
    if export is None or export[1] != FUSED:
        return None
    ranked = export[0].export_dir(RANKED)
    return ranked if ranked.is_dir() else None
