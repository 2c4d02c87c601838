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

from fusion_core.errors import ConfigError, ModelFileError
from fusion_core.geometry import (
    alpha_from_rotation_y,
    boxes_lidar_bottom_to_rect,
    project_boxes_to_image,
)
from fusion_core.model import Boxes3D, Calibration, Frame
from fusion_core.sources.pointpillars.anchors import anchor_grid
from fusion_core.sources.pointpillars.config import FORMATS, INPUTS, OUTPUTS, PointPillarsConfig
from fusion_core.sources.pointpillars.decode import LidarDetections, decode_head
from fusion_core.sources.pointpillars.pillars import FEATURE_SETS, FEATURES_9, pillarise

__all__ = ["PointPillarsConfig", "PointPillarsSource", "LidarDetections", "detections_to_rect"]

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

        try:
            self.session = ort.InferenceSession(str(self.path), providers=["CPUExecutionProvider"])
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

    With ``config.keep_only_in_image``, boxes whose projection misses the image are dropped.
    """
    rect = boxes_lidar_bottom_to_rect(detections.boxes, calib)
    box2d = project_boxes_to_image(rect, calib.P2, image_shape)
    if config.keep_only_in_image:
        with np.errstate(invalid="ignore"):
            seen = (box2d[:, 2] > box2d[:, 0]) & (box2d[:, 3] > box2d[:, 1])
        rect, box2d, detections = rect[seen], box2d[seen], detections[seen]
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


def from_spec(argument: str | None) -> PointPillarsSource:
    """The source of spec ``pointpillars:PATH.onnx``."""
    if not argument:
        raise ConfigError(
            "source spec 'pointpillars' needs a model: pointpillars:PATH.onnx "
            "(make one with: fusion-review convert-pointpillars CHECKPOINT OUT.onnx)"
        )
    return PointPillarsSource(argument)
