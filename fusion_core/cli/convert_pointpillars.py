"""``fusion-review convert-pointpillars CHECKPOINT OUT.onnx [--format zhulf0804|mmdet3d]``.

Turns a KITTI 3-class PointPillars checkpoint (``.pth``) into the ONNX network the
``pointpillars:OUT.onnx`` source runs. Reads the checkpoint without torch; see
docs/pointpillars.md for the graph's inputs and outputs.
"""

from __future__ import annotations

import argparse

from fusion_core.sources.pointpillars.config import FORMATS


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "convert-pointpillars",
        help="convert a PointPillars .pth checkpoint to ONNX (no torch needed)",
        description=(
            "Convert a KITTI 3-class PointPillars checkpoint (zhulf0804/PointPillars' "
            "epoch_160.pth or an mmdetection3d checkpoint) to the ONNX network of the "
            "pointpillars:PATH.onnx LiDAR source."
        ),
    )
    parser.add_argument("checkpoint", help="the .pth file (torch.save zip format)")
    parser.add_argument("out", help="the ONNX file to write")
    parser.add_argument(
        "--format",
        choices=FORMATS,
        help="the checkpoint's layout (default: told from its key names)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fusion_core.sources.pointpillars.onnx_export import convert_checkpoint

    out = convert_checkpoint(args.checkpoint, args.out, args.format)
    print(f"wrote {out}")
    return 0
