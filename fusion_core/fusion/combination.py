"""Step 4a, combination: the score of a matched camera–LiDAR pair."""

from __future__ import annotations

from fusion_core.errors import ConfigError


def combine_scores(camera_score: float, lidar_score: float, rule: str) -> float:
    """The fused score of a matched pair, in [0, 1].

    ``prob_or``: 1 − (1 − s_cam)(1 − s_lidar), the chance that at least one detector is right if
    they err independently (the paper's rule); ``max``; ``mean``; ``product``.
    """
    if rule == "prob_or":
        return 1.0 - (1.0 - camera_score) * (1.0 - lidar_score)
    if rule == "max":
        return max(camera_score, lidar_score)
    if rule == "mean":
        return (camera_score + lidar_score) / 2
    if rule == "product":
        return camera_score * lidar_score
    raise ConfigError(f"decisions.score_rule: expected prob_or, max, mean or product, got {rule!r}")
