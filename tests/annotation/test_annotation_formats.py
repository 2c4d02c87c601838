"""Label export and import: KITTI label_2 and ASAM OpenLABEL 1.0, on the shared KITTI frames."""

from __future__ import annotations

import json
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fusion_core.annotation.kitti_labels import (
    complete_boxes,
    occluded_fractions,
    occlusion_levels,
    read_kitti_labels,
    truncation,
    write_kitti_labels,
)
from fusion_core.annotation.labels import Label, ReviewState, labels_from_result
from fusion_core.annotation.openlabel.checks import check_openlabel
from fusion_core.annotation.openlabel.export import (
    CAMERA,
    FrameLabels,
    openlabel_document,
    write_openlabel,
)
from fusion_core.annotation.openlabel.imports import read_openlabel
from fusion_core.classes import DONTCARE, class_is
from fusion_core.cli import main
from fusion_core.errors import LabelError, OpenLabelError, OutputFileError
from fusion_core.evaluation.evaluate import evaluate_folder
from fusion_core.evaluation.rules import DIFFICULTIES, EVALUATED_CLASSES, too_hard
from fusion_core.geometry import iou_2d
from fusion_core.kitti import read_results
from fusion_core.model import Boxes3D, Frame
from fusion_core.runs import RunFolder

PROJECT_ROOT = Path(__file__).resolve().parents[2]
RUN_FRAMES = ("000008", "000010", "000016")
EXAMPLES = ("openlabel100_kitti_tracking_0003.json", "openlabel100_test_cuboids.json")


@pytest.fixture(scope="module")
def schema(shared_root) -> Path:
    return shared_root / "schemas" / "openlabel_json_schema_v1.0.0.json"


@pytest.fixture(scope="module")
def examples(shared_root) -> Path:
    return shared_root / "schemas" / "examples"


@pytest.fixture(scope="module")
def run_dir(kitti_root, models_dir, tmp_path_factory) -> Path:
    """A run folder of three shared frames: YOLOv8n-seg-320 and the clusters detector."""
    out = tmp_path_factory.mktemp("run")
    status = main(
        [
            "run",
            str(kitti_root),
            "--camera",
            f"yolo:{models_dir / 'yolov8n-seg-320-int8.onnx'}",
            "--lidar",
            "clusters",
            "--config",
            str(PROJECT_ROOT / "resources" / "configs" / "clusters.toml"),
            "--frames",
            ",".join(RUN_FRAMES),
            "--out",
            str(out),
        ]
    )
    assert status == 0
    return out


@pytest.fixture(scope="module")
def reviewed_frames(run_dir, kitti_dataset) -> list[FrameLabels]:
    """The run's fused labels with the camera masks, in every review state (the first label of
    each frame rejected)."""
    run = RunFolder(run_dir)
    states = list(ReviewState)
    frames = []
    for frame_id in RUN_FRAMES:
        frame = kitti_dataset.frame(frame_id)
        labels = labels_from_result(run.read_record(frame_id).result)
        labels = tuple(
            replace(label, state=states[(i + 3) % len(states)]) for i, label in enumerate(labels)
        )
        frames.append(FrameLabels(frame, labels, run.read(frame).camera))
    assert sum(len(item.labels) for item in frames) >= 8
    assert all(item.camera is not None and item.camera.mask is not None for item in frames)
    return frames


def gt_labels(dataset, frame_id: str) -> tuple[Label, ...]:
    return read_kitti_labels(dataset.label_path(frame_id), ReviewState.ACCEPTED)


# --- KITTI label_2 ---------------------------------------------------------------------------


