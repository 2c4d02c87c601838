"""The file3d source: KITTI result files and LiDAR-frame box lists on real KITTI frames."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from fusion_core.errors import ConfigError, InputFileError, LabelError
from fusion_core.geometry import (
    alpha_from_rotation_y,
    bev_iou,
    boxes_rect_to_lidar_bottom,
    boxes_rect_to_lidar_center,
    iou_2d,
    iou_3d,
)
from fusion_core.kitti import KittiDataset, format_kitti_lines
from fusion_core.sources import lidar_source
from fusion_core.sources.files import FileBoxesSource, read_lidar_boxes


def test_zhulf0804_car_lands_on_the_ground_truth_car(kitti_root, frame134, labels134):
    frame, labels = frame134, labels134
    folder = kitti_root / "detections" / "pointpillars_zhulf0804"
    boxes = lidar_source(f"file3d:zhulf0804={folder}")(frame)

    assert len(boxes) == 18
    names, counts = np.unique(boxes.class_name, return_counts=True)
    assert dict(zip(names, counts, strict=True)) == {"Pedestrian": 9, "Cyclist": 7, "Car": 2}
    near_car = boxes[np.flatnonzero(boxes.class_name == "Car")[0]]
    gt_car = labels[np.flatnonzero(labels.class_name == "Car")[0]]
    # The detector's box is 0.12 m lower and 0.2 m narrower than the label: 3D IoU 0.69 with the
    # bottom-centre convention (0.31 if z were read as the centre).
    assert iou_3d(near_car.array7, gt_car.array7)[0, 0] > 0.6
    assert bev_iou(near_car.array7, gt_car.array7)[0, 0] > 0.7
    assert near_car.score[0] == pytest.approx(0.9641)
    # box2d and alpha are filled from the 3D box and agree with the label's.
    assert iou_2d(near_car.box2d, gt_car.box2d)[0, 0] > 0.8
    assert near_car.alpha[0] == pytest.approx(gt_car.alpha[0], abs=0.05)


def test_pointgnn_results_match_ground_truth_cars(kitti_root, kitti_dataset):
    source = lidar_source(f"file3d:{kitti_root / 'detections' / 'pointgnn_car_val'}")
    val_ids = set(KittiDataset(kitti_root / "training", split="val").frame_ids)
    best_ious = []
    for frame_id in sorted(val_ids):
        labels = kitti_dataset.labels(frame_id)
        cars = labels[
            (labels.class_name == "Car") & (labels.occluded == 0) & (labels.truncated < 0.3)
        ]
        boxes = source(kitti_dataset.frame(frame_id))
        assert set(boxes.class_name) <= {"Car"}
        if len(cars):
            assert len(boxes), frame_id
            best_ious += list(iou_3d(cars.array7, boxes.array7).max(axis=1))
    assert len(best_ious) >= 20
    assert min(best_ious) >= 0.5
    assert np.median(best_ious) >= 0.7


def test_blank_result_file_gives_no_boxes(kitti_root, kitti_dataset):
    source = lidar_source(f"file3d:{kitti_root / 'detections' / 'pointgnn_car_val'}")
    assert (kitti_root / "detections" / "pointgnn_car_val" / "000005.txt").read_text().strip() == ""
    assert len(source(kitti_dataset.frame("000005"))) == 0


def test_openpcdet_centre_format_reads_back_the_boxes(tmp_path, kitti_dataset):
    frame = kitti_dataset.frame("000008")
    labels = kitti_dataset.labels("000008")
    labels = labels[np.isin(labels.class_name, ["Car", "Pedestrian", "Cyclist"])]
    velo = boxes_rect_to_lidar_center(labels.array7, frame.calib)
    index = {"Car": 1, "Pedestrian": 2, "Cyclist": 3}
    lines = [
        " ".join(f"{v:.6f}" for v in row) + f" 0.5 {index[name]}"
        for row, name in zip(velo, labels.class_name, strict=True)
    ]
    (tmp_path / "000008.txt").write_text("\n".join(lines) + "\n")

    boxes = lidar_source(f"file3d:openpcdet={tmp_path}")(frame)
    np.testing.assert_array_equal(boxes.class_name, labels.class_name)
    np.testing.assert_allclose(boxes.array7[:, :6], labels.array7[:, :6], atol=1e-5)
    yaw_error = (boxes.rotation_y - labels.rotation_y + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(yaw_error, 0, atol=1e-5)
    np.testing.assert_allclose(boxes.alpha, alpha_from_rotation_y(boxes.rotation_y, boxes.location))
    assert np.diag(iou_2d(boxes.box2d, labels.box2d)).min() > 0.5


def test_lidar_label_may_be_a_class_name(tmp_path, kitti_dataset):
    frame = kitti_dataset.frame("000008")
    labels = kitti_dataset.labels("000008")[:1]
    row = boxes_rect_to_lidar_bottom(labels.array7, frame.calib)[0]
    (tmp_path / "000008.txt").write_text(" ".join(map(str, row)) + " 0.7 Car\n")
    boxes = read_lidar_boxes(tmp_path / "000008.txt", "zhulf0804", frame.calib)
    assert list(boxes.class_name) == ["Car"]
    np.testing.assert_allclose(boxes.array7, labels.array7, atol=1e-6)


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        ("1 2 3 4 5 6 7 0.5", "expected 9 fields"),
        ("1 2 3 4 5 6 x 0.5 2", r"field 7 \(yaw\): expected a finite number, got 'x'"),
        ("1 2 3 nan 5 6 7 0.5 2", r"field 4 \(w\): expected a finite number, got 'nan'"),
        ("1 2 3 4 5 6 7 inf 2", r"field 8 \(score\): expected a finite number, got 'inf'"),
        ("1 2 3 4 5 6 7 0.5 7", "label '7'"),
    ],
)
def test_malformed_lidar_line_names_file_and_line(tmp_path, kitti_dataset, line, problem):
    good = "10 1 -1.5 1.6 3.9 1.5 0.1 0.9 2"
    path = tmp_path / "000008.txt"
    path.write_text(f"{good}\n\n{line}\n")
    with pytest.raises(LabelError, match=problem) as raised:
        lidar_source(f"file3d:zhulf0804={tmp_path}")(kitti_dataset.frame("000008"))
    assert raised.value.path == path
    assert raised.value.line == 3
    assert str(raised.value).startswith(f"{path}:3: ")


def test_malformed_kitti_result_line_names_file_and_line(tmp_path, kitti_dataset):
    boxes = kitti_dataset.labels("000008")[:2]
    text = format_kitti_lines(boxes, with_score=True).splitlines()
    path = tmp_path / "000008.txt"
    path.write_text(f"{text[0]}\n{text[1].rsplit(' ', 1)[0]}\n")  # second line lacks its score
    with pytest.raises(LabelError) as raised:
        lidar_source(f"file3d:{tmp_path}")(kitti_dataset.frame("000008"))
    assert raised.value.path == path and raised.value.line == 2


def test_a_folder_without_frame_files_is_refused(tmp_path):
    (tmp_path / "readme.txt").write_text("PointPillars outputs, val frames\n")
    with pytest.raises(InputFileError, match="no detection files"):
        lidar_source(f"file3d:{tmp_path}")


def test_a_byte_order_mark_is_not_part_of_the_first_field(tmp_path, kitti_dataset):
    frame = kitti_dataset.frame("000008")
    labels = kitti_dataset.labels("000008")[:2]
    row = boxes_rect_to_lidar_bottom(labels.array7, frame.calib)
    lines = [" ".join(map(str, values)) + " 0.7 2" for values in row]
    (tmp_path / "000008.txt").write_text("\ufeff" + "\n".join(lines) + "\n", encoding="utf-8")
    boxes = lidar_source(f"file3d:zhulf0804={tmp_path}")(frame)
    np.testing.assert_allclose(boxes.array7, labels.array7, atol=1e-6)


def test_missing_frame_file_is_no_detections_with_a_warning(tmp_path, kitti_dataset, caplog):
    (tmp_path / "000001.txt").write_text("")
    source = lidar_source(f"file3d:{tmp_path}")
    with caplog.at_level(logging.WARNING, logger="fusion_core.sources.files"):
        boxes = source(kitti_dataset.frame("000008"))
    assert len(boxes) == 0
    assert "000008.txt" in caplog.text


def test_bad_folders_are_refused_when_the_source_is_built(tmp_path):
    with pytest.raises(InputFileError, match="no such detections folder"):
        lidar_source(f"file3d:{tmp_path / 'absent'}")
    with pytest.raises(InputFileError, match="no detection files"):
        lidar_source(f"file3d:openpcdet={tmp_path}")
    with pytest.raises(ConfigError, match="expected a folder"):
        lidar_source("file3d")
    with pytest.raises(ConfigError, match="unknown 3D box file format"):
        FileBoxesSource(tmp_path, "mmdet")
