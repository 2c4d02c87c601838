"""The joint size distribution of a class, and the size of best expected overlap with an object.

:class:`ClassSizes` holds the distinct (h, w, l) of a class's KITTI training labels and how many
boxes have each (``resources/class_sizes.csv``, written by ``scripts/make_class_sizes.py`` with
the sample pack's frames left out). :meth:`ClassSizes.best_size` weighs each size by the
likelihood of what the sensor saw of the object and returns the size that maximises the
*expected* 3D IoU with it, the box anchored where the object was seen (its near faces, its
bottom): not the distribution's median, nor its mean given the evidence.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from fusion_core.config import RESOURCES
from fusion_core.errors import ConfigError
from fusion_core.fusion.priors import ClassPrior

CLASS_SIZES = RESOURCES / "class_sizes.csv"
SIZES_HEADER = "class,h_m,w_m,l_m,count"
#: the candidates of :meth:`ClassSizes.best_size`: the most likely sizes that hold this share of
#: the weight, at most :data:`MAX_CANDIDATES` of them (a size less likely is not the best)
CANDIDATE_MASS = 0.999
MAX_CANDIDATES = 400
#: :meth:`ClassSizes.normal` lays the prior's normal on a grid this many spreads either side of
#: the median, with this many steps per axis
NORMAL_SPREADS = 3.0
NORMAL_STEPS = 13


@dataclass(frozen=True, eq=False, slots=True)
class ClassSizes:
    """A class's sizes: ``hwl_m`` (N, 3) distinct (h, w, l), metres, ``count`` (N,) how many
    labelled boxes have each (a weight), ``bandwidth_m`` (3,) the kernel each stands for: the
    labels are a sample of the sizes, and a likelihood sharper than their spacing must not pick
    single labels."""

    hwl_m: np.ndarray
    count: np.ndarray
    bandwidth_m: np.ndarray

    @classmethod
    def sample(cls, hwl_m: np.ndarray, count: np.ndarray) -> ClassSizes:
        """The sizes of labelled boxes, each a kernel by Scott's rule (the weighted standard
        deviation × n^(−1/7) in three dimensions)."""
        weights = count / count.sum()
        deviation = np.sqrt(weights @ (hwl_m - weights @ hwl_m) ** 2)
        return cls(hwl_m, count, deviation * count.sum() ** (-1 / 7))

    @classmethod
    def normal(cls, prior: ClassPrior) -> ClassSizes:
        """The independent normal of a :class:`ClassPrior` on a grid (for a class the labels
        lack), each node a kernel half a step wide."""
        median, spread = np.asarray(prior.hwl_m), np.maximum(prior.spread_hwl_m, 1e-3)
        steps = np.linspace(-NORMAL_SPREADS, NORMAL_SPREADS, NORMAL_STEPS)
        grid = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), -1).reshape(-1, 3)
        weights = np.exp(-0.5 * (grid**2).sum(axis=1))
        return cls(median + grid * spread, weights, (steps[1] - steps[0]) / 2 * spread)

    def best_size(self, likelihood: np.ndarray) -> np.ndarray:
        """(3,) the (h, w, l) that maximises the expected 3D IoU with the object, each size
        weighted by its count and its (N,) ``likelihood`` (of what was seen of the object,
        given that size). The box and the object share a corner (both are anchored on the faces
        seen and on the ground), so the two overlap by the smaller size along each axis. An
        evidence no size explains (every likelihood 0) leaves the counts alone."""
        weights = self.count * likelihood
        if not weights.sum() > 0:
            weights = self.count
        order = np.argsort(-weights)
        held = np.cumsum(weights[order]) / weights.sum()
        keep = min(int(np.searchsorted(held, CANDIDATE_MASS)) + 1, MAX_CANDIDATES)
        candidates = self.hwl_m[order[:keep]]
        overlap = np.prod(np.minimum(candidates[:, None, :], self.hwl_m[None]), axis=2)
        union = np.prod(candidates, axis=1)[:, None] + np.prod(self.hwl_m, axis=1) - overlap
        return candidates[int(np.argmax((overlap / union) @ weights))].astype(np.float64)


@lru_cache(maxsize=4)
def load_class_sizes(path: Path = CLASS_SIZES) -> dict[str, ClassSizes]:
    """The sizes of a class sizes CSV (:data:`SIZES_HEADER`), by class name;
    :class:`~fusion_core.errors.ConfigError` naming the file, the line and the field of a value
    that is not a positive number."""
    rows: dict[str, list[list[float]]] = {}
    try:
        with open(path, newline="") as handle:
            lines = list(csv.reader(handle))
    except OSError as exc:
        raise ConfigError(f"{path}: not a readable class sizes file ({exc})") from None
    if not lines or ",".join(lines[0]) != SIZES_HEADER:
        raise ConfigError(f"{path}:1: expected the header {SIZES_HEADER!r}")
    fields = SIZES_HEADER.split(",")
    for number, line in enumerate(lines[1:], start=2):
        if len(line) != len(fields):
            raise ConfigError(f"{path}:{number}: expected {len(fields)} fields, got {len(line)}")
        values = []
        for name, text in zip(fields[1:], line[1:], strict=True):
            try:
                value = float(text)
            except ValueError:
                value = float("nan")
            if not value > 0:
                raise ConfigError(
                    f"{path}:{number}: {name}: expected a positive number, got {text!r}"
                )
            values.append(value)
        rows.setdefault(line[0], []).append(values)
    return {
        name: ClassSizes.sample(np.array(v)[:, :3], np.array(v)[:, 3]) for name, v in rows.items()
    }


def class_sizes(class_name: str, prior: ClassPrior, path: Path = CLASS_SIZES) -> ClassSizes:
    """The sizes of ``class_name`` in the sizes file, the normal of its ``prior`` where the
    file has none."""
    return load_class_sizes(path).get(class_name) or ClassSizes.normal(prior)