def test_kitti_export_import_export_is_identical(reviewed_frames, tmp_path):
    for item in reviewed_frames:
        first = write_kitti_labels(
            tmp_path / "a" / f"{item.frame.frame_id}.txt", item.labels, item.frame, item.camera
        )
        back = read_kitti_labels(first)
        assert [label.state for label in back] == [ReviewState.ADDED] * len(back)
        second = write_kitti_labels(tmp_path / "b" / first.name, back, item.frame, item.camera)
        assert second.read_bytes() == first.read_bytes()
        lines = first.read_text().splitlines()
        exported = [label for label in item.labels if label.exported]
        assert len(lines) == len(exported) < len(item.labels)  # the rejected are left out
        assert all(len(line.split()) == 15 for line in lines)  # no score column
        assert [line.split()[0] for line in lines] == [label.class_name for label in exported]


def test_kitti_export_of_ground_truth_has_ap_100_against_itself(kitti_dataset, tmp_path):
    """Labels exported from the ground truth, read back as results, against themselves.

    The devkit's AP takes the precision at its k-th score threshold for recall k/40, and a class
    has at most one threshold per counted object: with n < 41 counted objects (Car easy and
    every Pedestrian and Cyclist difficulty on 33 frames) a perfect result scores (n − 1)/40.
    That ceiling is what must come out; 100 where n ≥ 41.
    """
    for frame_id in kitti_dataset.frame_ids:
        frame = kitti_dataset.frame(frame_id)
        write_kitti_labels(tmp_path / f"{frame_id}.txt", gt_labels(kitti_dataset, frame_id), frame)
    evaluation = evaluate_folder(tmp_path, tmp_path)
    exported = Boxes3D.concatenate([read_results(path) for path in sorted(tmp_path.glob("*.txt"))])
    full_marks = 0
    for class_name in EVALUATED_CLASSES:
        ap = evaluation.kitti_ap.of(class_name)
        for difficulty in range(len(DIFFICULTIES)):
            counted = class_is(exported.class_name, class_name) & ~too_hard(exported, difficulty)
            ceiling = 100 * min(max(int(counted.sum()) - 1, 0), 40) / 40
            full_marks += ceiling == 100
            for metric, precision in ap.by_metric():
                r40 = list(precision.r40)[difficulty]
                assert r40 == pytest.approx(ceiling), (class_name, metric)
        for criterion in evaluation.paper_metrics.criteria:
            figures = evaluation.paper_metrics.of(criterion, class_name)
            assert figures.tp > 0 and figures.fp == figures.fn == 0, (criterion, class_name)
    assert full_marks >= 2  # Car moderate and hard


def test_exported_image_fields_of_ground_truth_agree_with_kitti(kitti_dataset):
    """Our truncation, occlusion and 2D box of the shared frames' 3D labels against KITTI's.

    Truncation is KITTI's own measure (projected box area outside the image): equal up to the
    labels' two decimals and the one-pixel difference between clipping to W − 1 and W (1 % of a
    100 px box). A car is a rigid box, so its projection's box is its 2D box to a few pixels;
    a pedestrian's 3D box holds the swing of arms and legs, wider than the one pose of the tight
    2D box. Occlusion sees only labelled occluders as their boxes; KITTI's annotators saw all.
    """
    truncation_errors, iou_by_kind, levels = [], {"rigid": [], "person": []}, []
    for frame_id in kitti_dataset.frame_ids:
        frame = kitti_dataset.frame(frame_id)
        truth = kitti_dataset.labels(frame_id)
        ours = complete_boxes(gt_labels(kitti_dataset, frame_id), frame)
        regions = truth.class_name == DONTCARE
        np.testing.assert_array_equal(ours.box2d[regions], truth.box2d[regions])
        for i in np.flatnonzero(~regions):
            truncation_errors.append(abs(ours.truncated[i] - truth.truncated[i]))
            kind = "person" if truth.class_name[i] in ("Pedestrian", "Person_sitting") else "rigid"
            iou_by_kind[kind].append(iou_2d(ours.box2d[i], truth.box2d[i])[0, 0])
            levels.append((truth.occluded[i], ours.occluded[i]))
    assert len(truncation_errors) > 100
    assert max(truncation_errors) <= 0.02
    assert min(iou_by_kind["rigid"]) >= 0.9
    assert min(iou_by_kind["person"]) >= 0.4 and np.median(iou_by_kind["person"]) >= 0.6
    levels = np.array([pair for pair in levels if pair[0] != 3])  # KITTI's 3: unknown
    assert np.mean(levels[:, 0] == levels[:, 1]) >= 0.75
    assert np.mean(np.abs(levels[:, 0] - levels[:, 1]) <= 1) >= 0.95


