"""``fusion-review effort``: the shortest corrections script that turns a run's labels into the
ground truth, on real shared frames 000008 and 000010, checked through ``export`` and ``eval``."""

from __future__ import annotations

import json
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from fusion_core.annotation.agreement import agreement
from fusion_core.annotation.effort import KIND_OF, measure_effort, write_baseline_run
from fusion_core.annotation.review_file import read_review, review_path
from fusion_core.annotation.session import labels_as_they_stand
from fusion_core.cli import main
from fusion_core.kitti import read_label, read_results
from fusion_core.model import KITTI_CLASSES, Boxes3D, Rule
from fusion_core.runs import RunFolder

FRAMES = ("000008", "000010")


@pytest.fixture(scope="module")
def gt_dir(kitti_root) -> Path:
    return kitti_root / "training" / "label_2"


@pytest.fixture(scope="module")
def effort_run(review_run, gt_dir, tmp_path_factory) -> dict[str, Path]:
    """``fusion-review effort`` on a copy of ``review_run`` with every output written: the
    copy (``run``), the corrected copies (``out``), both scripts and the JSON."""
    root = tmp_path_factory.mktemp("effort")
    paths = {
        "run": Path(shutil.copytree(review_run, root / "run")),
        "out": root / "out",
        "script": root / "fused-script.json",
        "baseline_script": root / "baseline-script.json",
        "json": root / "effort.json",
    }
    status = main(
        [
            "effort",
            str(paths["run"]),
            "--gt",
            str(gt_dir),
            "--out",
            str(paths["out"]),
            "--script",
            str(paths["script"]),
            "--baseline-script",
            str(paths["baseline_script"]),
            "--json",
            str(paths["json"]),
            "--workers",
            "2",
        ]
    )
    assert status == 0
    return paths


def _export_and_eval(run: Path, gt_dir: Path, out: Path) -> dict:
    """``export --format kitti`` then ``eval --json`` of the exported labels: the JSON."""
    assert main(["export", str(run), "--format", "kitti", "--out", str(out)]) == 0
    evaluation = out / "evaluation.json"
    assert main(["eval", str(out / "label_2"), "--gt", str(gt_dir), "--json", str(evaluation)]) == 0
    return json.loads(evaluation.read_text())


@pytest.mark.parametrize("side", ["baseline", "fused"])
def test_after_its_script_the_exported_labels_have_f1_1_at_every_criterion(
    effort_run, gt_dir, tmp_path, side
):
    metrics = _export_and_eval(effort_run["out"] / side, gt_dir, tmp_path)["paper_metrics"]
    assert set(metrics) == {"iou_strict", "iou_loose", "center_2m"}
    for criterion, classes in metrics.items():
        for class_name, counts in classes.items():
            where = f"{side} {criterion} {class_name}"
            assert (counts["fp"], counts["fn"]) == (0, 0), where
            assert counts["f1"] == (1.0 if counts["tp"] else 0.0), where
    # 000008 and 000010 hold 4 + 7 counted cars and 1 counted pedestrian
    assert [metrics["iou_strict"][c]["tp"] for c in KITTI_CLASSES] == [11, 1, 0]


def test_the_run_is_left_as_it_is_and_its_script_applies_to_it(effort_run, review_run, tmp_path):
    run = effort_run["run"]
    assert not (run / "review").exists()
    assert sorted(p.name for p in run.iterdir()) == sorted(p.name for p in review_run.iterdir())
    assert main(["apply", str(run), str(effort_run["script"])]) == 0
    for folder, source in (("applied", run), ("corrected", effort_run["out"] / "fused")):
        assert (
            main(["export", str(source), "--format", "kitti", "--out", str(tmp_path / folder)]) == 0
        )
    for frame_id in FRAMES:
        applied, corrected = (
            tmp_path / f / "label_2" / f"{frame_id}.txt" for f in ("applied", "corrected")
        )
        assert applied.read_text() == corrected.read_text()
    journal = read_review(review_path(effort_run["out"] / "fused", "000008")).journal
    assert journal and {entry.annotator for entry in journal} == {"effort"}


def test_the_figures_count_the_scripts_operations_by_kind(effort_run, capsys):
    figures = json.loads(effort_run["json"].read_text())
    assert figures["classes"] == list(KITTI_CLASSES)
    for side, script in (("fused", "script"), ("baseline", "baseline_script")):
        operations = json.loads(effort_run[script].read_text())["operations"]
        kinds = Counter(KIND_OF[op["op"]] for op in operations)
        total = figures[side]["total"]
        assert {kind: total[kind] for kind in kinds} == dict(kinds), side
        assert total["corrections"] == len(operations) - kinds["accept"]
        assert sorted(figures[side]["frames"]) == list(FRAMES)
        assert all(frame["exact"] for frame in figures[side]["frames"].values())
    # the LiDAR-only clusters boxes need more corrections than fusion's labels
    assert figures["baseline"]["total"]["corrections"] > figures["fused"]["total"]["corrections"]


def test_apply_corrects_the_runs_own_reviews(run_copy, gt_dir, tmp_path, capsys):
    script = tmp_path / "script.json"
    command = ["effort", str(run_copy), "--gt", str(gt_dir), "--apply", "--script", str(script)]
    assert main(command) == 0
    assert "applied" in capsys.readouterr().out
    journals = [read_review(review_path(run_copy, frame_id)).journal for frame_id in FRAMES]
    assert sum(map(len, journals)) == len(json.loads(script.read_text())["operations"])
    for frame_id in FRAMES:  # every label decided: accepted as it was, or corrected
        states = {label.state for label in labels_as_they_stand(run_copy, frame_id)}
        assert "unreviewed" not in states


