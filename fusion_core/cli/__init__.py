"""The ``fusion-review`` command line: one module per subcommand.

Each subcommand module defines ``register(subparsers)``, which adds its parser and sets
``func`` to a function taking the parsed arguments and returning an exit code. A command line
naming a subcommand loads that subcommand's module alone (and what it imports).
Bad input (:class:`FusionReviewError`) becomes one line on stderr and exit code 2; a worker
process that died, one line and exit code 1. SIGTERM (what schedulers and ``timeout`` send)
stops a command as Ctrl-C does: one line, workers stopped, exit code 143 (130 for Ctrl-C).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import threading

from fusion_core.errors import FusionReviewError, WorkerDiedError

SUBCOMMANDS = (
    "info",
    "eval",
    "compare",
    "track-eval",
    "run",
    "convert-pointpillars",
    "report",
    "export",
    "apply",
    "effort",
    "lint",
    "whatif",
    "queue",
    "adapt",
    "review",
)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand, or, when ``argv`` starts with one's name, of that one
    alone: the same parse and messages, without loading the others (matplotlib, jsonschema,
    trackeval cost a second of start-up on a loaded machine)."""
    parser = argparse.ArgumentParser(
        prog="fusion-review", description="Camera-LiDAR decision-fusion reviewer."
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    named = argv[0] if argv and argv[0] in SUBCOMMANDS else None
    for name in (named,) if named else SUBCOMMANDS:
        importlib.import_module(f"fusion_core.cli.{name.replace('-', '_')}").register(subparsers)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, so that it unwinds as Ctrl-C does."""


def _terminated(signum, frame) -> None:
    raise Terminated


class _StderrHandler(logging.StreamHandler):
    """Warnings of the command (and those its workers sent back) as plain lines on the
    ``sys.stderr`` of the moment: whatever runs the CLI, and whatever logging it set up (a test
    runner's capture, an application's handlers), a user sees them. The progress bar
    (:mod:`fusion_core.runs.progress`) prints them above itself."""

    def __init__(self):
        super().__init__()
        self.setLevel(logging.WARNING)

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:  # StreamHandler.__init__ sets it; sys.stderr is ours
        pass


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if in_main_thread else None
    stderr_handler = _StderrHandler()
    logging.getLogger().addHandler(stderr_handler)
    try:
        return int(args.func(args) or 0)
    except FusionReviewError as error:
        print(f"fusion-review: error: {error}", file=sys.stderr)
        return 2
    except WorkerDiedError as error:
        print(f"fusion-review: {error}", file=sys.stderr)
        return 1
    except Terminated:
        print("fusion-review: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print("fusion-review: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of our output went away (`fusion-review info | head`): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    finally:
        logging.getLogger().removeHandler(stderr_handler)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
