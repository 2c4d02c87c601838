"""``fusion-review eval`` and ``compare`` on real detections of a few val frames."""

from __future__ import annotations

import json

import pytest

from fusion_core.cli import main
from fusion_core.kitti import read_split

METRICS = {"2d", "bev", "3d", "aos"}
FIELDS = {"precision", "recall", "f1", "miou", "tp", "fp", "fn"}


@pytest.fixture(scope="module")
def small_split(shared_root, tmp_path_factory):
    ids = read_split(shared_root / "kitti" / "ImageSets" / "val.txt")[:60]
    path = tmp_path_factory.mktemp("split") / "val60.txt"
    path.write_text("\n".join(ids) + "\n")
    return path


def _check_evaluation(evaluation, classes):
    assert set(evaluation["kitti_ap"]) == set(classes)
    for per_metric in evaluation["kitti_ap"].values():
        assert set(per_metric) == METRICS
        for metric, points in per_metric.items():
            if points is None:
                assert metric == "aos"
                continue
            assert set(points) == {"R11", "R40"}
            assert all(len(v) == 3 and all(0 <= x <= 100 for x in v) for v in points.values())
    assert set(evaluation["paper_metrics"]) == {"iou_strict", "iou_loose", "center_2m"}
    for per_class in evaluation["paper_metrics"].values():
        assert set(per_class) == set(classes)
        for m in per_class.values():
            assert set(m) == FIELDS
            assert m["tp"] + m["fn"] > 0 and 0 <= m["f1"] <= 1


def test_eval_prints_tables_and_writes_json(shared_root, small_split, tmp_path, capsys):
    out = tmp_path / "eval.json"
    code = main(
        [
            "eval",
            str(shared_root / "kitti" / "detections" / "pointgnn_car_val"),
            "--gt",
            str(shared_root / "kitti" / "labels_full"),
            "--split",
            str(small_split),
            "--json",
            str(out),
            "--classes",
            "Car",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "| Method | Class | P | R | F1 | mIoU |" in printed and "3D E / M / H" in printed
    evaluation = json.loads(out.read_text())
    _check_evaluation(evaluation, ["Car"])
    car = evaluation["kitti_ap"]["Car"]
    assert car["3d"]["R11"][1] > 50 and car["aos"] is not None  # alpha 0: AOS still computed
    strict, loose = (evaluation["paper_metrics"][c]["Car"] for c in ("iou_strict", "iou_loose"))
    assert strict["tp"] <= loose["tp"] and strict["tp"] + strict["fn"] == loose["tp"] + loose["fn"]


def test_compare_writes_both_evaluations(shared_root, small_split, tmp_path, capsys):
    detections = shared_root / "kitti" / "detections"
    out, markdown = tmp_path / "compare.json", tmp_path / "compare.md"
    code = main(
        [
            "compare",
            str(detections / "pointgnn_car_val"),
            str(detections / "frustum3d_car_val"),
            "--gt",
            str(shared_root / "kitti" / "labels_full" / "label_2"),
            "--split",
            str(small_split),
            "--json",
            str(out),
            "--markdown",
            str(markdown),
        ]
    )
    assert code == 0
    document = json.loads(out.read_text())
    assert set(document) == {"baseline", "fused"}
    for evaluation in document.values():
        _check_evaluation(evaluation, ["Car", "Pedestrian", "Cyclist"])
    # The second detector's files carry alpha = -10: no AOS, as the devkit decides.
    assert document["fused"]["kitti_ap"]["Car"]["aos"] is None
    assert document["baseline"] != document["fused"]
    text = markdown.read_text()
    assert text == capsys.readouterr().out
    assert "| Baseline | Car |" in text and "| Fusion | Car |" in text and "n/a" in text


def test_bad_input_is_one_line_and_exit_code_2(shared_root, tmp_path, capsys):
    code = main(
        ["eval", str(tmp_path / "nowhere"), "--gt", str(shared_root / "kitti" / "labels_full")]
    )
    assert code == 2
    error = capsys.readouterr().err
    assert "nowhere: no such results folder" in error and error.count("\n") == 1
    code = main(
        [
            "eval",
            str(shared_root / "kitti" / "detections" / "pointgnn_car_val"),
            "--gt",
            str(shared_root / "kitti" / "labels_full"),
            "--classes",
            "Truck",
        ]
    )
    assert code == 2 and "'Truck'" in capsys.readouterr().err


def test_folders_that_do_not_fit_are_named(shared_root, tmp_path, capsys):
    baseline, fused = tmp_path / "baseline", tmp_path / "fused"
    for folder, frame_ids in ((baseline, ["000001", "000002"]), (fused, ["000001"])):
        folder.mkdir()
        for frame_id in frame_ids:
            (folder / f"{frame_id}.txt").write_text("")
    labels = str(shared_root / "kitti" / "labels_full")
    assert main(["compare", str(baseline), str(fused), "--gt", labels]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1
    assert "hold results for different frames (1 in only one, first: 000002)" in error
    assert main(["eval", str(baseline), "--gt", str(tmp_path / "nolabels")]) == 2
    assert "nolabels: no such label folder" in capsys.readouterr().err
    split = tmp_path / "split.txt"
    split.write_text("000001\n000003\n")
    assert main(["eval", str(baseline), "--gt", labels, "--split", str(split)]) == 2
    error = capsys.readouterr().err
    assert "no result file for 1 of the 2 frames" in error and "(first: 000003.txt)" in error


def test_a_stray_file_in_a_results_folder_is_no_frame(shared_root, small_split, tmp_path):
    detections = shared_root / "kitti" / "detections" / "pointgnn_car_val"
    results = tmp_path / "results"
    results.mkdir()
    for frame_id in read_split(small_split):
        (results / f"{frame_id}.txt").write_bytes((detections / f"{frame_id}.txt").read_bytes())
    labels = str(shared_root / "kitti" / "labels_full")
    args = ["eval", str(results), "--gt", labels, "--classes", "Car", "--json"]
    assert main([*args, str(tmp_path / "clean.json")]) == 0
    (results / "readme.txt").write_text("Point-GNN Car detections, val frames\n")
    assert main([*args, str(tmp_path / "stray.json")]) == 0
    assert (tmp_path / "stray.json").read_text() == (tmp_path / "clean.json").read_text()


@pytest.mark.parametrize(
    ("option", "value", "expected"),
    [
        ("--workers", "0", "expected an integer >= 1, got '0'"),
        ("--min-score", "nan", "expected a number in [0, 1], got 'nan'"),
        ("--min-score", "2", "expected a number in [0, 1], got '2'"),
        ("--classes", ",", "expected comma-separated class names, got ','"),
    ],
)
def test_out_of_range_options_are_refused(shared_root, capsys, option, value, expected):
    results = shared_root / "kitti" / "detections" / "pointgnn_car_val"
    labels = shared_root / "kitti" / "labels_full"
    with pytest.raises(SystemExit) as exit_:
        main(["eval", str(results), "--gt", str(labels), option, value])
    error = capsys.readouterr().err
    assert exit_.value.code == 2
    assert error.splitlines()[-1] == f"fusion-review eval: error: argument {option}: {expected}"


def test_a_split_of_no_frames_is_an_error(shared_root, tmp_path, capsys):
    split = tmp_path / "empty.txt"
    split.write_text("\n")
    results = shared_root / "kitti" / "detections" / "pointgnn_car_val"
    labels = shared_root / "kitti" / "labels_full"
    assert main(["eval", str(results), "--gt", str(labels), "--split", str(split)]) == 2
    assert capsys.readouterr().err == (
        f"fusion-review: error: {split}: the split lists no frames\n"
    )
