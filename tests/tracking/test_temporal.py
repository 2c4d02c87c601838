"""The temporal rule on synthetic drives: confirmation by confident neighbours, flickers, and
deciding again from the recorded evidence alone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from tracking_scene import drive

from fusion_core.config import TemporalConfig
from fusion_core.tracking.temporal import FLICKER, TRACK_CONFIRMED, decide, temporal_evidence


def candidates(probabilities, kept, frames=12):
    """A parked car seen in every frame, its fused probability and kept flag per frame."""
    boxes, poses = drive(lambda t: [("Car", 3.0, 30.0, 0.0)], frames)
    boxes = [replace(b, score=np.array([p])) for b, p in zip(boxes, probabilities, strict=True)]
    return boxes, [np.array([k]) for k in kept], poses


def test_a_dropped_candidate_between_confident_frames_is_track_confirmed():
    probabilities = [0.9] * 5 + [0.3] + [0.9] * 6
    kept = [True] * 5 + [False] + [True] * 6
    boxes, kept, poses = candidates(probabilities, kept)
    _, evidence = temporal_evidence(boxes, kept, poses, list(range(12)))
    (call,) = [c for c in decide(evidence) if c.rule == TRACK_CONFIRMED]
    assert (call.evidence.frame, call.evidence.index) == (5, 0)
    # the confirming frames are the kept, confident ones within 0.3 s
    assert call.frames == (2, 3, 4, 6, 7, 8)


def test_no_confirmation_without_enough_confident_kept_neighbours():
    # the neighbours within 0.3 s are kept but not confident, but for one
    probabilities = [0.9, 0.9, 0.4, 0.4, 0.4, 0.3, 0.4, 0.4, 0.9, 0.9, 0.9, 0.9]
    kept = [True] * 5 + [False] + [True] * 6
    boxes, kept, poses = candidates(probabilities, kept)
    _, evidence = temporal_evidence(boxes, kept, poses, list(range(12)))
    assert [c for c in decide(evidence) if c.rule == TRACK_CONFIRMED] == []
    loose = TemporalConfig(min_confirming=1)
    (call,) = [c for c in decide(evidence, loose) if c.rule == TRACK_CONFIRMED]
    assert call.frames == (8,)


def test_deciding_again_from_the_evidence_equals_deciding_afresh():
    probabilities = [0.9, 0.2, 0.2, 0.6, 0.2, 0.2, 0.2, 0.8, 0.9, 0.2, 0.7, 0.9]
    kept = [p >= 0.5 for p in probabilities]
    boxes, kept, poses = candidates(probabilities, kept)
    _, evidence = temporal_evidence(boxes, kept, poses, list(range(12)))
    for window in (0.1, 0.2, 0.3, 0.5, 1.0):
        for needed in (1, 2, 3):
            settings = TemporalConfig(window_s=window, min_confirming=needed)
            expected = set()
            for t in range(12):
                near = [u for u in range(12) if u != t and abs(u - t) * 0.1 <= window + 1e-9]
                confirming = [u for u in near if kept[u][0] and probabilities[u] >= 0.5]
                if not kept[t][0] and len(confirming) >= needed:
                    expected.add(t)
            calls = decide(evidence, settings)
            assert {c.evidence.frame for c in calls if c.rule == TRACK_CONFIRMED} == expected


def test_a_lone_kept_object_among_frames_without_its_track_is_a_flicker():
    # a parked car in every frame and, in frame 6 only, a second car 15 m away
    boxes, poses = drive(
        lambda t: [("Car", 3.0, 30.0, 0.0)] + ([("Car", -6.0, 15.0, 1.0)] if t == 6 else []), 12
    )
    kept = [np.ones(len(b), bool) for b in boxes]
    _, evidence = temporal_evidence(boxes, kept, poses, list(range(12)))
    (call,) = decide(evidence)
    assert call.rule == FLICKER and (call.evidence.frame, call.evidence.index) == (6, 1)
    assert call.frames == (3, 4, 5, 7, 8, 9)
