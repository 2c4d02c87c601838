"""Track operations on a sequence run (0001 frames 31–50, PointRCNN, no camera): each changes
every frame of its track through an ``apply`` script, as one batch, one journal entry a frame
that replays alone, and is undone as one."""

from __future__ import annotations

import json
import shutil
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from save_faults import failing_call, killed_before_call
from sequence_run import gt_box

from fusion_core.annotation import operations as ops
from fusion_core.annotation.effort import total
from fusion_core.annotation.journal import REDO, UNDO
from fusion_core.annotation.kitti_tracking import read_tracking_labels, write_tracking_labels
from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.openlabel.checks import sample_schema_path
from fusion_core.annotation.openlabel.export import FrameLabels, write_openlabel
from fusion_core.annotation.openlabel.imports import read_openlabel
from fusion_core.annotation.operations import TrackEdit
from fusion_core.annotation.review_file import review_path
from fusion_core.annotation.script import (
    apply_script,
    read_script,
    redo_track_operation,
    undo_track_operation,
)
from fusion_core.annotation.session import ReviewSession, labels_as_they_stand
from fusion_core.annotation.track_effort import (
    _Drive,
    _signature,
    id_assignments,
    measure_track_effort,
    track_script,
)
from fusion_core.annotation.tracks import (
    CENTRE_NOISE_M,
    TrackMerge,
    TrackSplit,
    fitted_velocity,
    track_operation_from_dict,
)
from fusion_core.cli import main
from fusion_core.errors import InputFileError, OperationError
from fusion_core.evaluation.tracking import counted_only, evaluate_tracking
from fusion_core.kitti import SequenceBoxes, read_tracking_file
from fusion_core.runs import RunFolder
from fusion_core.tracking import world_from_rect
from fusion_core.tracking.world import to_tracking, tracking_from_rect


@pytest.fixture
def run(sequence_run, tmp_path) -> Path:
    return Path(shutil.copytree(sequence_run, tmp_path / "run"))


def apply(run: Path, *operations: dict) -> dict[str, int]:
    path = run.parent / "script.json"
    path.write_text(json.dumps({"operations": list(operations)}))
    return apply_script(run, read_script(path), "tester", script=path)


def track(run: Path, track_id: int) -> dict[str, object]:
    """Frame id → the exported label of the track, as the review files stand."""
    held = {}
    for frame_id in RunFolder(run).frame_ids():
        labels = [
            lb
            for lb in labels_as_they_stand(run, frame_id)
            if lb.track_id == track_id and lb.exported
        ]
        assert len(labels) <= 1
        if labels:
            held[frame_id] = labels[0]
    return held


def states(run: Path, dataset, labels: dict) -> dict[str, np.ndarray]:
    """Frame id → the label's (7,) tracking-frame state."""
    return {f: state(run, dataset, f, lb.box.array7[0]) for f, lb in labels.items()}


def state(run: Path, dataset, frame_id: str, box7) -> np.ndarray:
    """(7,) the tracking-frame state of a rect box of frame ``frame_id``."""
    frame_ids = RunFolder(run).frame_ids()
    poses = tracking_from_rect(world_from_rect(dataset, frame_ids))
    return to_tracking(np.asarray(box7), poses[frame_ids.index(frame_id)])[0]


def test_set_class_changes_every_frame_commits_as_one_and_undoes_as_one(run):
    before = track(run, 3)
    assert len(before) == 20  # track 3 spans the run
    counts = apply(run, {"op": "track_set_class", "args": {"track_id": 3, "class_name": "Van"}})
    assert counts == {f: 1 for f in before}
    after = track(run, 3)
    assert {lb.class_name for lb in after.values()} == {"Van"}
    assert {lb.state for lb in after.values()} == {"corrected"}
    op_ids = set()
    for frame_id in before:
        with ReviewSession.open(run, frame_id, "tester") as session:
            assert session.history_restored  # the frame's journal replays alone
            (entry,) = session.journal
            assert entry.op == TrackEdit.name
            op_ids.add(entry.args["op_id"])
    (op_id,) = op_ids
    # a later correction in one frame: undo is refused, nothing changes
    label = before["000040"].label_id
    apply(run, {"frame_id": "000040", "op": "reject", "args": {"label_id": label}})
    with pytest.raises(OperationError, match="000040.*not its last step"):
        undo_track_operation(run, op_id, "tester")
    assert {lb.class_name for lb in track(run, 3).values()} == {"Van"}
    with ReviewSession.open(run, "000040", "tester") as session:
        session.undo()
    assert sorted(undo_track_operation(run, op_id, "tester")) == sorted(before)
    assert {f: lb.class_name for f, lb in track(run, 3).items()} == {f: "Car" for f in before}


