"""``--backend local|ray`` and ``--ray-address ADDR``: where a batch command does its frames.

A subcommand adds both with :func:`add_backend_arguments` and hands :func:`backend_of` to
:func:`fusion_core.runs.map_frames` (or to what calls it) with its ``--workers``.
"""

from __future__ import annotations

import argparse

from fusion_core.runs.backend import BACKENDS, RAY_INSTALL, Backend


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="where frames are done: local processes (default), or Ray actors, --workers of "
        f"them (needs {RAY_INSTALL})",
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="the Ray cluster to run on (HOST:PORT, ray://HOST:PORT or auto); default with "
        "--backend ray: a Ray instance started on this machine for the command",
    )


def backend_of(args: argparse.Namespace) -> Backend:
    """The backend the arguments name; a :class:`~fusion_core.errors.ConfigError` saying how to
    install Ray where it is named and missing."""
    backend = Backend(args.backend, args.ray_address)
    backend.check_installed()
    return backend
