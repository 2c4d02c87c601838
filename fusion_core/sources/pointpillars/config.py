"""The KITTI 3-class PointPillars setup of github zhulf0804/PointPillars (= mmdetection3d's
``pointpillars_hv_secfpn_kitti`` 3-class config): pillar grid, anchors and test thresholds.

All lengths are metres in the velo frame (x forward, y left, z up); angles are radians.
"""

from __future__ import annotations

from dataclasses import dataclass

#: the two checkpoint layouts the converter reads (see docs/pointpillars.md)
FORMATS = ("zhulf0804", "mmdet3d")
#: the converted network's ONNX inputs and outputs (see onnx_export)
INPUTS = ("pillar_features", "pillar_coords")
OUTPUTS = ("cls_logits", "box_deltas", "dir_logits")


@dataclass(frozen=True, slots=True)
class AnchorClass:
    """One class's anchor: KITTI class name, size (width, length, height) and bottom height.

    At yaw 0 (zhulf0804's convention) the width runs along velo x and the length along velo y.
    """

    name: str
    width_m: float
    length_m: float
    height_m: float
    bottom_z_m: float


@dataclass(frozen=True, slots=True)
class PointPillarsConfig:
    """Pillarisation, anchors and decoding of the KITTI 3-class model (test-time values)."""

    #: (x_min, y_min, z_min, x_max, y_max, z_max) of the points the network sees
    point_range_m: tuple[float, ...] = (0.0, -39.68, -3.0, 69.12, 39.68, 1.0)
    #: pillar size (x, y, z); z spans the whole range, so there is one pillar per (x, y) cell
    voxel_size_m: tuple[float, float, float] = (0.16, 0.16, 4.0)
    max_points_per_pillar: int = 32
    #: zhulf0804 and mmdet3d use 16000 pillars in training and 40000 at test time
    max_pillars: int = 40000
    #: in the head's channel order: label 0 Pedestrian, 1 Cyclist, 2 Car
    anchor_classes: tuple[AnchorClass, ...] = (
        AnchorClass("Pedestrian", 0.6, 0.8, 1.73, -0.6),
        AnchorClass("Cyclist", 0.6, 1.76, 1.73, -0.6),
        AnchorClass("Car", 1.6, 3.9, 1.56, -1.78),
    )
    #: the two anchor yaws of both repositories (1.57, not exactly π/2)
    anchor_rotations_rad: tuple[float, ...] = (0.0, 1.57)
    #: the head's maps are the pillar grid downsampled by this factor
    head_stride: int = 2
    #: anchors kept by best class score before NMS
    nms_pre: int = 100
    score_threshold: float = 0.1
    #: rotated BEV IoU above which the lower-scored box of a class is suppressed
    nms_iou_threshold: float = 0.01
    max_detections: int = 50
    #: boxes whose bottom centre lies outside this (x_min, y_min, z_min, x_max, y_max, z_max)
    #: are dropped (zhulf0804's ``pcd_limit_range``)
    output_range_m: tuple[float, ...] = (0.0, -40.0, -3.0, 70.4, 40.0, 0.0)
    #: apply zhulf0804's test-time image_2 filter (``corners_reach_image``)
    keep_only_in_image: bool = True

    @property
    def voxel_counts(self) -> tuple[int, int, int]:
        """(nx, ny, nz) voxels of the point range along velo x, y, z: (432, 496, 1)."""
        x0, y0, z0, x1, y1, z1 = self.point_range_m
        size_x, size_y, size_z = self.voxel_size_m
        return round((x1 - x0) / size_x), round((y1 - y0) / size_y), round((z1 - z0) / size_z)

    @property
    def grid_shape(self) -> tuple[int, int]:
        """(rows, columns) = (ny, nx) of the pillar grid / BEV canvas: (496, 432)."""
        nx, ny, _ = self.voxel_counts
        return ny, nx

    @property
    def head_shape(self) -> tuple[int, int]:
        """(rows, columns) of the head's output maps: (248, 216)."""
        rows, cols = self.grid_shape
        return rows // self.head_stride, cols // self.head_stride

    @property
    def class_names(self) -> tuple[str, ...]:
        return tuple(anchor.name for anchor in self.anchor_classes)

    @property
    def anchors_per_cell(self) -> int:
        return len(self.anchor_classes) * len(self.anchor_rotations_rad)