def _op_id(run: Path, frame_id: str) -> str:
    """The op id of the last track operation frame ``frame_id``'s journal holds."""
    with ReviewSession.open(run, frame_id, "tester") as session:
        return [e for e in session.journal if e.op == TrackEdit.name][-1].args["op_id"]


def test_redo_of_a_track_operation_redoes_it_in_every_frame_and_frame_steps_around_it(run):
    before = track(run, 3)
    label = before["000040"].label_id
    other = next(lb.label_id for lb in labels_as_they_stand(run, "000040") if lb.track_id == 5)
    apply(run, {"frame_id": "000040", "op": "reject", "args": {"label_id": other}})
    apply(run, {"op": "track_set_class", "args": {"track_id": 3, "class_name": "Van"}})
    op_id = _op_id(run, "000040")
    with pytest.raises(OperationError, match="000031.*not the step to redo"):
        redo_track_operation(run, op_id, "tester")  # nothing undone yet
    undo_track_operation(run, op_id, "tester")
    assert sorted(redo_track_operation(run, op_id, "tester")) == sorted(before)
    assert {lb.class_name for lb in track(run, 3).values()} == {"Van"}
    for frame_id in before:
        with ReviewSession.open(run, frame_id, "tester") as session:
            assert session.history_restored  # the frame's journal replays alone
            assert [e.op for e in session.journal][-3:] == [TrackEdit.name, UNDO, REDO]
            assert session.undo_text.endswith(f"[{op_id}]") and not session.can_redo
    # the frame's own steps, before and after the track operation's, undo and redo around it
    with ReviewSession.open(run, "000040", "tester") as session:
        session.apply(ops.Reject(label))
        session.undo()
        session.redo()
        session.undo()
    undo_track_operation(run, op_id, "tester")
    with ReviewSession.open(run, "000040", "tester") as session:
        session.undo()  # the reject before the track operation
        assert session.label(other).state is not ReviewState.REJECTED
        session.redo()
        assert session.label(other).state is ReviewState.REJECTED
    assert sorted(redo_track_operation(run, op_id, "tester")) == sorted(before)
    assert {lb.class_name for lb in track(run, 3).values()} == {"Van"}


def test_redo_of_a_track_operation_is_refused_when_a_frame_changed_since_the_undo(run):
    before = track(run, 3)
    apply(run, {"op": "track_set_class", "args": {"track_id": 3, "class_name": "Van"}})
    op_id = _op_id(run, "000040")
    undo_track_operation(run, op_id, "tester")
    label = before["000045"].label_id
    apply(run, {"frame_id": "000045", "op": "reject", "args": {"label_id": label}})
    with pytest.raises(OperationError, match=r"^frame 000045: .*not the step to redo.*changed"):
        redo_track_operation(run, op_id, "tester")
    assert {lb.class_name for lb in track(run, 3).values()} == {"Car"}  # no frame redone
    with ReviewSession.open(run, "000031", "tester") as session:
        assert session.redo_text.endswith(f"[{op_id}]")  # still to redo there


