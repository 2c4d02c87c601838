"""The ``fusion-review`` command line: one module per subcommand.

Each subcommand module defines ``register(subparsers)``, which adds its parser and sets
``func`` to a function taking the parsed arguments and returning an exit code.
Bad input (:class:`FusionReviewError`) becomes one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from fusion_core.errors import FusionReviewError

SUBCOMMANDS = (
    "info",
    "eval",
    "compare",
    "run",
    "convert-pointpillars",
    "report",
    "export",
    "apply",
    "effort",
    "lint",
    "whatif",
    "queue",
    "review",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fusion-review", description="Camera-LiDAR decision-fusion reviewer."
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(f"fusion_core.cli.{name.replace('-', '_')}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except FusionReviewError as error:
        print(f"fusion-review: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("fusion-review: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (`fusion-review info | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
