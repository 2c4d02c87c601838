"""Tracks over a sequence, Qt-free: :func:`track` gives every box of consecutive frames a track
id stable across them, in a world frame where the ego vehicle's motion is removed.

``config`` (:class:`TrackerConfig`, its defaults argued from the sensors), ``world`` (rect ↔
tracking frame), ``kalman`` (the constant-velocity filter over all tracks at once),
``tracker`` (association, life cycle, :class:`Track` and :class:`TrackSet`), ``sequence``
(a dataset's sequence tracked through its ego poses), ``temporal`` (what neighbouring frames
say of a frame's candidates: ``track-confirmed``, ``flicker``).
"""

from fusion_core.tracking.config import TrackerConfig
from fusion_core.tracking.sequence import read_sequence_boxes, track_sequence, world_from_rect
from fusion_core.tracking.tracker import DETECTED, NO_TRACK, Track, TrackSet, track, track_results

__all__ = [
    "DETECTED",
    "NO_TRACK",
    "Track",
    "TrackSet",
    "TrackerConfig",
    "read_sequence_boxes",
    "track",
    "track_results",
    "track_sequence",
    "world_from_rect",
]