def test_truncation_is_the_area_outside_the_image():
    extent = np.array([[-50, 0, 50, 100], [10, 10, 20, 20], [2000, 0, 2100, 50], [np.nan] * 4])
    clipped = np.clip(extent, 0, [1241, 374, 1241, 374])
    np.testing.assert_allclose(truncation(extent, clipped), [0.5, 0.0, 1.0, 1.0])


def test_box_reaching_behind_the_camera(kitti_dataset):
    frame = kitti_dataset.frame("000008")
    straddling = Boxes3D.create(["Car"], [[1.0, 1.6, 1.0]], [[1.5, 1.6, 4.0]], [np.pi / 2])
    behind = Boxes3D.create(["Car"], [[0.0, 1.6, -10.0]], [[1.5, 1.6, 4.0]], [0.0])
    labels = [
        Label(0, straddling, ReviewState.ADDED, None),
        Label(1, behind, ReviewState.ADDED, None),
    ]
    boxes = complete_boxes(labels, frame)
    assert boxes.truncated[0] > 0.5 and boxes.occluded[0] == 0
    assert np.all(np.isfinite(boxes.box2d[0]))
    assert boxes.truncated[1] == 1.0 and boxes.occluded[1] == 3 and np.isnan(boxes.box2d[1]).all()


def test_occlusion_by_masks_and_boxes():
    """A far box half behind a near one: the near box's mask covers only its own pixels, and the
    far label's own mask is never covered."""
    boxes = Boxes3D.create(
        ["Car", "Car"], [[0.0, 1.6, 10.0], [0.0, 1.6, 20.0]], [[1.5, 1.6, 4.0]] * 2, [0.0, 0.0]
    )
    box2d = np.array([[0.0, 0.0, 99.0, 99.0], [50.0, 0.0, 149.0, 99.0]])
    fraction = occluded_fractions(boxes, box2d, [None, None])
    np.testing.assert_allclose(fraction, [0.0, 0.5])
    near_mask = np.zeros((100, 200), bool)
    near_mask[:, 75:100] = True
    fraction = occluded_fractions(boxes, box2d, [near_mask, None])
    assert fraction[1] == pytest.approx(0.25)
    far_mask = np.zeros((100, 200), bool)
    far_mask[:, 50:60] = True
    fraction = occluded_fractions(boxes, box2d, [None, far_mask])
    assert fraction[1] == pytest.approx(0.4)
    np.testing.assert_array_equal(
        occlusion_levels([0.0, 0.14, 0.15, 0.49, 0.5, np.nan]), [0, 0, 1, 1, 2, 3]
    )


def test_kitti_label_of_a_class_with_a_space_is_refused(reviewed_frames, tmp_path):
    item = reviewed_frames[0]
    label = item.labels[1]
    bad = replace(label, box=replace(label.box, class_name=np.array(["Police car"])))
    with pytest.raises(OutputFileError, match=r"000008\.txt: label \d+: class 'Police car'"):
        write_kitti_labels(tmp_path / "000008.txt", [bad], item.frame)
    assert not (tmp_path / "000008.txt").exists()


def test_malformed_kitti_label_names_file_line_and_field(kitti_dataset, tmp_path):
    path = tmp_path / "000008.txt"
    lines = kitti_dataset.label_path("000008").read_text().splitlines()
    fields = lines[1].split()
    fields[9] = "1.6x"
    lines[1] = " ".join(fields)
    path.write_text("\n".join(lines))
    with pytest.raises(LabelError, match=r"000008\.txt:2: field 10 \(width\): .*'1\.6x'"):
        read_kitti_labels(path)


