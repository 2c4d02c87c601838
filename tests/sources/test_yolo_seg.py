"""YOLOv8-seg on ONNX Runtime: the shared KITTI frames, constructed models, bad model files."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from fusion_core.errors import ModelFileError
from fusion_core.geometry import iou_2d
from fusion_core.model import Frame
from fusion_core.sources import camera_source
from fusion_core.sources.yolo_seg import ClassMapping, YoloSegConfig, YoloSegSource

#: one worker runs them all, so that the 33 frames are segmented once (xdist makes a module
#: fixture in each worker that runs a test of the module)
pytestmark = pytest.mark.xdist_group("yolo-seg")

KITTI_IOU = 0.5  # KITTI's 2D overlap for a pedestrian or cyclist (and our car criterion)
NEAR_M = 30.0


def mask_boxes(masks: np.ndarray) -> np.ndarray:
    """(N, 4) xyxy pixel bounding boxes of (N, H, W) masks (zeros for empty masks)."""
    columns, rows = masks.any(axis=1), masks.any(axis=2)
    boxes = np.zeros((len(masks), 4))
    for k, (c, r) in enumerate(zip(columns, rows, strict=True)):
        if c.any():
            boxes[k] = [
                c.argmax(),
                r.argmax(),
                len(c) - c[::-1].argmax(),
                len(r) - r[::-1].argmax(),
            ]
    return boxes


def matched_labels(label_boxes: np.ndarray, detection_boxes: np.ndarray) -> int:
    """How many labels a one-to-one greedy matching at IoU ≥ KITTI_IOU pairs with detections."""
    iou = iou_2d(label_boxes, detection_boxes)
    matched = 0
    while iou.size and iou.max() >= KITTI_IOU:
        i, j = np.unravel_index(iou.argmax(), iou.shape)
        iou[i, :] = 0
        iou[:, j] = 0
        matched += 1
    return matched


@pytest.fixture(scope="module")
def yolo640(models_dir):
    return YoloSegSource(models_dir / "yolov8n-seg-640.onnx")


@pytest.fixture(scope="module")
def shared_frame_results(kitti_dataset, yolo640):
    """Per shared frame: (labels, detections without masks, the masks' bounding boxes)."""
    results = []
    for frame in kitti_dataset:
        detections = yolo640(frame)
        assert detections.mask.shape == (len(detections), *frame.image_shape)
        boxes = mask_boxes(detections.mask)
        labels = kitti_dataset.labels(frame.frame_id)
        results.append((labels, replace(detections, mask=None), boxes))
    return results


def test_near_unoccluded_cars_get_masks_matching_their_label_box(shared_frame_results):
    found = total = 0
    for labels, detections, boxes in shared_frame_results:
        cars = (
            (labels.class_name == "Car")
            & (labels.occluded == 0)
            & (labels.truncated == 0)
            & (labels.location[:, 2] < NEAR_M)
        )
        iou = iou_2d(labels.box2d[cars], boxes[detections.class_name == "Car"])
        found += int((iou >= KITTI_IOU).any(axis=1).sum()) if iou.size else 0
        total += int(cars.sum())
    assert total >= 15  # the criterion selects a real population on the 33 frames
    assert found / total >= 0.9, f"{found}/{total} cars"


def test_detections_are_kitti_classes_with_masks_inside_their_boxes(shared_frame_results):
    all_boxes = np.concatenate([boxes for _, _, boxes in shared_frame_results])
    assert (all_boxes[:, 2] > 0).mean() > 0.9  # nearly every detection has mask pixels
    for _, detections, boxes in shared_frame_results:
        assert set(detections.class_name) <= {"Car", "Pedestrian", "Cyclist"}
        assert np.all(np.diff(detections.score) <= 0)
        assert np.all((detections.score >= 0.25) & (detections.score <= 1))
        nonempty = boxes[:, 2] > 0
        inside = (boxes[:, :2] >= np.floor(detections.xyxy[:, :2]) - 1) & (
            boxes[:, 2:] <= np.ceil(detections.xyxy[:, 2:]) + 1
        )
        assert inside[nonempty].all()
        coco = {"Car": {"car"}, "Pedestrian": {"person"}, "Cyclist": {"person+bicycle"}}
        for kitti, source in zip(detections.class_name, detections.source_class, strict=True):
            assert source in coco[kitti]


def test_000134_unoccluded_pedestrians_and_cyclists_found_with_tiles(
    models_dir, frame134, labels134
):
    frame, labels = frame134, labels134
    source = YoloSegSource(models_dir / "yolov8n-seg-640.onnx", YoloSegConfig(tiles=True))
    detections = source(frame)
    pedestrians = (labels.class_name == "Pedestrian") & (labels.occluded == 0)
    assert pedestrians.sum() == 4
    found = matched_labels(
        labels.box2d[pedestrians], detections.xyxy[detections.class_name == "Pedestrian"]
    )
    assert found == pedestrians.sum()
    cyclists = detections.class_name == "Cyclist"
    found = matched_labels(labels.box2d[labels.class_name == "Cyclist"], detections.xyxy[cyclists])
    assert found >= 1
    assert set(detections.source_class[cyclists]) == {"person+bicycle"}
    for k in np.flatnonzero(cyclists):  # the union of rider and bicycle: wider than a rider
        assert detections.mask[k].any(axis=0).sum() > 0.6 * (
            detections.xyxy[k, 2] - detections.xyxy[k, 0]
        )


def test_tiles_find_more_pedestrians_with_the_320_model(models_dir, frame134, labels134):
    frame, labels = frame134, labels134
    pedestrians = labels.box2d[labels.class_name == "Pedestrian"]
    counts = []
    for tiles in (False, True):
        source = YoloSegSource(models_dir / "yolov8n-seg-320-int8.onnx", YoloSegConfig(tiles=tiles))
        detections = source(frame)
        counts.append(
            matched_labels(pedestrians, detections.xyxy[detections.class_name == "Pedestrian"])
        )
    assert counts[1] > counts[0], counts


def test_spec_builds_the_source_from_model_metadata(models_dir):
    source = camera_source(f"yolo:{models_dir / 'yolov8n-seg-320-int8.onnx'}")
    assert isinstance(source, YoloSegSource)
    assert source.input_size == (320, 320)
    assert len(source.class_names) == 80
    assert source.class_names[:3] == ["person", "bicycle", "car"]


# constructed models ---------------------------------------------------------------------------

NAMES = "{0: 'person', 1: 'bicycle', 2: 'car'}"


def constant_model(path, anchors, protos, size=64, names=NAMES, outputs=("output0", "output1")):
    """An ONNX model in the Ultralytics layout that outputs fixed tensors whatever the image.

    ``anchors``: rows (cx, cy, w, h, *class scores, *mask coefficients) in input pixels;
    ``protos``: (nm, h, w) mask prototypes.
    """
    out0 = np.asarray(anchors, np.float32).T[None]
    out1 = np.asarray(protos, np.float32)[None]
    nodes = [
        helper.make_node("Constant", [], [outputs[0]], value=numpy_helper.from_array(out0)),
        helper.make_node("Constant", [], [outputs[1]], value=numpy_helper.from_array(out1)),
    ]
    graph = helper.make_graph(
        nodes,
        "constant",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [
            helper.make_tensor_value_info(outputs[0], TensorProto.FLOAT, list(out0.shape)),
            helper.make_tensor_value_info(outputs[1], TensorProto.FLOAT, list(out1.shape)),
        ],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, {"names": names, "imgsz": f"[{size}, {size}]"})
    onnx.save(model, path)
    return path


def anchor(cx, cy, w, h, class_id, score, coeffs, nc=3):
    scores = np.zeros(nc)
    scores[class_id] = score
    return [cx, cy, w, h, *scores, *coeffs]


def blank_frame(height=100, width=200):
    image = np.zeros((height, width, 3), np.uint8)
    return Frame.from_arrays("000000", None, image, np.zeros((0, 4), np.float32))


def test_boxes_and_masks_are_unletterboxed_into_image_pixels(tmp_path):
    # 200×100 image into 64×64: scale 0.32, 64×32 content padded by 16 rows above.
    protos = np.full((2, 16, 16), -10.0)
    protos[0, :, :8] = 10.0  # channel 0: the left half of the input
    protos[1] = 10.0  # channel 1: everywhere
    path = constant_model(
        tmp_path / "m.onnx",
        [anchor(32, 32, 32, 16, 2, 0.9, [0, 1]), anchor(32, 32, 32, 16, 0, 0.8, [1, 0])],
        protos,
        names=NAMES,
    )
    source = YoloSegSource(path, YoloSegConfig(nms_iou=0.99))
    detections = source(blank_frame())
    assert list(detections.class_name) == ["Car", "Pedestrian"]
    np.testing.assert_allclose(detections.xyxy, [[50, 25, 150, 75]] * 2)
    expected = np.zeros((2, 100, 200), bool)
    expected[0, 25:75, 50:150] = True  # the whole box
    expected[1, 25:75, 50:100] = True  # the box left of input x = 32, image u = 100
    np.testing.assert_array_equal(detections.mask, expected)


def test_rider_and_bicycle_merge_into_one_cyclist(tmp_path):
    protos = np.full((1, 16, 16), 10.0)
    rider = anchor(32, 28, 8, 24, 0, 0.6, [1])  # input y 16..40: lower half 28..40
    bicycle = anchor(32, 36, 16, 12, 1, 0.15, [1])  # input y 30..42, wider than the rider
    walker = anchor(12, 28, 8, 24, 0, 0.7, [1])  # far from any bicycle
    path = constant_model(tmp_path / "m.onnx", [rider, bicycle, walker], protos)
    detections = YoloSegSource(path)(
        Frame.from_arrays("0", None, np.zeros((64, 64, 3), np.uint8), None)
    )
    assert list(detections.class_name) == ["Pedestrian", "Cyclist"]
    assert list(detections.source_class) == ["person", "person+bicycle"]
    np.testing.assert_allclose(detections.score, [0.7, 0.6])
    np.testing.assert_allclose(detections.xyxy[1], [24, 16, 40, 42])
    assert detections.mask[1].sum() == 8 * 24 + 16 * 12 - 8 * 10  # rider ∪ bicycle box
    # a lone bicycle is no KITTI object; nor is the rider without the merge's two-wheeler
    path = constant_model(tmp_path / "b.onnx", [bicycle], protos)
    assert len(YoloSegSource(path).detect(np.zeros((64, 64, 3), np.uint8))) == 0


def test_scores_below_threshold_and_unmapped_classes_are_dropped(tmp_path):
    protos = np.full((1, 16, 16), 10.0)
    anchors = [anchor(32, 32, 8, 8, 2, 0.2, [1]), anchor(10, 10, 8, 8, 1, 0.9, [1])]
    path = constant_model(tmp_path / "m.onnx", anchors, protos)
    assert len(YoloSegSource(path).detect(np.zeros((64, 64, 3), np.uint8))) == 0
    kept = YoloSegSource(path, YoloSegConfig(score_threshold=0.1))
    assert list(kept.detect(np.zeros((64, 64, 3), np.uint8)).class_name) == ["Car"]


def test_truck_and_motorcycle_mappings_are_opt_in(tmp_path):
    names = "{0: 'person', 1: 'motorcycle', 2: 'truck'}"  # classes found by name, not index
    protos = np.full((1, 16, 16), 10.0)
    rider = anchor(32, 28, 8, 24, 0, 0.6, [1])
    motorcycle = anchor(32, 36, 16, 12, 1, 0.5, [1])
    truck = anchor(10, 10, 12, 12, 2, 0.8, [1])
    path = constant_model(tmp_path / "m.onnx", [rider, motorcycle, truck], protos, names=names)
    image = np.zeros((64, 64, 3), np.uint8)
    default = YoloSegSource(path).detect(image)
    assert list(default.source_class) == ["person"]
    mapping = ClassMapping(truck="Car", motorcycle_riders_as_cyclists=True)
    opted = YoloSegSource(path, YoloSegConfig(classes=mapping)).detect(image)
    assert list(zip(opted.class_name, opted.source_class, strict=True)) == [
        ("Car", "truck"),
        ("Cyclist", "person+motorcycle"),
    ]


def test_source_pickles_as_path_and_config(tmp_path):
    path = constant_model(
        tmp_path / "m.onnx", [anchor(32, 32, 8, 8, 2, 0.9, [1])], np.ones((1, 16, 16))
    )
    source = YoloSegSource(path, YoloSegConfig(score_threshold=0.3))
    clone = pickle.loads(pickle.dumps(source))
    assert clone.config == source.config and clone.model_path == source.model_path
    image = np.zeros((64, 64, 3), np.uint8)
    np.testing.assert_array_equal(clone.detect(image).xyxy, source.detect(image).xyxy)


# bad model files ------------------------------------------------------------------------------


def test_text_file_is_not_a_model(tmp_path):
    path = tmp_path / "model.onnx"
    path.write_text("not a model\n")
    with pytest.raises(ModelFileError, match=r"model\.onnx.*not a loadable ONNX.*output0.*output1"):
        YoloSegSource(path)


def test_missing_model_file(tmp_path):
    with pytest.raises(ModelFileError, match=r"missing\.onnx.*no such model file.*output0"):
        camera_source(f"yolo:{tmp_path / 'missing.onnx'}")


def test_onnx_with_other_outputs_is_rejected(tmp_path):
    path = constant_model(
        tmp_path / "detector.onnx",
        [anchor(32, 32, 8, 8, 2, 0.9, [1])],
        np.ones((1, 16, 16)),
        outputs=("boxes", "scores"),
    )
    with pytest.raises(
        ModelFileError,
        match=r"detector\.onnx: outputs .*'boxes'.*expected .*'output0' \[1, 4 \+ nc \+ nm, N\]",
    ):
        YoloSegSource(path)


def test_onnx_whose_channels_disagree_with_its_names_is_rejected(tmp_path):
    path = constant_model(
        tmp_path / "m.onnx", [anchor(32, 32, 8, 8, 2, 0.9, [1, 0])], np.ones((1, 16, 16))
    )
    with pytest.raises(ModelFileError, match=r"output0 has 9 channels, not 4 \+ 3 classes \+ 1"):
        YoloSegSource(path)


def test_onnx_without_metadata_is_rejected(tmp_path):
    path = constant_model(
        tmp_path / "m.onnx", [anchor(32, 32, 8, 8, 2, 0.9, [1])], np.ones((1, 16, 16))
    )
    model = onnx.load(path)
    del model.metadata_props[:]
    onnx.save(model, path)
    with pytest.raises(ModelFileError, match=r"metadata 'names'/'imgsz' missing"):
        YoloSegSource(path)
