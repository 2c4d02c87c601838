"""Check ``fusion-review whatif`` against real runs: for settings spread over a grid, rerun
``fusion-review run --set ...`` (the run's own sources: the detectors run again) and
``compare``, and check that the fused paper metrics equal the what-if's to the last digit.

    python scripts/whatif_exactness.py RUN --config CONFIG.toml --gt LABELS \\
        --sweep matching.match_distance_m=1,2,3 --sweep decisions.rescue=true,false [--settings 5]

``CONFIG.toml`` is the file the run was made with (its manifest's config must equal it). Prints
one line per setting checked and exits with status 1 when any differs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

from fusion_core.cli import main
from fusion_core.config import load_config
from fusion_core.evaluation.evaluate import evaluation_frame_ids, resolve_labels_dir
from fusion_core.runs import RunFolder
from fusion_core.runs.folder import FUSED
from fusion_core.whatif.sweep import Sweep, WhatIf, what_if


def spread(checks: int, result: WhatIf) -> list[int]:
    """``checks`` settings spread over the grid: the k-th takes, of key i's n values, the one at
    ``((k + i) mod checks) / (checks - 1)`` of the way, so that every key varies across them."""
    sizes = [len({str(s.values[key]) for s in result.settings}) for key in result.keys]
    chosen = []
    for k in range(checks):
        index = 0
        for i, size in enumerate(sizes):
            position = ((k + i) % checks) / max(checks - 1, 1)
            index = index * size + round(position * (size - 1))
        if index not in chosen:
            chosen.append(index)
    return chosen


def main_(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--config", required=True, type=Path)
    parser.add_argument("--gt", required=True)
    parser.add_argument("--sweep", action="append", required=True)
    parser.add_argument("--settings", type=int, default=5, help="settings to check (default 5)")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)

    folder = RunFolder(args.run)
    manifest = folder.manifest()
    if load_config(args.config) != manifest.fusion_config():
        parser.error(f"{args.config}: not the config {args.run} was made with")
    frame_ids = evaluation_frame_ids(folder.root / FUSED, None)
    sweeps = [Sweep.parse(text) for text in args.sweep]
    result = what_if(folder, resolve_labels_dir(args.gt), sweeps, frame_ids)
    print(f"{len(result.settings)} settings x {len(frame_ids)} frames of {args.run}")
    differing = 0
    with tempfile.TemporaryDirectory(prefix="whatif-exactness-") as tmp:
        for index in spread(args.settings, result):
            setting = result.settings[index]
            out = Path(tmp) / str(index)
            sets = [item for s in setting.sets for item in ("--set", s)]
            compare_json = out / "compare.json"
            with (
                contextlib.redirect_stdout(io.StringIO()),
                contextlib.redirect_stderr(io.StringIO()),
            ):
                status = main(
                    ["run", str(manifest.dataset_root()), "--camera", manifest.camera]
                    + ["--lidar", manifest.lidar, "--config", str(args.config), *sets]
                    + ["--frames", ",".join(frame_ids), "--out", str(out)]
                    + ["--workers", str(args.workers)]
                )
                status |= main(
                    ["compare", str(out / "baseline"), str(out / FUSED), "--gt", args.gt]
                    + ["--json", str(compare_json)]
                )
            real = json.loads(compare_json.read_text())["fused"]["paper_metrics"]
            redecided = json.loads(json.dumps(result.metrics[index].to_json()))
            same = status == 0 and real == redecided
            differing += not same
            f1 = [
                f"{redecided[c][k]['f1']!r}"
                for c in ("iou_strict", "iou_loose", "center_2m")
                for k in ("Car", "Pedestrian", "Cyclist")
            ]
            print(
                f"setting {index} {' '.join(setting.sets)}: "
                f"{'EQUAL' if same else 'DIFFERENT'}; F1 strict/loose/centre x Car/Ped/Cyc "
                + " ".join(f1),
                flush=True,
            )
    print(f"{differing} of {min(args.settings, len(result.settings))} settings differ")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main_())
