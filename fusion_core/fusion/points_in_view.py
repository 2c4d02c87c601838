"""Step 1: the frame's points as the camera sees them, with the ground taken out.

The scan is projected into image_2 once per frame (``frame.projected``, cached on the Frame):
points in front of the camera whose pixel is inside the image. Here they get their integer
pixel and their height above the ground, a plane fitted per frame by RANSAC
(:func:`~fusion_core.pointcloud.fit_ground_plane`) or the flat-road prior ``camera_height_m``
below the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.config import LiftingConfig
from fusion_core.geometry import velo_to_rect
from fusion_core.model import Frame
from fusion_core.pointcloud import GroundFit, GroundPlane, fit_ground_plane

#: RANSAC scores its plane hypotheses on this many of the points near the expected road
RANSAC_SAMPLE_POINTS = 2000


@dataclass(frozen=True, slots=True, eq=False)
class PointsInView:
    """The points in view of one frame.

    ``pixel``: (M, 2) int64 (column, row) of each point's pixel in image_2.
    ``points_rect``: (M, 3) float64 rect-frame coordinates, metres.
    ``above_ground``: (M,) bool, higher than ``ground_clearance_m`` above ``ground``.
    ``object_points``: (K, 3) ``points_rect[above_ground]``, what objects are made of.
    ``ground``: the ground plane (rect frame); ``ground_fitted`` False where the prior is used.
    """

    pixel: np.ndarray
    points_rect: np.ndarray
    above_ground: np.ndarray
    object_points: np.ndarray
    ground: GroundPlane
    ground_fitted: bool


def fit_ground(points_rect: np.ndarray, config: LiftingConfig) -> tuple[GroundPlane, bool]:
    """The frame's ground plane from (M, 3) rect points and whether it was fitted.

    RANSAC draws its hypotheses from the points within ``ground_max_offset_m`` of the prior
    height; its plane is rejected for the flat prior when it is tilted more than
    ``ground_max_tilt_deg`` or passes more than ``ground_max_offset_m`` from the prior height.
    """
    prior = GroundPlane.level(config.camera_height_m)
    if config.ground_model == "camera_height":
        return prior, False
    plane = fit_ground_plane(
        points_rect,
        GroundFit(
            camera_height_m=config.camera_height_m,
            seed_band_m=config.ground_max_offset_m,
            inlier_m=config.ground_inlier_m,
            max_tilt_deg=config.ground_max_tilt_deg,
            sample_points=RANSAC_SAMPLE_POINTS,
        ),
    )
    tilted = -plane.normal[1] < np.cos(np.radians(config.ground_max_tilt_deg))
    if tilted or abs(plane.offset - config.camera_height_m) > config.ground_max_offset_m:
        return prior, False
    is_prior = np.array_equal(plane.normal, prior.normal) and plane.offset == prior.offset
    return plane, not is_prior


def points_in_view(frame: Frame, config: LiftingConfig) -> PointsInView:
    """The frame's points in view, their pixels and which of them stand above the ground."""
    projected = frame.projected
    pixel = np.floor(projected.uv).astype(np.int64)
    points = projected.points_rect
    ground, fitted = fit_ground(points, config)
    above = ground.height(points) > config.ground_clearance_m
    return PointsInView(pixel, points, above, points[above], ground, fitted)


def scan_above_ground(frame: Frame, config: LiftingConfig) -> tuple[np.ndarray, GroundPlane]:
    """The (K, 3) rect points of the frame's whole scan (in view or not: the LiDAR sees past the
    image) higher than ``ground_clearance_m`` above the ground fitted to its points in view,
    and that ground: what :func:`~fusion_core.fusion.fit.fit_box` fits a box to."""
    ground = points_in_view(frame, config).ground
    points = velo_to_rect(frame.points_velo[:, :3], frame.calib)
    return points[ground.height(points) > config.ground_clearance_m], ground
