"""PointPillars (KITTI 3-class) on ONNX Runtime: the ``pointpillars:PATH.onnx`` LiDAR source.

Per frame: range crop and pillarisation (numpy, :mod:`.pillars`), the network (an ONNX graph
made by ``fusion-review convert-pointpillars`` from a zhulf0804/PointPillars or mmdetection3d
checkpoint, :mod:`.onnx_export`), anchor decoding with the direction classifier and rotated BEV
NMS (:mod:`.decode`), then the boxes go to the rect frame. See docs/pointpillars.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fusion_core.cpus import thread_budget
from fusion_core.errors import ConfigError, ModelFileError
from fusion_core.geometry import (
    alpha_from_rotation_y,
    box_corners_rect,
    boxes_lidar_bottom_to_rect,
    project_boxes_to_image,
    rect_to_image,
)
from fusion_core.model import Boxes3D, Calibration, Frame
from fusion_core.sources.pointpillars.anchors import anchor_grid
from fusion_core.sources.pointpillars.config import FORMATS, INPUTS, OUTPUTS, PointPillarsConfig
from fusion_core.sources.pointpillars.decode import LidarDetections, decode_head
from fusion_core.sources.pointpillars.pillars import FEATURE_SETS, FEATURES_9, pillarise

__all__ = [
    "PointPillarsConfig",
    "PointPillarsSource",
    "LidarDetections",
    "detections_to_rect",
    "corners_reach_image",
]

_LAYOUT = (
    f"inputs {', '.join(INPUTS)} and outputs {', '.join(OUTPUTS)} "
    "(an ONNX made by fusion-review convert-pointpillars)"
)


class PointPillarsSource:
    """A converted PointPillars ONNX model run on frames; returns rect-frame :class:`Boxes3D`."""

    def __init__(self, model_path: str | Path, config: PointPillarsConfig | None = None):
        self.path = Path(model_path)
        self.config = config or PointPillarsConfig()
        if not self.path.is_file():
            raise ModelFileError(self.path, "PointPillars model file not found")
        import onnxruntime as ort  # here, so the CLI can import this package cheaply

        options = ort.SessionOptions()
        options.intra_op_num_threads = thread_budget()  # a pool worker's share of the cores
        try:
            self.session = ort.InferenceSession(
                str(self.path), options, providers=["CPUExecutionProvider"]
            )
        except Exception as error:  # onnxruntime raises its own untyped errors
            raise ModelFileError(
                self.path, f"not a loadable ONNX model ({error}); expected {_LAYOUT}"
            ) from None
        inputs = tuple(i.name for i in self.session.get_inputs())
        outputs = {o.name for o in self.session.get_outputs()}
        if inputs != INPUTS or not set(OUTPUTS) <= outputs:
            raise ModelFileError(
                self.path, f"has inputs {inputs} and outputs {sorted(outputs)}; expected {_LAYOUT}"
            )
        metadata = self.session.get_modelmeta().custom_metadata_map
        self.convention = metadata.get("box_convention", "zhulf0804")
        if self.convention not in FORMATS:
            raise ModelFileError(self.path, f"unknown box_convention {self.convention!r}")
        self._check_setup(metadata)
        self.anchors = anchor_grid(self.config, self.convention)
        self.feature_names = self._feature_names(metadata)

    def _check_setup(self, metadata: dict[str, str]) -> None:
        expected = {
            "class_names": list(self.config.class_names),
            "point_range_m": list(self.config.point_range_m),
            "voxel_size_m": list(self.config.voxel_size_m),
        }
        for key, value in expected.items():
            if key in metadata and json.loads(metadata[key]) != value:
                raise ModelFileError(
                    self.path, f"metadata {key} = {metadata[key]}, the config expects {value}"
                )

    def _feature_names(self, metadata: dict[str, str]) -> tuple[str, ...]:
        """The point features the network takes: from the metadata, checked against its input."""
        names = (
            tuple(json.loads(metadata["point_features"]))
            if "point_features" in metadata
            else FEATURES_9
        )
        width = self.session.get_inputs()[0].shape[-1]
        if names not in FEATURE_SETS.values() or width != len(names):
            raise ModelFileError(
                self.path, f"point_features {list(names)} do not fit input width {width}"
            )
        return names

    def detect_lidar(self, points_velo: np.ndarray) -> LidarDetections:
        """(N, 4) float32 velo points -> detections in zhulf0804's LiDAR convention."""
        pillars = pillarise(points_velo, self.config, self.feature_names)
        if len(pillars) == 0:
            return LidarDetections.empty()
        feeds = dict(zip(INPUTS, (pillars.features, pillars.coords), strict=True))
        cls_logits, box_deltas, dir_logits = self.session.run(list(OUTPUTS), feeds)
        return decode_head(
            cls_logits[0], box_deltas[0], dir_logits[0], self.anchors, self.config, self.convention
        )

    def __call__(self, frame: Frame) -> Boxes3D:
        detections = self.detect_lidar(frame.points_velo)
        return detections_to_rect(detections, frame.calib, frame.image_shape, self.config)


