"""Drawing primitives on BGR uint8 images: (dashed) segments, tags, point splats."""

from __future__ import annotations

import cv2
import numpy as np

from fusion_core.render.style import TEXT_COLOUR, Colour

_FONT = cv2.FONT_HERSHEY_SIMPLEX
# cv2 drawing takes int coordinates; clamp far-off points so they stay representable.
_COORD_LIMIT = 1e6


def draw_segments(
    image: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    colour: Colour,
    thickness_px: int = 1,
    dash_px: int | None = None,
) -> None:
    """Draw K segments ``starts[k] → ends[k]`` ((K, 2) pixel (u, v)) in place, solid or dashed.

    Segments are clipped to the image first, so dashes are only laid where they can be seen.
    """
    height, width = image.shape[:2]
    rect = (0, 0, width, height)
    starts = np.clip(np.asarray(starts, np.float64), -_COORD_LIMIT, _COORD_LIMIT)
    ends = np.clip(np.asarray(ends, np.float64), -_COORD_LIMIT, _COORD_LIMIT)
    visible = []
    for start, end in zip(np.rint(starts).astype(int), np.rint(ends).astype(int), strict=True):
        inside, p, q = cv2.clipLine(rect, tuple(map(int, start)), tuple(map(int, end)))
        if inside:
            visible.append((p, q))
    if not visible:
        return
    pieces = np.array(visible, np.float64)  # (K, 2 ends, 2)
    if dash_px is not None:
        pieces = _dashes(pieces[:, 0], pieces[:, 1], dash_px)
    # One call for every segment: a 2-point open polyline draws exactly as cv2.line does.
    cv2.polylines(image, list(np.rint(pieces).astype(np.int32)), False, colour, thickness_px)


def _dashes(p: np.ndarray, q: np.ndarray, dash_px: int) -> np.ndarray:
    """(D, 2, 2) dashes of ``dash_px`` with gaps of the same length along the K segments
    ``p[k] → q[k]`` ((K, 2) pixels), each starting with a dash at ``p[k]``."""
    length = np.maximum(np.hypot(*(q - p).T), 1.0)
    count = np.ceil(length / (2 * dash_px)).astype(np.intp)
    segment = np.repeat(np.arange(len(p)), count)
    k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    t0 = 2 * dash_px * k / length[segment]
    t1 = np.minimum(t0 + dash_px / length[segment], 1.0)
    direction = q[segment] - p[segment]
    a = p[segment] + t0[:, None] * direction
    b = p[segment] + t1[:, None] * direction
    return np.stack([a, b], axis=1)


def draw_polygons(
    image: np.ndarray,
    polygons: np.ndarray,
    colour: Colour,
    thickness_px: int = 1,
    dash_px: int | None = None,
) -> None:
    """Draw the closed outlines of (N, K, 2) pixel polygons in place."""
    polygons = np.asarray(polygons, np.float64)
    if len(polygons) == 0:
        return
    starts = polygons.reshape(-1, 2)
    ends = np.roll(polygons, -1, axis=1).reshape(-1, 2)
    draw_segments(image, starts, ends, colour, thickness_px, dash_px)


def draw_tag(
    image: np.ndarray,
    text: str,
    anchor_uv: tuple[float, float],
    colour: Colour,
    scale: float = 0.4,
) -> None:
    """Draw ``text`` on a filled ``colour`` plate whose bottom-left corner is ``anchor_uv``,
    moved inside the image where it would leave it (:func:`tag_rect`)."""
    left, top, right, bottom = tag_rect(image, text, anchor_uv, scale)
    baseline = cv2.getTextSize(text, _FONT, scale, 1)[1]
    cv2.rectangle(image, (left, top), (right, bottom), colour, cv2.FILLED)
    cv2.putText(
        image,
        text,
        (left + 2, bottom - baseline),
        _FONT,
        scale,
        _text_colour_on(colour),
        1,
        cv2.LINE_AA,
    )


def tag_rect(
    image: np.ndarray, text: str, anchor_uv: tuple[float, float], scale: float = 0.4
) -> tuple[int, int, int, int]:
    """(left, top, right, bottom) pixels of the plate :func:`draw_tag` draws for ``text``."""
    (text_w, text_h), baseline = cv2.getTextSize(text, _FONT, scale, 1)
    height, width = image.shape[:2]
    u = int(np.clip(anchor_uv[0], 0, max(width - text_w - 4, 0)))
    v = int(np.clip(anchor_uv[1], text_h + baseline + 2, height - 1))
    return u, v - text_h - baseline - 2, u + text_w + 4, v


def _text_colour_on(colour: Colour) -> Colour:
    """Black on light plates, white on dark ones."""
    b, g, r = colour
    return (0, 0, 0) if 0.114 * b + 0.587 * g + 0.299 * r > 140 else TEXT_COLOUR


def splat_points(image: np.ndarray, uv: np.ndarray, colours: np.ndarray, radius_px: int) -> None:
    """Paint (N, 2) pixel points with (N, 3) uint8 colours in place as squares of side
    ``2 * radius_px - 1``; later points paint over earlier ones (pass them far to near)."""
    height, width = image.shape[:2]
    cols = np.rint(uv[:, 0]).astype(np.intp)
    rows = np.rint(uv[:, 1]).astype(np.intp)
    for dv in range(1 - radius_px, radius_px):
        for du in range(1 - radius_px, radius_px):
            r, c = rows + dv, cols + du
            inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
            image[r[inside], c[inside]] = colours[inside]
