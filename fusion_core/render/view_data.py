"""What one frame's views show: the frame and the optional layers drawn over it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.model import Boxes3D, Detections2D, Frame, FusionResult


@dataclass(frozen=True, slots=True, eq=False)
class ViewData:
    """The inputs of every renderer for one frame.

    ``detections``: the camera stream (masks drawn in the camera view); ``lidar``: the LiDAR
    stream's proposals (the boxes ``Provenance.lidar_index`` refers to); ``result``: the fused
    objects; ``ground_truth``: label boxes (DontCare rows are never drawn). All boxes rect frame.
    """

    frame: Frame
    detections: Detections2D | None = None
    result: FusionResult | None = None
    lidar: Boxes3D | None = None
    ground_truth: Boxes3D | None = None

    @property
    def fused(self) -> Boxes3D:
        """The fused boxes (empty when there is no result)."""
        return Boxes3D.empty() if self.result is None else self.result.boxes()

    @property
    def proposals(self) -> Boxes3D:
        return Boxes3D.empty() if self.lidar is None else self.lidar

    @property
    def labels(self) -> Boxes3D:
        """The ground-truth boxes without DontCare regions (empty when there is no label)."""
        if self.ground_truth is None:
            return Boxes3D.empty()
        return self.ground_truth[np.asarray(self.ground_truth.class_name) != "DontCare"]
