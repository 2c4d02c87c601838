"""YOLOv8 / YOLO11 instance segmentation on ONNX Runtime, with COCO classes mapped to KITTI's.

Runs any Ultralytics-layout segmentation export (see :data:`EXPECTED_LAYOUT`): class names and
input size come from the model's metadata (``names``, ``imgsz``).

One frame goes through the network as one or more *views*: the whole image, and optionally
overlapping square tiles across its width (KITTI's 1242×375 shrinks to 640×193 as one view, so a
tile of the full height sees distant pedestrians at about three times that resolution). Per view:
letterbox, network, decode. Then, over all views together: drop detections cut by an inner tile
edge (another view sees them whole), per-class NMS, masks = sigmoid(coefficients @ prototypes)
resampled to full-image pixels and cropped to the box. Finally a bicycle with its rider becomes
one Cyclist and the COCO classes are mapped to KITTI's (:class:`ClassMapping`).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import onnxruntime as ort

from fusion_core.cpus import thread_budget
from fusion_core.errors import ConfigError, ModelFileError
from fusion_core.geometry import greedy_nms, iou_2d
from fusion_core.model import Detections2D, Frame

EXPECTED_LAYOUT = (
    "expected an Ultralytics YOLOv8/YOLO11 segmentation ONNX: one float32 input [1, 3, H, W] "
    "(RGB / 255, letterboxed), outputs 'output0' [1, 4 + nc + nm, N] (cx, cy, w, h in input "
    "pixels, nc class scores, nm mask coefficients) and 'output1' [1, nm, h, w] (mask "
    "prototypes), metadata 'names' (a dict of the nc class names) and 'imgsz'"
)
LETTERBOX_GREY = 114


@dataclass(frozen=True, slots=True)
class ClassMapping:
    """Which COCO classes become which KITTI classes (None: dropped).

    A person riding a bicycle (or a motorcycle, with ``motorcycle_riders_as_cyclists``) becomes
    one Cyclist: the rider is the person whose box's lower half lies inside the two-wheeler's box
    by at least ``rider_min_containment`` (fraction of the lower half's area, 0..1). Two-wheelers
    without a rider are dropped: KITTI labels only ridden bicycles.
    """

    person: str | None = "Pedestrian"
    car: str | None = "Car"
    truck: str | None = None
    bus: str | None = None
    cyclist: str = "Cyclist"
    motorcycle_riders_as_cyclists: bool = False
    rider_min_containment: float = 0.5

    @property
    def direct(self) -> dict[str, str]:
        """COCO class → KITTI class for the classes mapped one to one."""
        pairs = {"person": self.person, "car": self.car, "truck": self.truck, "bus": self.bus}
        return {coco: kitti for coco, kitti in pairs.items() if kitti}

    @property
    def two_wheelers(self) -> tuple[str, ...]:
        """COCO classes whose rider makes a Cyclist."""
        return ("bicycle", "motorcycle") if self.motorcycle_riders_as_cyclists else ("bicycle",)


@dataclass(frozen=True, slots=True)
class YoloSegConfig:
    """Thresholds of the YOLO-seg camera source.

    ``score_threshold``: class confidence (0..1) a detection needs (Ultralytics' default).
    ``two_wheeler_score_threshold``: the same for bicycles (motorcycles): lower, since a
    two-wheeler is never output alone, only turns an overlapping, confident person into a
    Cyclist, and yolov8n scores ridden bicycles low (0.1–0.3 on KITTI 000134).
    ``nms_iou``: box IoU (0..1) above which the lower-scored of two same-class detections of one
    view is suppressed; below Ultralytics' 0.7, which leaves yolov8n's duplicate boxes on KITTI
    cars (on the 33 shared frames 0.5 removes 10 of 35 unmatched car boxes and loses 1 of 49
    moderate cars). ``mask_threshold``: mask probability (0..1) of an instance pixel.
    ``max_detections``: per frame, after NMS.
    ``tiles``: also run overlapping square tiles of the image's shorter side across its longer
    side, overlapping by ``tile_overlap_fraction`` of the tile side; ``tiles_with_full_image``
    keeps the whole image as a view too (it is the only view that sees objects wider than the
    overlap whole). A tile detection whose box lies within ``tile_edge_margin_px`` pixels of an
    inner tile edge is cut by it and dropped; detections of one class from two views are one object
    above ``tile_merge_iou`` box IoU (0..1), and the higher-scored keeps its box and mask (both
    saw the object whole, so their masks are alternatives, not parts).
    ``threads``: ONNX Runtime intra-op threads; 0, this process's share of the cores
    (:func:`fusion_core.cpus.thread_budget`: all of them, or a pool worker's part).
    """

    score_threshold: float = 0.25
    two_wheeler_score_threshold: float = 0.1
    nms_iou: float = 0.5
    mask_threshold: float = 0.5
    max_detections: int = 100
    tiles: bool = False
    tile_overlap_fraction: float = 0.25
    tiles_with_full_image: bool = True
    tile_edge_margin_px: float = 2.0
    tile_merge_iou: float = 0.5
    threads: int = 0
    classes: ClassMapping = field(default_factory=ClassMapping)


@dataclass(frozen=True, slots=True)
class _View:
    """A crop ``[x0, x1) × [y0, y1)`` of the image, in image pixels, letterboxed into the input.

    Image pixel (u, v) ↦ input pixel ((u - x0)·scale + pad_x, (v - y0)·scale + pad_y).
    ``inner_edges``: (left, top, right, bottom) True where that edge is inside the image.
    """

    x0: int
    y0: int
    x1: int
    y1: int
    scale: float
    pad_x: int
    pad_y: int
    inner_edges: tuple[bool, bool, bool, bool] = (False, False, False, False)

    @classmethod
    def letterboxed(
        cls,
        x0: int,
        y0: int,
        x1: int,
        y1: int,
        input_size: tuple[int, int],
        inner_edges: tuple[bool, bool, bool, bool] = (False,) * 4,
    ) -> _View:
        """The crop fitted into ``input_size`` (height, width) as Ultralytics' letterbox does."""
        in_h, in_w = input_size
        scale = min(in_h / (y1 - y0), in_w / (x1 - x0))
        pad_x = round((in_w - round((x1 - x0) * scale)) / 2 - 0.1)
        pad_y = round((in_h - round((y1 - y0) * scale)) / 2 - 0.1)
        return cls(x0, y0, x1, y1, scale, pad_x, pad_y, inner_edges)


@dataclass(frozen=True, slots=True)
class _Raw:
    """Decoded detections of the views, in image pixels: ``xyxy`` (K, 4), ``score`` (K,),
    ``class_id`` (K,) model class ids, ``coeffs`` (K, nm), ``view`` (K,) index of the view."""

    xyxy: np.ndarray
    score: np.ndarray
    class_id: np.ndarray
    coeffs: np.ndarray
    view: np.ndarray

    def __len__(self) -> int:
        return len(self.score)

    def __getitem__(self, index) -> _Raw:
        return _Raw(*(getattr(self, f)[index] for f in self.__slots__))

    @classmethod
    def concatenate(cls, parts: list[_Raw]) -> _Raw:
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in cls.__slots__))


class YoloSegSource:
    """A camera source: ``source(frame) -> Detections2D`` with full-image masks.

    Holds one ONNX Runtime session (``config.threads`` threads). Pickles as (path, config), so
    a worker process rebuilds its own session.
    """

    def __init__(self, model_path: str | Path, config: YoloSegConfig | None = None):
        self.model_path = Path(model_path)
        self.config = config or YoloSegConfig()
        self._session = _open_session(self.model_path, self.config.threads)
        self._input_name, self.class_names, self.input_size = _read_layout(
            self._session, self.model_path
        )
        # (nc,) the score each model class needs; infinite for the classes not wanted
        self._min_score = np.full(len(self.class_names), np.inf)
        mapping = self.config.classes
        for i, name in enumerate(self.class_names):
            if name in mapping.direct:
                self._min_score[i] = self.config.score_threshold
            elif name in mapping.two_wheelers:
                self._min_score[i] = self.config.two_wheeler_score_threshold

    def __reduce__(self):
        return (type(self), (self.model_path, self.config))

    def __call__(self, frame: Frame) -> Detections2D:
        return self.detect(frame.image)

    def detect(self, image: np.ndarray) -> Detections2D:
        """Detections in ``image`` (H, W, 3) uint8 BGR; masks (N, H, W) bool."""
        views = self._views(image.shape[:2])
        outputs = [self._run(image, view) for view in views]
        raw = _Raw.concatenate(
            [self._decode(out0, views[i], i) for i, (out0, _) in enumerate(outputs)]
        )
        raw = raw[~_cut_by_inner_edge(raw, views, self.config.tile_edge_margin_px)]
        kept = _nms(raw, self.config.nms_iou, self.config.tile_merge_iou)
        raw = raw[kept[: self.config.max_detections]]
        masks = self._masks(raw, views, [protos for _, protos in outputs], image.shape[:2])
        return self._to_kitti(raw, masks, image.shape[:2])

    # views and network ---------------------------------------------------------------------

    def _views(self, image_shape: tuple[int, int]) -> list[_View]:
        height, width = image_shape
        full = _View.letterboxed(0, 0, width, height, self.input_size)
        if not self.config.tiles or height == width:
            return [full]
        side, long_side = min(height, width), max(height, width)
        step = side * (1.0 - self.config.tile_overlap_fraction)
        count = math.ceil((long_side - side) / step) + 1
        tiles = []
        for start in np.round(np.linspace(0, long_side - side, count)).astype(int):
            before, after = bool(start > 0), bool(start + side < long_side)
            if width > height:
                crop, inner = (start, 0, start + side, height), (before, False, after, False)
            else:
                crop, inner = (0, start, width, start + side), (False, before, False, after)
            tiles.append(_View.letterboxed(*crop, self.input_size, inner))
        return ([full] if self.config.tiles_with_full_image else []) + tiles

    def _run(self, image: np.ndarray, view: _View) -> tuple[np.ndarray, np.ndarray]:
        """Letterbox the view's crop and run the network: (output0[0], output1[0])."""
        blob = _letterbox(image[view.y0 : view.y1, view.x0 : view.x1], view, self.input_size)
        out0, out1 = self._session.run(["output0", "output1"], {self._input_name: blob})
        return out0[0], out1[0]

    def _decode(self, out0: np.ndarray, view: _View, view_index: int) -> _Raw:
        """Rows of ``out0`` (4 + nc + nm, N) whose best class is wanted and confident enough."""
        nc = len(self.class_names)
        class_scores = out0[4 : 4 + nc]
        class_id = class_scores.argmax(axis=0)
        score = np.take_along_axis(class_scores, class_id[None], axis=0)[0]
        keep = np.flatnonzero(score >= self._min_score[class_id])
        cx, cy, w, h = out0[:4, keep].astype(np.float64)
        xyxy_input = np.column_stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])
        xyxy = (xyxy_input - [view.pad_x, view.pad_y, view.pad_x, view.pad_y]) / view.scale
        xyxy += [view.x0, view.y0, view.x0, view.y0]
        xyxy = np.clip(xyxy, [view.x0, view.y0] * 2, [view.x1, view.y1] * 2)
        coeffs = out0[4 + nc :, keep].T
        return _Raw(
            xyxy,
            score[keep].astype(np.float64),
            class_id[keep],
            coeffs,
            np.full(len(keep), view_index),
        )

    def _masks(
        self, raw: _Raw, views: list[_View], protos: list[np.ndarray], image_shape: tuple[int, int]
    ) -> np.ndarray:
        """(K, H, W) bool: sigmoid(coeffs @ prototypes) resampled to image pixels in each box."""
        masks = np.zeros((len(raw), *image_shape), bool)
        for k in range(len(raw)):
            view, proto = views[raw.view[k]], protos[raw.view[k]]
            u0, v0, u1, v1 = np.round(raw.xyxy[k]).astype(int)
            if u1 <= u0 or v1 <= v0:
                continue
            logits = np.tensordot(raw.coeffs[k], proto, axes=1)
            probability = 1.0 / (1.0 + np.exp(-logits))
            # image pixel centre (u + ½) ↦ prototype pixel coordinate (input px · gain − ½)
            gain = proto.shape[-1] / self.input_size[1]
            offset_u = ((u0 + 0.5 - view.x0) * view.scale + view.pad_x) * gain - 0.5
            offset_v = ((v0 + 0.5 - view.y0) * view.scale + view.pad_y) * gain - 0.5
            step = view.scale * gain
            transform = np.array([[step, 0.0, offset_u], [0.0, step, offset_v]])
            patch = cv2.warpAffine(
                probability.astype(np.float32),
                transform,
                (u1 - u0, v1 - v0),
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=cv2.BORDER_REPLICATE,
            )
            masks[k, v0:v1, u0:u1] = patch > self.config.mask_threshold
        return masks

    # classes -------------------------------------------------------------------------------

    def _to_kitti(self, raw: _Raw, masks: np.ndarray, image_shape: tuple[int, int]) -> Detections2D:
        """Merge riders with their two-wheelers into Cyclists and map COCO → KITTI classes."""
        mapping = self.config.classes
        coco = np.array(self.class_names, dtype=object)[raw.class_id]
        rider, wheels = _match_riders(
            raw.xyxy,
            coco == "person",
            np.isin(coco, mapping.two_wheelers),
            mapping.rider_min_containment,
        )
        rows = []  # (kitti class, score, xyxy, mask, source class)
        for p, b in zip(rider, wheels, strict=True):
            box = np.concatenate(
                [
                    np.minimum(raw.xyxy[p, :2], raw.xyxy[b, :2]),
                    np.maximum(raw.xyxy[p, 2:], raw.xyxy[b, 2:]),
                ]
            )
            rows.append(
                (
                    mapping.cyclist,
                    max(raw.score[p], raw.score[b]),
                    box,
                    masks[p] | masks[b],
                    f"person+{coco[b]}",
                )
            )
        merged = set(rider) | set(wheels)
        for k in range(len(raw)):
            if k not in merged and coco[k] in mapping.direct:
                rows.append((mapping.direct[coco[k]], raw.score[k], raw.xyxy[k], masks[k], coco[k]))
        if not rows:
            return Detections2D.empty(image_shape)
        rows.sort(key=lambda row: -row[1])
        kitti, score, xyxy, mask, source = zip(*rows, strict=True)
        return Detections2D(
            np.array(kitti),
            np.array(score, np.float64),
            np.array(xyxy),
            np.stack(mask),
            np.array(source),
        )