# --- OpenLABEL -------------------------------------------------------------------------------


def test_openlabel_export_validates_and_round_trips(reviewed_frames, schema, tmp_path):
    first = write_openlabel(tmp_path / "a.json", reviewed_frames, schema)
    imported = read_openlabel(first, schema=schema)
    assert imported.skipped == ()
    assert list(imported.frames) == list(RUN_FRAMES)
    for item in reviewed_frames:
        exported = [label for label in item.labels if label.exported]
        back = imported.frames[item.frame.frame_id]
        assert [(b.label_id, b.state, b.provenance) for b in back] == [
            (e.label_id, e.state, e.provenance) for e in exported
        ]
        for b, e in zip(back, exported, strict=True):
            assert b.class_name == e.class_name and b.box.score[0] == e.box.score[0]
            np.testing.assert_allclose(b.box.array7, e.box.array7, atol=1e-6)
    again = [
        FrameLabels(item.frame, imported.frames[item.frame.frame_id], item.camera)
        for item in reviewed_frames
    ]
    second = write_openlabel(tmp_path / "b.json", again, schema)
    assert second.read_bytes() == first.read_bytes()


def test_openlabel_cuboid_and_element_data_conventions(reviewed_frames):
    item = reviewed_frames[0]
    document = openlabel_document([item])["openlabel"]
    assert document["metadata"]["schema_version"] == "1.0.0"
    pose = np.array(document["coordinate_systems"]["velodyne"]["pose_wrt_parent"]["matrix4x4"])
    np.testing.assert_array_equal(pose.reshape(4, 4), item.frame.calib.velo_to_rect)
    intrinsics = document["streams"][CAMERA]["stream_properties"]["intrinsics_pinhole"]
    np.testing.assert_array_equal(
        np.reshape(intrinsics["camera_matrix"], (3, 4)), item.frame.calib.P2
    )
    assert (intrinsics["height_px"], intrinsics["width_px"]) == item.frame.image_shape
    label = next(label for label in item.labels if label.exported)
    box = complete_boxes(item.labels, item.frame, item.camera, decimals=6)[0]
    data = document["frames"]["8"]["objects"]["0"]["object_data"]
    (x, y, z), (h, w, length) = box.location[0], box.dimensions[0]
    assert data["cuboid"][0]["coordinate_system"] == CAMERA
    assert data["cuboid"][0]["val"] == [x, y - h / 2, z, 0.0, box.rotation_y[0], 0.0, length, h, w]
    x1, y1, x2, y2 = box.box2d[0]
    assert data["bbox"][0]["val"] == [(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1]
    values = {e["name"]: e["val"] for kind in ("num", "text", "boolean", "vec") for e in data[kind]}
    assert values["review_state"] == str(label.state)
    assert values["provenance.rule"] == str(label.provenance.rule)
    assert values["occluded"] == box.occluded[0] and values["label_id"] == label.label_id


def test_openlabel_cuboid_in_the_lidar_frame_imports_in_the_camera_frame(reviewed_frames):
    item = reviewed_frames[1]
    document = openlabel_document([item])
    objects = document["openlabel"]["frames"]["10"]["objects"]
    expected = labels_from_document(document)
    to_velo = item.frame.calib.rect_to_velo
    for entry in objects.values():
        cuboid = entry["object_data"]["cuboid"][0]
        val = np.array(cuboid["val"])
        rotation = to_velo[:3, :3] @ Rotation.from_euler("y", val[4]).as_matrix()
        centre = to_velo[:3, :3] @ val[:3] + to_velo[:3, 3]
        quaternion = Rotation.from_matrix(rotation).as_quat()  # x, y, z, w
        cuboid["coordinate_system"] = "velodyne"
        cuboid["val"] = [*centre, *quaternion, *val[6:]]
    moved = labels_from_document(document)
    assert len(moved) == len(expected) > 0
    for a, b in zip(moved, expected, strict=True):
        np.testing.assert_allclose(a.box.location, b.box.location, atol=2e-6)
        np.testing.assert_allclose(a.box.dimensions, b.box.dimensions, atol=1e-6)
        np.testing.assert_allclose(np.cos(a.box.rotation_y - b.box.rotation_y), 1.0, atol=1e-10)


def labels_from_document(document) -> tuple[Label, ...]:
    from fusion_core.annotation.openlabel.imports import labels_from_openlabel

    (labels,) = labels_from_openlabel(document, "test document").frames.values()
    return labels


def test_shared_examples_import_without_loss_of_their_cuboids(
    examples, schema, kitti_dataset, tmp_path
):
    calib = kitti_dataset.frame("000000").calib
    for name, camera in zip(EXAMPLES, ("CAM_LEFT", "vehicle-iso8855"), strict=True):
        path = examples / name
        document = json.loads(path.read_text())["openlabel"]
        first = read_openlabel(path, camera=camera, schema=schema)
        cuboids = file_cuboids(document)
        assert sum(len(labels) for labels in first.frames.values()) == sum(
            val is not None for *_, val in cuboids
        )
        assert len(first.skipped) == sum(val is None for *_, val in cuboids)
        for frame_id, _, system, val in cuboids:
            if system != camera or val is None:
                continue
            label = next(
                label
                for label in first.frames[frame_id]
                if np.allclose(label.box.location[0, [0, 2]], val[[0, 2]])
            )
            h, w, length = val[7], val[8], val[6]
            np.testing.assert_allclose(
                label.box.array7[0], [val[0], val[1] + h / 2, val[2], h, w, length, val[4]]
            )
        frames = [
            FrameLabels(stand_in_frame(frame_id, calib), labels)
            for frame_id, labels in first.frames.items()
        ]
        second = read_openlabel(write_openlabel(tmp_path / name, frames, schema))
        assert list(second.frames) == list(first.frames)
        for frame_id, labels in first.frames.items():
            again = second.frames[frame_id]
            assert [label.class_name for label in again] == [label.class_name for label in labels]
            np.testing.assert_array_equal(
                np.vstack([label.box.array7 for label in again]),
                np.vstack([label.box.array7 for label in labels]),
            )


def file_cuboids(document) -> list[tuple[str, str, str, np.ndarray | None]]:
    """(frame id, object uid, coordinate system, val) of every cuboid in a frame of the file,
    static ones once per frame."""
    frames = document.get("frames") or {"0": {}}
    cuboids = []
    for key, frame in frames.items():
        present = frame.get("objects", {})
        for uid, obj in document["objects"].items():
            data = present.get(uid, {}).get("object_data", {})
            for cuboid in data.get("cuboid") or obj.get("object_data", {}).get("cuboid", []):
                val = None if cuboid["val"] is None else np.array(cuboid["val"], float)
                cuboids.append((f"{int(key):06d}", uid, cuboid["coordinate_system"], val))
    return cuboids


def stand_in_frame(frame_id: str, calib) -> Frame:
    """A frame of the given id with a shared frame's calibration and KITTI's image size (the
    examples' own scans and images are not in the sample pack)."""
    unused = partial(pytest.fail, "the export reads neither image nor scan")
    return Frame(frame_id, calib, unused, unused, lambda: (375, 1242))


def test_openlabel_example_without_camera_needs_one_named(examples):
    with pytest.raises(OpenLabelError, match=r"test_cuboids\.json: openlabel\.streams: no camera"):
        read_openlabel(examples / EXAMPLES[1])


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda d: d["objects"].update({"car1": d["objects"].pop("0")}),
            r"openlabel\.objects: .*schema",
        ),
        (
            lambda d: d["frames"]["8"]["objects"]["0"]["object_data"]["cuboid"][0].update(
                coordinate_system="lidar_top"
            ),
            r"openlabel\.frames\.8\.objects\.0\.object_data\.cuboid\.0\.coordinate_system: "
            "'lidar_top' is not a declared coordinate system",
        ),
        (
            lambda d: d["coordinate_systems"]["velodyne"]["pose_wrt_parent"]["matrix4x4"].pop(),
            r"openlabel\.coordinate_systems\.velodyne\.pose_wrt_parent\.matrix4x4: "
            "expected 16 values, got 15",
        ),
        (
            lambda d: d.update(frame_intervals=[{"frame_start": 9, "frame_end": 8}]),
            r"openlabel\.frame_intervals\.0: expected integers frame_start ≤ frame_end",
        ),
        (
            lambda d: d["streams"][CAMERA]["stream_properties"]["intrinsics_pinhole"][
                "camera_matrix"
            ].pop(),
            r"openlabel\.streams\.image_2\.stream_properties\.intrinsics_pinhole\.camera_matrix: "
            "expected 12 values, got 11",
        ),
        (
            lambda d: d["frames"]["8"]["objects"].update({"99": {}}),
            r"openlabel\.frames\.8\.objects\.99: object not declared in openlabel\.objects",
        ),
        (
            lambda d: d["frames"]["8"]["objects"]["0"]["object_data"]["text"][0].update(val="done"),
            r"openlabel\.frames\.8\.objects\.0\.object_data\.text\[review_state\]: expected one "
            "of unreviewed, .*got 'done'",
        ),
    ],
)
def test_malformed_openlabel_names_file_and_field(reviewed_frames, schema, tmp_path, edit, message):
    document = openlabel_document([reviewed_frames[0]])
    edit(document["openlabel"])
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(document))
    with pytest.raises(OpenLabelError, match=rf"^{path}: {message}"):
        read_openlabel(path, schema=schema)


