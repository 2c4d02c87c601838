"""KITTI I/O on the real sample frames, and every bad-input case the readers must report."""

from __future__ import annotations

import pickle
import re
import shutil

import numpy as np
import pytest

from fusion_core.errors import (
    CalibrationError,
    DatasetError,
    ImageError,
    LabelError,
    PointCloudError,
)
from fusion_core.kitti import (
    KittiDataset,
    format_kitti_lines,
    read_calib,
    read_image,
    read_label,
    read_results,
    read_split,
    read_velodyne,
    velodyne_point_count,
    write_label,
    write_results,
)
from fusion_core.model import Boxes3D

# Train frames of shared/kitti/training, as its ImageSets/train.txt lists them; the other 16
# are val.
TRAIN_FRAMES = {f"{i:06d}" for i in [0, 3, 7, *range(9, 15), 16, 17, 18, 22, 26, 29, 30, 38]}


@pytest.fixture(scope="module")
def training(kitti_root):
    return kitti_root / "training"


def homogeneous(points):
    return np.column_stack([points, np.ones(len(points))])


# --- calib ----------------------------------------------------------------------------------


def test_calib_of_frame_000000_parses_into_consistent_matrices(training):
    calib = read_calib(training / "calib" / "000000.txt")
    for name in ("P0", "P1", "P2", "P3", "Tr_velo_to_cam", "Tr_imu_to_velo"):
        assert getattr(calib, name).shape == (3, 4)
        assert getattr(calib, name).dtype == np.float64
    assert calib.R0_rect.shape == (3, 3)
    assert calib.P2[0, 0] == pytest.approx(707.0493)
    # The four rectified cameras share intrinsics; rotations are orthonormal (6-digit values).
    for p in (calib.P1, calib.P2, calib.P3):
        np.testing.assert_allclose(p[:, :3], calib.P0[:, :3])
    for rotation in (calib.R0_rect, calib.Tr_velo_to_cam[:, :3], calib.Tr_imu_to_velo[:, :3]):
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-4)


def test_projected_label_centres_fall_inside_their_2d_boxes(kitti_dataset):
    """P2 @ [centre, 1] lands inside the label's 2D box, near its middle, for clear objects."""
    checked = 0
    for frame_id in kitti_dataset.frame_ids:
        boxes = kitti_dataset.labels(frame_id)
        clear = (boxes.occluded == 0) & (boxes.truncated < 0.1) & (boxes.class_name != "DontCare")
        boxes = boxes[clear]
        if not len(boxes):
            continue
        projected = (kitti_dataset.frame(frame_id).calib.P2 @ homogeneous(boxes.center).T).T
        uv = projected[:, :2] / projected[:, 2:]
        low, high = boxes.box2d[:, :2], boxes.box2d[:, 2:]
        assert np.all((uv >= low) & (uv <= high)), frame_id
        offset = np.abs(uv - (low + high) / 2).max(axis=1) / (high - low).max(axis=1)
        assert np.all(offset < 0.15), frame_id
        checked += len(boxes)
    assert checked >= 50


def test_calib_tolerates_crlf_blank_lines_and_key_aliases(training, tmp_path):
    original = training / "calib" / "000000.txt"
    text = (
        original.read_text()
        .replace("R0_rect:", "R_rect:")
        .replace("Tr_velo_to_cam:", "Tr_velo_cam:")
    )
    variant = tmp_path / "000000.txt"
    variant.write_bytes(("\n\n" + text).replace("\n", "\r\n").encode())
    expected, actual = read_calib(original), read_calib(variant)
    for name in ("P0", "P1", "P2", "P3", "R0_rect", "Tr_velo_to_cam", "Tr_imu_to_velo"):
        np.testing.assert_array_equal(getattr(actual, name), getattr(expected, name))


# --- velodyne, image, labels ------------------------------------------------------------------