def _open_session(path: Path, threads: int) -> ort.InferenceSession:
    if not path.is_file():
        raise ModelFileError(path, f"no such model file; {EXPECTED_LAYOUT}")
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads or thread_budget()
    options.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as error:  # onnxruntime raises its own untyped errors for unreadable models
        raise ModelFileError(
            path, f"not a loadable ONNX model ({error}); {EXPECTED_LAYOUT}"
        ) from error


def _read_layout(
    session: ort.InferenceSession, path: Path
) -> tuple[str, list[str], tuple[int, int]]:
    """(input name, class names by id, input (height, width)), checked against the layout."""
    inputs = session.get_inputs()
    outputs = {o.name: o.shape for o in session.get_outputs()}
    if len(inputs) != 1 or len(inputs[0].shape) != 4 or inputs[0].type != "tensor(float)":
        found = [(i.name, i.shape, i.type) for i in inputs]
        raise ModelFileError(path, f"inputs {found}; {EXPECTED_LAYOUT}")
    if (
        set(outputs) != {"output0", "output1"}
        or len(outputs["output0"]) != 3
        or len(outputs["output1"]) != 4
    ):
        raise ModelFileError(path, f"outputs {outputs}; {EXPECTED_LAYOUT}")
    metadata = session.get_modelmeta().custom_metadata_map
    try:
        names = ast.literal_eval(metadata["names"])
        names = [names[i] for i in range(len(names))] if isinstance(names, dict) else list(names)
        imgsz = ast.literal_eval(metadata["imgsz"])
        height, width = (
            (imgsz, imgsz) if isinstance(imgsz, int) else (int(imgsz[0]), int(imgsz[-1]))
        )
    except (KeyError, ValueError, SyntaxError, TypeError, IndexError) as error:
        raise ModelFileError(
            path, f"metadata 'names'/'imgsz' missing or unreadable ({error!r}); {EXPECTED_LAYOUT}"
        ) from error
    nm, channels = outputs["output1"][1], outputs["output0"][1]
    if isinstance(nm, int) and isinstance(channels, int) and channels != 4 + len(names) + nm:
        raise ModelFileError(
            path,
            f"output0 has {channels} channels, not 4 + {len(names)} classes "
            f"+ {nm} mask coefficients; {EXPECTED_LAYOUT}",
        )
    static = [d for d in inputs[0].shape[2:] if isinstance(d, int)]
    if len(static) == 2 and tuple(static) != (height, width):
        raise ModelFileError(
            path,
            f"input {inputs[0].shape} does not match metadata imgsz "
            f"{metadata['imgsz']}; {EXPECTED_LAYOUT}",
        )
    return inputs[0].name, names, (height, width)


