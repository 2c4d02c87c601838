"""COCO-style JSON camera detections: round trips, the file2d source, RLE against pycocotools."""

from __future__ import annotations

import json

import numpy as np
import pytest
from pycocotools import mask as coco_mask

from fusion_core.errors import InputFileError
from fusion_core.model import Detections2D
from fusion_core.sources import camera_source
from fusion_core.sources.coco_json import (
    CocoJsonSource,
    detections_path,
    read_detections,
    rle_decode,
    rle_encode,
    rle_from_string,
    rle_to_string,
    write_detections,
)
from fusion_core.sources.yolo_seg import YoloSegConfig, YoloSegSource


@pytest.fixture(scope="module")
def detections134(models_dir, frame134):
    """Real detections with masks, cyclists (source class person+bicycle) among them."""
    source = YoloSegSource(models_dir / "yolov8n-seg-640.onnx", YoloSegConfig(tiles=True))
    detections = source(frame134)
    assert {"Car", "Pedestrian", "Cyclist"} <= set(detections.class_name)
    return detections


def assert_same(read: Detections2D, written: Detections2D):
    np.testing.assert_array_equal(read.class_name, written.class_name)
    np.testing.assert_array_equal(read.source_class, written.source_class)
    np.testing.assert_array_equal(read.score, written.score)  # exact: JSON keeps float64 repr
    np.testing.assert_allclose(read.xyxy, written.xyxy, rtol=0, atol=1e-9)
    if written.mask is None:
        assert read.mask is None
    else:
        np.testing.assert_array_equal(read.mask, written.mask)


def test_round_trip_preserves_masks_scores_and_classes(tmp_path, detections134, frame134):
    path = write_detections(tmp_path / "000134.json", detections134, frame134.image_shape)
    assert [p.name for p in tmp_path.iterdir()] == ["000134.json"]  # no temp file left
    assert_same(read_detections(path), detections134)
    data = json.loads(path.read_text())
    height, width = frame134.image_shape
    assert data["images"] == [
        {"id": 134, "file_name": "000134.png", "height": height, "width": width}
    ]
    names = {c["id"]: c["name"] for c in data["categories"]}
    first = data["annotations"][0]
    assert names[first["category_id"]] == detections134.class_name[0]
    x1, y1, x2, y2 = detections134.xyxy[0]
    np.testing.assert_allclose(first["bbox"], [x1, y1, x2 - x1, y2 - y1])
    assert first["area"] == detections134.mask[0].sum()


@pytest.mark.filterwarnings("ignore:__array__ implementation:DeprecationWarning")  # pycocotools
def test_masks_are_pycocotools_rles(tmp_path, detections134, frame134):
    path = write_detections(tmp_path / "000134.json", detections134, frame134.image_shape)
    annotations = json.loads(path.read_text())["annotations"]
    reference = coco_mask.encode(
        np.asfortranarray(np.moveaxis(detections134.mask, 0, -1).astype(np.uint8))
    )
    assert [a["segmentation"]["counts"] for a in annotations] == [
        r["counts"].decode() for r in reference
    ]
    decoded = coco_mask.decode(
        [{**a["segmentation"], "counts": a["segmentation"]["counts"].encode()} for a in annotations]
    )
    np.testing.assert_array_equal(np.moveaxis(decoded, -1, 0).astype(bool), detections134.mask)


def test_rle_codec_matches_pycocotools_on_random_masks():
    rng = np.random.default_rng(7)
    for _ in range(200):
        height, width = rng.integers(1, 50, 2)
        mask = rng.random((height, width)) < rng.random()
        reference = coco_mask.encode(np.asfortranarray(mask.astype(np.uint8)))["counts"].decode()
        counts = rle_encode(mask)
        assert counts.sum() == height * width
        assert rle_to_string(counts) == reference
        np.testing.assert_array_equal(rle_from_string(reference), counts)
        np.testing.assert_array_equal(rle_decode(counts, (height, width)), mask)