def test_openlabel_not_json_names_the_line(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"openlabel": {\n  "metadata": {"schema_version": "1.0.0"},,\n}}')
    with pytest.raises(OpenLabelError, match=r"broken\.json:2: not JSON"):
        read_openlabel(path)


def test_check_accepts_the_shared_examples(examples):
    for name in EXAMPLES:
        check_openlabel(json.loads((examples / name).read_text()), name)


# --- the export command ----------------------------------------------------------------------


def test_export_command_writes_what_eval_and_compare_read(run_dir, kitti_root, tmp_path, capsys):
    out = tmp_path / "export"
    assert main(["export", str(run_dir), "--format", "kitti", "--out", str(out)]) == 0
    run = RunFolder(run_dir)
    for frame_id in RUN_FRAMES:
        exported = read_results(out / "label_2" / f"{frame_id}.txt")
        fused = run.read_record(frame_id).result.boxes()
        assert list(exported.class_name) == list(fused.class_name)
        np.testing.assert_allclose(exported.location, fused.location, atol=0.005)
        np.testing.assert_array_equal(exported.score, 1.0)
    gt = str(kitti_root)
    assert main(["eval", str(out / "label_2"), "--gt", gt]) == 0
    assert main(["compare", str(run_dir / "fused"), str(out / "label_2"), "--gt", gt]) == 0
    assert main(["export", str(run_dir), "--format", "openlabel", "--out", str(out)]) == 0
    assert "exported" in capsys.readouterr().out
    imported = read_openlabel(out / "openlabel.json")
    assert {frame_id: len(labels) for frame_id, labels in imported.frames.items()} == {
        frame_id: len(run.read_record(frame_id).result.objects) for frame_id in RUN_FRAMES
    }


def test_export_command_without_a_dataset(run_dir, tmp_path, capsys):
    run_copy = tmp_path / "run"
    for name in ("fused", "frames"):
        (run_copy / name).mkdir(parents=True)
        for path in (run_dir / name).iterdir():
            (run_copy / name / path.name).write_bytes(path.read_bytes())
    assert main(["export", str(run_copy), "--format", "kitti", "--out", str(tmp_path / "x")]) == 2
    assert "run.json: names no dataset; give the run's dataset" in capsys.readouterr().err