def detections_to_rect(
    detections: LidarDetections,
    calib: Calibration,
    image_shape: tuple[int, int],
    config: PointPillarsConfig,
) -> Boxes3D:
    """LiDAR detections -> rect-frame :class:`Boxes3D` with their image_2 boxes and alpha.

    With ``config.keep_only_in_image``, boxes are kept by :func:`corners_reach_image`. The
    image box is that of the part in front of the camera
    (:func:`~fusion_core.geometry.project_boxes_to_image`), NaN for a box with no such part.
    """
    rect = boxes_lidar_bottom_to_rect(detections.boxes, calib)
    if config.keep_only_in_image:
        seen = corners_reach_image(rect, calib.P2, image_shape)
        rect, detections = rect[seen], detections[seen]
    box2d = project_boxes_to_image(rect, calib.P2, image_shape)
    names = np.asarray(config.class_names)[detections.label]
    return Boxes3D.create(
        names,
        rect[:, :3],
        rect[:, 3:6],
        rect[:, 6],
        score=detections.score,
        box2d=box2d,
        alpha=alpha_from_rotation_y(rect[:, 6], rect[:, :3]),
    )


def corners_reach_image(
    boxes_rect: np.ndarray, P: np.ndarray, image_shape: tuple[int, int]
) -> np.ndarray:
    """(N, 7) rect boxes -> (N,) bool: zhulf0804's test-time image filter.

    The 8 corners are projected through the (3, 4) ``P`` and divided by their depth whatever
    its sign, so a corner behind the camera lands where its reflection through the camera
    centre would. A box is kept when the bounding box of its 8 pixels overlaps the open image
    (0, W) × (0, H) for ``image_shape`` = (H, W). A box that straddles the camera plane is thus
    kept when its reflected corners reach into the image, even if its part in front of the
    camera is out of view.
    """
    corners = box_corners_rect(boxes_rect)  # (N, 8, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = rect_to_image(corners.reshape(-1, 3), P)[0].reshape(-1, 8, 2)
        low, high = uv.min(axis=1), uv.max(axis=1)  # a NaN pixel (0 / 0) drops its box
        height, width = image_shape
        return (low[:, 0] < width) & (low[:, 1] < height) & (high[:, 0] > 0) & (high[:, 1] > 0)


def from_spec(argument: str | None) -> PointPillarsSource:
    """The source of spec ``pointpillars:PATH.onnx``."""
    if not argument:
        raise ConfigError(
            "source spec 'pointpillars' needs a model: pointpillars:PATH.onnx "
            "(make one with: fusion-review convert-pointpillars CHECKPOINT OUT.onnx)"
        )
    return PointPillarsSource(argument)