def test_velodyne_is_memory_mapped_float32_rows(training):
    path = training / "velodyne" / "000000.bin"
    points = read_velodyne(path)
    assert isinstance(points, np.memmap)
    assert points.dtype == np.float32
    assert points.shape == (path.stat().st_size // 16, 4)
    # Velodyne HDL-64 range: within 120 m, reflectance in [0, 1].
    assert np.linalg.norm(points[:, :3], axis=1).max() < 120
    assert 0 <= points[:, 3].min() and points[:, 3].max() <= 1


def test_image_is_bgr_uint8(training):
    image = read_image(training / "image_2" / "000000.png")
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    assert 370 <= image.shape[0] <= 376 and 1224 <= image.shape[1] <= 1242


def test_every_label_line_becomes_one_box(kitti_dataset):
    for frame_id in kitti_dataset.frame_ids:
        path = kitti_dataset.label_path(frame_id)
        lines = [line.split() for line in path.read_text().splitlines() if line.strip()]
        boxes = read_label(path)
        assert len(boxes) == len(lines), frame_id
        assert boxes.class_name.tolist() == [line[0] for line in lines]
        np.testing.assert_array_equal(boxes.score, 1.0)
        np.testing.assert_array_equal(boxes.occluded, [int(line[2]) for line in lines])
    assert "DontCare" in kitti_dataset.labels("000008").class_name


def test_label_fields_land_in_the_documented_columns(training):
    first = read_label(training / "label_2" / "000000.txt")[0]
    # "Pedestrian 0.00 0 -0.20 712.40 143.00 810.73 307.92 1.89 0.48 1.20 1.84 1.47 8.41 0.01"
    assert first.class_name[0] == "Pedestrian"
    np.testing.assert_allclose(first.box2d[0], [712.40, 143.00, 810.73, 307.92])
    np.testing.assert_allclose(first.dimensions[0], [1.89, 0.48, 1.20])
    np.testing.assert_allclose(first.location[0], [1.84, 1.47, 8.41])
    assert (first.alpha[0], first.rotation_y[0], first.occluded[0]) == (-0.20, 0.01, 0)


def test_written_labels_reproduce_the_kitti_lines(kitti_dataset, tmp_path):
    """label_2 → Boxes3D → label_2 gives back every object line byte for byte."""
    for frame_id in kitti_dataset.frame_ids:
        path = kitti_dataset.label_path(frame_id)
        original = [line for line in path.read_text().splitlines() if line.strip()]
        written = write_label(tmp_path / f"{frame_id}.txt", read_label(path)).read_text()
        for before, after in zip(original, written.splitlines(), strict=True):
            if not before.startswith("DontCare"):
                assert after == before.strip()


def test_results_round_trip_with_scores(training, tmp_path):
    boxes = read_label(training / "label_2" / "000008.txt")
    scored = Boxes3D.create(
        boxes.class_name,
        boxes.location,
        boxes.dimensions,
        boxes.rotation_y,
        score=np.linspace(0.05, 0.95, len(boxes)),
    )
    back = read_results(write_results(tmp_path / "000008.txt", scored))
    np.testing.assert_allclose(back.score, scored.score, atol=5e-5)
    np.testing.assert_allclose(back.array7, scored.array7, atol=5e-3)
    # Unknown alpha and 2D box are written as KITTI's placeholders.
    np.testing.assert_array_equal(back.alpha, -10.0)
    np.testing.assert_array_equal(back.box2d, -1.0)
    assert not list(tmp_path.glob(".*"))  # no temp file left by the atomic write


def test_format_of_no_boxes_is_empty():
    assert format_kitti_lines(Boxes3D.empty(), with_score=True) == ""


# --- datasets ---------------------------------------------------------------------------------


def test_dataset_lists_the_frames_with_a_scan(kitti_dataset, training):
    assert len(kitti_dataset) == 33
    assert kitti_dataset.frame_ids == sorted(p.stem for p in (training / "velodyne").glob("*.bin"))
    assert kitti_dataset.missing_ids == []
    assert set(kitti_dataset.split_files) == {"train", "val", "trainval"}
    frames = list(kitti_dataset)
    assert [f.frame_id for f in frames] == kitti_dataset.frame_ids


def test_val_split_keeps_the_16_val_frames_present(kitti_root):
    val = KittiDataset(kitti_root, split="val")
    listed = (kitti_root / "ImageSets" / "val.txt").read_text().split()
    assert val.frame_ids == sorted(set(val.available_ids) - TRAIN_FRAMES)
    assert len(val) == 16
    assert len(val.missing_ids) == len(listed) - 16
    assert set(val.missing_ids).isdisjoint(val.available_ids)
    by_path = KittiDataset(kitti_root, split=kitti_root / "ImageSets" / "val.txt")
    assert by_path.frame_ids == val.frame_ids
    with pytest.raises(DatasetError, match="000000"):
        val.frame("000000")  # a train frame


def test_frame_loads_lazily_and_pickles(kitti_dataset, training):
    frame = kitti_dataset.frame("000008")
    assert "points_velo" not in frame.__dict__ and "image" not in frame.__dict__
    restored = pickle.loads(pickle.dumps(frame))
    np.testing.assert_array_equal(
        restored.points_velo, read_velodyne(training / "velodyne" / "000008.bin")
    )
    assert restored.image.shape == read_image(training / "image_2" / "000008.png").shape


def test_reduced_frame_000134(reduced_dataset):
    """The reduced scan of 000134: only points in the camera's view, all projecting into it."""
    reduced = reduced_dataset
    assert reduced.frame_ids == ["000134"]
    frame = reduced.frame("000134")
    points = frame.points_velo
    assert points.shape == (reduced.velodyne_path("000134").stat().st_size // 16, 4)
    rect = (frame.calib.velo_to_rect @ homogeneous(points[:, :3].astype(np.float64)).T).T[:, :3]
    projected = (frame.calib.P2 @ homogeneous(rect).T).T
    u, v = projected[:, 0] / projected[:, 2], projected[:, 1] / projected[:, 2]
    height, width = frame.image_shape
    inside = (rect[:, 2] > 0) & (u >= -1) & (u <= width) & (v >= -1) & (v <= height)
    assert inside.mean() > 0.99
    labels = reduced.labels("000134")
    assert sorted(set(labels.class_name)) == ["Car", "Cyclist", "DontCare", "Pedestrian"]


def test_labels_dir_override(kitti_root):
    full = KittiDataset(kitti_root, labels_dir=kitti_root / "labels_full" / "label_2")
    assert full.label_path("000008").parent == kitti_root / "labels_full" / "label_2"
    np.testing.assert_array_equal(
        full.labels("000008").array7, KittiDataset(kitti_root).labels("000008").array7
    )


def test_dataset_without_velodyne_uses_calib_ids(training, tmp_path):
    (tmp_path / "calib").mkdir()
    shutil.copy(training / "calib" / "000003.txt", tmp_path / "calib")
    data = KittiDataset(tmp_path)
    assert data.frame_ids == ["000003"]
    assert not data.has_labels("000003")


# --- bad input: one test per case, each message names the file (and line / key / field) ----


def copy_of(source, tmp_path, name=None):
    target = tmp_path / (name or source.name)
    shutil.copy(source, target)
    target.chmod(0o644)
    return target


def test_truncated_velodyne(training, tmp_path):
    path = tmp_path / "000000.bin"
    path.write_bytes((training / "velodyne" / "000000.bin").read_bytes()[:1000])
    with pytest.raises(PointCloudError) as error:
        read_velodyne(path)
    assert str(path) in str(error.value) and "1000 bytes" in str(error.value)
    assert "multiple of 16" in str(error.value)


def test_calib_missing_a_key(training, tmp_path):
    path = tmp_path / "000000.txt"
    lines = (training / "calib" / "000000.txt").read_text().splitlines()
    path.write_text("\n".join(line for line in lines if not line.startswith("Tr_imu_to_velo")))
    with pytest.raises(CalibrationError) as error:
        read_calib(path)
    assert str(path) in str(error.value)
    assert "Tr_imu_to_velo" in str(error.value) and "12 values" in str(error.value)


def test_calib_wrong_number_of_values(training, tmp_path):
    path = tmp_path / "000000.txt"
    lines = (training / "calib" / "000000.txt").read_text().splitlines()
    number = next(i for i, line in enumerate(lines) if line.startswith("R0_rect"))
    lines[number] = lines[number].rsplit(" ", 1)[0]  # drop the 9th value
    path.write_text("\n".join(lines))
    with pytest.raises(CalibrationError) as error:
        read_calib(path)
    assert str(error.value).startswith(f"{path}:{number + 1}: ")
    assert "R0_rect" in str(error.value) and "expected 9 values, got 8" in str(error.value)


def test_calib_non_number(training, tmp_path):
    path = tmp_path / "000000.txt"
    path.write_text((training / "calib" / "000000.txt").read_text().replace("7.070493", "x7.07", 1))
    with pytest.raises(CalibrationError, match=r"000000\.txt:1: P0: expected numbers, got 'x7\.07"):
        read_calib(path)


def test_label_wrong_field_count(training, tmp_path):
    path = tmp_path / "000008.txt"
    lines = (training / "label_2" / "000008.txt").read_text().splitlines()
    lines[2] = lines[2].rsplit(" ", 1)[0]
    path.write_text("\n".join(lines))
    with pytest.raises(LabelError) as error:
        read_label(path)
    assert str(error.value).startswith(f"{path}:3: ")
    assert "expected 15 or 16 fields, got 14" in str(error.value)


def test_label_non_number(training, tmp_path):
    path = tmp_path / "000008.txt"
    lines = (training / "label_2" / "000008.txt").read_text().splitlines()
    fields = lines[1].split()
    fields[12] = "1.6o"  # y of the location
    lines[1] = " ".join(fields)
    path.write_text("\n".join(lines))
    with pytest.raises(LabelError) as error:
        read_label(path)
    message = str(error.value)
    assert message.startswith(f"{path}:2: ") and "field 13 (y)" in message and "'1.6o'" in message


@pytest.mark.parametrize(
    ("reader", "field", "text"),
    [(read_label, 12, "nan"), (read_label, 9, "inf"), (read_results, 16, "-inf")],
)
def test_label_and_result_non_finite_values_name_line_and_field(
    training, tmp_path, reader, field, text
):
    path = tmp_path / "000008.txt"
    lines = (training / "label_2" / "000008.txt").read_text().splitlines()
    rows = [line.split() + ["0.9"] for line in lines]
    rows[1][field - 1] = text
    path.write_text("\n".join(" ".join(row) for row in rows))
    with pytest.raises(LabelError) as error:
        reader(path)
    assert str(error.value).startswith(f"{path}:2: field {field} (")
    assert str(error.value).endswith(f"): expected a finite number, got {text!r}")


def test_calib_non_finite_value_names_line_and_key(training, tmp_path):
    path = tmp_path / "000000.txt"
    lines = (training / "calib" / "000000.txt").read_text().splitlines()
    number = next(i for i, line in enumerate(lines) if line.startswith("Tr_velo_to_cam"))
    lines[number] = lines[number].replace(lines[number].split()[4], "nan", 1)
    path.write_text("\n".join(lines))
    with pytest.raises(CalibrationError) as error:
        read_calib(path)
    assert str(error.value) == (
        f"{path}:{number + 1}: Tr_velo_to_cam: expected finite numbers, got 'nan'"
    )


def test_non_finite_scan_points_are_left_out_with_a_warning(training, tmp_path, caplog):
    points = read_velodyne(training / "velodyne" / "000008.bin")
    broken = np.array(points)
    broken[::1000, 0] = np.nan
    broken[5, 3] = np.inf
    path = tmp_path / "000008.bin"
    broken.tofile(path)
    with caplog.at_level("WARNING", logger="fusion_core.kitti"):
        read = read_velodyne(path)
    bad = len(range(0, len(points), 1000)) + 1
    np.testing.assert_array_equal(read, np.delete(points, [*range(0, len(points), 1000), 5], 0))
    assert caplog.messages == [
        f"{path}: {bad} of {len(points)} points have a non-finite value (NaN or inf); "
        "they are left out"
    ]


def test_a_directory_named_like_a_scan_is_not_a_scan(tmp_path):
    path = tmp_path / "000001.bin"
    path.mkdir()
    for reader in (read_velodyne, velodyne_point_count):
        with pytest.raises(PointCloudError, match=r"000001\.bin: a directory, expected a file"):
            reader(path)


def test_a_byte_order_mark_is_not_part_of_the_first_class_name(training, tmp_path):
    text = (training / "label_2" / "000008.txt").read_text()
    path = tmp_path / "000008.txt"
    path.write_text("\ufeff" + text, encoding="utf-8")
    boxes = read_label(path)
    assert boxes.class_name[0] == "Car"
    np.testing.assert_array_equal(
        boxes.class_name, read_label(training / "label_2" / "000008.txt").class_name
    )


def test_a_split_listing_a_frame_twice_names_the_line(tmp_path):
    path = tmp_path / "val.txt"
    path.write_text("000001\n000002\n\n000001\n")
    with pytest.raises(DatasetError) as error:
        read_split(path)
    assert str(error.value) == f"{path}:4: frame 000001 is listed again (first on line 1)"


def test_files_not_named_by_a_frame_id_are_no_frames(training, tmp_path):
    root = tmp_path / "training"
    shutil.copytree(training / "calib", root / "calib")
    (root / "calib" / "readme.txt").write_text("KITTI calibration\n")
    (root / "calib" / "000001 (copy).txt").write_text("")
    assert KittiDataset(root).frame_ids == sorted(p.stem for p in (training / "calib").glob("*"))


def test_results_without_score_column_read_as_score_one(training, tmp_path):
    path = copy_of(training / "label_2" / "000008.txt", tmp_path)
    boxes = read_results(path)
    np.testing.assert_array_equal(boxes.score, 1.0)
    np.testing.assert_array_equal(boxes.array7, read_label(path).array7)


def test_results_mixing_scored_and_unscored_lines(training, tmp_path):
    path = tmp_path / "000008.txt"
    lines = (training / "label_2" / "000008.txt").read_text().splitlines()
    lines[0] += " 0.9"
    path.write_text("\n".join(lines))
    with pytest.raises(LabelError, match=r"000008\.txt:2: expected 16 fields as on line 1, got 15"):
        read_results(path)


def test_missing_files_name_the_file(tmp_path):
    for reader, error in (
        (read_calib, CalibrationError),
        (read_velodyne, PointCloudError),
        (read_label, LabelError),
    ):
        with pytest.raises(error, match="no such file") as raised:
            reader(tmp_path / "000042.txt")
        assert raised.value.path == tmp_path / "000042.txt"


def test_missing_image(tmp_path):
    path = tmp_path / "000000.png"
    with pytest.raises(ImageError) as error:
        read_image(path)
    assert str(error.value) == f"{path}: no such file"


def test_unreadable_image(training, tmp_path):
    path = tmp_path / "000000.png"
    path.write_bytes((training / "image_2" / "000000.png").read_bytes()[:64])  # a cut-off PNG
    with pytest.raises(ImageError) as error:
        read_image(path)
    assert str(path) in str(error.value) and "cannot decode" in str(error.value)


def test_missing_image_surfaces_when_the_frame_image_is_used(training, tmp_path):
    for folder in ("calib", "velodyne"):
        (tmp_path / folder).mkdir()
    copy_of(training / "calib" / "000001.txt", tmp_path / "calib")
    copy_of(training / "velodyne" / "000001.bin", tmp_path / "velodyne")
    frame = KittiDataset(tmp_path).frame("000001")
    assert frame.points_velo.shape[1] == 4
    with pytest.raises(ImageError, match=r"image_2/000001\.png: no such file"):
        _ = frame.image


def test_unknown_frame_id(kitti_dataset, kitti_root):
    with pytest.raises(DatasetError) as error:
        kitti_dataset.frame("999999")
    assert str(kitti_root) in str(error.value) and "'999999'" in str(error.value)
    with pytest.raises(DatasetError):
        kitti_dataset.labels("000032")


def test_not_a_dataset_and_unknown_split(kitti_root, tmp_path):
    with pytest.raises(DatasetError, match=re.escape(str(tmp_path))):
        KittiDataset(tmp_path)
    with pytest.raises(DatasetError, match=r"nosuch\.txt: no such split file"):
        KittiDataset(kitti_root, split="nosuch")


def test_label_occlusion_must_be_an_integer(training, tmp_path):
    path = tmp_path / "000000.txt"
    path.write_text(
        (training / "label_2" / "000000.txt").read_text().replace(" 0 -0.20", " 0.5 -0.20")
    )
    with pytest.raises(
        LabelError, match=r"000000\.txt:1: field 3 \(occluded\): expected an integer"
    ):
        read_label(path)


@pytest.mark.parametrize("key", ["P2", "R0_rect", "Tr_velo_to_cam"])
def test_a_singular_calib_matrix_is_refused_naming_line_and_key(training, tmp_path, key):
    path = tmp_path / "000000.txt"
    lines = (training / "calib" / "000000.txt").read_text().splitlines()
    number = next(i for i, line in enumerate(lines) if line.startswith(f"{key}:"))
    values = lines[number].split()[1:]
    columns = 3 if key == "R0_rect" else 4
    values[columns : 2 * columns] = values[:columns]  # the second row repeats the first
    lines[number] = f"{key}: {' '.join(values)}"
    path.write_text("\n".join(lines))
    with pytest.raises(CalibrationError) as error:
        read_calib(path)
    assert str(error.value) == f"{path}:{number + 1}: {key}: singular (its 3×3 part has no inverse)"


@pytest.mark.parametrize("again", ["P2:", "R_rect:"])
def test_a_calib_key_given_twice_is_refused(training, tmp_path, again):
    path = tmp_path / "000000.txt"
    lines = (training / "calib" / "000000.txt").read_text().splitlines()
    key = "R0_rect" if again == "R_rect:" else "P2"
    first = next(i for i, line in enumerate(lines) if line.startswith(f"{key}:"))
    lines.append(lines[first].replace(f"{key}:", again))
    path.write_text("\n".join(lines))
    with pytest.raises(CalibrationError) as error:
        read_calib(path)
    assert str(error.value) == (
        f"{path}:{len(lines)}: {key}: given again (first on line {first + 1})"
    )
