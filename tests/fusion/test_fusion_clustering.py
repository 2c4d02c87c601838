"""Our DBSCAN gives sklearn's clusters."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.cluster import DBSCAN

from fusion_core.fusion.clustering import dbscan


def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two labelings split the points alike (noise -1 must agree exactly)."""
    if not np.array_equal(a < 0, b < 0):
        return False
    pairs = set(zip(a[a >= 0].tolist(), b[b >= 0].tolist(), strict=True))
    return len(pairs) == len(set(a[a >= 0])) == len(set(b[b >= 0]))


@pytest.mark.parametrize("seed", range(5))
def test_core_clusters_and_noise_equal_sklearn(seed):
    rng = np.random.default_rng(seed)
    blobs = [rng.normal(c, 0.3, (60, 3)) for c in rng.uniform(-5, 5, (4, 3))]
    points = np.vstack([*blobs, rng.uniform(-8, 8, (30, 3))])
    ours = dbscan(points, 0.5, 4, max_points=10_000)
    theirs = DBSCAN(eps=0.5, min_samples=4).fit_predict(points)
    core = DBSCAN(eps=0.5, min_samples=4).fit(points).core_sample_indices_
    assert _same_partition(ours[core], theirs[core])
    assert np.array_equal(ours < 0, theirs < 0)


def test_subsampled_dense_set_keeps_its_clusters():
    rng = np.random.default_rng(0)
    a = rng.uniform([0, 0, 0], [4, 1.5, 1.6], (1500, 3))
    b = rng.uniform([8, 0, 0], [9, 1.5, 1], (600, 3))
    labels = dbscan(np.vstack([a, b]), 0.5, 3, max_points=400)
    # two clusters; a point with no subset point within eps (a rare corner point) is noise
    first, second = (
        np.bincount(labels[:1500] + 1).argmax() - 1,
        np.bincount(labels[1500:] + 1).argmax() - 1,
    )
    assert first >= 0 and second >= 0 and first != second
    assert np.mean(labels[:1500] == first) > 0.99 and np.mean(labels[1500:] == second) > 0.99


def test_empty_and_all_noise():
    assert dbscan(np.zeros((0, 3)), 0.5, 3).shape == (0,)
    assert (dbscan(np.array([[0, 0, 0], [5, 5, 5.0]]), 0.5, 3) == -1).all()
