"""Impossible boxes are refused where they enter, by one definition (fusion_core.box_ranges):
corrections, review files, KITTI label files and OpenLABEL imports, each error naming the
file, the line or object, and the field."""

from __future__ import annotations

import copy
import json
import math
import shutil
from pathlib import Path

import pytest

from fusion_core.annotation import operations as ops
from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.annotation.openlabel.export import FrameLabels, openlabel_document
from fusion_core.annotation.openlabel.imports import labels_from_openlabel
from fusion_core.annotation.review_file import read_review, review_path
from fusion_core.cli import main
from fusion_core.errors import LabelError, OpenLabelError, OperationError, ReviewFileError
from fusion_core.kitti import read_label, read_results

FAR = 1e308


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: ops.SetBox(0, location=(FAR, 1.6, 5.0)), r"location\[0\] \(x\)"),
        (lambda: ops.SetBox(0, location=(1.0, 1.6, -400.0)), r"location\[2\] \(z\)"),
        (lambda: ops.SetBox(0, dimensions=(FAR,) * 3), r"dimensions\[0\] \(height\)"),
        (lambda: ops.SetBox(0, dimensions=(1.5, 1.6, 60.0)), r"dimensions\[2\] \(length\)"),
        (lambda: ops.SetBox(0, rotation_y=1e6), r"rotation_y"),
        (lambda: ops.AddBox("Car", (3.0, 1.6, 10.0), (1.5, -1.6, 4.0), 0.0), r"\(width\)"),
    ],
)
def test_a_correction_out_of_the_scene_is_refused(make, field):
    with pytest.raises(OperationError, match=f"{field}: expected a number in"):
        make()


def test_a_script_far_out_of_the_scene_changes_nothing(run_copy, tmp_path, capsys):
    script = tmp_path / "far.json"
    operation = {"frame_id": "000008", "op": "set_box", "args": {"label_id": 0}}
    operation["args"]["location"] = [FAR, 1.6, 5]
    script.write_text(json.dumps({"operations": [operation]}))
    assert main(["apply", str(run_copy), str(script)]) == 2
    error = capsys.readouterr().err
    assert "operations[0]: set_box: location[0] (x): expected a number in [-300, 300] m" in error
    assert not review_path(run_copy, "000008").exists()


def _reviewed(run_root: Path, tmp_path: Path) -> Path:
    """The review file of frame 000008 after one accept."""
    script = tmp_path / "accept.json"
    script.write_text(
        '{"operations": [{"frame_id": "000008", "op": "accept", "args": {"label_id": 0}}]}'
    )
    assert main(["apply", str(run_root), str(script)]) == 0
    return review_path(run_root, "000008")


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("location", [None, None, None], r"box\.location\[0\] \(x\): expected a number .* got nan"),
        ("location", [FAR, 1.6, 5.0], r"box\.location\[0\] \(x\)"),
        ("dimensions", [1.5, 0.0, 4.0], r"box\.dimensions\[1\] \(width\)"),
        ("class_name", 5, r"box\.class_name: expected a class name \(one word\), got 5"),
        ("class_name", "two words", r"box\.class_name"),
        ("score", None, r"box\.score"),
        ("occluded", 9, r"box\.occluded: expected an integer in \[0, 3\] or -1"),
    ],
)
def test_a_review_file_is_held_to_the_rules_of_the_operations(
    run_copy, tmp_path, capsys, key, value, field
):
    path = _reviewed(run_copy, tmp_path)
    data = json.loads(path.read_text())
    data["labels"][0]["box"][key] = value
    path.write_text(json.dumps(data))
    with pytest.raises(ReviewFileError, match=rf"000008\.json: labels\[0\]: {field}"):
        read_review(path)
    capsys.readouterr()
    assert main(["export", str(run_copy), "--format", "kitti", "--out", str(tmp_path / "x")]) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert last.startswith("fusion-review: error: ") and "labels[0]: box." in last


GOOD_LINE = "Car 0.00 0 -1.58 587.01 173.33 614.12 200.12 1.65 1.67 3.64 -0.65 1.71 46.70 -1.59"


@pytest.mark.parametrize(
    ("column", "text", "field"),
    [
        (8, "-1.50", "field 9 (height): expected a number in (0, 50] m"),
        (2, "7", "field 3 (occluded): expected an integer in [0, 3] or -1"),
        (1, "5.0", "field 2 (truncated): expected a number in [0, 2] or -1"),
        (13, "1e308", "field 14 (z): expected a number in [-300, 300] m"),
        (14, "40", "field 15 (rotation_y)"),
    ],
)
def test_an_impossible_kitti_label_is_refused_with_its_line_and_field(
    tmp_path, column, text, field
):
    parts = GOOD_LINE.split()
    parts[column] = text
    path = tmp_path / "000008.txt"
    path.write_text(f"{GOOD_LINE}\n{' '.join(parts)}\n")
    for reader in (read_label, read_results):
        with pytest.raises(LabelError, match=rf"000008\.txt:2: {_escaped(field)}"):
            reader(path)