def test_a_redo_killed_anywhere_in_its_batch_redoes_every_frame_or_none(run, tmp_path):
    """A SIGKILL before system calls of the redo's batch (its staged files, commit record and
    renames; kills while the locks are taken are the batch tests'): the frames as readers see
    them, as the next session leaves them, and a redo again redoes what was left."""
    frames = sorted(track(run, 11))
    assert len(frames) == 3  # a short track: few calls to kill before
    apply(run, {"op": "track_set_class", "args": {"track_id": 11, "class_name": "Van"}})
    op_id = _op_id(run, frames[0])
    undo_track_operation(run, op_id, "tester")

    def redone(copy: Path) -> list[bool]:
        return [
            any(
                lb.track_id == 11 and lb.class_name == "Van" for lb in labels_as_they_stand(copy, f)
            )
            for f in frames
        ]

    with failing_call(0, None) as calls:
        redo_track_operation(Path(shutil.copytree(run, tmp_path / "dry")), op_id, "dry")
    in_batch = [k for k, (_, path) in enumerate(calls, 1) if ".batch-" in str(path)]
    # the staged files put in place, after the batch's commit record
    renames = [
        k
        for k in in_batch
        if calls[k - 1][0] == "replace" and not calls[k - 1][1].name.endswith(".tmp")
    ]
    assert in_batch[0] < renames[0] - 1, calls  # staged files, then the record, then renames
    # every fourth call of the batch, each around its commit, and each after a frame of the
    # track is put in place (before the next)
    after_frames = {k + 1 for k in renames if calls[k - 1][1].stem in frames}
    kills = {*in_batch[::4], renames[0] - 1, renames[0], *after_frames, in_batch[-1] + 1}
    for k in sorted(kills):
        copy = Path(shutil.copytree(run, tmp_path / str(k)))
        assert killed_before_call(k, partial(redo_track_operation, copy, op_id, "killed"))
        seen = redone(copy)
        assert seen in ([True] * 3, [False] * 3), f"killed before call {k}: {seen}"
        for frame_id in frames:  # the next sessions complete or roll back the batch
            ReviewSession.open(copy, frame_id, "next").close()
        assert redone(copy) == seen
        if not seen[0]:
            redo_track_operation(copy, op_id, "rerun")
            assert redone(copy) == [True] * 3


def test_a_failing_track_operation_changes_no_frame(run):
    with pytest.raises(InputFileError, match=r"operations\[1\] \(track_merge\).*both hold"):
        apply(
            run,
            {"op": "track_set_class", "args": {"track_id": 3, "class_name": "Van"}},
            {"op": "track_merge", "args": {"track_id": 4, "into": 3}},
        )
    assert not list(run.glob("review/*.json"))
    assert {lb.class_name for lb in track(run, 3).values()} == {"Car"}


def test_split_then_merge_gives_the_track_back(run):
    whole = track(run, 0)  # frames 31–38
    apply(run, {"op": "track_split", "args": {"track_id": 0, "frame_id": "000035"}})
    head, new = track(run, 0), track(run, 16)  # 16: the next free id
    assert sorted(head) == [f for f in sorted(whole) if f < "000035"]
    assert sorted(new) == [f for f in sorted(whole) if f >= "000035"]
    apply(run, {"op": "track_merge", "args": {"track_id": 16, "into": 0}})
    assert {f: lb.label_id for f, lb in track(run, 0).items()} == {
        f: lb.label_id for f, lb in whole.items()
    }
    assert not track(run, 16)


def test_set_size_and_fit_size_give_every_frame_one_size(run):
    apply(run, {"op": "track_set_size", "args": {"track_id": 5, "size": [4.2, 1.7, 1.5]}})
    sizes = {tuple(lb.box.array7[0, 3:6]) for lb in track(run, 5).values()}
    assert sizes == {(1.5, 1.7, 4.2)}  # (h, w, l)
    apply(run, {"op": "track_fit_size", "args": {"track_id": 5}})
    sizes = {tuple(lb.box.array7[0, 3:6]) for lb in track(run, 5).values()}
    ((h, w, length),) = sizes
    assert 3.2 < length < 5.0 and 1.4 < w < 2.1 and 1.2 < h < 1.9  # a car's


def test_interpolate_is_constant_velocity_in_the_world_and_turns_the_shorter_way(
    run, tracking_dataset
):
    labels = track(run, 3)
    start, end = labels["000031"], labels["000041"]
    near_pi = float(np.pi - 0.05)
    apply(
        run,
        {
            "frame_id": "000031",
            "op": "set_box",
            "args": {"label_id": start.label_id, "rotation_y": near_pi},
        },
        {
            "frame_id": "000041",
            "op": "set_box",
            "args": {"label_id": end.label_id, "rotation_y": -near_pi},
        },
        {"op": "track_interpolate", "args": {"track_id": 3, "start": "000031", "end": "000041"}},
    )
    got = states(run, tracking_dataset, track(run, 3))
    a, b = got["000031"], got["000041"]
    for k in range(1, 10):
        s = got[f"{31 + k:06d}"]
        np.testing.assert_allclose(s[:3], a[:3] + k / 10 * (b[:3] - a[:3]), atol=1e-6)
        # the turn between the keyframes is ~0.1 rad across ±π, not ~2π − 0.1 through 0
        assert abs(np.cos(s[3])) > 0.99
        np.testing.assert_allclose(s[4:], a[4:], atol=1e-6)


