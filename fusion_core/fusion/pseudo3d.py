"""Camera-only 3D boxes: the class size prior placed by two monocular depth cues.

* *ground contact*: the mask's bottom edge is where the object stands on the road; the ray of
  that pixel meets the ground plane at the depth of the object's nearest bottom edge. Its error
  grows as z² / (f · camera height) per pixel, so it is sharp near and vague far.
* *height*: the 2D box is the class's prior height seen at depth z = f · H / h_px; its relative
  error is that of the prior height plus that of the pixel height.

Each cue is used unless the edge it rests on is cut by the image border; where both are, they
are averaged with inverse-variance weights. The box, the prior's size, stands on the ground
behind that nearest edge by half the class's mean depth along a ray, under the centre of the
2D box, with the configured heading (a camera-only box's heading is not observed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.config import Pseudo3DConfig
from fusion_core.fusion.priors import ClassPrior
from fusion_core.geometry import image_to_rect
from fusion_core.model import Calibration
from fusion_core.pointcloud import GroundPlane


@dataclass(frozen=True, slots=True)
class DepthCue:
    """One monocular depth estimate: ``depth_m`` ± ``sigma_m`` (rect z of the near bottom edge)."""

    name: str
    depth_m: float
    sigma_m: float


def ground_contact_depth(
    u: float, v: float, calib: Calibration, ground: GroundPlane, sigma_px: float
) -> DepthCue | None:
    """Depth at which the ray of pixel (u, v) meets the ground, or None if it does not (at or
    above the horizon). ``sigma_m``: the change for a ``sigma_px`` error in v."""
    depth = _ray_ground_depth(u, v, calib.P2, ground)
    if depth is None:
        return None
    farther = _ray_ground_depth(u, v - sigma_px, calib.P2, ground)
    sigma = abs(farther - depth) if farther is not None else depth
    return DepthCue("ground contact", depth, max(sigma, 1e-3))


def height_depth(
    height_px: float, prior: ClassPrior, calib: Calibration, sigma_px: float
) -> DepthCue:
    """Depth at which the class's prior height spans ``height_px`` rows: z = f_y · H / h_px."""
    focal = calib.P2[1, 1]
    prior_h, spread_h = prior.hwl_m[0], prior.spread_hwl_m[0]
    depth = focal * prior_h / max(height_px, 1.0)
    relative = np.hypot(spread_h / prior_h, sigma_px / max(height_px, 1.0))
    return DepthCue("2D height", float(depth), float(depth * relative))


def fuse_cues(cues: list[DepthCue]) -> tuple[float, float]:
    """Inverse-variance mean ``(depth_m, sigma_m)`` of one or more cues."""
    weights = np.array([1.0 / c.sigma_m**2 for c in cues])
    depths = np.array([c.depth_m for c in cues])
    return float(weights @ depths / weights.sum()), float(1.0 / np.sqrt(weights.sum()))


def bottom_edge(mask: np.ndarray | None, xyxy: np.ndarray) -> tuple[float, float, float]:
    """``(u, v_bottom, v_top)`` of a detection: the centre column of its lowest mask pixels and
    the rows of its lowest and highest mask pixels (its box's where there is no mask)."""
    x1, y1, x2, y2 = xyxy
    if mask is None or not mask.any():
        return (x1 + x2) / 2, y2, y1
    rows = np.flatnonzero(mask.any(axis=1))
    bottom = rows[-1]
    columns = np.flatnonzero(mask[max(bottom - 2, 0) : bottom + 1].any(axis=0))
    return float(np.median(columns)) + 0.5, float(bottom) + 1.0, float(rows[0])


def pseudo3d_box(
    xyxy: np.ndarray,
    mask: np.ndarray | None,
    prior: ClassPrior,
    calib: Calibration,
    ground: GroundPlane,
    image_shape: tuple[int, int],
    config: Pseudo3DConfig,
) -> tuple[np.ndarray, str]:
    """The (7,) rect box ``[x, y, z, h, w, l, ry]`` of a camera detection from priors alone, and
    a sentence on the cues used."""
    height, _ = image_shape
    u, v_bottom, v_top = bottom_edge(mask, xyxy)
    bottom_cut = v_bottom >= height - config.border_margin_px
    top_cut = v_top <= config.border_margin_px
    cues = []
    contact = (
        None
        if bottom_cut
        else ground_contact_depth(u, v_bottom, calib, ground, config.edge_sigma_px)
    )
    if contact is not None:
        cues.append(contact)
    if not (top_cut or bottom_cut) or not cues:
        cues.append(height_depth(v_bottom - v_top, prior, calib, config.edge_sigma_px))
    near_depth, sigma = fuse_cues(cues)
    centre_u = (xyxy[0] + xyxy[2]) / 2
    near = image_to_rect(np.array([[centre_u, v_bottom]]), np.array([near_depth]), calib.P2)[0]
    ray = np.array([near[0], near[2]]) / max(float(np.hypot(near[0], near[2])), 1e-9)
    x, z = np.array([near[0], near[2]]) + prior.mean_ray_depth_m / 2 * ray
    y = float(ground.ground_y(np.array([x]), np.array([z]))[0])
    box = np.array([x, y, z, *prior.hwl_m, config.rotation_y_rad])
    used = " and ".join(f"{c.name} {c.depth_m:.1f} ± {c.sigma_m:.1f} m" for c in cues)
    return box, f"pseudo-3D: near edge at depth {near_depth:.1f} ± {sigma:.1f} m from {used}"


def _ray_ground_depth(u: float, v: float, P: np.ndarray, ground: GroundPlane) -> float | None:
    """Rect depth z where the ray of pixel (u, v) meets ``ground``, or None (no crossing ahead)."""
    at_one, at_two = image_to_rect(np.array([[u, v], [u, v]]), np.array([1.0, 2.0]), P)
    step = at_two - at_one  # the ray moves by this per metre of depth
    origin = at_one - step  # its point at depth 0
    rate = float(ground.normal @ step)
    if rate >= 0:
        return None
    depth = -(float(ground.normal @ origin) + ground.offset) / rate
    return depth if depth > 0 else None
