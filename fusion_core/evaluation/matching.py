"""Greedy one-to-one matching of a frame's detections to its ground truth, by score."""

from __future__ import annotations

import numpy as np


def greedy_match(
    affinity: np.ndarray, allowed: np.ndarray, score: np.ndarray, gt_counted: np.ndarray
) -> np.ndarray:
    """(D,) index of the ground truth each detection takes, −1 for none.

    Detections are taken in descending ``score`` (D,) order (ties: file order). Each takes, among
    the ground truths not yet taken that ``allowed`` (D, G) pairs it with, the one of largest
    ``affinity`` (D, G) (e.g. IoU, or minus a distance): a counted one (``gt_counted`` (G,) bool)
    if any, else an ignored one.
    """
    taken = np.zeros(allowed.shape[1], bool)
    match = np.full(allowed.shape[0], -1)
    for det in np.argsort(-score, kind="stable"):
        free = allowed[det] & ~taken
        if not free.any():
            continue
        tier = free & gt_counted if (free & gt_counted).any() else free
        gt = int(np.where(tier, affinity[det], -np.inf).argmax())
        match[det] = gt
        taken[gt] = True
    return match
