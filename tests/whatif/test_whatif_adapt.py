"""Adapting the decisions to reviewed frames: the setting learnt, its leave-one-out guard, and
the unreviewed frames decided again without touching a review."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from sequence_run import POINTRCNN_CONFIG

from fusion_core.annotation import operations as ops
from fusion_core.annotation.session import ReviewSession
from fusion_core.cli import main
from fusion_core.errors import ConfigError
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.evaluation.paper_metrics import paper_metrics
from fusion_core.fusion.probability import ConfirmationRates, load_rates, posterior
from fusion_core.kitti import read_label
from fusion_core.runs import RunFolder
from fusion_core.whatif.adapt import (
    ADAPTED,
    BLOCK_FRAMES,
    Adaptation,
    blocks,
    choose,
    corrections_table,
    learn,
    search_grid,
    write_adapted,
)
from fusion_core.whatif.estimates import PRIOR_WEIGHT, estimate, evidence, rates_estimate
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
    assert "expected gain by leave-one-out +0 over 1 blocks (no change)" in capsys.readouterr().out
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


def test_choose_leaves_out_a_block_of_frames_whole():
    # frames 0 and 1 are one block (a drive's neighbours): setting 1 wins on both and loses on
    # frame 2; frame by frame each of 0 and 1 is "confirmed" by the other (+2 each, −1 for
    # frame 2), the block by nothing: left out, frame 2 alone keeps the run's setting
    table = np.array([[2, 0], [2, 0], [0, 1]])
    assert choose(table, 0) == (1, 3)
    assert choose(table, 0, [[0, 1], [2]]) == (1, -1)


def test_a_sequence_run_is_left_out_by_windows_of_frames(sequence_run, review_run):
    reviewed = ["000031", "000038", "000040", "000049", "000050"]  # windows 20-39 and 40-59
    assert blocks(RecordedRun(RunFolder(sequence_run)), reviewed) == [[0, 1], [2, 3, 4]]
    assert BLOCK_FRAMES == 20 and blocks(RecordedRun(RunFolder(review_run)), FRAMES) == [[0], [1]]


def test_re_estimates_move_from_the_shipped_values_by_the_weight_of_the_evidence(sequence_run):
    run = RecordedRun(RunFolder(sequence_run))
    frame_ids = run.folder.frame_ids()
    found = [evidence(run, f, run.dataset.labels(f)) for f in frame_ids]
    shipped = np.array(run.config.decisions.lidar_score_calibration)
    assert estimate(run.config, []).calibration == run.config.decisions.lidar_score_calibration
    detection = [load_rates(run.config.camera_rates)["Car"].detection_rate]
    for k in (5, 10, 20):
        estimates = estimate(run.config, found[:k])
        raw, p = np.array(estimates.calibration).T
        assert raw.tolist() == shipped[:, 0].tolist() and np.all(np.diff(p) >= 0)
        # a knot moves at most n / (n + W) of the way to any outcome, n the boxes' weight on it
        scores = np.concatenate([f.scores for f in found[:k]])
        basis = np.eye(len(raw))
        n = np.stack([np.interp(scores, raw, basis[j]) for j in range(len(raw))], 1).sum(0)
        assert np.all(np.abs(p - shipped[:, 1]) <= n / (n + PRIOR_WEIGHT) + 1e-4)
        detection.append(estimates.camera_rates["Car"].detection_rate)
    # the run has no camera detections: the camera confirms none of the cars it could see, and
    # its detection rate falls with every reviewed frame, but 5 frames keep a third of it
    assert detection == sorted(detection, reverse=True) and detection[1] > detection[0] / 3
    # PointRCNN on 0001: the shipped calibration (fitted on the 20 other drives) says 0.55 at
    # 3.47; the 20 frames' boxes near it are right more often, and the estimate follows them
    # part of the way only
    scores = np.concatenate([f.scores for f in found])
    right = np.concatenate([f.right for f in found])
    near = (scores > 1.817) & (scores < 5.971)
    estimated = dict(estimate(run.config, found).calibration)[3.473]
    assert abs(estimated - 0.55) < abs(right[near].mean() - 0.55)
    unshrunk = dict(estimate(run.config, found, weight=1e-9).calibration)[3.473]
    assert abs(unshrunk - 0.55) > abs(estimated - 0.55)


def test_rates_follow_the_reviewed_candidates_shrunk_by_their_count():
    shipped = {"Car": ConfirmationRates(0.6, 0.1, 30, 40)}
    counts = Counter({("Car", True, True): 10, ("Car", False, False): 20})
    rates = rates_estimate(shipped, counts, PRIOR_WEIGHT)["Car"]
    # 10 of 10 right candidates confirmed, 0 of 20 wrong ones: a third and two fifths of the way
    assert rates.detection_rate == pytest.approx((30 * 0.6 + 10) / 40)
    assert rates.false_alarm_rate == pytest.approx(30 * 0.1 / 50)
    assert (rates.right, rates.wrong) == (40, 60)
    assert rates_estimate(shipped, Counter(), PRIOR_WEIGHT)["Car"] == shipped["Car"]


@pytest.fixture(scope="module")
def camera_sequence_run(tracking_dataset, models_dir, tmp_path_factory):
    """0001 frames 31-50 fused with YOLOv8n-seg-640 live and PointRCNN (pointrcnn.toml), as
    docs/results.md's adapt figures."""
    out = tmp_path_factory.mktemp("adapt-0001") / "run"
    pointrcnn = tracking_dataset.root / "detections" / "pointrcnn"
    args = ["run", str(tracking_dataset.root), "--sequence", "0001", "--frames", "31-50"]
    args += ["--camera", f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}"]
    args += ["--lidar", f"file3d:tracking={pointrcnn}", "--config", str(POINTRCNN_CONFIG)]
    assert main([*args, "--out", str(out)]) == 0
    return RecordedRun(RunFolder(out))


