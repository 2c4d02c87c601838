"""``fusion-review review DATASET --results RUN``: the desktop reviewer (PySide6).

Qt is imported only when this subcommand runs, so the rest of the command line and every
``fusion_core`` module stay usable without it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fusion_core.annotation.journal import annotator_name
from fusion_core.errors import ConfigError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "review",
        help="open the desktop reviewer on a run (camera, bird's-eye and 3D views, provenance)",
        description="Open a run's frames in the reviewer window: the camera view, the "
        "bird's-eye editor and the Open3D 3D view on one selection, the object table, the "
        "decision panel that explains each fused object, the findings against the labels. "
        "With --screenshot, draw the state asked for (offscreen where there is no display), "
        "save a PNG of the whole window and exit.",
    )
    parser.add_argument("dataset", help="KITTI root the run was fused from")
    parser.add_argument(
        "--results", required=True, type=Path, help="output folder of `fusion-review run`"
    )
    parser.add_argument(
        "--gt", type=Path, help="label_2 folder (default: the dataset's own labels)"
    )
    parser.add_argument("--frame", help="frame id to open (default: the first)")
    parser.add_argument("--select", type=int, metavar="OBJECT_ID", help="object to select")
    parser.add_argument(
        "--screenshot", type=Path, metavar="PNG", help="save the window as PNG and exit"
    )
    parser.add_argument(
        "--annotator", help="who the corrections are journalled as (default: $USER)"
    )
    parser.add_argument(
        "--no-3d",
        dest="scene_3d",
        action="store_false",
        help="start with the 3D view off (View > 3D view, F3, shows it): lighter on a slow "
        "machine or a remote display",
    )
    parser.set_defaults(func=review)


#: what to install where the reviewer's Qt is missing (a headless install has none)
GUI_INSTALL = "the reviewer needs PySide6: pip install 'fusion-review[gui]'"


def review(args: argparse.Namespace) -> int:
    annotator_name(args.annotator)  # a name no review could journal is refused before Qt starts
    try:
        import PySide6  # noqa: F401 - only whether it is there
    except ImportError:
        raise ConfigError(GUI_INSTALL) from None
    from reviewer.app import run_review

    return run_review(
        args.dataset,
        args.results,
        labels_dir=args.gt,
        frame_id=args.frame,
        select=args.select,
        screenshot=args.screenshot,
        annotator=args.annotator,
        scene_3d=args.scene_3d,
    )
