"""Where detections come from, chosen by a spec string shared by the CLI and configs.

``KIND:ARGUMENT`` or ``KIND``: ``yolo:PATH.onnx``, ``file2d:DIR`` (camera sources, returning
:class:`~fusion_core.model.Detections2D`); ``pointpillars:PATH.onnx``, ``file3d:DIR``,
``clusters`` (LiDAR sources, returning :class:`~fusion_core.model.Boxes3D` in the rect frame).

:data:`CAMERA_SOURCES` and :data:`LIDAR_SOURCES` map each spec kind to the factory that builds
its source from the spec's argument (None when there is none); :func:`camera_source` and
:func:`lidar_source` parse a spec and call it. A factory imports its module when it is called,
so that naming the sources costs nothing (the YOLO source loads ONNX Runtime and OpenCV).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from fusion_core.errors import ConfigError
from fusion_core.model import Boxes3D, Detections2D, Frame


class CameraSource(Protocol):
    """Gives the 2D instance detections of a frame."""

    def __call__(self, frame: Frame) -> Detections2D: ...


class LidarSource(Protocol):
    """Gives the 3D boxes of a frame, rect frame (KITTI camera convention)."""

    def __call__(self, frame: Frame) -> Boxes3D: ...


def _yolo(argument: str | None) -> CameraSource:
    from fusion_core.sources import yolo_seg

    return yolo_seg.from_spec(argument)


def _file2d(argument: str | None) -> CameraSource:
    from fusion_core.sources import coco_json

    return coco_json.from_spec(argument)


def _pointpillars(argument: str | None) -> LidarSource:
    from fusion_core.sources import pointpillars

    return pointpillars.from_spec(argument)


def _file3d(argument: str | None) -> LidarSource:
    from fusion_core.sources import files

    return files.from_spec(argument)


def _clusters(argument: str | None) -> LidarSource:
    from fusion_core.sources import clusters

    return clusters.from_spec(argument)


#: spec kind → factory of the camera sources, ``factory(argument) -> CameraSource``
CAMERA_SOURCES: dict[str, Callable[[str | None], CameraSource]] = {
    "yolo": _yolo,
    "file2d": _file2d,
}
#: spec kind → factory of the LiDAR sources, ``factory(argument) -> LidarSource``
LIDAR_SOURCES: dict[str, Callable[[str | None], LidarSource]] = {
    "pointpillars": _pointpillars,
    "file3d": _file3d,
    "clusters": _clusters,
}


def camera_source(spec: str) -> CameraSource:
    """The camera source for a spec such as ``yolo:models/yolov8n-seg-640.onnx``."""
    return _build(spec, "camera", CAMERA_SOURCES, LIDAR_SOURCES)


def lidar_source(spec: str) -> LidarSource:
    """The LiDAR source for a spec such as ``file3d:detections/pointgnn`` or ``clusters``."""
    return _build(spec, "lidar", LIDAR_SOURCES, CAMERA_SOURCES)


def _build(spec: str, stream: str, factories: dict, others: dict):
    kind, _, argument = spec.partition(":")
    if kind not in factories:
        other = "lidar" if stream == "camera" else "camera"
        problem = (
            f"{kind!r} is a {other} source, not a {stream} one"
            if kind in others
            else f"unknown {stream} source {kind!r}"
        )
        raise ConfigError(
            f"source spec {spec!r}: {problem}; expected one of {', '.join(factories)}"
        )
    return factories[kind](argument or None)