@pytest.mark.parametrize("side", ["baseline", "fused"])
def test_agreement_counts_what_eval_counts(review_run, gt_dir, tmp_path, side):
    """Label by label, :func:`agreement` finds the true and false positives and the missed
    objects ``eval`` counts, on the labels as they come out of the run."""
    run = review_run if side == "fused" else write_baseline_run(review_run, tmp_path / "base")
    evaluation = _export_and_eval(run, gt_dir, tmp_path / "export")["paper_metrics"]
    counted = Counter()
    for frame_id in FRAMES:
        labels = read_results(tmp_path / "export" / "label_2" / f"{frame_id}.txt")
        seen = agreement(frame_id, read_label(gt_dir / f"{frame_id}.txt"), labels, KITTI_CLASSES)
        for k, criterion in enumerate(seen.criteria):
            for name in KITTI_CLASSES:
                mine = labels.class_name == name
                tp = int((seen.true_positive[k] & mine).sum())
                counted[criterion.name, name, "tp"] += tp
                counted[criterion.name, name, "fp"] += int((seen.false_positive[k] & mine).sum())
                objects = int((seen.counted & (seen.target_class == name)).sum())
                counted[criterion.name, name, "fn"] += objects - tp
    for criterion, classes in evaluation.items():
        for name, counts in classes.items():
            for key in ("tp", "fp", "fn"):
                assert counted[criterion, name, key] == counts[key], (criterion, name, key)
    assert sum(counted[key] for key in counted if key[2] == "fp") > 0  # the test can fail


def test_each_kind_of_error_gets_its_one_correction(review_run, kitti_dataset, gt_dir, tmp_path):
    """LiDAR boxes made from frame 000010's ground truth, with one error of each kind: a car
    moved 0.6 m (geometry), a car called a pedestrian (class), a car left out (add), a car where
    there is none (reject); the truncated car, which the evaluation ignores, and a pedestrian in
    a DontCare region are right as they are (accept), as is every exact box."""
    run = Path(shutil.copytree(review_run, tmp_path / "run"))
    gt = kitti_dataset.labels("000010")
    objects = gt[gt.class_name != "DontCare"]
    location, class_name = objects.location.copy(), objects.class_name.copy()
    location[1, 0] += 0.6
    class_name[3] = "Pedestrian"
    extra = Boxes3D.create(
        ["Car", "Pedestrian"],
        location=[[-10.0, 1.7, 40.0], [8.6, 1.7, 40.0]],
        dimensions=[[1.5, 1.6, 3.9], [1.7, 0.6, 0.8]],
        rotation_y=[0.0, 0.0],
    )
    kept = [i for i in range(len(objects)) if i != 5]
    lidar = Boxes3D.concatenate(
        [
            Boxes3D.create(
                class_name[kept],
                location[kept],
                objects.dimensions[kept],
                objects.rotation_y[kept],
            ),
            extra,
        ]
    )
    folder = RunFolder(run)
    folder.write_fusion(folder.read_record("000010").result, lidar)
    effort = measure_effort(run, gt_dir, tmp_path / "out")
    frame = next(f for f in effort.baseline if f.frame_id == "000010")
    moved, relabelled, far = kept.index(1), kept.index(3), len(kept)
    kinds = {op.label_id: KIND_OF[op.name] for op in frame.operations if op.name != "add_box"}
    assert kinds == {
        **{label_id: "accept" for label_id in range(len(lidar))},
        moved: "geometry",
        relabelled: "class",
        far: "reject",
    }
    (added,) = [op for op in frame.operations if op.name == "add_box"]
    assert (added.class_name, added.location) == ("Car", tuple(objects.location[5]))
    assert frame.corrections == 4 and frame.exact


def test_the_baseline_run_holds_the_lidar_boxes_as_labels(review_run, tmp_path):
    baseline = write_baseline_run(review_run, tmp_path / "baseline")
    for frame_id in FRAMES:
        boxes = RunFolder(review_run).exported_boxes(frame_id, "baseline")  # full precision
        labels = labels_as_they_stand(baseline, frame_id)
        assert len(labels) == len(boxes) > 0
        assert [lb.provenance.lidar_index for lb in labels] == list(range(len(boxes)))
        assert {lb.provenance.rule for lb in labels} == {Rule.RESCUED}
        assert np.array_equal(Boxes3D.concatenate([lb.box for lb in labels]).array7, boxes.array7)
    assert not (baseline / "camera").exists()


def test_bad_requests_are_refused_before_anything_is_written(run_copy, gt_dir, tmp_path, capsys):
    taken = tmp_path / "taken"
    (taken / "mine").mkdir(parents=True)
    for extra, message in (
        (["--out", str(taken)], "not empty"),
        (["--classes", "Car,Truck"], "class 'Truck': expected one of Car, Pedestrian, Cyclist"),
        (["--tracks"], f"--tracks: --gt {gt_dir}: expected a label_02/SSSS.txt file"),
        (["--track-script", str(tmp_path / "t.json")], "--track-script: needs --tracks"),
    ):
        assert main(["effort", str(run_copy), "--gt", str(gt_dir), *extra]) == 2
        assert message in capsys.readouterr().err
    assert sorted(p.name for p in taken.iterdir()) == ["mine"]
    assert not (run_copy / "review").exists()


def test_track_effort_on_a_run_over_object_frames_is_refused_in_one_line(
    run_copy, tracking_dataset, capsys
):
    labels = tracking_dataset.layout.labels_path
    assert main(["effort", str(run_copy), "--gt", str(labels), "--tracks"]) == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .endswith(f"--tracks: {run_copy} is a run over object frames, no sequence")
    )
