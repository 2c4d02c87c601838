"""Matching by centre distance (one-to-one, class-compatible) and score combination."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.config import MatchingConfig
from fusion_core.fusion.combination import combine_scores
from fusion_core.fusion.matching import assign, match_objects


def _match(camera_centers, camera_classes, lidar_centers, lidar_classes, config=None):
    config = config or MatchingConfig()
    matches, _ = match_objects(
        np.arange(len(camera_centers)),
        np.asarray(camera_centers, float),
        np.asarray(camera_classes),
        np.arange(len(lidar_centers)),
        np.asarray(lidar_centers, float),
        np.asarray(lidar_classes),
        config,
    )
    return [(m.camera, m.lidar) for m in matches]


@pytest.mark.parametrize(("gap_m", "matches"), [(2.4, True), (2.6, False)])
def test_pairs_match_within_match_distance_only(gap_m, matches):
    # the gap along a diagonal, so every coordinate takes part
    offset = gap_m * np.array([2.0, 1.0, 2.0]) / 3.0
    center = np.array([3.0, 0.9, 20.0])
    found = _match([center], ["Car"], [center + offset], ["Car"])
    assert found == ([(0, 0)] if matches else [])


def test_the_threshold_itself_matches():
    assert _match([[0.0, 1.0, 20.0]], ["Car"], [[0.0, 1.0, 22.5]], ["Car"]) == [(0, 0)]


def test_incompatible_classes_never_match():
    assert _match([[0, 1, 10]], ["Car"], [[0, 1, 10.2]], ["Pedestrian"]) == []
    # a camera pedestrian may be the LiDAR's cyclist (its bicycle unseen), not the reverse
    assert _match([[0, 1, 10]], ["Pedestrian"], [[0, 1, 10.2]], ["Cyclist"]) == [(0, 0)]
    assert _match([[0, 1, 10]], ["Cyclist"], [[0, 1, 10.2]], ["Pedestrian"]) == []
    strict = MatchingConfig(compatible_classes=())
    assert _match([[0, 1, 10]], ["Pedestrian"], [[0, 1, 10.2]], ["Cyclist"], strict) == []


def test_assignment_is_one_to_one_and_optimal_not_greedy():
    # greedy would give camera 0 the nearest box 0 (1.0 m) and leave camera 1 without a match
    # (box 1 is 2.6 m away); the optimal assignment matches both
    distances = np.array([[1.0, 1.2], [1.1, 2.6]])
    pairs = assign(distances, 2.5)
    assert sorted((r, c) for r, c, _ in pairs) == [(0, 1), (1, 0)]
    # with every pair feasible the least total wins: 1.2 + 1.1 < 1.0 + 2.4
    assert sorted((r, c) for r, c, _ in assign(np.array([[1.0, 1.2], [1.1, 2.4]]), 2.5)) == [
        (0, 1),
        (1, 0),
    ]


def test_each_box_matches_one_camera_object():
    found = _match([[0, 1, 10], [0.3, 1, 10]], ["Car", "Car"], [[0.1, 1, 10]], ["Car"])
    assert len(found) == 1 and found[0][1] == 0


@pytest.mark.parametrize(
    ("rule", "expected"),
    [("prob_or", 1 - 0.4 * 0.3), ("max", 0.7), ("mean", 0.65), ("product", 0.42)],
)
def test_score_rules(rule, expected):
    assert combine_scores(0.6, 0.7, rule) == pytest.approx(expected)
