"""The what-if decides a run again exactly as a run under the same settings would, and the
review queue puts the closest calls first."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from fusion_core.cli import main
from fusion_core.config import FusionConfig
from fusion_core.errors import ConfigError, InputFileError
from fusion_core.evaluation.evaluate import resolve_labels_dir
from fusion_core.fusion.recorded import REDECIDABLE_KEYS
from fusion_core.model import Boxes3D, FusedObject, FusionResult, Provenance, Rule
from fusion_core.report import build_report
from fusion_core.runs import FrameRecord, RunFolder
from fusion_core.whatif.margins import frame_calls, review_queue, run_calls
from fusion_core.whatif.redecide import RecordedRun
from fusion_core.whatif.sweep import Sweep, what_if

FRAMES = ["000008", "000010"]
CLUSTERS_CONFIG = Path(__file__).resolve().parents[2] / "resources" / "configs" / "clusters.toml"


def test_deciding_again_under_the_run_config_gives_its_records(review_run):
    """The decisions, provenance text included; the what-if leaves the ranking out."""
    run = RecordedRun(RunFolder(review_run))
    for frame_id in FRAMES:
        record = run.folder.read_record(frame_id)
        [again] = run.decide(frame_id, [run.config])
        assert record.result.ranked and not again.ranked
        expected = FrameRecord(replace(record.result, ranked=()), record.lidar).to_dict()
        assert FrameRecord(again, record.lidar).to_dict() == expected


def test_decision_inputs_survive_the_record_round_trip(review_run):
    record = RunFolder(review_run).read_record("000010")
    assert record.to_dict()["format_version"] == 3
    back = FrameRecord.from_dict(json.loads(record.to_json()))
    assert back.to_dict() == record.to_dict()
    assert set(back.decision_inputs.overrides) == set(back.decision_inputs.lifted)
    np.testing.assert_array_equal(
        back.decision_inputs.camera_xyxy, record.decision_inputs.camera_xyxy
    )


@pytest.mark.parametrize(
    "sweeps",
    [
        ["matching.match_distance_m=0.8", "decisions.override_min_score=0.3"],
        ["decisions.rescue=true", "decisions.rescue_min_score=0.2", "decisions.score_rule=max"],
    ],
)
def test_whatif_equals_a_real_run_with_the_same_settings(review_run, kitti_root, tmp_path, sweeps):
    """A real `run --set` (the detectors run again) and `compare` give the what-if's figures,
    to the last digit; and the settings do change the fused objects."""
    labels = resolve_labels_dir(kitti_root / "training")
    result = what_if(RunFolder(review_run), labels, [Sweep.parse(s) for s in sweeps], FRAMES)
    manifest = RunFolder(review_run).manifest()
    out = tmp_path / "run"
    sets = [item for s in result.settings[0].sets for item in ("--set", s)]
    status = main(
        ["run", manifest.dataset, "--camera", manifest.camera, "--lidar", manifest.lidar]
        + ["--config", str(CLUSTERS_CONFIG), "--frames", ",".join(FRAMES), "--out", str(out)]
        + sets
    )
    assert status == 0
    compare_json = tmp_path / "compare.json"
    compare = ["compare", str(out / "baseline"), str(out / "fused"), "--gt", str(labels)]
    assert main([*compare, "--json", str(compare_json)]) == 0
    real = json.loads(compare_json.read_text())["fused"]["paper_metrics"]
    assert json.loads(json.dumps(result.metrics[0].to_json())) == real
    again = [RunFolder(out).read_record(f).result.boxes() for f in FRAMES]
    before = [RunFolder(review_run).read_record(f).result.boxes() for f in FRAMES]
    assert any(
        len(a) != len(b) or not np.array_equal(a.score, b.score)
        for a, b in zip(again, before, strict=True)
    )


def test_a_key_the_records_cannot_answer_is_refused_with_the_keys_that_can():
    with pytest.raises(ConfigError, match="lifting.min_points: cannot .* what can be swept: "):
        Sweep.parse("lifting.min_points=3:9:2")
    assert Sweep.parse("decisions.rescue_min_score=0.3:0.5:0.05").texts == (
        "0.3",
        "0.35",
        "0.4",
        "0.45",
        "0.5",
    )


def test_a_record_without_decision_inputs_is_refused(run_copy):
    folder = RunFolder(run_copy)
    record = folder.read_record("000008")
    folder.write_fusion(record.result, record.lidar)  # a version-2 record
    with pytest.raises(InputFileError, match="000008.json: no decision_inputs"):
        RecordedRun(folder).frame("000008")


def _matched(object_id: int, distance_m: float) -> FusedObject:
    box = Boxes3D.create(["Car"], [[0.0, 1.6, 10.0 + 5 * object_id]], [[1.5, 1.6, 3.9]], [0.0])
    provenance = Provenance(
        Rule.MATCHED,
        0.9,
        camera_index=object_id,
        lidar_index=object_id,
        match_distance_m=distance_m,
    )
    return FusedObject(object_id, box, provenance)


def test_the_queue_puts_a_pair_matched_at_2_4_m_before_one_at_0_5_m():
    result = FusionResult("000001", (_matched(0, 0.5), _matched(1, 2.4)), ())
    queue = review_queue(frame_calls(result, FusionConfig()))
    assert [call.object_id for call in queue] == [1, 0]
    closest = queue[0].closest
    assert closest.key == "matching.match_distance_m"
    assert closest.margin == pytest.approx(-0.1) and closest.normalised == pytest.approx(0.04)


def test_the_run_queue_gives_every_fused_object_a_margin(review_run):
    calls = run_calls(RecordedRun(RunFolder(review_run)))
    objects = [c for c in calls if c.object_id is not None]
    assert len(objects) == sum(
        len(RunFolder(review_run).read_record(f).result.objects) for f in FRAMES
    )
    assert all(c.margins for c in objects)
    queue = review_queue(calls)
    sizes = [c.closest.normalised for c in queue]
    assert sizes == sorted(sizes)


def test_the_report_shows_the_closest_calls_the_margins_and_the_what_if_surface(
    review_run, kitti_root, tmp_path
):
    out = tmp_path / "report"
    report = build_report(kitti_root, review_run, out, scene3d=False, progress=False)
    assert report.failed == ()
    index = report.index.read_text()
    closest = review_queue(run_calls(RecordedRun(RunFolder(review_run))))[0]
    assert "<h2>Closest calls</h2>" in index and closest.closest.describe() in index
    for key in REDECIDABLE_KEYS:
        assert cv2.imread(str(out / "plots" / f"whatif_{key}.png")) is not None
    page = (out / "frames" / f"{closest.frame_id}.html").read_text()
    assert "closest call" in page and closest.closest.describe() in page


def test_the_cli_refuses_an_unsweepable_key_in_one_line(review_run, kitti_root, capsys):
    status = main(
        ["whatif", str(review_run), "--gt", str(kitti_root / "training")]
        + ["--sweep", "refinement.min_points=5,10"]
    )
    assert status == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "refinement.min_points: cannot" in error
    assert "decisions.override_min_score" in error


def test_the_cli_writes_the_json_and_a_heat_map_per_pair_of_keys(review_run, kitti_root, tmp_path):
    out = tmp_path / "whatif"
    sweeps = ["matching.match_distance_m=1,2.5", "decisions.override=true,false"]
    sweeps += ["decisions.score_rule=prob_or,max"]
    arguments = [item for s in sweeps for item in ("--sweep", s)]
    gt = ["--gt", str(kitti_root / "training")]
    assert main(["whatif", str(review_run), *gt, *arguments, "--out", str(out)]) == 0
    written = json.loads((out / "whatif.json").read_text())
    assert len(written["settings"]) == 8 and written["own_setting"] == 4  # 2.5, true, prob_or
    assert len(written["best"]) == 9
    for a, b in (
        ("matching.match_distance_m", "decisions.override"),
        ("matching.match_distance_m", "decisions.score_rule"),
        ("decisions.override", "decisions.score_rule"),
    ):
        assert cv2.imread(str(out / f"heatmap_{a}__{b}.png")) is not None
