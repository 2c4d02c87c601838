"""What one frame's views show: the frame, the optional layers drawn over it, and which to draw."""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property
from typing import TypeVar

import numpy as np

from fusion_core.classes import DONTCARE, class_is
from fusion_core.geometry import ValueBins, points_in_boxes_rect, velo_to_rect
from fusion_core.model import Boxes3D, Detections2D, Frame, FusionResult
from fusion_core.render.style import (
    DIMMED_STYLE,
    FUSED_STYLE,
    GROUND_TRUTH_STYLE,
    LIDAR_STYLE,
    POINT_COLOUR_MODES,
    BoxStyle,
)

L = TypeVar("L", bound="Layers")
_X_BIN_M = 1.0  # the scan's bins by rect x, metres, to find the points near a box


@dataclass(frozen=True, eq=False)
class ViewData:
    """The inputs of every renderer for one frame.

    ``detections``: the camera stream (masks drawn in the camera view); ``lidar``: the LiDAR
    stream's proposals (the boxes ``Provenance.lidar_index`` refers to); ``result``: the fused
    objects, or a review's labels shown as such (a label drawn by hand has no provenance:
    None); ``ground_truth``: label boxes (DontCare rows are never drawn). All boxes rect frame.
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

    @cached_property
    def points_in_fused(self) -> np.ndarray:
        """(N, M) bool: whether point n (of :attr:`points_rect`) lies in fused box m.

        Each box tests only the points whose rect x is within its bird's-eye radius (a few
        bins of the scan by x), not the whole scan."""
        rect, boxes = self.points_rect, self.fused.array7
        inside = np.zeros((len(rect), len(boxes)), bool)
        if not len(boxes):
            return inside
        by_x = ValueBins.of(rect[:, 0], _X_BIN_M)
        radius = np.hypot(boxes[:, 4], boxes[:, 5]) / 2
        for m, box in enumerate(boxes):
            rows = by_x.rows(box[0] - radius[m], box[0] + radius[m])
            inside[rows, m] = points_in_boxes_rect(rect[rows], box[None])[:, 0]
        return inside

    def rows_of(self, object_ids: frozenset[int]) -> np.ndarray:
        """(M,) bool over :attr:`fused`: which rows are the objects ``object_ids``."""
        objects = () if self.result is None else self.result.objects
        return np.array([o.object_id in object_ids for o in objects], bool)

    def row_of(self, object_id: int | None) -> int | None:
        """The row (in ``result.objects``, :attr:`fused`) of the fused object ``object_id``;
        None when there is no such object."""
        if object_id is None or self.result is None:
            return None
        rows = [row for row, o in enumerate(self.result.objects) if o.object_id == object_id]
        return rows[0] if rows else None


@dataclass(frozen=True, slots=True)
class Layers:
    """The layers every view can draw; each view's options add their own to these.

    ``masks`` and ``tags``: the camera view's (the others have none); ``candidates``: the
    dropped candidate chosen is drawn; ``point_colours``: what the points are coloured by,
    one of :data:`~fusion_core.render.style.POINT_COLOUR_MODES`;
    ``selected``: the ``object_id`` of the fused object drawn highlighted (None: none);
    ``dimmed``: those of the fused objects drawn dimmed (a review's rejected labels);
    ``candidate``: an input drawn highlighted, ``("camera", detection row)`` or
    ``("lidar", proposal row)`` (a dropped candidate the reviewer chose; None: none).
    """

    points: bool = True
    fused: bool = True
    lidar: bool = True
    ground_truth: bool = True
    masks: bool = True
    tags: bool = True
    candidates: bool = True
    point_colours: str = POINT_COLOUR_MODES[0]
    selected: int | None = None
    dimmed: frozenset[int] = frozenset()
    candidate: tuple[str, int] | None = None

    def options(self, kind: type[L], **overrides) -> L:
        """These layers as the options ``kind`` of one view (a subclass), ``overrides`` set."""
        return kind(**{f.name: getattr(self, f.name) for f in fields(Layers)} | overrides)

    @property
    def chosen_candidate(self) -> tuple[str, int] | None:
        """The candidate drawn highlighted: :attr:`candidate` while ``candidates`` is on."""
        return self.candidate if self.candidates else None

    def candidate_box(self, data: ViewData) -> Boxes3D | None:
        """The LiDAR proposal chosen as :attr:`candidate` (None: none, or a camera one)."""
        candidate = self.chosen_candidate
        if candidate is None or candidate[0] != "lidar":
            return None
        row = candidate[1]
        return data.proposals[row] if 0 <= row < len(data.proposals) else None

    def style_of(self, object_id: int) -> BoxStyle:
        """The style of fused object ``object_id``'s box: dimmed or fused."""
        return DIMMED_STYLE if object_id in self.dimmed else FUSED_STYLE

    def box_layers(
        self, data: ViewData, without_selected: bool = False
    ) -> list[tuple[str, Boxes3D, BoxStyle]]:
        """(name, rect boxes, style) of the box layers switched on, in drawing order: ground
        truth, LiDAR proposals, dimmed fused boxes, fused boxes (on top); ``without_selected``
        leaves the selected object out (a view that draws it in a style of its own instead)."""
        dimmed = data.rows_of(self.dimmed)
        kept = np.ones(len(dimmed), bool)
        if without_selected:
            kept &= ~data.rows_of(frozenset({self.selected}))
        layers = [
            ("ground_truth", self.ground_truth, data.labels, GROUND_TRUTH_STYLE),
            ("lidar", self.lidar, data.proposals, LIDAR_STYLE),
            ("dimmed", self.fused, data.fused[dimmed & kept], DIMMED_STYLE),
            ("fused", self.fused, data.fused[~dimmed & kept], FUSED_STYLE),
        ]
        return [(name, boxes, style) for name, enabled, boxes, style in layers if enabled]