def test_a_velocity_is_fitted_over_the_boxes_and_a_parked_cars_jitter_is_no_motion():
    rng = np.random.default_rng(7)
    frames = np.arange(10)
    jitter = rng.normal(0.0, CENTRE_NOISE_M, (10, 3))
    parked = {int(k): np.array([5.0, 1.6, 20.0]) + jitter[k] for k in frames}
    np.testing.assert_array_equal(fitted_velocity(parked), 0.0)
    # 8 m/s along x at 10 Hz, the same jitter: 0.8 m a frame, to within the noise's share
    driving = {int(k): np.array([5.0 + 0.8 * k, 1.6, 20.0]) + jitter[k] for k in frames}
    np.testing.assert_allclose(fitted_velocity(driving), [0.8, 0.0, 0.0], atol=0.05)
    # two boxes alone: 0.15 m apart is their noise, 0.8 m is a car driving
    two = {0: np.array([5.0, 1.6, 20.0]), 1: np.array([5.15, 1.6, 20.0])}
    np.testing.assert_array_equal(fitted_velocity(two), 0.0)
    two[1] = np.array([5.8, 1.6, 20.0])
    np.testing.assert_allclose(fitted_velocity(two), [0.8, 0.0, 0.0])
    np.testing.assert_array_equal(fitted_velocity({3: np.ones(3)}), 0.0)


def test_copy_to_the_next_frame_moves_by_the_tracks_velocity_in_the_world(run, tracking_dataset):
    labels = track(run, 0)  # frames 31–38: frame 39 holds none of it
    assert "000039" not in labels
    apply(run, {"op": "track_copy", "args": {"track_id": 0, "frame_id": "000038", "step": 1}})
    after = track(run, 0)
    assert after["000039"].state == "added" and after["000039"].class_name == "Car"
    got = states(run, tracking_dataset, after)
    velocity = fitted_velocity({int(f): got[f][:3] for f in labels})  # frames 31–38
    np.testing.assert_allclose(got["000039"][:3] - got["000038"][:3], velocity, atol=1e-6)
    # the ego car drives on: in its own rect frame the copy is not the box it came from
    moved = after["000039"].box.array7[0, :3] - after["000038"].box.array7[0, :3]
    world_step = got["000039"][:3] - got["000038"][:3]
    assert np.linalg.norm(moved - world_step) > 0.3


def test_propagate_carries_a_correction_to_the_end_of_the_track(run, tracking_dataset):
    labels = track(run, 5)
    fixed = labels["000040"]
    moved = fixed.box.array7[0, :3] + [0.3, 0.0, 0.4]
    apply(
        run,
        {
            "frame_id": "000040",
            "op": "set_box",
            "args": {
                "label_id": fixed.label_id,
                "location": moved.tolist(),
                "dimensions": [1.6, 1.8, 4.5],
            },
        },
        {"op": "track_propagate", "args": {"track_id": 5, "frame_id": "000040"}},
    )
    after = track(run, 5)
    was, now = states(run, tracking_dataset, labels), states(run, tracking_dataset, after)

    def offset(f):  # the box's move in the object's own frame (along, across)
        d, c, s = now[f][[0, 2]] - was[f][[0, 2]], np.cos(was[f][3]), np.sin(was[f][3])
        return np.array([d[0] * c - d[1] * s, d[0] * s + d[1] * c])

    later = [f for f in after if f > "000040"]
    assert len(later) == 10
    for frame_id in later:
        np.testing.assert_allclose(offset(frame_id), offset("000040"), atol=1e-5)
        np.testing.assert_allclose(after[frame_id].box.array7[0, 3:6], (1.6, 1.8, 4.5))
    for frame_id in (f for f in after if f < "000040"):
        np.testing.assert_array_equal(after[frame_id].box.array7, labels[frame_id].box.array7)