def test_on_0001_adapt_never_makes_more_corrections(camera_sequence_run):
    run = camera_sequence_run
    frame_ids = run.folder.frame_ids()
    truths = {f: run.dataset.labels(f) for f in frame_ids}
    results = {f: run.folder.read_record(f).result for f in frame_ids}
    orders = (
        frames_by_margin(run_calls(run, frame_ids), frame_ids),
        frames_by_expected_corrections(results),
    )
    for order in orders:
        for k in (5, 10):
            adaptation = learn(run, {f: truths[f] for f in order[:k]})
            used = adaptation.chosen if adaptation.changes else adaptation.own
            rest = {f: truths[f] for f in order[k:]}
            settings = [adaptation.settings[adaptation.own], adaptation.settings[used]]
            before, after = corrections_table(run, rest, settings).sum(axis=0)
            assert after <= before, (k, adaptation.summary())


def test_adapted_frames_are_ranked_with_the_re_estimated_rates(run_copy):
    run = RecordedRun(RunFolder(run_copy))
    truths = {f: run.dataset.labels(f) for f in FRAMES}
    estimates = estimate(run.config, [evidence(run, f, truths[f]) for f in FRAMES])
    settings, own = search_grid(run, ("decisions.override_min_score=0.99",))
    adaptation = Adaptation(settings, own, FRAMES * 3, np.zeros((6, 2), int), 1, 2, estimates)
    assert write_adapted(run, adaptation, ["000010"]) == ["000010"]
    written = json.loads((run_copy / ADAPTED).read_text())
    camera_rates = load_rates(written["camera_rates"])
    assert Path(written["camera_rates"]).parent == run_copy
    assert camera_rates == estimates.camera_rates != load_rates(run.config.camera_rates)
    assert [tuple(k) for k in written["lidar_score_calibration"]] == list(
        settings[1].config.decisions.lidar_score_calibration
    )
    result = run.folder.read_record("000010").result
    for candidate in result.ranked:  # an unconfirmed LiDAR box the camera saw: the new rates
        if candidate.lidar_index is not None and candidate.camera_index is None:
            if candidate.camera_view:
                lidar_score = float(run.frame("000010").boxes.score[candidate.lidar_index])
                rates = camera_rates[str(candidate.box.class_name[0])]
                assert candidate.probability == pytest.approx(
                    posterior(lidar_score, rates.silence_likelihood_ratio)
                )
    assert "confirmation rates re-estimated from 6 reviewed frames" in adaptation.note