def _letterbox(crop: np.ndarray, view: _View, input_size: tuple[int, int]) -> np.ndarray:
    """The view's BGR ``crop`` letterboxed with grey: blob (1, 3, height, width) RGB / 255."""
    new_w, new_h = round(crop.shape[1] * view.scale), round(crop.shape[0] * view.scale)
    canvas = np.full((*input_size, 3), LETTERBOX_GREY, np.uint8)
    canvas[view.pad_y : view.pad_y + new_h, view.pad_x : view.pad_x + new_w] = cv2.resize(
        crop, (new_w, new_h), interpolation=cv2.INTER_LINEAR
    )
    return cv2.dnn.blobFromImage(canvas, 1.0 / 255.0, swapRB=True)


def _cut_by_inner_edge(raw: _Raw, views: list[_View], margin_px: float) -> np.ndarray:
    """(K,) True where a detection's box lies within ``margin_px`` of an inner edge of its view."""
    if not len(raw):
        return np.zeros(0, bool)
    edges = np.array([[v.x0, v.y0, v.x1, v.y1] for v in views], np.float64)[raw.view]
    inner = np.array([v.inner_edges for v in views], bool)[raw.view]
    return ((np.abs(raw.xyxy - edges) <= margin_px) & inner).any(axis=1)


def _nms(raw: _Raw, same_view_iou: float, cross_view_iou: float) -> np.ndarray:
    """Indices kept by greedy per-class NMS, best score first.

    Two detections of one view are duplicates above ``same_view_iou``; of different views
    (the same object seen at two scales, whose boxes agree less) above ``cross_view_iou``.
    """
    threshold = np.where(raw.view[:, None] == raw.view[None, :], same_view_iou, cross_view_iou)
    same_class = raw.class_id[:, None] == raw.class_id[None, :]
    return greedy_nms((iou_2d(raw.xyxy, raw.xyxy) > threshold) & same_class, raw.score)