def test_track_add_fills_a_tracks_missing_head_from_one_keyframe_and_its_own_box(
    run, tracking_dataset
):
    held = track(run, 7)  # object 10 of label_02, held from frame 37 on
    assert min(held) == "000037"
    keyframe = {"frame_id": "000034", "box": gt_box(tracking_dataset, 10, 34)}
    args = {"start": "000034", "end": "000036", "keyframes": [keyframe], "track_id": 7}
    counts = apply(run, {"op": "track_add", "args": args})
    assert counts == {"000034": 1, "000035": 1, "000036": 1}  # one entry a frame
    after = track(run, 7)
    assert {f: after[f].state for f in ("000034", "000035", "000036")} == dict.fromkeys(
        ("000034", "000035", "000036"), "added"
    )
    np.testing.assert_allclose(after["000034"].box.array7[0], keyframe["box"], atol=1e-9)
    got = states(run, tracking_dataset, after)
    a, b = got["000034"], got["000037"]  # the keyframe and the track's own first box
    for k, frame_id in ((1, "000035"), (2, "000036")):
        np.testing.assert_allclose(got[frame_id][:3], a[:3] + k / 3 * (b[:3] - a[:3]), atol=1e-6)
    # one operation: undone as one in the three frames
    with ReviewSession.open(run, "000035", "tester") as session:
        op_id = session.journal[-1].args["op_id"]
    assert undo_track_operation(run, op_id, "tester") == ["000034", "000035", "000036"]
    assert sorted(track(run, 7)) == sorted(held)


def test_track_add_of_a_new_track_from_two_keyframes_fills_between_and_carries_beyond(
    run, tracking_dataset
):
    # object 11 of label_02: no label holds it before frame 38
    first, second = (gt_box(tracking_dataset, 11, f) for f in (31, 33))
    keyframes = [{"frame_id": "000031", "box": first}, {"frame_id": "000033", "box": second}]
    args = {"start": "000031", "end": "000036", "keyframes": keyframes, "class_name": "Car"}
    apply(run, {"op": "track_add", "args": args})
    (new_id,) = {
        lb.track_id
        for f in ("000031", "000036")
        for lb in labels_as_they_stand(run, f)
        if lb.state == "added"
    }
    assert new_id == 16  # the next free id
    added = track(run, new_id)
    assert sorted(added) == [f"{f:06d}" for f in range(31, 37)]
    assert {lb.class_name for lb in added.values()} == {"Car"}
    got = states(run, tracking_dataset, added)
    a, b = got["000031"][:3], got["000033"][:3]
    np.testing.assert_allclose(got["000032"][:3], (a + b) / 2, atol=1e-6)
    # a parked car: its keyframes, 2 frames apart, differ by under 0.04 m a frame, within two
    # standard errors of two centres' noise (0.14 m a frame): no motion is carried beyond them
    assert np.hypot(*(b - a)[[0, 2]]) / 2 < 0.04
    for frame in range(34, 37):
        np.testing.assert_allclose(got[f"{frame:06d}"][:3], b, atol=1e-6)
    truth = state(run, tracking_dataset, "000036", gt_box(tracking_dataset, 11, 36))
    assert np.linalg.norm(got["000036"][:3] - truth[:3]) < 0.5  # a parked car's


def test_track_add_refuses_a_new_track_without_a_keyframe_or_a_class(run):
    with pytest.raises(InputFileError, match="class_name: required for a new track"):
        apply(run, {"op": "track_add", "args": {"start": "000031", "end": "000033"}})
    with pytest.raises(InputFileError, match="keyframe 000040 is not among"):
        keyframe = {"frame_id": "000040", "box": [0, 1.6, 10, 1.5, 1.6, 4, 0]}
        args = {"start": "000031", "end": "000033", "keyframes": [keyframe], "track_id": 0}
        apply(run, {"op": "track_add", "args": args})
    assert not list(run.glob("review/*.json"))


def test_track_delete_of_a_range_rejects_the_tracks_tail_alone(run):
    before = track(run, 4)
    apply(run, {"op": "track_delete", "args": {"track_id": 4, "start": "000049"}})
    after = track(run, 4)
    assert sorted(after) == [f for f in sorted(before) if f < "000049"]
    for frame_id in ("000049", "000050"):
        (label,) = [
            lb
            for lb in labels_as_they_stand(run, frame_id)
            if lb.label_id == before[frame_id].label_id
        ]
        assert label.state == "rejected"
    with pytest.raises(InputFileError, match="track 4 has no frame from frame 000051 to its last"):
        apply(run, {"op": "track_delete", "args": {"track_id": 4, "start": "000051"}})


