"""Sizes against the class priors: ``size-prior`` when a box's height, width or length lies
many robust spreads from its class's median (``resources/class_priors.toml``, made from the
7481 KITTI label files).

``Misc`` is left out: it is KITTI's class for anything else, whose sizes have no typical value.
"""

from __future__ import annotations

import numpy as np

from fusion_core.fusion.priors import ClassPrior
from fusion_core.lint.findings import Flag, LintRule, Severity
from fusion_core.lint.scene import FrameScene, LintBox
from fusion_core.lint.thresholds import LintThresholds

CATCH_ALL_CLASSES = ("Misc",)
#: spreads are floored at this (metres): a prior with no spread still allows label rounding
MIN_SPREAD_M = 0.01
AXES = ("h", "w", "l")


def prior_deviation(hwl_m: np.ndarray, prior: ClassPrior) -> np.ndarray:
    """(3,) how many robust spreads each of (h, w, l) lies from the prior's median."""
    spread = np.maximum(np.asarray(prior.spread_hwl_m), MIN_SPREAD_M)
    return (np.asarray(hwl_m, np.float64) - np.asarray(prior.hwl_m)) / spread


def closest_class(hwl_m: np.ndarray, priors: dict[str, ClassPrior]) -> str:
    """The class whose prior lies nearest to (h, w, l) (smallest worst-axis deviation)."""
    named = {n: p for n, p in priors.items() if n not in CATCH_ALL_CLASSES}
    return min(named, key=lambda n: np.abs(prior_deviation(hwl_m, named[n])).max())


def size_flag(scene: FrameScene, box: LintBox, t: LintThresholds) -> Flag | None:
    """``size-prior`` when a size lies more than ``t.size_warning_sigma`` spreads out."""
    prior = scene.priors.get(box.class_name)
    if prior is None or box.class_name in CATCH_ALL_CLASSES:
        return None
    hwl = np.asarray(box.box7[3:6], np.float64)
    deviation = prior_deviation(hwl, prior)
    worst = int(np.argmax(np.abs(deviation)))
    if abs(deviation[worst]) <= t.size_warning_sigma:
        return None
    severity = Severity.ERROR if abs(deviation[worst]) > t.size_error_sigma else Severity.WARNING
    fits = closest_class(hwl, scene.priors)
    message = (
        f"{AXES[worst]} {hwl[worst]:.2f} m is {deviation[worst]:+.1f} spreads from the "
        f"{box.class_name} prior {prior.hwl_m[worst]:.2f} m"
        + (f"; the size fits {fits} best" if fits != box.class_name else "")
    )
    values = (
        *((f"{axis}_m", round(float(v), 3)) for axis, v in zip(AXES, hwl, strict=True)),
        *((f"{axis}_sigma", round(float(v), 2)) for axis, v in zip(AXES, deviation, strict=True)),
        ("closest_class", fits),
    )
    return Flag(LintRule.SIZE_PRIOR, severity, message, values)