def _match_riders(
    xyxy: np.ndarray, is_person: np.ndarray, is_wheel: np.ndarray, min_containment: float
) -> tuple[list[int], list[int]]:
    """One-to-one (person, two-wheeler) index pairs, greedily by containment of the person's
    lower box half (K, 4 xyxy pixels) in the two-wheeler's box."""
    persons, wheels = np.flatnonzero(is_person), np.flatnonzero(is_wheel)
    if not len(persons) or not len(wheels):
        return [], []
    lower = xyxy[persons].copy()
    lower[:, 1] = (lower[:, 1] + lower[:, 3]) / 2
    corner_min = np.maximum(lower[:, None, :2], xyxy[None, wheels, :2])
    corner_max = np.minimum(lower[:, None, 2:], xyxy[None, wheels, 2:])
    overlap = np.prod(np.clip(corner_max - corner_min, 0, None), axis=-1)
    area = np.maximum(np.prod(lower[:, 2:] - lower[:, :2], axis=-1), 1e-9)
    containment = overlap / area[:, None]
    pairs: tuple[list[int], list[int]] = ([], [])
    for flat in np.argsort(-containment, axis=None):
        i, j = np.unravel_index(flat, containment.shape)
        if containment[i, j] < min_containment:
            break
        if persons[i] not in pairs[0] and wheels[j] not in pairs[1]:
            pairs[0].append(int(persons[i]))
            pairs[1].append(int(wheels[j]))
    return pairs


def from_spec(argument: str | None) -> YoloSegSource:
    """The source of spec ``yolo:PATH.onnx``."""
    if not argument:
        raise ConfigError(
            "source spec 'yolo': expected 'yolo:PATH.onnx' (a YOLOv8/YOLO11-seg model)"
        )
    return YoloSegSource(argument)
