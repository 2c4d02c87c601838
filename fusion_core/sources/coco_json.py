"""Camera detections as COCO-style JSON with RLE masks, one file per frame: the ``file2d`` source.

A file ``DIR/NNNNNN.json`` holds one frame's :class:`~fusion_core.model.Detections2D`::

    {"info": {"frame_id": "000134", ...},
     "images": [{"id": 134, "file_name": "000134.png", "height": 375, "width": 1242}],
     "categories": [{"id": 1, "name": "Car"}, {"id": 2, "name": "Pedestrian"}, ...],
     "annotations": [{"id": 1, "image_id": 134, "category_id": 1, "bbox": [x, y, w, h],
                      "area": 11869, "iscrowd": 0, "score": 0.79, "source_class": "car",
                      "segmentation": {"size": [375, 1242], "counts": "..."}}, ...]}

``bbox`` is COCO's (x, y, width, height) in image_2 pixels, the category is the KITTI class and
``source_class`` the detector's own. Masks are COCO run-length encodings: runs of 0s and 1s in
column-major pixel order, starting with 0s; written in COCO's compressed string form, read in it or
uncompressed (``counts`` a list of run lengths). The codec is our own, vectorised, and checks what
it reads (pycocotools decodes a malformed string into garbage without a word); the tests check it
against pycocotools. Box-only detections have no ``segmentation``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from fusion_core.errors import ConfigError, InputFileError
from fusion_core.io_utils import atomic_write_text
from fusion_core.model import KITTI_CLASSES, Detections2D, Frame


def detections_path(directory: str | Path, frame_id: str) -> Path:
    """Where the detections of ``frame_id`` live in a ``file2d`` folder."""
    return Path(directory) / f"{frame_id}.json"


def detections_to_coco(
    detections: Detections2D, image_shape: tuple[int, int], frame_id: str
) -> dict[str, Any]:
    """The COCO-style dict of one frame's detections; ``image_shape`` is (height, width)."""
    height, width = image_shape
    image_id = int(frame_id) if frame_id.isdigit() else 0
    names = list(KITTI_CLASSES) + sorted(set(map(str, detections.class_name)) - set(KITTI_CLASSES))
    category_id = {name: i + 1 for i, name in enumerate(names)}
    masks = detections.mask
    annotations = []
    for k in range(len(detections)):
        x1, y1, x2, y2 = (float(v) for v in detections.xyxy[k])
        annotation = {
            "id": k + 1,
            "image_id": image_id,
            "category_id": category_id[str(detections.class_name[k])],
            "bbox": [x1, y1, x2 - x1, y2 - y1],
            "area": (x2 - x1) * (y2 - y1) if masks is None else int(masks[k].sum()),
            "iscrowd": 0,
            "score": float(detections.score[k]),
            "source_class": str(detections.source_class[k]),
        }
        if masks is not None:
            annotation["segmentation"] = {
                "size": [height, width],
                "counts": rle_to_string(rle_encode(masks[k])),
            }
        annotations.append(annotation)
    return {
        "info": {"description": "fusion-review camera detections", "frame_id": frame_id},
        "images": [
            {"id": image_id, "file_name": f"{frame_id}.png", "height": height, "width": width}
        ],
        "categories": [{"id": i, "name": name} for name, i in category_id.items()],
        "annotations": annotations,
    }


def write_detections(
    path: str | Path,
    detections: Detections2D,
    image_shape: tuple[int, int],
    frame_id: str | None = None,
) -> Path:
    """Write one frame's detections as COCO JSON, atomically; ``frame_id`` defaults to the stem."""
    path = Path(path)
    data = detections_to_coco(detections, image_shape, frame_id or path.stem)
    return atomic_write_text(path, json.dumps(data, separators=(",", ":")) + "\n")


