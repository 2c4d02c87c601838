"""The reviewer's track view-model, Qt-free, on a sequence run (0001 frames 31–50, PointRCNN,
no camera): the tracks and their frames as the labels' track ids stand after review, the gaps a
correction makes, the flickers of ``tracks.json``, the trail of a parked car in one frame, and
the tracks a box drawn may join."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from sequence_run import gt_box

from fusion_core.annotation.operations import Accept, Reject
from fusion_core.annotation.script import apply_script, read_script
from fusion_core.annotation.session import ReviewSession
from fusion_core.errors import OperationError
from fusion_core.geometry import bev_corners
from fusion_core.runs import RunFolder
from fusion_core.runs.sequence_tracks import read_tracks
from fusion_core.tracking import world_from_rect
from fusion_core.tracking.world import tracking_from_rect
from reviewer.track_choices import JOIN_REACH_FRAMES, TrackStates
from reviewer.track_view import FLICKER, GAP, HELD, RunLabels, TrackTimeline, trail_footprints


@pytest.fixture
def run(sequence_run, tmp_path) -> Path:
    return Path(shutil.copytree(sequence_run, tmp_path / "run"))


def timeline_of(run: Path, labels: RunLabels | None = None) -> TrackTimeline:
    folder = RunFolder(run)
    ids = folder.frame_ids()
    labels = labels or RunLabels(folder)
    return TrackTimeline.of(ids, labels.read(ids), read_tracks(folder))


def test_the_timeline_holds_every_tracked_label_and_the_recorded_flickers(sequence_run):
    timeline = timeline_of(sequence_run)
    recorded = read_tracks(RunFolder(sequence_run))
    assert {r.track_id for r in timeline.rows} == {t.track_id for t in recorded.tracks}
    for summary in recorded.tracks:
        row = timeline.row(summary.track_id)
        assert [int(f) for f in row.frames] == list(summary.frames)  # unreviewed: as fused
        assert [int(f) for f in row.flickers] == list(summary.flickers)
        assert all(row.cell(f) == FLICKER for f in row.flickers)
    assert any(r.flickers for r in timeline.rows)  # the run has one to show
    track3 = timeline.row(3)
    assert len(track3.frames) == 20 and track3.gaps == ()
    assert timeline.track_of("000040", track3.labels["000040"]) == 3
    assert "Track 3: Car" in track3.describe() and "rescued ×20" in track3.describe()


def test_the_timeline_follows_the_reviews_a_rejected_label_is_a_gap_a_split_a_new_track(run):
    reader = RunLabels(RunFolder(run))  # one reader: what changed since is read again
    session = ReviewSession.open(run, "000040", "tester")
    session.apply(Reject(timeline_of(run, reader).row(3).labels["000040"]))
    session.close()
    row = timeline_of(run, reader).row(3)
    assert "000040" not in row.frames and row.gaps == ("000040",)
    assert row.cell("000040") == GAP and row.cell("000041") == HELD
    assert row.gap_around("000040", timeline_of(run).frame_ids) == ("000039", "000041")
    assert row.gap_around("000041", timeline_of(run).frame_ids) is None

    script = run.parent / "split.json"
    split = {"op": "track_split", "args": {"track_id": 3, "frame_id": "000045"}}
    script.write_text(json.dumps({"operations": [split]}))
    apply_script(run, read_script(script), "tester")
    after = timeline_of(run, reader)
    assert after.row(3).frames[-1] == "000044"
    new = [r for r in after.rows if r.frames[0] == "000045" and r.track_id > 15]
    assert len(new) == 1 and new[0].frames[-1] == "000050"


def test_a_tracks_keyframes_are_the_frames_a_person_reviewed_and_the_last_one_before_is_found(
    run,
):
    reader = RunLabels(RunFolder(run))
    labels = timeline_of(run, reader).row(3).labels
    for frame_id, operation in (("000033", Accept), ("000036", Accept)):
        with ReviewSession.open(run, frame_id, "tester") as session:
            session.apply(operation(labels[frame_id]))
    row = timeline_of(run, reader).row(3)  # an accept alone changes the timeline
    assert row.keyframes == ("000033", "000036")
    assert row.keyframe_before("000040") == "000036"
    assert row.keyframe_before("000035") == "000033"
    with pytest.raises(OperationError, match="its keyframe 000036 is the frame before 000037"):
        row.keyframe_before("000037")
    with pytest.raises(OperationError, match="track 3 has no keyframe before frame 000033"):
        row.keyframe_before("000033")


def run_states(run: Path, dataset) -> TrackStates:
    """The run's tracks as its labels stand, in the tracking frame."""
    folder = RunFolder(run)
    ids = folder.frame_ids()
    labels = RunLabels(folder).read(ids)
    timeline = TrackTimeline.of(ids, labels, read_tracks(folder))
    return TrackStates(timeline, labels, tracking_from_rect(world_from_rect(dataset, ids)))


def test_a_parked_cars_trail_lies_on_its_box_once_ego_motion_is_removed(
    sequence_run, tracking_dataset
):
    states = run_states(sequence_run, tracking_dataset)
    timeline = states.timeline
    row = timeline.row(3)  # a car parked along the street, seen over the 20 frames
    boxes = row.boxes(states.labels)
    trail = trail_footprints(timeline, 3, "000040", boxes, states.poses)
    assert [offset for offset, _ in trail] == [i - 9 for i in range(20) if i != 9]
    here = bev_corners(boxes["000040"][None])[0].mean(axis=0)
    centres = np.array([corners.mean(axis=0) for _, corners in trail])
    as_seen = np.array([b[[0, 2]] for f, b in boxes.items() if f != "000040"])
    assert np.abs(as_seen - here).max() > 5  # the ego drove past it
    assert np.linalg.norm(centres - here, axis=1).max() < 1.0


def test_the_tracks_a_box_may_join_are_those_around_its_frame_without_one_in_it_nearest_first(
    sequence_run, tracking_dataset
):
    states = run_states(sequence_run, tracking_dataset)
    rows = states.timeline.rows
    box = np.array(gt_box(tracking_dataset, 5, 44))  # object 5: track 1 holds it until frame 43
    offered = states.join_choices("000044", box)
    assert (offered[0].track_id, offered[0].nearest) == (1, "000043")
    assert offered[0].distance_m < 0.5 < offered[1].distance_m  # where track 1 would be
    assert [c.distance_m for c in offered] == sorted(c.distance_m for c in offered)
    assert {c.track_id for c in offered} == {r.track_id for r in rows if "000044" not in r.labels}
    early = {c.track_id for c in states.join_choices("000031", box)}
    far = {r.track_id for r in rows if int(r.frames[0]) - 31 > JOIN_REACH_FRAMES}
    assert far == {11, 12, 13, 14, 15}  # first seen from frame 44 on
    assert early == {r.track_id for r in rows if "000031" not in r.labels} - far
