"""``fusion-review whatif RUN --gt LABELS --sweep KEY=SPEC [--sweep ...] [--out DIR]``.

Decides a finished run's frames again under every setting of a grid, from what its frame records
keep (no detector runs, nor the lifting or the refinement): ``--sweep KEY=a:b:step`` or
``KEY=v1,v2,...``, over the matching distance, the score rule, the rescue and override switches
and thresholds, the occlusion thresholds and the override overlap; several sweeps make a grid.
Prints the paper's F1 per setting, criterion and class and the best setting of each; writes
``whatif.json`` (every setting's ``--set`` values and P, R, F1, mIoU, TP, FP, FN) and a heat map
PNG per pair of swept keys (a curve PNG per key when one is swept) into ``--out`` (default
RUN/whatif). Each setting's figures are those of ``fusion-review run --set KEY=VALUE ...`` and
``compare`` on the same frames.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

from fusion_core.cli.backend import add_backend_arguments, backend_of
from fusion_core.cli.dataset import add_dataset_argument
from fusion_core.cli.eval import class_list
from fusion_core.cli.frames import add_evaluated_frames, evaluated_frames
from fusion_core.evaluation.evaluate import evaluation_frame_ids, resolve_labels_dir
from fusion_core.evaluation.rules import EVALUATED_CLASSES
from fusion_core.fusion.recorded import REDECIDABLE_KEYS
from fusion_core.runs import RunFolder
from fusion_core.runs.folder import FUSED
from fusion_core.whatif.plots import heat_map_name, plot_heat_map, plot_surface
from fusion_core.whatif.sweep import Sweep, WhatIf, what_if


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "whatif",
        help="decide a finished run again over a grid of settings: metrics per setting",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    parser.add_argument("run", type=Path, help="a `fusion-review run` output folder")
    parser.add_argument(
        "--gt",
        required=True,
        metavar="LABELS",
        help="label_2 folder, or a tracking label file label_02/SSSS.txt",
    )
    parser.add_argument(
        "--sweep",
        action="append",
        required=True,
        metavar="KEY=SPEC",
        help="a:b:step or v1,v2,...; repeatable (a grid). KEY one of: "
        + ", ".join(REDECIDABLE_KEYS),
    )
    add_evaluated_frames(parser)
    parser.add_argument(
        "--classes",
        type=class_list,
        default=EVALUATED_CLASSES,
        metavar="LIST",
        help="comma-separated classes to evaluate (default: Car,Pedestrian,Cyclist)",
    )
    parser.add_argument(
        "--min-score",
        type=float,
        default=0.0,
        metavar="S",
        help="leave fused objects scoring below S out of the metrics, as compare does",
    )
    parser.add_argument("--out", type=Path, help="output folder (default RUN/whatif)")
    parser.add_argument("--workers", type=int, default=1, metavar="N", help="processes")
    add_backend_arguments(parser)
    add_dataset_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    backend = backend_of(args)
    sweeps = [Sweep.parse(text) for text in args.sweep]
    folder = RunFolder(args.run)
    frame_ids = evaluation_frame_ids(folder.root / FUSED, evaluated_frames(args))
    result = what_if(
        folder,
        resolve_labels_dir(args.gt),
        sweeps,
        frame_ids,
        classes=args.classes,
        min_score=args.min_score,
        workers=args.workers,
        backend=backend,
        dataset_root=args.dataset,
    )
    print(markdown(result, len(frame_ids)), end="")
    out = args.out or folder.whatif_dir
    written = [result.write_json(out / "whatif.json")]
    for key_x, key_y in itertools.combinations(result.keys, 2):
        written.append(plot_heat_map(result, key_x, key_y, out / heat_map_name(key_x, key_y)))
    if len(result.keys) == 1:
        written.append(plot_surface(result, result.keys[0], out / f"surface_{result.keys[0]}.png"))
    print(f"\nwrote {', '.join(str(p) for p in written)}")
    return 0


def markdown(result: WhatIf, frames: int) -> str:
    """The F1 table (a row per setting, a column per criterion and class) and the best
    settings."""
    first = result.metrics[0]
    columns = [(c, k) for c in first.criteria for k in first.classes]
    header = ["#", *result.keys] + [f"F1 {k} {c}" for c, k in columns]
    lines = [
        f"What-if over {len(result.settings)} settings x {frames} frames of {result.run}",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for index, (setting, metrics) in enumerate(zip(result.settings, result.metrics, strict=True)):
        number = f"{index} (run's)" if index == result.own else str(index)
        values = [number] + [str(setting.values[k]) for k in result.keys]
        f1 = [f"{metrics.of(c, k).f1:.4f}" for c, k in columns]
        lines.append("| " + " | ".join(values + f1) + " |")
    lines += ["", "Best setting per criterion and class (F1; first of equals):", ""]
    for best in result.best():
        sets = " ".join(result.settings[best.setting].sets)
        lines.append(
            f"- {best.criterion} {best.class_name}: F1 {best.counts.f1:.4f} "
            f"(P {best.counts.precision:.4f}, R {best.counts.recall:.4f}) at {sets}"
        )
    return "\n".join(lines) + "\n"
