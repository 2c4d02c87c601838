"""Adapting the decisions to reviewed frames: the setting learnt, its leave-one-out guard, and
the unreviewed frames decided again without touching a review."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fusion_core.annotation import operations as ops
from fusion_core.annotation.session import ReviewSession
from fusion_core.cli import main
from fusion_core.errors import ConfigError
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.evaluation.paper_metrics import paper_metrics
from fusion_core.kitti import read_label
from fusion_core.runs import RunFolder
from fusion_core.whatif.adapt import (
    ADAPTED,
    Adaptation,
    choose,
    corrections_table,
    learn,
    search_grid,
    write_adapted,
)
from fusion_core.whatif.margins import (
    expected_corrections,
    frames_by_expected_corrections,
    frames_by_margin,
    review_queue,
    run_calls,
)
from fusion_core.whatif.redecide import RecordedRun

FRAMES = ["000008", "000010"]


def test_the_setting_of_fewest_corrections_is_learnt_and_the_run_s_own_wins_ties():
    # frames × settings; setting 0 the run's own
    table = np.array([[3, 1, 1], [2, 1, 2], [1, 1, 0]])
    # without frame 0 setting 1 is chosen (gain 3 − 1), without frame 1 setting 2 (2 − 2),
    # without frame 2 setting 1 (1 − 1)
    assert choose(table, 0) == (1, 2)
    assert choose(np.array([[1, 1], [2, 2]]), 0) == (0, 0)  # equals: nothing learnt


def test_a_setting_that_wins_by_one_frame_only_has_no_expected_gain():
    # setting 1 is better on the first frame, worse elsewhere: learnt from all three it wins,
    # but left out of the other two each frame would choose something that fails it
    table = np.array([[5, 0], [1, 2], [1, 2]])
    chosen, gain = choose(table, 0)
    assert chosen == 1 and gain <= 0


def test_the_own_setting_s_corrections_are_those_of_the_run_s_output(review_run, kitti_root):
    run = RecordedRun(RunFolder(review_run))
    truths = {f: read_label(kitti_root / "training" / "label_2" / f"{f}.txt") for f in FRAMES}
    settings, own = search_grid(run, ("decisions.override_min_score=0.4,0.99",))
    assert [s.values["decisions.override_min_score"] for s in settings] == [0.6, 0.4, 0.99]
    table = corrections_table(run, truths, settings)
    for row, frame_id in enumerate(FRAMES):
        fused = run.folder.read_record(frame_id).result.boxes()
        metrics = paper_metrics([frame_overlaps(frame_id, truths[frame_id], fused)])
        errors = sum(c.fp + c.fn for _, c in metrics.per_class("center_2m"))
        assert table[row, own] == errors  # the run's own setting decides as the run did
    assert table.sum() > 0
    with pytest.raises(ConfigError, match="at least min_reviewed 5"):
        learn(run, truths)


def test_adapt_writes_nothing_without_gain_and_never_touches_a_review(run_copy, capsys):
    with ReviewSession.open(run_copy, "000008", annotator="tester") as session:
        for label in session.review.labels:
            session.apply(ops.Reject(label.label_id))
        session.apply(ops.Finish())
    review = (RunFolder(run_copy).review_path("000008")).read_bytes()
    records = {f: RunFolder(run_copy).record_path(f).read_bytes() for f in FRAMES}
    assert main(["adapt", str(run_copy), "--min-reviewed", "1"]) == 0
    assert "expected gain by leave-one-out +0 (no change)" in capsys.readouterr().out
    assert RunFolder(run_copy).review_path("000008").read_bytes() == review
    assert {f: RunFolder(run_copy).record_path(f).read_bytes() for f in FRAMES} == records


def test_adapted_frames_say_what_they_were_decided_under(run_copy):
    run = RecordedRun(RunFolder(run_copy))
    settings, own = search_grid(run, ("decisions.override_min_score=0.99",))
    adaptation = Adaptation(settings, own, ("000008",) * 5, np.zeros((5, 2), int), 1, 2)
    assert (
        adaptation.note
        == "adapted: setting decisions.override_min_score=0.99 from 5 reviewed frames"
    )
    assert write_adapted(run, adaptation, ["000010"]) == ["000010"]
    result = run.folder.read_record("000010").result
    assert result.objects and all(adaptation.note in o.provenance.detail for o in result.objects)
    assert not any(o.provenance.rule.name.startswith("OVERRIDE") for o in result.objects)
    written = json.loads((run_copy / ADAPTED).read_text())
    assert written["set"] == ["decisions.override_min_score=0.99"] and written["frames"] == [
        "000010"
    ]


def test_frames_by_expected_corrections_puts_the_least_certain_frame_first(review_run, capsys):
    folder = RunFolder(review_run)
    results = {f: folder.read_record(f).result for f in FRAMES}
    expected = {f: expected_corrections(r) for f, r in results.items()}
    for result in results.values():  # a kept candidate of probability p costs 1 − p, a dropped p
        kept = [c for c in result.ranked if c.object_id is not None]
        assert kept and 0 < expected_corrections(result) < len(result.ranked)
    order = frames_by_expected_corrections(results)
    assert expected[order[0]] >= expected[order[1]] and set(order) == set(FRAMES)
    assert main(["queue", str(review_run), "--limit", "0", "--frames", "expected"]) == 0
    assert f"first to review first: {' '.join(order)}" in capsys.readouterr().out


def test_frames_by_margin_follow_the_review_queue(review_run):
    run = RecordedRun(RunFolder(review_run))
    calls = run_calls(run)
    first = review_queue(calls)[0].frame_id
    assert frames_by_margin(calls, FRAMES)[0] == first
    assert frames_by_margin([], FRAMES) == FRAMES
