"""The tracking and odometry layouts read as datasets, beside the object layout, without flags."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.errors import CalibrationError, DatasetError, LabelError
from fusion_core.kitti import KittiDataset, read_calib, read_tracking_file, write_tracking_file


def test_tracking_sequence_frames_and_files(tracking_dataset):
    dataset = tracking_dataset
    assert dataset.layout.kind == "tracking" and dataset.sequence == "0001"
    assert dataset.frame_ids == [f"{i:06d}" for i in range(31, 51)]
    frame = dataset.frame("000040")
    assert frame.sequence == "0001" and dataset.frame_index("000040") == 40
    assert frame.image.shape == (375, 1242, 3) and len(frame.points_velo) > 100_000
    assert dataset.image_path("000040").parts[-3:] == ("image_02", "0001", "000040.png")
    # the calib's devkit spelling (no colon) reads the same matrices as the object spelling
    calib = frame.calib
    assert calib.Tr_imu_to_velo[0, 3] == pytest.approx(-0.8086759)
    assert calib.R0_rect[0, 0] == pytest.approx(0.9999239)
    # its scan projects into its image: the calib belongs to the frames
    assert len(frame.projected.uv) > 15_000


def test_tracking_labels_carry_tracks(tracking_dataset):
    labels = tracking_dataset.sequence_labels
    assert set(labels.frame_index) == set(range(31, 51))
    assert list(labels.tracks()) == [4, 5, 6, 7, 8, 9, 10, 11, 13, 14, 89]
    boxes, tracks = tracking_dataset.labels("000031"), tracking_dataset.track_ids("000031")
    assert len(boxes) == len(tracks) == 13
    assert set(boxes.class_name[tracks == -1]) == {"DontCare"}
    assert set(boxes.class_name[tracks >= 0]) <= {"Car", "Van"}
    assert tracking_dataset.has_labels("000031")
    # the first line of frame 31 that has a track: its columns after frame and track id
    first = np.flatnonzero(tracks >= 0)[0]
    line = next(
        row.split()
        for row in tracking_dataset.label_path("000031").read_text().splitlines()
        if row.split()[0] == "31" and row.split()[1] != "-1"
    )
    assert tracks[first] == int(line[1]) and boxes.class_name[first] == line[2]
    np.testing.assert_allclose(boxes.location[first], [float(v) for v in line[13:16]])
    assert boxes.truncated[first] == int(line[3]) / 2  # tracking levels 0, 1, 2 → 0, 0.5, 1


def test_odometry_sequence(odometry_dataset, shared_root):
    dataset = odometry_dataset
    assert dataset.layout.kind == "odometry" and dataset.sequence == "04"
    assert len(dataset) == 31 and dataset.frame_ids[0] == "000000"
    frame = dataset.frame("000030")
    # Tr: velodyne → rectified camera 0, no R0_rect (identity) and no IMU
    np.testing.assert_array_equal(frame.calib.R0_rect, np.eye(3))
    assert frame.calib.Tr_imu_to_velo is None
    assert len(frame.projected.uv) > 15_000
    assert not dataset.has_labels("000030")
    with pytest.raises(DatasetError, match="an odometry dataset has no labels"):
        dataset.labels("000030")
    assert KittiDataset(shared_root / "kitti_odometry", sequence=4).sequence == "04"


def test_object_layout_is_unchanged(kitti_dataset):
    assert kitti_dataset.layout.kind == "object" and kitti_dataset.sequence is None
    assert kitti_dataset.ego_poses() is None
    assert kitti_dataset.frame(kitti_dataset.frame_ids[0]).sequence is None


def test_sequence_errors_name_what_was_wrong(shared_root, tmp_path):
    with pytest.raises(DatasetError, match=r"kitti_tracking: no sequence 0002 .*sequences: 0001"):
        KittiDataset(shared_root / "kitti_tracking", sequence="2")
    with pytest.raises(DatasetError, match="split applies to the object layout"):
        KittiDataset(shared_root / "kitti_tracking", split="val")
    with pytest.raises(DatasetError, match="has no sequences; got sequence '1'"):
        KittiDataset(shared_root / "kitti", sequence="1")
    for name in ("0003", "0004"):
        (tmp_path / "training" / "velodyne" / name).mkdir(parents=True)
    (tmp_path / "training" / "label_02").mkdir()
    with pytest.raises(DatasetError, match=r"2 sequences in .* \(0003, 0004\); name one"):
        KittiDataset(tmp_path)
    with pytest.raises(DatasetError, match="frame '000001' is not in the dataset .sequence 0003"):
        KittiDataset(tmp_path, sequence=3).frame("000001")


def test_calib_spellings(tmp_path, tracking_dataset):
    text = tracking_dataset.layout.calib_path().read_text()
    colon = text.replace("R_rect ", "R_rect: ").replace("Tr_velo_cam ", "Tr_velo_cam: ")
    path = tmp_path / "calib.txt"
    path.write_text(colon)
    a, b = read_calib(path), tracking_dataset.frame("000031").calib
    np.testing.assert_array_equal(a.velo_to_rect, b.velo_to_rect)
    path.write_text(text.replace("Tr_velo_cam ", "Tr_velo_cam 1 2 3 #"))
    with pytest.raises(CalibrationError, match=r"calib.txt:6: Tr_velo_to_cam: expected numbers"):
        read_calib(path)


def test_bad_tracking_line_is_named(tmp_path):
    path = tmp_path / "0001.txt"
    good = "31 4 Car 0 0 -1.6 296.7 161.8 455.2 292.8 1.6 1.6 3.8 -4.6 1.7 13.3 -1.9"
    path.write_text(f"{good}\n{good.replace(' 4 ', ' x ')}\n")
    with pytest.raises(LabelError, match=r"0001.txt:2: field 2 \(track_id\): expected an integer"):
        read_tracking_file(path)
    path.write_text(f"{good.replace('13.3', 'nan')}\n")
    with pytest.raises(LabelError, match=r"0001.txt:1: field 16 \(z\): expected a finite number"):
        read_tracking_file(path)
    path.write_text(f"{good} 0.9\n")
    assert read_tracking_file(path).boxes.score[0] == 0.9


def test_labels_replaced_by_another_tracking_file(shared_root, tmp_path):
    """``labels_dir`` may be a tracking label file (the reviewer's and report's ``--gt``)."""
    own = shared_root / "kitti_tracking" / "training" / "label_02" / "0001.txt"
    first_car = next(line for line in own.read_text().splitlines() if " Car " in line)
    other = tmp_path / "0001.txt"
    other.write_text(first_car + "\n")
    dataset = KittiDataset(shared_root / "kitti_tracking", labels_dir=other)
    index = f"{int(first_car.split()[0]):06d}"
    assert list(dataset.labels(index).class_name) == ["Car"]
    assert list(dataset.track_ids(index)) == [int(first_car.split()[1])]
    assert dataset.has_labels("000050") and len(dataset.labels("000050")) == 0


def test_tracking_file_round_trip(tracking_dataset, tmp_path):
    """label_02 written back reads the same boxes, track ids and truncation levels (floats at
    the two decimals KITTI files keep), with integer truncation as the devkit parses it."""
    labels = tracking_dataset.sequence_labels
    path = write_tracking_file(tmp_path / "0001.txt", labels, with_score=False)
    again = read_tracking_file(path)
    np.testing.assert_array_equal(again.frame_index, labels.frame_index)
    np.testing.assert_array_equal(again.track_id, labels.track_id)
    np.testing.assert_array_equal(again.boxes.class_name, labels.boxes.class_name)
    np.testing.assert_array_equal(again.boxes.truncated, labels.boxes.truncated)
    np.testing.assert_allclose(again.boxes.location, labels.boxes.location, atol=0.005)
    assert all(line.split()[3].lstrip("-").isdigit() for line in path.read_text().splitlines())
    scored = write_tracking_file(tmp_path / "results.txt", labels, with_score=True)
    assert len(scored.read_text().splitlines()[0].split()) == 18
