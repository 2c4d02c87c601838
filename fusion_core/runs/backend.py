"""Where per-frame work runs: processes on this machine, or actors on a Ray cluster.

A :class:`Backend` is what ``--backend`` and ``--ray-address`` name; :func:`~.pool.map_frames`
takes one. The work and its outputs are the same on both: each worker starts the frame plan
once and writes the frame's files with the atomic writers, into a folder that every node reaches.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path

from fusion_core.errors import ConfigError

BACKENDS = ("local", "ray")
#: how to get Ray where ``--backend ray`` finds none
RAY_INSTALL = "pip install 'fusion-review[ray]'"


@dataclass(frozen=True, slots=True)
class Backend:
    """``local``: ``--workers`` spawned processes here. ``ray``: ``--workers`` Ray actors, on the
    cluster at ``address`` (``auto``: the one this machine belongs to), or with ``address`` None
    on a Ray instance started here for the run, listening on loopback only."""

    name: str = "local"
    address: str | None = None

    def __post_init__(self):
        if self.name not in BACKENDS:
            expected = ", ".join(BACKENDS)
            raise ConfigError(f"backend: expected one of {expected}, got {self.name!r}")
        if self.address is not None and self.name != "ray":
            raise ConfigError(f"address {self.address}: only for the ray backend")

    @property
    def on_ray(self) -> bool:
        return self.name == "ray"

    def check_installed(self) -> None:
        """Raise :class:`ConfigError` saying how to install Ray, where it is needed and missing."""
        if self.on_ray and importlib.util.find_spec("ray") is None:
            raise ray_not_installed()

    def shared_path(self, path: str | Path) -> Path:
        """``path`` as every worker must see it: absolute on Ray, whose workers run in folders
        (and on nodes) of their own; as given for local processes."""
        return Path(path).absolute() if self.on_ray else Path(path)


LOCAL = Backend()


def ray_not_installed() -> ConfigError:
    return ConfigError(f"backend ray: Ray is not installed; install it with {RAY_INSTALL}")
