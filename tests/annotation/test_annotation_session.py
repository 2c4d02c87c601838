"""Review sessions on real frame 000008: undo and redo of every operation, the journal's exact
replay, groups, events, and what happens to review files that are stale, corrupt or older."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from fusion_core.annotation import operations as ops
from fusion_core.annotation.codec import review_to_dict
from fusion_core.annotation.journal import replay
from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.review_file import (
    read_review,
    review_document,
    review_path,
    set_aside,
)
from fusion_core.annotation.session import ReviewSession
from fusion_core.errors import (
    FrameLockedError,
    OperationError,
    ReviewFileError,
    StaleReviewError,
)
from fusion_core.model import Rule

FRAME = "000008"


def _open(run, **kwargs) -> ReviewSession:
    return ReviewSession.open(run, FRAME, annotator="tester", **kwargs)


def _matched(session: ReviewSession):
    return next(lb for lb in session.labels if lb.provenance.rule is Rule.MATCHED)


def _shifted(session: ReviewSession) -> list[ops.Operation]:
    label = _matched(session)
    x, y, z = label.box.location[0]
    return [ops.SetBox(label.label_id, location=(x + 0.4, y, z))]


def _car_points(session: ReviewSession) -> np.ndarray:
    inside = session.point_indices(_matched(session).label_id)
    inputs = session.inputs
    height = inputs.fusion.in_view.ground.height(inputs.points_rect[inside])
    return inside[height > inputs.config.lifting.ground_clearance_m]


@dataclass(frozen=True)
class Case:
    """An operation to undo and redo, after some ``setup`` operations."""

    name: str
    operation: Callable[[ReviewSession], ops.Operation]
    setup: Callable[[ReviewSession], list[ops.Operation]] = lambda session: []


def _unmatched(session: ReviewSession) -> list[ops.Operation]:
    return [ops.Unmatch(_matched(session).label_id)]


def _rematch(session: ReviewSession) -> ops.Operation:
    """Match again the pair the setup split (its camera half is an override label now)."""
    split = session.journal[-1].args["label_id"]
    pair = next(o.provenance for o in session.inputs.result.objects if o.object_id == split)
    return ops.Match(pair.camera_index, pair.lidar_index)


CASES = [
    Case("accept", lambda s: ops.Accept(s.labels[0].label_id)),
    Case("reject", lambda s: ops.Reject(s.labels[0].label_id)),
    Case("accept_where", lambda s: ops.AcceptWhere(ops.LabelFilter(rules=("matched",)))),
    Case("reject_where", lambda s: ops.RejectWhere(ops.LabelFilter(max_score=0.95))),
    Case("set_class", lambda s: ops.SetClass(s.labels[0].label_id, "Pedestrian")),
    Case("set_box", lambda s: _shifted(s)[0]),
    Case("flip_heading", lambda s: ops.FlipHeading(s.labels[0].label_id)),
    Case("fit_to_points", lambda s: ops.FitToPoints(_matched(s).label_id), _shifted),
    Case("unmatch", lambda s: _unmatched(s)[0]),
    Case("match", _rematch, _unmatched),
    Case(
        "add_from_camera",
        lambda s: ops.AddFromCamera(next(c.index for c in s.dropped if c.stream == "camera")),
    ),
    Case("add_from_points", lambda s: ops.AddFromPoints("Car", tuple(_car_points(s).tolist()))),
    Case("add_from_seed", lambda s: ops.AddFromSeed("Car", int(_car_points(s)[0]))),
    Case("add_box", lambda s: ops.AddBox("Cyclist", (3.0, 1.6, 12.0), (1.7, 0.6, 1.8), 1.0)),
    Case("delete", lambda s: ops.Delete(s.labels[-1].label_id)),
    Case("finish", lambda s: ops.Finish(), lambda s: [ops.AcceptWhere()]),
    Case("track_edit", lambda s: _track_edit(s)),
]


def _track_edit(session) -> ops.TrackEdit:
    """A track operation's part in a frame: a label's class and track, a label added, one
    rejected."""
    first, second = session.labels[0].label_id, session.labels[1].label_id
    added = (3.0, 1.6, 12.0, 1.5, 1.6, 4.0, 0.0)
    return ops.TrackEdit(
        "a track operation",
        "0-test",
        (
            ops.LabelChange(first, class_name="Pedestrian", track_id=7),
            ops.LabelChange(session.review.next_label_id, "add", "Car", added, 2),
            ops.LabelChange(second, "reject"),
        ),
    )


def test_the_cases_cover_every_operation():
    assert {case.name for case in CASES} == set(ops.OPERATIONS)


@pytest.mark.parametrize("case", CASES, ids=lambda case: case.name)
def test_every_operation_undoes_and_redoes_exactly(run_copy, case):
    with _open(run_copy) as session:
        for operation in case.setup(session):
            session.apply(operation)
        before = review_to_dict(session.review)
        operation = case.operation(session)
        session.apply(operation)
        after = review_to_dict(session.review)
        assert after != before
        assert session.can_undo and session.undo_text == operation.describe()
        session.undo()
        assert review_to_dict(session.review) == before
        assert review_to_dict(read_review(session.path).review) == before  # saved at once
        session.redo()
        assert review_to_dict(session.review) == after
        assert not session.can_redo


def test_replaying_the_journal_rebuilds_the_file_byte_for_byte(run_copy):
    with _open(run_copy) as session:
        first, second = _matched(session), session.labels[-1]
        session.apply(ops.Accept(first.label_id))
        with session.group("drag"):
            for dz in (0.1, 0.2, 0.3):
                x, y, z = second.box.location[0]
                session.apply(ops.SetBox(second.label_id, location=(x, y, z + dz)))
        session.apply(ops.Unmatch(first.label_id))
        session.undo()
        session.apply(ops.FlipHeading(first.label_id))
        session.undo()
        session.redo()
        session.apply(ops.AddBox("Pedestrian", (2.0, 1.6, 15.0), (1.7, 0.6, 0.8), 0.5))
        session.apply(ops.RejectWhere(ops.LabelFilter(rules=("override-cluster",))))
        text = session.path.read_text()
        inputs, made_from = session.inputs, session.made_from
        undo_text, redo_text = session.undo_text, session.redo_text
    stored = read_review(review_path(run_copy, FRAME))
    replayed = replay(stored.journal, inputs)
    assert review_document(made_from, replayed.review, stored.journal) == text
    assert (replayed.undo_text, replayed.redo_text) == (undo_text, redo_text)


def test_a_group_is_one_undo_step(run_copy):
    with _open(run_copy) as session:
        label = session.labels[0]
        start = review_to_dict(session.review)
        session.begin_group("drag label")
        for step in range(1, 6):
            x, y, z = label.box.location[0]
            session.apply(ops.SetBox(label.label_id, location=(x + 0.1 * step, y, z)))
        session.end_group()
        assert session.undo_text == "drag label"
        session.undo()
        assert review_to_dict(session.review) == start and not session.can_undo
        session.begin_group("nothing")
        session.end_group()
        assert [entry.op for entry in session.journal][-2:] == ["end_group", "undo"]


def test_a_refused_operation_changes_nothing_and_is_not_journalled(run_copy):
    with _open(run_copy) as session:
        session.apply(ops.Accept(session.labels[0].label_id))
        saved = session.path.read_bytes()
        with pytest.raises(OperationError):
            session.apply(ops.Accept(session.labels[0].label_id))
        with pytest.raises(OperationError, match="nothing to redo"):
            session.redo()
        assert len(session.journal) == 1 and session.path.read_bytes() == saved


def test_listeners_hear_what_changed(run_copy):
    with _open(run_copy) as session:
        heard = []
        session.changed.connect(heard.append)
        label, first_new_id = _matched(session), session.review.next_label_id
        session.apply(ops.Unmatch(label.label_id))
        session.undo()
        assert [event.kind for event in heard] == ["applied", "undone"]
        assert heard[0].text == f"unmatch label {label.label_id}"
        changed = heard[0].label_ids
        assert label.label_id in changed and max(changed) >= first_new_id  # its camera half
        assert heard[1].label_ids == changed


def test_reopening_restores_the_labels_and_the_undo_history(run_copy):
    with _open(run_copy) as session:
        session.apply(ops.Reject(session.labels[0].label_id))
        session.apply(ops.FlipHeading(session.labels[1].label_id))
        session.undo()
        expected = review_to_dict(session.review)
    with _open(run_copy) as again:
        assert review_to_dict(again.review) == expected and again.history_restored
        assert again.undo_text.startswith("reject") and again.redo_text.startswith("flip")
        again.redo()
        assert again.label(again.labels[1].label_id).state is ReviewState.CORRECTED


def test_points_in_box_count_follows_the_box(run_copy):
    with _open(run_copy) as session:
        label = _matched(session)
        held = session.point_count(label.label_id)
        x, y, z = label.box.location[0]
        session.apply(ops.SetBox(label.label_id, location=(x, y - 10.0, z)))
        assert held > 0 and session.point_count(label.label_id) == 0
        session.undo()
        assert session.point_count(label.label_id) == held


def test_a_review_of_a_redone_run_is_refused_and_kept(run_copy):
    with _open(run_copy) as session:
        session.apply(ops.Accept(session.labels[0].label_id))
    saved = review_path(run_copy, FRAME).read_bytes()
    record = run_copy / "frames" / f"{FRAME}.json"
    record.write_text(json.dumps(json.loads(record.read_text()), indent=2))  # same data, new run
    with pytest.raises(StaleReviewError, match=f"frames/{FRAME}.json: sha256"):
        _open(run_copy)
    assert review_path(run_copy, FRAME).read_bytes() == saved
    assert not (run_copy / "review" / f"{FRAME}.lock").exists()  # the lock was given back


def test_an_input_rewritten_in_place_with_its_old_times_put_back_is_still_noticed(run_copy):
    """Digests are remembered against a file's times: one changed in place (same size, its
    mtime set back to the old one, as a copy tool preserving times would) must not pass."""
    record = run_copy / "frames" / f"{FRAME}.json"
    old = record.stat()
    os.utime(record, ns=(old.st_atime_ns - 3_600 * 10**9, old.st_mtime_ns - 3_600 * 10**9))
    with _open(run_copy) as session:  # reviewed, its digest remembered (an hour old)
        session.apply(ops.Accept(session.labels[0].label_id))
    with _open(run_copy):  # the same times: the remembered digest serves
        pass
    aged = record.stat()
    data = record.read_bytes()
    changed = data.replace(b'"score": 0.', b'"score": 1.', 1)
    assert changed != data and len(changed) == len(data)
    record.write_bytes(changed)
    os.utime(record, ns=(aged.st_atime_ns, aged.st_mtime_ns))
    assert record.stat().st_mtime_ns == aged.st_mtime_ns and record.stat().st_size == aged.st_size
    with pytest.raises(StaleReviewError, match=f"frames/{FRAME}.json: sha256"):
        _open(run_copy)


def test_a_corrupt_review_is_refused_kept_and_set_aside_on_request(run_copy):
    path = review_path(run_copy, FRAME)
    path.parent.mkdir()
    path.write_text('{"schema": "fusion-review/review", "version": 2, "labels": [')
    with pytest.raises(ReviewFileError, match=f"{FRAME}.json:1: not JSON"):
        _open(run_copy)
    assert path.read_text().endswith("[")
    aside = set_aside(path)
    assert aside.name.startswith(f"{FRAME}.corrupt-") and aside.read_text().endswith("[")
    with _open(run_copy) as session:
        assert not session.journal and not path.exists()


def test_a_review_file_that_does_not_fit_the_schema_names_the_field(run_copy):
    with _open(run_copy) as session:
        session.apply(ops.Accept(session.labels[0].label_id))
    path = review_path(run_copy, FRAME)
    data = json.loads(path.read_text())
    data["labels"][1]["state"] = "approved"
    path.write_text(json.dumps(data))
    with pytest.raises(ReviewFileError, match=r"labels\[1\].*'approved'"):
        read_review(path)


def test_a_version_1_review_is_migrated_with_its_history(run_copy):
    with _open(run_copy) as session:
        session.apply(ops.Reject(session.labels[0].label_id))
        session.apply(ops.SetClass(session.labels[1].label_id, "Cyclist"))
        expected = review_to_dict(session.review)
    path = review_path(run_copy, FRAME)
    v2 = json.loads(path.read_text())
    v1 = {
        "version": 1,
        "frame_id": FRAME,
        "labels": [
            {
                "id": lb["label_id"],
                "state": lb["state"],
                "box": lb["box"],
                "provenance": lb["provenance"],
            }
            for lb in v2["labels"]
        ],
        "journal": [
            {
                "operation": e["op"],
                "arguments": e["args"],
                "user": e["annotator"],
                "time": e["time"],
            }
            for e in v2["journal"]
        ],
    }
    path.write_text(json.dumps(v1))
    with _open(run_copy) as session:
        assert review_to_dict(session.review) == expected and session.history_restored
        assert session.undo_text.startswith("make label")
    migrated = read_review(path)
    assert migrated.version == 2 and migrated.made_from is not None
    assert json.loads((path.parent / f"{FRAME}.v1.json").read_text()) == v1  # the original kept


def test_stored_labels_win_over_a_journal_that_no_longer_replays(run_copy):
    """E.g. fusion's code changed since: the annotator's labels are kept, history restarts."""
    with _open(run_copy) as session:
        label = session.labels[0]
        session.apply(ops.Accept(label.label_id))
    path = review_path(run_copy, FRAME)
    data = json.loads(path.read_text())
    data["labels"][0]["box"]["location"][2] += 0.5  # what the journal no longer gives
    path.write_text(json.dumps(data))
    with _open(run_copy) as session:
        assert not session.history_restored and not session.can_undo
        assert session.labels[0].box.location[0, 2] == data["labels"][0]["box"]["location"][2]
        assert session.journal[-1].op == "checkpoint"
        inputs = session.inputs
    stored = read_review(path)
    replayed = replay(stored.journal, inputs)
    assert review_to_dict(replayed.review) == review_to_dict(stored.review)


def test_a_second_session_reads_and_may_take_over(run_copy):
    first = _open(run_copy)
    first.apply(ops.Accept(first.labels[0].label_id))
    second = ReviewSession.open(run_copy, FRAME, annotator="other")
    assert second.read_only and second.holder.user == "tester"
    assert review_to_dict(second.review) == review_to_dict(first.review)
    with pytest.raises(FrameLockedError, match="tester on .* read-only"):
        second.apply(ops.Reject(second.labels[1].label_id))
    assert not second.can_undo
    second.take_over()
    second.apply(ops.Reject(second.labels[1].label_id))
    with pytest.raises(FrameLockedError, match="taken over by other"):
        first.apply(ops.Reject(first.labels[2].label_id))
    assert first.read_only
    first.close()
    second.close()
    assert not (run_copy / "review" / f"{FRAME}.lock").exists()
    assert read_review(review_path(run_copy, FRAME)).review.labels[1].state is ReviewState.REJECTED


def test_a_lost_lock_shows_the_file_s_review_and_says_the_edit_was_not_saved(run_copy):
    first = _open(run_copy)
    heard = []
    first.changed.connect(heard.append)
    second = ReviewSession.open(run_copy, FRAME, annotator="other", take_over=True)
    second.apply(ops.Accept(second.labels[0].label_id))
    label_id = first.labels[1].label_id
    with pytest.raises(FrameLockedError, match="taken over by other"):
        first.apply(ops.Reject(label_id))
    assert first.read_only
    assert first.label(label_id).state is ReviewState.UNREVIEWED  # the reject was not saved
    assert review_to_dict(first.review) == review_to_dict(second.review)  # the file's review
    assert heard[-1].kind == "read-only" and "not saved" in heard[-1].text
    assert first.labels[0].label_id in heard[-1].label_ids
    first.close()
    second.close()