def read_detections(path: str | Path, image_shape: tuple[int, int] | None = None) -> Detections2D:
    """Read one frame's detections; masks (N, H, W) bool, or None if no annotation has one.

    ``image_shape`` (height, width), when given, must be the file's image size.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputFileError(path, "no such camera detections file") from None
    except json.JSONDecodeError as error:
        raise InputFileError(path, f"not JSON: {error.msg}", line=error.lineno) from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputFileError(path, f"unreadable: {error}") from None
    return detections_from_coco(data, path, image_shape)


def detections_from_coco(
    data: Any, path: Path, image_shape: tuple[int, int] | None = None
) -> Detections2D:
    """Detections from a COCO-style dict read from ``path`` (named in errors)."""
    reader = _Reader(path)
    images = reader.field(data, "images", list)
    if len(images) != 1:
        reader.fail("images", f"expected exactly one image, found {len(images)}")
    height = reader.field(images[0], "height", int, "images[0]")
    width = reader.field(images[0], "width", int, "images[0]")
    if image_shape is not None and tuple(image_shape) != (height, width):
        reader.fail(
            "images[0]",
            f"image is {height}x{width}, the frame's is "
            f"{image_shape[0]}x{image_shape[1]} (height x width)",
        )
    names = {}
    for i, category in enumerate(reader.field(data, "categories", list)):
        names[reader.field(category, "id", int, f"categories[{i}]")] = reader.field(
            category, "name", str, f"categories[{i}]"
        )
    rows = [
        reader.annotation(a, i, names, (height, width))
        for i, a in enumerate(reader.field(data, "annotations", list))
    ]
    if not rows:
        return Detections2D.empty((height, width))
    with_mask = [row[4] is not None for row in rows]
    if any(with_mask) and not all(with_mask):
        reader.fail(
            f"annotations[{with_mask.index(False)}]",
            "no 'segmentation' while other annotations have one",
        )
    kitti, score, xyxy, source, counts = zip(*rows, strict=True)
    masks = None
    if all(with_mask):
        masks = np.stack([rle_decode(c, (height, width)) for c in counts])
    return Detections2D(
        np.array(kitti),
        np.array(score, np.float64),
        np.array(xyxy, np.float64),
        masks,
        np.array(source),
    )


class _Reader:
    """Field access with errors that name the file and the field."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, where: str, problem: str):
        raise InputFileError(self.path, f"{where}: {problem}")

    def field(self, obj: Any, key: str, kind: type | tuple[type, ...], where: str = ""):
        name = f"{where}.{key}" if where else key
        if not isinstance(obj, dict) or key not in obj:
            self.fail(name, "missing")
        value = obj[key]
        if not isinstance(value, kind) or isinstance(value, bool):
            expected = getattr(kind, "__name__", "number")
            self.fail(name, f"expected {expected}, got {type(value).__name__}")
        return value

    def annotation(self, obj: Any, index: int, names: dict[int, str], shape: tuple[int, int]):
        """(KITTI class, score, xyxy, source class, run lengths or None) of annotations[index]."""
        where = f"annotations[{index}]"
        category = self.field(obj, "category_id", int, where)
        if category not in names:
            self.fail(f"{where}.category_id", f"{category} is not in categories")
        bbox = self.field(obj, "bbox", list, where)
        if len(bbox) != 4 or not all(isinstance(v, int | float) for v in bbox):
            self.fail(f"{where}.bbox", "expected [x, y, width, height] numbers")
        x, y, w, h = (float(v) for v in bbox)
        score = float(self.field(obj, "score", (int, float), where))
        source = obj.get("source_class", names[category])
        if not isinstance(source, str):
            self.fail(f"{where}.source_class", "expected a string")
        rle = None
        if "segmentation" in obj:
            rle = self._rle(obj["segmentation"], f"{where}.segmentation", shape)
        return names[category], score, (x, y, x + w, y + h), source, rle

    def _rle(self, segmentation: Any, where: str, shape: tuple[int, int]) -> np.ndarray:
        """The run lengths of a COCO RLE (compressed or not), checked against the image size."""
        height, width = shape
        if not isinstance(segmentation, dict) or "counts" not in segmentation:
            self.fail(where, "expected an RLE {'size': [height, width], 'counts': ...}")
        if segmentation.get("size") != [height, width]:
            self.fail(
                f"{where}.size",
                f"expected [{height}, {width}] (the image's height, width), "
                f"got {segmentation.get('size')}",
            )
        counts = segmentation["counts"]
        if isinstance(counts, str):
            try:
                counts = rle_from_string(counts)
            except ValueError as error:
                self.fail(f"{where}.counts", str(error))
        elif isinstance(counts, list) and all(isinstance(c, int) for c in counts):
            counts = np.array(counts, np.int64)
        else:
            self.fail(
                f"{where}.counts", "expected a compressed RLE string or a list of run lengths"
            )
        if (counts < 0).any() or counts.sum() != height * width:
            self.fail(
                f"{where}.counts",
                f"runs must be non-negative and add up to the image's "
                f"{height * width} pixels, got {counts.sum()}",
            )
        return counts


