"""``fusion-review run`` and ``info`` on a sequence: ``--sequence``, ``--frames FIRST-LAST``,
tracking-format detections (``file3d:tracking=``) and frame records that name their frame."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fusion_core.cli import main
from fusion_core.config import PAPER_CONFIG, load_config
from fusion_core.errors import ConfigError, DatasetError
from fusion_core.kitti import KittiDataset, read_tracking_file, write_label
from fusion_core.runs import RunFolder
from fusion_core.sources import lidar_source

POINTRCNN_CONFIG = PAPER_CONFIG.parent / "pointrcnn.toml"


@pytest.fixture(scope="module")
def pointrcnn(shared_root):
    return shared_root / "kitti_tracking" / "detections" / "pointrcnn"


@pytest.fixture(scope="module")
def two_sequences(shared_root, tmp_path_factory) -> Path:
    """A tracking root of two sequences: 0001 (links to the shared one) and 0002, its copy."""
    source, root = shared_root / "kitti_tracking" / "training", tmp_path_factory.mktemp("tracking")
    for folder in ("image_02", "velodyne"):
        for sequence in ("0001", "0002"):
            (root / folder).mkdir(exist_ok=True)
            (root / folder / sequence).symlink_to(source / folder / "0001")
    for folder in ("calib", "label_02", "oxts"):
        (root / folder).mkdir()
        for sequence in ("0001", "0002"):
            (root / folder / f"{sequence}.txt").symlink_to(source / folder / "0001.txt")
    return root


@pytest.fixture(scope="module")
def sequence_run(two_sequences, models_dir, pointrcnn, tmp_path_factory):
    """Frames 31–33 of tracking 0001 (of a root with two sequences): YOLOv8n-seg live,
    PointRCNN's tracking results, pointrcnn.toml."""
    out = tmp_path_factory.mktemp("sequence_run")
    code = main(
        [
            "run",
            str(two_sequences),
            "--sequence",
            "1",
            "--frames",
            "31-33",
            "--camera",
            f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}",
            "--lidar",
            f"file3d:tracking={pointrcnn}",
            "--config",
            str(POINTRCNN_CONFIG),
            "--out",
            str(out),
        ]
    )
    assert code == 0
    return out


def test_run_over_a_sequence_records_sequence_and_frame(sequence_run, pointrcnn):
    run = RunFolder(sequence_run)
    manifest = json.loads(run.manifest_path.read_text())
    assert manifest["sequence"] == "0001"
    assert manifest["frame_ids"] == ["000031", "000032", "000033"]
    expected = read_tracking_file(pointrcnn / "0001.txt")
    for index in (31, 32, 33):
        record = run.read_record(f"{index:06d}")
        assert (record.sequence, record.frame_index) == ("0001", index)
        raw = json.loads(run.record_path(f"{index:06d}").read_text())
        assert (raw["sequence"], raw["frame_index"]) == ("0001", index)
        # the LiDAR stream is the frame's lines of the sequence's file, none of another frame
        boxes, _ = expected.frame(index)
        np.testing.assert_allclose(record.lidar.location, boxes.location)
        np.testing.assert_allclose(record.lidar.score, boxes.score)
        # its unbounded scores were fused as pointrcnn.toml's calibrated probabilities
        knots = np.array(load_config(POINTRCNN_CONFIG).decisions.lidar_score_calibration)
        with_lidar = [
            o.provenance for o in record.result.objects if o.provenance.lidar_index is not None
        ]
        assert with_lidar
        for provenance in with_lidar:
            raw = boxes.score[provenance.lidar_index]
            assert provenance.lidar_score == pytest.approx(np.interp(raw, *knots.T))


def test_readers_of_the_run_open_its_sequence(sequence_run, two_sequences, tmp_path, capsys):
    """The run's sequence comes from run.json: export (and every reader of the run) opens the
    same sequence of a root that has two, without being told again."""
    with pytest.raises(DatasetError, match="2 sequences"):
        KittiDataset(two_sequences)
    assert RunFolder(sequence_run).manifest().open_dataset().sequence == "0001"
    out = tmp_path / "export"
    assert main(["export", str(sequence_run), "--format", "kitti", "--out", str(out)]) == 0
    assert sorted(p.name for p in (out / "label_2").iterdir()) == [
        "000031.txt",
        "000032.txt",
        "000033.txt",
    ]


def test_tracking_detections_need_a_sequence_frame(pointrcnn, kitti_dataset):
    source = lidar_source(f"file3d:tracking={pointrcnn}")
    frame = kitti_dataset.frame(kitti_dataset.frame_ids[0])
    with pytest.raises(ConfigError, match="frame 000000 is of no sequence"):
        source(frame)
    unlisted = replace(frame, frame_id="000099", sequence="0001")  # no line in 0001.txt
    assert len(source(unlisted)) == 0