def test_uncompressed_rle_is_read(tmp_path):
    mask = np.zeros((4, 5), bool)
    mask[1:3, 1:4] = True  # column-major runs: 5 zeros, 2 ones, 2 zeros, 2 ones, 2 zeros, ...
    data = coco_file({"size": [4, 5], "counts": [5, 2, 2, 2, 2, 2, 5]})
    path = tmp_path / "000001.json"
    path.write_text(json.dumps(data))
    detections = read_detections(path)
    np.testing.assert_array_equal(detections.mask[0], mask)
    assert list(detections.source_class) == ["Car"]  # no source_class: the category


def test_box_only_detections_round_trip(tmp_path):
    boxes = Detections2D(
        np.array(["Car", "Van"]), np.array([0.9, 0.125]), np.array([[1.5, 2, 30, 40], [5, 6, 7, 8]])
    )
    path = write_detections(tmp_path / "x" / "000007.json", boxes, (375, 1242))
    assert_same(read_detections(path, (375, 1242)), boxes)
    empty = write_detections(tmp_path / "000008.json", Detections2D.empty((375, 1242)), (375, 1242))
    assert read_detections(empty).mask.shape == (0, 375, 1242)


def test_file2d_source_reads_the_frame_file(tmp_path, detections134, frame134):
    write_detections(detections_path(tmp_path, "000134"), detections134, frame134.image_shape)
    source = camera_source(f"file2d:{tmp_path}")
    assert isinstance(source, CocoJsonSource)
    assert_same(source(frame134), detections134)


def test_file2d_source_errors_name_the_file(tmp_path, kitti_root, frame134):
    with pytest.raises(
        InputFileError, match=r"000134\.json: no camera detections for frame 000134"
    ):
        camera_source(f"file2d:{tmp_path}")(frame134)
    with pytest.raises(InputFileError, match=r"nowhere: no such folder"):
        camera_source(f"file2d:{tmp_path / 'nowhere'}")
    write_detections(tmp_path / "000134.json", Detections2D.empty(), (375, 1242))
    with pytest.raises(
        InputFileError, match=r"images\[0\]: image is 375x1242, the frame's is 370x1224"
    ):
        camera_source(f"file2d:{tmp_path}")(frame134)


def coco_file(segmentation, **annotation):
    return {
        "images": [{"id": 1, "height": 4, "width": 5}],
        "categories": [{"id": 1, "name": "Car"}],
        "annotations": [
            {
                "id": 1,
                "category_id": 1,
                "bbox": [1, 1, 3, 2],
                "score": 0.5,
                "segmentation": segmentation,
                **annotation,
            }
        ],
    }


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", r"bad\.json:1: not JSON"),
        (json.dumps({"images": []}), r"images: expected exactly one image, found 0"),
        (
            json.dumps(coco_file({"size": [4, 5], "counts": "0"})),
            r"segmentation\.counts: runs .* add up to the image's 20 pixels, got 0",
        ),
        (
            json.dumps(coco_file({"size": [4, 5], "counts": "5a"})),
            r"segmentation\.counts: compressed RLE ends inside a run",
        ),
        (
            json.dumps(coco_file({"size": [4, 5], "counts": "5~"})),
            r"outside the compressed RLE alphabet",
        ),
        (
            json.dumps(coco_file({"size": [5, 4], "counts": [20]})),
            r"segmentation\.size: expected \[4, 5\]",
        ),
        (
            json.dumps(coco_file({"size": [4, 5], "counts": [20]}, bbox=[1, 2])),
            r"annotations\[0\]\.bbox: expected \[x, y, width, height\]",
        ),
        (
            json.dumps(coco_file({"size": [4, 5], "counts": [20]}, category_id=3)),
            r"category_id: 3 is not in categories",
        ),
        (
            json.dumps(coco_file({"size": [4, 5], "counts": [20]}, score="high")),
            r"annotations\[0\]\.score: expected number, got str",
        ),
    ],
)
def test_malformed_files_raise_errors_naming_file_and_field(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(InputFileError, match=message):
        read_detections(path)
