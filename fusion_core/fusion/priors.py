"""Class size priors: each KITTI class's median box and its spread (resources/class_priors.toml)."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from fusion_core.errors import ConfigError

_KEYS = ("median_h_m", "median_w_m", "median_l_m", "spread_h_m", "spread_w_m", "spread_l_m")


@dataclass(frozen=True, slots=True)
class ClassPrior:
    """Typical size of one class: ``hwl_m`` (3,) median (h, w, l), ``spread_hwl_m`` (3,) its
    robust standard deviation, metres."""

    hwl_m: tuple[float, float, float]
    spread_hwl_m: tuple[float, float, float]

    @property
    def mean_ray_depth_m(self) -> float:
        """Mean extent of the footprint along a viewing ray, over all headings: 2 (l + w) / π."""
        _, w, length = self.hwl_m
        return 2 * (length + w) / math.pi


@lru_cache(maxsize=8)
def load_class_priors(path: Path) -> dict[str, ClassPrior]:
    """The priors of a class_priors.toml, by class name."""
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such class priors file") from None
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: not a readable TOML file ({exc})") from None
    priors = {}
    for name, table in data.items():
        try:
            values = [float(table[key]) for key in _KEYS]
        except (KeyError, TypeError, ValueError):
            raise ConfigError(f"{path}: [{name}] needs the numbers {', '.join(_KEYS)}") from None
        priors[name] = ClassPrior(tuple(values[:3]), tuple(values[3:]))
    return priors
