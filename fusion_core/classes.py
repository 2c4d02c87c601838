"""Class names as KITTI's label files spell them, compared as the KITTI devkit compares them.

Below everything that reads labels (rendering, evaluation, the report), so that none of them
imports another for a name test.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

DONTCARE = "DontCare"  # label_2 rows marking image regions where detections are not scored
#: every class of KITTI's label_2 files, in the devkit's order
KITTI_CLASSES = (
    "Car",
    "Van",
    "Truck",
    "Pedestrian",
    "Person_sitting",
    "Cyclist",
    "Tram",
    "Misc",
    DONTCARE,
)


def label_classes(fused: Iterable[str]) -> tuple[str, ...]:
    """The classes a reviewer may give a label: the ``fused`` classes of the run first, then
    KITTI's others."""
    fused = tuple(fused)
    return (*fused, *(c for c in KITTI_CLASSES if c not in fused))


def class_is(names: np.ndarray, class_name: str) -> np.ndarray:
    """(N,) bool: ``names`` equal to ``class_name``, ignoring case as the devkit does."""
    return np.char.lower(np.asarray(names, str)) == class_name.lower()


def class_in(names: np.ndarray, class_names: Iterable[str]) -> np.ndarray:
    """(N,) bool: ``names`` equal to any of ``class_names``, ignoring case."""
    selected = np.zeros(len(names), bool)
    for class_name in class_names:
        selected |= class_is(names, class_name)
    return selected