def rle_encode(mask: np.ndarray) -> np.ndarray:
    """COCO run lengths (R,) int64 of an (H, W) bool mask: column-major, starting with 0s."""
    flat = np.asarray(mask, bool).T.ravel()
    changes = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    edges = np.concatenate([[0], changes, [flat.size]])
    counts = np.diff(edges)
    return np.concatenate([[0], counts]) if flat.size and flat[0] else counts


def rle_decode(counts: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The (H, W) bool mask of COCO run lengths (which must add up to H·W)."""
    values = np.arange(len(counts)) % 2 == 1
    return np.repeat(values, counts).reshape(shape[1], shape[0]).T


def rle_to_string(counts: np.ndarray) -> str:
    """COCO's compressed form of run lengths (pycocotools' ``rleToString``).

    Each run from the third on is stored as its difference to the run two before, then as
    little-endian 5-bit groups, sign-extended from the last group's high bit, each group a
    character 48 + bits with 0x20 set while more groups follow.
    """
    x = np.asarray(counts, np.int64).copy()
    x[3:] -= np.asarray(counts, np.int64)[1:-2]
    shifts = 5 * np.arange(_MAX_GROUPS)
    groups = (x[:, None] >> shifts) & 0x1F  # (R, G)
    rest = x[:, None] >> (shifts + 5)
    more = np.where(groups & 0x10, rest != -1, rest != 0)
    length = np.argmin(more, axis=1) + 1
    used = np.arange(_MAX_GROUPS) < length[:, None]
    chars = groups | np.where(more, 0x20, 0)
    return (chars[used] + 48).astype(np.uint8).tobytes().decode("ascii")


def rle_from_string(text: str) -> np.ndarray:
    """Run lengths (R,) int64 of COCO's compressed string (the inverse of :func:`rle_to_string`).

    Raises ValueError for characters outside COCO's alphabet or a truncated last run.
    """
    try:
        chars = np.frombuffer(text.encode("ascii"), np.uint8).astype(np.int64) - 48
    except UnicodeEncodeError:
        raise ValueError("non-ASCII character in a compressed RLE") from None
    if ((chars < 0) | (chars > 63)).any():
        raise ValueError("character outside the compressed RLE alphabet ('0'..'o')")
    if not len(chars):
        return np.zeros(0, np.int64)
    last = (chars & 0x20) == 0
    if not last[-1]:
        raise ValueError("compressed RLE ends inside a run")
    starts = np.concatenate([[0], np.flatnonzero(last)[:-1] + 1])
    position = np.arange(len(chars)) - np.repeat(starts, np.diff(np.append(starts, len(chars))))
    if position.max() >= _MAX_GROUPS:
        raise ValueError("compressed RLE run longer than 64-bit")
    x = np.add.reduceat((chars & 0x1F) << (5 * position), starts)
    ends = np.flatnonzero(last)
    negative = (chars[ends] & 0x10) != 0
    x[negative] -= np.int64(1) << (5 * (position[ends[negative]] + 1))
    counts = x.copy()  # undo the differences: run i (i ≥ 3) = x_i + run i − 2
    counts[3::2] = np.cumsum(x[1::2])[1:]
    counts[2::2] = np.cumsum(x[2::2])
    return counts


_MAX_GROUPS = 13  # 5-bit groups enough for any int64 difference


class CocoJsonSource:
    """A camera source reading ``DIR/NNNNNN.json`` for frame NNNNNN (see the module docstring)."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        if not self.directory.is_dir():
            raise InputFileError(
                self.directory,
                "no such folder of camera detections "
                "(file2d:DIR expects DIR/NNNNNN.json per frame)",
            )

    def __call__(self, frame: Frame) -> Detections2D:
        path = detections_path(self.directory, frame.frame_id)
        if not path.is_file():
            raise InputFileError(
                path,
                f"no camera detections for frame {frame.frame_id} "
                f"(file2d:{self.directory} expects one JSON per frame)",
            )
        return read_detections(path, frame.image_shape)


def from_spec(argument: str | None) -> CocoJsonSource:
    """The source of spec ``file2d:DIR``."""
    if not argument:
        raise ConfigError("source spec 'file2d': expected 'file2d:DIR' (a folder of NNNNNN.json)")
    return CocoJsonSource(argument)
