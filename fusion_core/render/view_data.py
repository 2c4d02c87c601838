"""What one frame's views show: the frame, the optional layers drawn over it, and which to draw."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fusion_core.classes import DONTCARE, class_is
from fusion_core.geometry import velo_to_rect
from fusion_core.model import Boxes3D, Detections2D, Frame, FusionResult
from fusion_core.render.style import FUSED_STYLE, GROUND_TRUTH_STYLE, LIDAR_STYLE, BoxStyle


@dataclass(frozen=True, eq=False)
class ViewData:
    """The inputs of every renderer for one frame.

    ``detections``: the camera stream (masks drawn in the camera view); ``lidar``: the LiDAR
    stream's proposals (the boxes ``Provenance.lidar_index`` refers to); ``result``: the fused
    objects; ``ground_truth``: label boxes (DontCare rows are never drawn). All boxes rect frame.
    What is derived from them (the fused boxes, the points in rect) is computed once and shared
    by every view of the frame.
    """

    frame: Frame
    detections: Detections2D | None = None
    result: FusionResult | None = None
    lidar: Boxes3D | None = None
    ground_truth: Boxes3D | None = None

    @cached_property
    def fused(self) -> Boxes3D:
        """The fused boxes (empty when there is no result)."""
        return Boxes3D.empty() if self.result is None else self.result.boxes()

    @property
    def proposals(self) -> Boxes3D:
        """The LiDAR stream's boxes (empty when there are none)."""
        return Boxes3D.empty() if self.lidar is None else self.lidar

    @cached_property
    def labels(self) -> Boxes3D:
        """The ground-truth boxes without DontCare regions (empty when there is no label)."""
        if self.ground_truth is None:
            return Boxes3D.empty()
        return self.ground_truth[~class_is(self.ground_truth.class_name, DONTCARE)]

    @cached_property
    def points_rect(self) -> np.ndarray:
        """(N, 3) float64 the frame's LiDAR points in rect, row n = ``frame.points_velo[n]``."""
        return velo_to_rect(self.frame.points_velo[:, :3], self.frame.calib)


@dataclass(frozen=True, slots=True)
class Layers:
    """The layers every view can draw; each view's options add their own to these."""

    points: bool = True
    fused: bool = True
    lidar: bool = True
    ground_truth: bool = True

    def box_layers(self, data: ViewData) -> list[tuple[str, Boxes3D, BoxStyle]]:
        """(name, rect boxes, style) of the box layers switched on, in drawing order: ground
        truth, LiDAR proposals, fused boxes (on top)."""
        layers = [
            ("ground_truth", self.ground_truth, data.labels, GROUND_TRUTH_STYLE),
            ("lidar", self.lidar, data.proposals, LIDAR_STYLE),
            ("fused", self.fused, data.fused, FUSED_STYLE),
        ]
        return [(name, boxes, style) for name, enabled, boxes, style in layers if enabled]
