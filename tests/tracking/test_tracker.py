"""The tracker on synthetic drives: identities through ego motion, gaps, heading flips,
births, classes and neighbours."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from tracking_scene import drive

from fusion_core.model import FusedObject, FusionResult, Provenance, Rule
from fusion_core.tracking import NO_TRACK, TrackerConfig, track, track_results
from fusion_core.tracking.world import to_rect, to_tracking


def test_a_parked_car_keeps_one_id_and_stands_still_in_the_world_while_the_ego_drives():
    frames, poses = drive(lambda t: [("Car", -4.0, 30.0, 0.3)], 15)
    tracks = track(frames, poses)
    assert [list(ids) for ids in tracks.ids] == [[0]] * 15
    (car,) = tracks.tracks
    assert car.frames == tuple(range(15)) and car.missed == ()
    assert np.hypot(car.states[-1, 7], car.states[-1, 9]) < 0.5


def test_a_moving_car_is_followed_and_its_velocity_estimated():
    # 8 m/s across the ego's path, in the world
    frames, poses = drive(lambda t: [("Car", -10.0 + 0.8 * t, 25.0, 0.0)], 20)
    (car,) = track(frames, poses).tracks
    assert car.hits == 20
    assert car.states[-1, 7] == pytest.approx(8.0, abs=0.5)
    assert abs(car.states[-1, 9]) < 0.5


def test_a_short_gap_keeps_the_id_and_a_long_one_ends_the_track():
    config = TrackerConfig()
    short = set(range(5, 5 + config.max_coast_frames))
    frames, poses = drive(lambda t: [] if t in short else [("Car", 3.0, 30.0, 0.0)], 16)
    (car,) = track(frames, poses, config).tracks
    assert car.missed == tuple(sorted(short))
    long = set(range(5, 6 + config.max_coast_frames))
    frames, poses = drive(lambda t: [] if t in long else [("Car", 3.0, 30.0, 0.0)], 16)
    before, after = track(frames, poses, config).tracks
    assert before.frames[-1] < min(long) and after.frames[0] > max(long)


def test_a_box_pointing_backwards_stays_on_its_track_and_is_recorded_as_flipped():
    frames, poses = drive(lambda t: [("Car", 3.0, 30.0, 0.2 + (np.pi if t == 6 else 0.0))], 12)
    (car,) = track(frames, poses).tracks
    assert car.hits == 12 and car.flipped == (6,)
    assert car.states[-1, 3] == pytest.approx(0.2, abs=0.05)


def test_a_box_seen_in_fewer_frames_than_confirm_hits_gets_no_track():
    config = TrackerConfig()
    ghost = set(range(4, 4 + config.confirm_hits - 1))
    frames, poses = drive(
        lambda t: [("Car", 3.0, 30.0, 0.0)] + ([("Car", -6.0, 12.0, 1.0)] if t in ghost else []),
        10,
    )
    tracks = track(frames, poses, config)
    assert len(tracks.tracks) == 1
    assert [list(tracks.ids_in(t)) for t in sorted(ghost)] == [[0, NO_TRACK]] * len(ghost)


def test_a_pedestrian_never_joins_a_cars_track():
    frames, poses = drive(lambda t: [("Car" if t < 5 else "Pedestrian", 3.0, 30.0, 0.0)], 10)
    car, pedestrian = track(frames, poses).tracks
    assert (car.class_name, car.frames) == ("Car", tuple(range(5)))
    assert (pedestrian.class_name, pedestrian.frames) == ("Pedestrian", tuple(range(5, 10)))


def test_two_cars_driving_side_by_side_keep_their_ids():
    # two lanes 3.5 m apart, the same speed; the boxes come in a shuffled order each frame
    rng = np.random.default_rng(0)

    def scene(t):
        cars = [("Car", 0.0, 10.0 + 1.2 * t, 0.0), ("Car", 3.5, 10.0 + 1.2 * t, 0.0)]
        return [cars[i] for i in rng.permutation(2)]

    frames, poses = drive(scene, 20)
    tracks = track(frames, poses)
    assert len(tracks.tracks) == 2
    for boxes, ids in zip(frames, tracks.ids, strict=True):
        left = boxes.location[:, 0] < 1.0
        assert set(ids[left]) == {0} and set(ids[~left]) == {1}


def test_each_frames_rule_is_recorded_with_the_frame_ids():
    frames, poses = drive(lambda t: [("Car", 3.0, 30.0, 0.0)], 6)
    rules = [["matched"], ["rescued"], ["matched"], ["track-confirmed"], ["matched"], ["matched"]]
    ids = [40, 41, 42, 43, 44, 45]
    (car,) = track(frames, poses, frame_ids=ids, rules=rules).tracks
    assert car.frames == tuple(ids)
    assert car.rules == ("matched", "rescued", "matched", "track-confirmed", "matched", "matched")


def test_skipped_frames_count_their_periods():
    # a car at 8 m/s seen every third frame: the prediction covers three periods
    ids = list(range(0, 30, 3))
    frames, poses = drive(lambda t: [("Car", -10.0 + 0.8 * t, 25.0, 0.0)], 30)
    (car,) = track([frames[i] for i in ids], poses[ids], frame_ids=ids).tracks
    assert car.hits == len(ids)
    assert car.states[-1, 7] == pytest.approx(8.0, abs=0.5)


def test_inputs_of_different_lengths_or_unordered_frames_are_refused():
    frames, poses = drive(lambda t: [("Car", 3.0, 30.0, 0.0)], 4)
    with pytest.raises(ValueError, match="differ in length"):
        track(frames, poses[:3])
    with pytest.raises(ValueError, match="frame_ids must increase"):
        track(frames, poses, frame_ids=[0, 2, 1, 3])
    with pytest.raises(ValueError, match="frame 2: 2 rules for 1 boxes"):
        track(frames, poses, rules=[["a"], ["a"], ["a", "b"], ["a"]])


def test_boxes_go_to_the_tracking_frame_and_back():
    rng = np.random.default_rng(1)
    yaw = 0.7
    pose = np.eye(4)
    pose[:3, :3] = [[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]]
    pose[:3, 3] = [5.0, 0.2, -3.0]
    boxes = np.column_stack(
        [rng.normal(size=(5, 3)) * 10, rng.uniform(1, 4, (5, 3)), rng.uniform(-3, 3, 5)]
    )
    states = to_tracking(boxes, pose)
    # a turn of the ego by yaw about y turns every heading by yaw
    assert np.allclose(np.cos(states[:, 3] - boxes[:, 6] - yaw), 1.0)
    assert np.allclose(to_rect(states, pose), boxes)


def test_tracked_boxes_are_the_held_boxes_with_their_frames_and_ids():
    config = TrackerConfig()
    ghost = set(range(4, 4 + config.confirm_hits - 1))
    frames, poses = drive(
        lambda t: [("Car", 3.0, 30.0, 0.0)] + ([("Car", -6.0, 12.0, 1.0)] if t in ghost else []),
        8,
    )
    tracks = track(frames, poses, config, frame_ids=range(10, 18))
    held = tracks.tracked_boxes(frames)
    assert list(held.frame_index) == list(range(10, 18)) and set(held.track_id) == {0}
    assert np.allclose(held.boxes.location, [b.location[0] for b in frames])


def test_fused_objects_get_the_track_ids_and_their_rules_the_provenance():
    frames, poses = drive(lambda t: [("Car", 3.0, 30.0, 0.0), ("Car", -5.0, 20.0, 0.5)], 6)
    rules = [Rule.MATCHED, Rule.RESCUED]
    results = [
        FusionResult(
            f"{t:06d}",
            tuple(
                FusedObject(k, boxes[[k]], Provenance(rules[(t + k) % 2], 0.9)) for k in range(2)
            ),
            (),
        )
        for t, boxes in enumerate(frames)
    ]
    tracks = track_results(results, poses)
    assert [list(ids) for ids in tracks.ids] == [[0, 1]] * 6
    assert tracks.tracks[0].rules == ("matched", "rescued") * 3
    assert tracks.tracks[1].rules == ("rescued", "matched") * 3


def test_a_track_of_improbable_boxes_is_dropped_when_scores_are_probabilities():
    frames, poses = drive(lambda t: [("Car", 3.0, 30.0, 0.0), ("Car", -5.0, 20.0, 0.5)], 6)
    frames = [replace(b, score=np.array([0.8, 0.3])) for b in frames]
    assert len(track(frames, poses).tracks) == 2
    (kept,) = track(frames, poses, TrackerConfig(min_track_probability=0.5)).tracks
    assert kept.indices == (0,) * 6


def test_without_a_track_probability_raw_scores_below_zero_keep_their_track():
    # detector logits, as PointRCNN's, may be negative: no probability, no threshold
    frames, poses = drive(lambda t: [("Car", 3.0, 30.0, 0.0)], 6)
    frames = [replace(b, score=np.array([-0.7])) for b in frames]
    assert len(track(frames, poses).tracks) == 1