def test_dont_care_regions_and_detector_unknowns_still_read(tmp_path):
    path = tmp_path / "000008.txt"
    dont_care = "DontCare -1 -1 -10 503.89 169.71 590.61 190.13 -1 -1 -1 -1000 -1000 -1000 -10"
    detection = GOOD_LINE.replace("Car 0.00 0 -1.58", "Car -1 -1 -10") + " 12.5"
    path.write_text(f"{dont_care}\n{detection}\n")
    assert len(read_label(path)) == 2


def test_effort_with_an_impossible_ground_truth_names_its_file_line_and_field(
    review_run, kitti_root, tmp_path, capsys
):
    gt = tmp_path / "label_2"
    shutil.copytree(kitti_root / "training" / "label_2", gt)
    lines = (gt / "000010.txt").read_text().splitlines()
    parts = lines[1].split()
    parts[8] = "-1.50"
    lines[1] = " ".join(parts)
    (gt / "000010.txt").write_text("\n".join(lines) + "\n")
    assert main(["effort", str(review_run), "--gt", str(gt)]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert error[-1].endswith(
        f"{gt / '000010.txt'}:2: field 9 (height): expected a number in (0, 50] m, got -1.5"
    )


def _escaped(text: str) -> str:
    return "".join(f"\\{c}" if c in "()[]." else c for c in text)


@pytest.fixture(scope="module")
def document134(reduced_dataset):
    """The OpenLABEL export of frame 000134's ground truth (17 labels)."""
    boxes = reduced_dataset.labels("000134")
    labels = tuple(Label(i, boxes[i], ReviewState.ADDED, None) for i in range(len(boxes)))
    return openlabel_document([FrameLabels(reduced_dataset.frame("000134"), labels)])


OBJECT = "openlabel.frames.134.objects.0.object_data"


def _num(name: str, value):
    def change(data):
        (item,) = [n for n in data["num"] if n["name"] == name]
        item["val"] = value

    return change


def _size(index: int, value: float):
    def change(data):
        data["cuboid"][0]["val"][6 + index] = value

    return change


def _drop_val(data):
    del data["num"][1]["val"]


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (_size(1, -1.5), f"{OBJECT}.cuboid.0: height (in the camera's rect frame): expected a"),
        (_size(0, 0.0), f"{OBJECT}.cuboid.0: length"),
        (_num("score", math.nan), f"{OBJECT}.num[score]: expected a number in [-1000, 1000]"),
        (_num("score", -1e9), f"{OBJECT}.num[score]"),
        (_num("truncated", 7), f"{OBJECT}.num[truncated]: expected a number in [0, 2] or -1"),
        (_num("occluded", 99), f"{OBJECT}.num[occluded]: expected an integer in [0, 3] or -1"),
        (_num("label_id", 1e20), f"{OBJECT}.num[label_id]: expected an integer in [0, 2147483647]"),
        (_drop_val, f"{OBJECT}.num.1: 'score' has no val"),
    ],
)
def test_an_impossible_openlabel_label_is_refused_naming_its_object_and_field(
    document134, change, where
):
    document = copy.deepcopy(document134)
    change(document["openlabel"]["frames"]["134"]["objects"]["0"]["object_data"])
    with pytest.raises(OpenLabelError, match=rf"^in\.json: {_escaped(where)}"):
        labels_from_openlabel(document, "in.json")


def test_an_openlabel_object_of_no_class_is_refused(document134):
    document = copy.deepcopy(document134)
    document["openlabel"]["objects"]["0"]["type"] = 5
    with pytest.raises(OpenLabelError, match=r"openlabel\.objects\.0\.type: expected a class"):
        labels_from_openlabel(document, "in.json")


def test_a_singular_openlabel_pose_is_refused(document134):
    document = copy.deepcopy(document134)
    pose = document["openlabel"]["coordinate_systems"]["velodyne"]["pose_wrt_parent"]
    pose["matrix4x4"][:12] = [1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0]
    field = "openlabel.coordinate_systems.velodyne.pose_wrt_parent.matrix4x4"
    with pytest.raises(OpenLabelError, match=rf"{_escaped(field)}: singular"):
        labels_from_openlabel(document, "in.json")
