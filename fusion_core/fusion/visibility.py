"""Could the camera have seen a LiDAR box? How much of its image is hidden, and how tall it is.

The camera's silence is evidence against a LiDAR-only box only where the camera had a view of
it. A box's projected 2D box (its 8 corners projected, not clipped to the image) is *hidden*
where it lies outside the image or behind an object the camera saw nearer to the sensor: the
instance masks (2D boxes where there is no mask) of the camera objects whose 3D centre is
nearer than the box's. Only objects count: structure without a class (hedges, walls) is what a
weak LiDAR detector's false boxes are cut from, and would hide them from themselves. A box whose
projected height is below what the camera detector resolves is as unseen as a hidden one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.geometry import box_corners_rect, rect_to_image


@dataclass(frozen=True, slots=True)
class Occluder:
    """Something the camera saw: ``range_m`` its BEV distance from the sensor, ``xyxy`` (4,) its
    image box, ``mask`` (H, W) bool its instance mask or None."""

    range_m: float
    xyxy: np.ndarray
    mask: np.ndarray | None = None


@dataclass(frozen=True, slots=True)
class Visibility:
    """How well the camera could see a 3D box.

    ``hidden_fraction``: of its projected 2D box, the part outside the image or behind nearer
    objects (0..1); ``outside_fraction``: the part outside the image alone; ``height_px``: its
    projected height, pixels (0 when behind the camera).
    """

    hidden_fraction: float
    outside_fraction: float
    height_px: float

    def describe(self) -> str:
        return (
            f"{self.hidden_fraction:.2f} of its image hidden ({self.outside_fraction:.2f} outside "
            f"the image), {self.height_px:.0f} px tall"
        )


def box_visibility(
    box7: np.ndarray,
    occluders: list[Occluder],
    P2: np.ndarray,
    image_shape: tuple[int, int],
) -> Visibility:
    """The :class:`Visibility` of the (7,) rect box ``[x, y, z, h, w, l, ry]`` seen through the
    (3, 4) projection ``P2`` into an image of ``image_shape`` (H, W); ``occluders`` whose range is
    below the box centre's hide what they cover."""
    corners = box_corners_rect(np.asarray(box7, np.float64)[None])[0]
    uv, depth = rect_to_image(corners, P2)
    if (depth <= 0.1).any():
        return Visibility(1.0, 1.0, 0.0)
    u0, v0 = np.floor(uv.min(axis=0)).astype(int)
    u1, v1 = np.ceil(uv.max(axis=0)).astype(int)
    height, width = image_shape
    area = max((u1 - u0) * (v1 - v0), 1)
    c0, r0, c1, r1 = max(u0, 0), max(v0, 0), min(u1, width), min(v1, height)
    if c1 <= c0 or r1 <= r0:
        return Visibility(1.0, 1.0, float(v1 - v0))
    inside = (c1 - c0) * (r1 - r0)
    hidden = np.zeros((r1 - r0, c1 - c0), bool)
    box_range = float(np.hypot(box7[0], box7[2]))
    for occluder in occluders:
        if occluder.range_m < box_range:
            _cover(hidden, occluder, c0, r0)
    outside = (area - inside) / area
    return Visibility(float((area - inside + hidden.sum()) / area), float(outside), float(v1 - v0))


def _cover(hidden: np.ndarray, occluder: Occluder, c0: int, r0: int) -> None:
    """Mark in ``hidden`` (the crop at column c0, row r0) what ``occluder`` covers."""
    rows, cols = hidden.shape
    x1, y1, x2, y2 = np.round(occluder.xyxy).astype(int)
    a0, b0 = max(x1 - c0, 0), max(y1 - r0, 0)
    a1, b1 = min(x2 + 1 - c0, cols), min(y2 + 1 - r0, rows)
    if a1 <= a0 or b1 <= b0:
        return
    if occluder.mask is None:
        hidden[b0:b1, a0:a1] = True
    else:
        hidden[b0:b1, a0:a1] |= occluder.mask[r0 + b0 : r0 + b1, c0 + a0 : c0 + a1]