def test_frame_ranges_and_errors(shared_root, tmp_path, capsys):
    root = str(shared_root / "kitti_tracking")
    cases = [
        (["--frames", "49-52"], "--frames: frame 000051 is not in sequence 0001 of"),
        (["--frames", "40-35"], "--frames: range '40-35' ends before it starts"),
        (["--frames", "31-33,32"], "--frames: frame 000032 is given twice"),
        (["--sequence", "7"], "no sequence 0007"),
    ]
    for extra, message in cases:
        code = main(["run", root, "--camera", "x", "--lidar", "y", "--out", str(tmp_path), *extra])
        error = capsys.readouterr().err
        assert code == 2 and message in error and error.count("\n") == 1, error


def test_info_describes_a_sequence(shared_root, capsys):
    assert main(["info", str(shared_root / "kitti_tracking"), "--frames", "31-50"]) == 0
    rows = dict(
        line.split(None, 1) if "  " not in line else map(str.strip, line.split("  ", 1))
        for line in capsys.readouterr().out.splitlines()
    )
    dataset = KittiDataset(shared_root / "kitti_tracking")
    poses = dataset.ego_poses()
    assert rows["sequence"] == "0001 (tracking)"
    assert rows["frames"] == "20 (31–50)"
    assert rows["time span"] == "1.9 s"
    assert rows["distance driven"] == f"{poses.distance_m(31, 50):.1f} m"
    assert rows["labelled tracks"].startswith("11 (")
    assert main(["info", str(shared_root / "kitti_odometry")]) == 0
    out = capsys.readouterr().out
    assert "04 (odometry)" in out and "31 (0–30)" in out and "labelled tracks" not in out


def test_report_of_a_sequence_run_counts_label_02(sequence_run, two_sequences, tmp_path):
    """The report reads the sequence's labels from label_02 (the frame's lines of it): frames
    31–33 of 0001 count their Car rows (not DontCare or Van)."""
    out = tmp_path / "report"
    code = main(
        ["report", str(two_sequences), "--results", str(sequence_run), "--out", str(out), "--no-3d"]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    cars = summary["baseline"]["paper_metrics"]["iou_loose"]["Car"]
    labels = KittiDataset(two_sequences, sequence="0001")
    cars_labelled = sum(
        int((labels.labels(f"{i:06d}").class_name == "Car").sum()) for i in (31, 32, 33)
    )
    # the devkit's rules leave out the hard-to-see ones (far, occluded): at most all are counted
    assert 0 < cars["tp"] + cars["fn"] <= cars_labelled
    index = (out / "index.html").read_text()
    assert "label_02 of sequence 0001" in index and "No what-if" not in index
    assert list((out / "plots").glob("whatif_*.png"))  # decided again against label_02 too


def test_eval_takes_a_tracking_label_file(sequence_run, shared_root, tmp_path):
    """``--gt label_02/SSSS.txt``: each frame's lines are its ground truth, as the dataset's."""
    label_file = shared_root / "kitti_tracking" / "training" / "label_02" / "0001.txt"
    fused = sequence_run / "fused"
    as_file, as_folder = tmp_path / "file.json", tmp_path / "folder.json"
    assert main(["eval", str(fused), "--gt", str(label_file), "--json", str(as_file)]) == 0
    folder = tmp_path / "label_2"
    folder.mkdir()
    dataset = KittiDataset(shared_root / "kitti_tracking")
    for frame_id in ("000031", "000032", "000033"):
        write_label(folder / f"{frame_id}.txt", dataset.labels(frame_id))
    assert main(["eval", str(fused), "--gt", str(folder), "--json", str(as_folder)]) == 0
    a, b = (json.loads(p.read_text())["paper_metrics"] for p in (as_file, as_folder))
    for criterion, classes in a.items():  # label_2 files round to 2 decimals: the IoUs differ
        for name, metrics in classes.items():
            other = b[criterion][name]
            assert [metrics[k] for k in ("tp", "fp", "fn")] == [
                other[k] for k in ("tp", "fp", "fn")
            ]
            assert metrics["miou"] == pytest.approx(other["miou"], abs=0.01)
    assert a["iou_loose"]["Car"]["tp"] > 0


def test_evaluated_frames_by_range(sequence_run, shared_root, tmp_path, capsys):
    label_file = shared_root / "kitti_tracking" / "training" / "label_02" / "0001.txt"
    fused, figures = str(sequence_run / "fused"), {}
    for frames in ("31-33", "31-32", None):
        path = tmp_path / f"{frames}.json"
        chosen = [] if frames is None else ["--frames", frames]
        assert main(["eval", fused, "--gt", str(label_file), *chosen, "--json", str(path)]) == 0
        figures[frames] = json.loads(path.read_text())["paper_metrics"]["iou_loose"]["Car"]
    assert figures["31-33"] == figures[None]
    assert (
        figures["31-32"]["tp"] + figures["31-32"]["fn"] < figures[None]["tp"] + figures[None]["fn"]
    )
    capsys.readouterr()
    assert main(["eval", fused, "--gt", str(label_file), "--frames", "32-34"]) == 2
    assert (
        "no result file for 1 of the 3 frames chosen (first: 000034.txt)" in capsys.readouterr().err
    )
