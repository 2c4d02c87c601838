"""Class size priors: each KITTI class's median box and its spread (resources/class_priors.toml)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from fusion_core.settings import NON_NEGATIVE, POSITIVE, load_toml, setting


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


@dataclass(frozen=True, slots=True)
class _PriorTable:
    """One ``[CLASS]`` table of a class priors file: medians and spreads (1.4826 × the median
    absolute deviation) of the labels' sizes, metres, and how many labels they come from."""

    median_h_m: float = setting(bounds=POSITIVE)
    median_w_m: float = setting(bounds=POSITIVE)
    median_l_m: float = setting(bounds=POSITIVE)
    spread_h_m: float = setting(bounds=NON_NEGATIVE)
    spread_w_m: float = setting(bounds=NON_NEGATIVE)
    spread_l_m: float = setting(bounds=NON_NEGATIVE)
    #: labels the sizes come from (0: not counted, e.g. a prior written by hand)
    count: int = setting(0, NON_NEGATIVE)


@lru_cache(maxsize=8)
def load_class_priors(path: Path) -> dict[str, ClassPrior]:
    """The priors of a class_priors.toml, by class name; :class:`~fusion_core.errors.ConfigError`
    naming the file and the key for a missing, non-numeric or non-positive size."""
    tables = load_toml(path, dict[str, _PriorTable], "class priors file")
    return {
        name: ClassPrior(
            (t.median_h_m, t.median_w_m, t.median_l_m), (t.spread_h_m, t.spread_w_m, t.spread_l_m)
        )
        for name, t in tables.items()
    }
