"""``fusion-review track-eval`` on KITTI tracking 0001, frames 31-50."""

from __future__ import annotations

import json
import re
from pathlib import Path

from fusion_core.cli import main
from fusion_core.evaluation.tracking import evaluate_tracking
from fusion_core.kitti import KittiDataset, read_tracking_file, write_results
from fusion_core.tracking import track_sequence


def test_track_eval_prints_and_writes_the_figures_of_each_named_set(shared_root, tmp_path, capsys):
    root = shared_root / "kitti_tracking"
    detections = root / "detections" / "pointrcnn"
    # the same detections as a folder of per-frame result files, as a run exports them
    per_frame = tmp_path / "per_frame"
    per_frame.mkdir()
    boxes = read_tracking_file(detections / "0001.txt")
    for index in range(31, 51):
        write_results(per_frame / f"{index:06d}.txt", boxes.frame(index)[0])
    out = tmp_path / "tracking.json"
    argv = [str(root), "--sequence", "0001", "--frames", "31-50", "--classes", "car"]
    argv += ["--tracks", f"file={detections}", "--tracks", f"frames={per_frame}"]
    assert (
        main(["track-eval", *argv, "--json", str(out), "--markdown", str(tmp_path / "t.md")]) == 0
    )
    printed = capsys.readouterr().out
    assert "KITTI 2D-box IoU" in printed and "3D IoU" in printed
    assert printed == (tmp_path / "t.md").read_text()
    figures = json.loads(out.read_text())
    dataset = KittiDataset(root, sequence="0001")
    frame_ids = [f"{i:06d}" for i in range(31, 51)]
    tracks, frames = track_sequence(dataset, frame_ids, boxes)
    expected = evaluate_tracking(
        {"0001": (dataset.sequence_labels, tracks.tracked_boxes(frames))}, "2d", ["car"]
    )["car"]
    assert figures["2d"]["file"]["car"]["hota"] == expected.hota
    assert figures["2d"]["file"]["car"]["id_switches"] == expected.id_switches
    # two decimals in the result files move a box by millimetres: the same tracks
    assert figures["2d"]["frames"]["car"]["idf1"] == expected.idf1


def test_bad_arguments_are_one_line_and_exit_code_2(shared_root, tmp_path, capsys):
    root = shared_root / "kitti_tracking"
    assert main(["track-eval", str(root), "--tracks", f"a={tmp_path}"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("fusion-review: error:") and "no 0001.txt" in error
    assert "\n" not in error
    detections = root / "detections" / "pointrcnn"
    argv = ["track-eval", str(shared_root / "kitti"), "--tracks", f"a={detections}"]
    assert main(argv) == 2
    assert "needs a tracking sequence" in capsys.readouterr().err


def test_with_a_run_its_decisions_are_tracked_with_and_without_the_temporal_rule(
    shared_root, models_dir, tmp_path, capsys
):
    root = shared_root / "kitti_tracking"
    detections = root / "detections" / "pointrcnn"
    frames = ["--sequence", "0001", "--frames", "31-35"]
    run = tmp_path / "run"
    argv = ["run", str(root), *frames, "--camera", f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}"]
    assert main([*argv, "--lidar", f"file3d:tracking={detections}", "--out", str(run)]) == 0
    capsys.readouterr()
    out = tmp_path / "tracking.json"
    argv = ["track-eval", str(root), *frames, "--tracks", f"lidar={detections}", "--run", str(run)]
    assert main([*argv, "--similarity", "3d", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert re.search(r"\n\d+ candidates kept by track-confirmed, \d+ flicker findings\n", printed)
    assert "### Per-frame detection metrics of the run's decisions" in printed
    names = set(json.loads(out.read_text())["3d"])
    assert names == {
        "lidar",
        "run fused",
        "run fused + track-confirmed",
        "run ranked, tracks of mean probability >= 0.5",
    }


def test_calibrated_scores_keep_only_the_probable_tracks(shared_root, tmp_path, capsys):
    root = shared_root / "kitti_tracking"
    detections = root / "detections" / "pointrcnn"
    project = Path(__file__).resolve().parents[2]
    calibration = project / "resources/calibration/lidar_pointrcnn_car_tracking.toml"
    argv = ["track-eval", str(root), "--frames", "31-50", "--classes", "car", "--similarity", "3d"]
    argv += ["--tracks", f"lidar={detections}"]
    figures = {}
    for name, extra in (("raw", []), ("calibrated", ["--score-calibration", str(calibration)])):
        out = tmp_path / f"{name}.json"
        assert main([*argv, *extra, "--json", str(out)]) == 0
        figures[name] = json.loads(out.read_text())["3d"]["lidar"]["car"]
    capsys.readouterr()
    # the improbable tracks go: fewer false boxes, the same labelled cars found
    assert figures["calibrated"]["mota"] > figures["raw"]["mota"]
    assert figures["calibrated"]["gt_boxes"] == figures["raw"]["gt_boxes"]
    missing = tmp_path / "none.toml"
    assert main([*argv, "--score-calibration", str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err
