"""Where detections come from, chosen by a spec string shared by the CLI and configs.

``KIND:ARGUMENT`` or ``KIND``: ``yolo:PATH.onnx``, ``file2d:DIR`` (camera sources, returning
:class:`~fusion_core.model.Detections2D`); ``pointpillars:PATH.onnx``, ``file3d:DIR``,
``clusters`` (LiDAR sources, returning :class:`~fusion_core.model.Boxes3D` in the rect frame).

A source module registers its factory with :func:`register`; :func:`camera_source` and
:func:`lidar_source` parse a spec and build the source.
"""

from __future__ import annotations

import importlib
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


# spec kind → (stream, module that registers it)
_MODULES = {
    "yolo": ("camera", "fusion_core.sources.yolo_seg"),
    "file2d": ("camera", "fusion_core.sources.coco_json"),
    "pointpillars": ("lidar", "fusion_core.sources.pointpillars"),
    "file3d": ("lidar", "fusion_core.sources.files"),
    "clusters": ("lidar", "fusion_core.sources.clusters"),
}
_FACTORIES: dict[str, Callable[[str | None], CameraSource | LidarSource]] = {}


def register(kind: str, factory: Callable[[str | None], CameraSource | LidarSource]) -> None:
    """Make ``kind`` buildable: ``factory(argument)`` returns the source (argument may be None)."""
    _FACTORIES[kind] = factory


def _build(spec: str, stream: str):
    kind, _, argument = spec.partition(":")
    if kind not in _MODULES or _MODULES[kind][0] != stream:
        kinds = ", ".join(k for k, (s, _) in _MODULES.items() if s == stream)
        problem = (
            f"{kind!r} is a {_MODULES[kind][0]} source, not a {stream} one"
            if kind in _MODULES
            else f"unknown {stream} source {kind!r}"
        )
        raise ConfigError(f"source spec {spec!r}: {problem}; expected one of {kinds}")
    importlib.import_module(_MODULES[kind][1])
    return _FACTORIES[kind](argument or None)


def camera_source(spec: str) -> CameraSource:
    """The camera source for a spec such as ``yolo:models/yolov8n-seg-640.onnx``."""
    return _build(spec, "camera")


def lidar_source(spec: str) -> LidarSource:
    """The LiDAR source for a spec such as ``file3d:detections/pointgnn`` or ``clusters``."""
    return _build(spec, "lidar")
