"""``--dataset DIR``: the run's KITTI dataset where it is not where ``run.json`` says.

Every subcommand that reads a run's frames (calibration, scans, images) adds it with
:func:`add_dataset_argument`; without it the run's manifest finds the dataset
(:meth:`fusion_core.runs.RunManifest.dataset_root`).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_dataset_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--dataset",
        type=Path,
        metavar="DIR",
        help="the run's KITTI dataset, where it is not where the run's run.json says "
        "(it has moved)",
    )