def test_a_track_operation_writes_only_the_frames_it_changes(run):
    """Planning reads every frame's review; a frame the operation leaves alone keeps having no
    review file (else it would count as reviewed, and its lock and mtime would change)."""
    before = {f for f in RunFolder(run).frame_ids() if review_path(run, f).exists()}
    assert not before  # the fixture's run has no review yet
    apply(run, {"op": "track_delete", "args": {"track_id": 4, "start": "000049"}})
    written = {f for f in RunFolder(run).frame_ids() if review_path(run, f).exists()}
    assert written == {"000049", "000050"}
    op_id = _op_id(run, "000049")
    assert sorted(undo_track_operation(run, op_id, "tester")) == ["000049", "000050"]
    assert {f for f in RunFolder(run).frame_ids() if review_path(run, f).exists()} == written


def test_a_box_added_by_hand_is_assigned_to_a_track(run, tracking_dataset):
    box = gt_box(tracking_dataset, 5, 44)  # object 5: track 1 holds it until frame 43
    add = {"location": box[:3], "dimensions": box[3:6], "rotation_y": box[6], "class_name": "Car"}
    apply(run, {"frame_id": "000044", "op": "add_box", "args": add})
    (label,) = [lb for lb in labels_as_they_stand(run, "000044") if lb.state == "added"]
    assert label.track_id is None
    assign = {"frame_id": "000044", "label_id": label.label_id, "track_id": 1}
    apply(run, {"op": "track_assign", "args": assign})
    assert track(run, 1)["000044"].label_id == label.label_id
    other = next(lb for lb in labels_as_they_stand(run, "000043") if lb.track_id not in (1, None))
    with pytest.raises(InputFileError, match="frame 000043: track 1 holds label"):
        apply(
            run,
            {
                "op": "track_assign",
                "args": {**assign, "frame_id": "000043", "label_id": other.label_id},
            },
        )


def test_a_box_added_by_hand_without_a_track_id_starts_a_new_track(run, tracking_dataset):
    box = gt_box(tracking_dataset, 5, 44)
    add = {"location": box[:3], "dimensions": box[3:6], "rotation_y": box[6], "class_name": "Car"}
    apply(run, {"frame_id": "000044", "op": "add_box", "args": add})
    (label,) = [lb for lb in labels_as_they_stand(run, "000044") if lb.state == "added"]
    ids = {lb.track_id for f in RunFolder(run).frame_ids() for lb in labels_as_they_stand(run, f)}
    apply(run, {"op": "track_assign", "args": {"frame_id": "000044", "label_id": label.label_id}})
    new = max(i for i in ids if i is not None) + 1
    assert {f: lb.label_id for f, lb in track(run, new).items()} == {"000044": label.label_id}
    with ReviewSession.open(run, "000044", "tester") as session:
        (entry,) = [e for e in session.journal if e.op == TrackEdit.name]
    assert entry.args["text"] == f"assign label {label.label_id} of frame 000044 to a new track"


def test_kitti_tracking_export_carries_the_track_operations_and_reads_back_the_same(
    run, tracking_dataset, tmp_path
):
    apply(run, {"op": "track_split", "args": {"track_id": 0, "frame_id": "000035"}})
    out = tmp_path / "export"
    assert main(["export", str(run), "--format", "kitti-tracking", "--out", str(out)]) == 0
    path = out / "label_02" / "0001.txt"
    imported = read_tracking_labels(path)
    folder = RunFolder(run)
    for frame_id in folder.frame_ids():
        mine = [lb for lb in labels_as_they_stand(run, frame_id) if lb.exported]
        theirs = imported.get(frame_id, ())
        assert len(theirs) == len(mine)
        for a, b in zip(mine, theirs, strict=True):
            # a label of no track gets an id of its own, one no track has
            assert b.track_id == a.track_id if a.track_id is not None else b.track_id > 16
        assert [lb.class_name for lb in theirs] == [lb.class_name for lb in mine]
    assert {f for f, labels in imported.items() for lb in labels if lb.track_id == 16} == {
        f"{i:06d}" for i in range(35, 39)
    }
    # the labels read back write the same file again
    frames = [
        FrameLabels(
            tracking_dataset.frame(f), labels, folder.read(tracking_dataset.frame(f)).camera
        )
        for f, labels in imported.items()
    ]
    again = write_tracking_labels(tmp_path / "again.txt", frames)
    assert again.read_text() == path.read_text()


