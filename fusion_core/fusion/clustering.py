"""DBSCAN (Ester et al., 1996) on a k-d tree radius graph.

The same clusters as ``sklearn.cluster.DBSCAN(eps, min_samples)``: a point is *core* when at
least ``min_samples`` points (itself included) lie within ``eps``; core points within ``eps``
of each other share a cluster; a non-core point within ``eps`` of a core point joins the
nearest one's cluster (sklearn takes whichever its expansion reaches first); the rest is noise.
sklearn's estimator costs several milliseconds per call in input checks alone, and fusion
clusters a few dozen point sets per frame, hence this.

A dense set (a near car holds a thousand points, each with a hundred neighbours within eps) is
clustered on an evenly spread subset of ``max_points``; every other point then takes the label
of its nearest subset point within ``eps`` (noise if there is none).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def dbscan(points: np.ndarray, eps: float, min_samples: int, max_points: int = 250) -> np.ndarray:
    """(N,) int64 cluster label of each of the (N, D) points, -1 for noise; labels 0..K-1."""
    if len(points) > max_points:
        subset = np.linspace(0, len(points) - 1, max_points).round().astype(np.int64)
        subset_labels = _dbscan(points[subset], eps, min_samples)
        gap, nearest = cKDTree(points[subset]).query(points, distance_upper_bound=eps)
        found = np.isfinite(gap)
        labels = np.full(len(points), -1, np.int64)
        labels[found] = subset_labels[nearest[found]]
        return labels
    return _dbscan(points, eps, min_samples)


def found_clusters(
    points: np.ndarray, eps: float, min_samples: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`dbscan`'s (N,) labels of the (N, D) points, and the (K,) labels and (K,) sizes of
    the clusters it found (K = 0 for only noise, or fewer than ``min_samples`` points)."""
    if len(points) < min_samples:
        labels = np.full(len(points), -1, np.int64)
    else:
        labels = dbscan(points, eps, min_samples)
    names, sizes = np.unique(labels[labels >= 0], return_counts=True)
    return labels, names, sizes


def _dbscan(points: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    count = len(points)
    labels = np.full(count, -1, np.int64)
    if count == 0:
        return labels
    pairs = cKDTree(points).query_pairs(eps, output_type="ndarray")
    core = np.bincount(pairs.ravel(), minlength=count) + 1 >= min_samples
    if not core.any():
        return labels
    component = connected_components(count, pairs[core[pairs[:, 0]] & core[pairs[:, 1]]])
    _, labels[core] = np.unique(component[core], return_inverse=True)
    one_core = pairs[core[pairs[:, 0]] != core[pairs[:, 1]]]
    if len(one_core):
        border = np.where(core[one_core[:, 0]], one_core[:, 1], one_core[:, 0])
        anchor = np.where(core[one_core[:, 0]], one_core[:, 0], one_core[:, 1])
        gap = np.linalg.norm(points[border] - points[anchor], axis=1)
        order = np.lexsort((gap, border))  # by border point, nearest core first
        first = order[np.r_[True, border[order][1:] != border[order][:-1]]]
        labels[border[first]] = labels[anchor[first]]
    return labels


def connected_components(count: int, pairs: np.ndarray) -> np.ndarray:
    """(count,) component label (its smallest member) of each node of the graph whose (E, 2)
    edges are given: roots hook to the smaller root of each edge, then pointer jumping, until
    every edge joins equal labels (faster than scipy.sparse.csgraph on graphs this small)."""
    label = np.arange(count)
    while True:
        low = np.minimum(label[pairs[:, 0]], label[pairs[:, 1]])
        hooked = label.copy()
        np.minimum.at(hooked, label[pairs[:, 0]], low)
        np.minimum.at(hooked, label[pairs[:, 1]], low)
        while not np.array_equal(hooked[hooked], hooked):
            hooked = hooked[hooked]
        if np.array_equal(hooked, label):
            return label
        label = hooked