def test_openlabel_export_has_one_object_per_track_and_reads_back_the_same(
    run, tracking_dataset, tmp_path
):
    van = track(run, 3)["000040"].label_id
    apply(
        run,
        {"op": "track_split", "args": {"track_id": 0, "frame_id": "000035"}},
        {"frame_id": "000040", "op": "set_class", "args": {"label_id": van, "class_name": "Van"}},
    )
    out = tmp_path / "export"
    schema = sample_schema_path()
    args = ["export", str(run), "--format", "openlabel", "--schema", str(schema)]
    assert main([*args, "--out", str(out)]) == 0
    path = out / "openlabel.json"
    objects = json.loads(path.read_text())["openlabel"]["objects"]
    frames = RunFolder(run).frame_ids()
    for track_id in (0, 3, 16):
        held = sorted(int(f) for f in track(run, track_id))
        intervals = objects[str(track_id)]["frame_intervals"]
        spanned = [n for i in intervals for n in range(i["frame_start"], i["frame_end"] + 1)]
        if track_id == 3:  # its frame 40 is a Van: an object of its own, the same track
            assert held == [int(f) for f in frames]
            held.remove(40)
        assert spanned == held
    imported = read_openlabel(path, schema=schema)
    for frame_id in frames:
        mine = [lb for lb in labels_as_they_stand(run, frame_id) if lb.exported]
        assert [lb.track_id for lb in imported.frames[frame_id]] == [lb.track_id for lb in mine]
        assert [lb.class_name for lb in imported.frames[frame_id]] == [lb.class_name for lb in mine]
    again = [
        FrameLabels(
            tracking_dataset.frame(f), labels, RunFolder(run).read(tracking_dataset.frame(f)).camera
        )
        for f, labels in imported.frames.items()
    ]
    assert write_openlabel(tmp_path / "again.json", again, schema).read_text() == path.read_text()


def test_the_shared_kitti_tracking_example_imports_with_its_tracks(shared_root):
    (example,) = (shared_root / "schemas" / "examples").glob("*tracking*")
    imported = read_openlabel(example, camera="CAM_LEFT")
    tracks = {}
    for frame_id, labels in imported.frames.items():
        for label in labels:
            if label.class_name == "Car":  # (the ego car and DontCare regions are no tracks)
                tracks.setdefault(label.track_id, []).append(int(frame_id))
    assert None not in tracks and len(tracks) > 5
    objects = json.loads(example.read_text())["openlabel"]["objects"]
    for track_id, numbers in tracks.items():
        intervals = objects[str(track_id)]["frame_intervals"]
        assert (
            numbers[0] == intervals[0]["frame_start"] and numbers[-1] == intervals[-1]["frame_end"]
        )


def test_a_review_file_from_before_track_ids_takes_them_from_its_replay(run):
    labels = track(run, 3)
    label = labels["000040"].label_id
    apply(run, {"frame_id": "000040", "op": "accept", "args": {"label_id": label}})
    path = run / "review" / "000040.json"
    document = json.loads(path.read_text())
    for stored in document["labels"]:
        del stored["track_id"]
    path.write_text(json.dumps(document))
    with ReviewSession.open(run, "000040", "tester") as session:
        assert session.history_restored
        assert session.label(label).track_id == 3 and session.label(label).state == "accepted"


def test_track_effort_finds_fewer_corrections_and_leaves_tracks_without_id_switches(
    sequence_run, tracking_dataset, tmp_path
):
    labels = tracking_dataset.layout.labels_path
    effort = measure_track_effort(sequence_run, labels, tmp_path / "w")
    names = {op.name for op in effort.track_script}
    assert {"track_delete", "track_add"} <= names
    assert effort.with_tracks < effort.without_tracks
    frames = total(effort.after.fused)["corrections"]
    assert effort.with_tracks == effort.track_corrections + frames + len(effort.track_ids)
    assert total(effort.after.fused)["exact"]  # per-frame F1 1 at every criterion
    assert not any(op.name == "add_box" for f in effort.after.fused for op in f.operations)
    # frame by frame, the boxes drawn carry no track: each takes its id set, counted
    assert effort.frame_by_frame_ids and not effort.track_ids
    document = json.loads(json.dumps(effort.to_dict()))  # the effort JSON's tracks
    script = [track_operation_from_dict(op) for op in document["track_script"]]
    assert script == list(effort.track_script) and document["with_tracks"] == effort.with_tracks
    # the whole correction as one script, applied to the run: the corrected copy's labels
    run = Path(shutil.copytree(sequence_run, tmp_path / "run"))
    apply_script(run, effort.steps(), "tester")
    for frame_id in RunFolder(run).frame_ids():
        assert _signature(run, frame_id) == _signature(effort.corrected, frame_id)
    truth = read_tracking_file(labels)
    shown = (truth.frame_index >= 31) & (truth.frame_index <= 50)
    truth = SequenceBoxes(truth.frame_index[shown], truth.track_id[shown], truth.boxes[shown])
    for corrected in (effort.corrected, tmp_path / "w" / "frames" / "fused"):
        out = tmp_path / "export" / corrected.parent.name
        args = ["export", str(corrected), "--format", "kitti-tracking", "--out", str(out)]
        assert main(args) == 0
        tracked = read_tracking_file(out / "label_02" / "0001.txt")
        car = evaluate_tracking({"0001": (counted_only(truth), tracked)}, "3d", ("car",))["car"]
        # every counted object found at the criterion's 3D IoU 0.7, each by one track
        assert (car.hota_at(0.7), car.id_switches, car.mota) == (1.0, 0, 1.0)
        assert car.hota < 1.0  # averaged up to α = 0.95: the boxes are right, not the labels


def test_a_track_that_holds_an_object_for_a_while_is_cut_to_those_frames_before_its_merge(
    tracking_dataset,
):
    # track 3 holds object 7 in frames 31–47; track 6 holds two false labels (42–43) and then
    # object 7 in 48–50: merging it whole would put two labels of track 3 in frames 42 and 43
    frames = [f"{i:06d}" for i in range(31, 51)]
    drive = _Drive(frames)
    drive.frames_of[3] = frames[:17]
    drive.frames_of[6] = ["000042", "000043", "000048", "000049", "000050"]
    drive.pairs[3] = [(f, 7) for f in frames[:17]]
    drive.pairs[6] = [("000048", 7), ("000049", 7)]
    drive.classes[3]["Car"], drive.classes[6]["Car"] = 17, 5
    drive.fixed[6] = {"000042": {"reject"}, "000043": {"reject"}, "000050": {"reject"}}
    script, held_by = track_script(drive, read_tracking_file(tracking_dataset.layout.labels_path))
    # its paired frames 48–49 become track 7 (the next free id), its tail 50 track 8, and 7
    # joins track 3; the frames it held for no one stay track 6
    assert script == [TrackSplit(6, "000048"), TrackSplit(7, "000050"), TrackMerge(7, 3)]
    assert held_by == {7: 3}


def test_the_ids_to_set_move_every_object_to_its_track_and_undo_a_swap_in_one_frame(
    run, tracking_dataset
):
    truth = read_tracking_file(tracking_dataset.layout.labels_path)
    assert id_assignments(run, truth) == []  # the run's tracks hold one object each here
    a, b = (lb for lb in labels_as_they_stand(run, "000040") if lb.track_id in (1, 3))
    swap = [(a.label_id, 99), (b.label_id, a.track_id), (a.label_id, b.track_id)]
    apply(
        run,
        *(
            {
                "op": "track_assign",
                "args": {"frame_id": "000040", "label_id": label, "track_id": to},
            }
            for label, to in swap
        ),
    )
    assert track(run, a.track_id)["000040"].label_id == b.label_id
    assignments = id_assignments(run, truth)
    # a swap takes three: one label to a new track, then each to its own
    assert len(assignments) == 3 and {op.frame_id for op in assignments} == {"000040"}
    apply(run, *(op.to_dict() for op in assignments))
    assert track(run, a.track_id)["000040"].label_id == a.label_id
    assert track(run, b.track_id)["000040"].label_id == b.label_id
    assert id_assignments(run, truth) == []
