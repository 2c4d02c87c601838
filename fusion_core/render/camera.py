"""The camera view: image_2 with masks, depth-coloured LiDAR points and projected 3D boxes."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from fusion_core.geometry import BOX_EDGES, box_corners_rect, rect_to_image
from fusion_core.model import Boxes3D, Detections2D
from fusion_core.render.draw import draw_segments, draw_tag, splat_points, tag_rect
from fusion_core.render.style import (
    HAND_MADE_TAG_COLOUR,
    RULE_COLOURS,
    SELECTED_COLOUR,
    SELECTED_HALO_STYLE,
    UNUSED_MASK_COLOUR,
    BoxStyle,
    Colour,
    class_colour,
    cluster_colour,
    point_colours,
)
from fusion_core.render.view_data import Layers, ViewData


@dataclass(frozen=True, slots=True)
class CameraOptions(Layers):
    """Which layers the camera view draws (:class:`Layers`), and how;
    points farther than ``max_depth_m`` share the far colour, box edges are cut at rect
    z = ``near_m``. ``mask_colours``: "class" tints each mask in its class colour, "object" in
    the cluster colour of the fused object made from it (the colour of its points in the
    bird's-eye view), grey where no fused object was. ``tag_scale``: the tags' font scale
    (0.4: about 7 px high)."""

    tag_scale: float = 0.4
    mask_colours: str = "class"
    mask_opacity: float = 0.45
    point_radius_px: int = 1
    max_depth_m: float = 60.0
    near_m: float = 0.1


def render_camera(data: ViewData, options: CameraOptions = CameraOptions()) -> np.ndarray:
    """(H, W, 3) uint8 BGR: the frame's image_2 with the layers of ``options`` drawn on a copy.

    Drawn bottom to top: masks, points (coloured by ``options.point_colours``), ground truth, LiDAR
    proposals, fused boxes, tags (class, rule, score above each fused box's projection). The
    selected object's mask is outlined, its points and its box drawn in the selection colour.
    """
    image = data.frame.image.copy()
    P = data.frame.calib.P2
    selected = data.row_of(options.selected)
    if options.masks and data.detections is not None:
        colours = _mask_colours(data, options)
        tint_masks(image, data.detections, options.mask_opacity, colours)
        camera_index = None if selected is None else _camera_index(data, selected)
        if camera_index is not None and data.detections.mask is not None:
            _outline(image, data.detections.mask[camera_index], SELECTED_COLOUR, 2)
    if options.points:
        projected = data.frame.projected
        order = np.argsort(-projected.depth)  # far first, so near points stay on top
        rows = projected.index[order]
        colours = point_colours(
            projected.points_rect[order],
            data.frame.points_velo[rows, 3],
            options.point_colours,
            options.max_depth_m,
        )
        if selected is not None:
            colours[data.points_in_fused[rows, selected]] = SELECTED_COLOUR
        splat_points(image, projected.uv[order], colours, options.point_radius_px)
    for _, boxes, style in options.box_layers(data):
        draw_wireframes(image, boxes, P, style, options.near_m)
    if selected is not None and options.fused:
        box = data.fused[selected]
        draw_wireframes(image, box, P, SELECTED_HALO_STYLE, options.near_m)
        draw_wireframes(image, box, P, options.style_of(options.selected), options.near_m)
    _draw_candidate(image, data, options)
    if options.tags and data.result is not None:
        _draw_tags(image, data, options)
    return image


def _draw_candidate(image: np.ndarray, data: ViewData, options: CameraOptions) -> None:
    """The chosen input (:attr:`Layers.candidate`): a detection's mask outlined, a LiDAR
    proposal's box over a halo, in the selection colour."""
    box = options.candidate_box(data)
    if box is not None:
        draw_wireframes(image, box, data.frame.calib.P2, SELECTED_HALO_STYLE, options.near_m)
    stream, row = options.chosen_candidate or ("", -1)
    detections = data.detections
    if stream == "camera" and detections is not None and detections.mask is not None:
        if 0 <= row < len(detections):
            _outline(image, detections.mask[row], SELECTED_COLOUR, 3)


def _draw_tags(image: np.ndarray, data: ViewData, options: CameraOptions) -> None:
    """Each fused object's tag (class, rule, score) above its projected box, the nearest
    first; a farther tag that would cover a nearer one is left out (the selected object's is
    always drawn)."""
    starts, ends, owner = project_wireframes(data.fused.array7, data.frame.calib.P2, options.near_m)
    drawn: list[tuple[int, int, int, int]] = []
    order = np.argsort(data.fused.location[:, 2], kind="stable")
    order = sorted(order, key=lambda i: data.result.objects[i].object_id != options.selected)
    for i in order:
        obj = data.result.objects[i]
        ends_of_box = np.concatenate([starts[owner == i], ends[owner == i]])
        if len(ends_of_box) == 0 or obj.object_id in options.dimmed:
            continue
        u, v = ends_of_box[:, 0].min(), ends_of_box[:, 1].min()
        rule = None if obj.provenance is None else obj.provenance.rule
        made = "by hand" if rule is None else rule.value
        colour = HAND_MADE_TAG_COLOUR if rule is None else RULE_COLOURS[rule]
        text = f"{obj.class_name} {made} {obj.score:.2f}"
        plate = tag_rect(image, text, (u, v - 2), options.tag_scale)
        if any(_overlap(plate, other) for other in drawn):
            continue
        draw_tag(image, text, (u, v - 2), colour, options.tag_scale)
        drawn.append(plate)


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    """Whether two (left, top, right, bottom) pixel rectangles share a pixel."""
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def tint_masks(
    image: np.ndarray,
    detections: Detections2D,
    opacity: float,
    colours: list[Colour] | None = None,
) -> None:
    """Blend each (H, W) instance mask of ``detections`` into the (H, W, 3) BGR ``image`` in
    place, ``opacity`` of its colour (``colours[k]``; default its class colour); outline it.
    Only the mask's bounding window of the image is touched."""
    if detections.mask is None:
        return
    if colours is None:
        colours = [class_colour(str(c)) for c in detections.class_name]
    for mask, colour in zip(detections.mask, colours, strict=True):
        window = _bounding_window(mask)
        if window is None:
            continue
        inside, pixels = mask[window], image[window]
        tinted = np.rint((1 - opacity) * pixels[inside] + opacity * np.array(colour, np.float64))
        pixels[inside] = tinted.astype(np.uint8)
        _outline(image, mask, colour, 1)


def _bounding_window(mask: np.ndarray) -> tuple[slice, slice] | None:
    """(rows, cols) slices of the smallest window holding every pixel of (H, W) ``mask``."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return None
    return slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1)


def _outline(image: np.ndarray, mask: np.ndarray, colour: Colour, thickness_px: int) -> None:
    """Draw the outer contours of (H, W) ``mask`` on ``image`` in place."""
    window = _bounding_window(mask)
    if window is None:
        return
    rows, cols = window
    contours, _ = cv2.findContours(
        mask[window].astype(np.uint8),
        cv2.RETR_EXTERNAL,
        cv2.CHAIN_APPROX_SIMPLE,
        offset=(int(cols.start), int(rows.start)),
    )
    cv2.drawContours(image, contours, -1, colour, thickness_px, cv2.LINE_8)


def _camera_index(data: ViewData, row: int) -> int | None:
    """The camera detection fused object ``row`` was made from (None: none)."""
    provenance = data.result.objects[row].provenance
    return None if provenance is None else provenance.camera_index


def _mask_colours(data: ViewData, options: CameraOptions) -> list[Colour]:
    """The tint of each camera detection's mask under ``options.mask_colours`` ("class" or
    "object"; a dimmed object's mask is tinted as if no object came from it)."""
    detections, scheme = data.detections, options.mask_colours
    if scheme == "class":
        return [class_colour(str(c)) for c in detections.class_name]
    if scheme != "object":
        raise ValueError(f"mask_colours: expected 'class' or 'object', got {scheme!r}")
    colours = [UNUSED_MASK_COLOUR] * len(detections)
    for row, obj in enumerate(() if data.result is None else data.result.objects):
        index = _camera_index(data, row)
        if index is not None and index < len(colours) and obj.object_id not in options.dimmed:
            colours[index] = cluster_colour(row)
    return colours


def project_wireframes(
    boxes7: np.ndarray, P: np.ndarray, near_m: float = 0.1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project the 12 edges of each (N, 7) rect box into the image with ``P`` (3, 4).

    Edges are clipped to the plane z = ``near_m`` first, so boxes partly behind the camera keep
    their visible part. Returns (K, 2) start and end pixels and (K,) the box index of each edge.
    """
    corners = box_corners_rect(boxes7).reshape(-1, 8, 3)
    a = corners[:, BOX_EDGES[:, 0]].reshape(-1, 3)
    b = corners[:, BOX_EDGES[:, 1]].reshape(-1, 3)
    owner = np.repeat(np.arange(len(corners)), len(BOX_EDGES))
    keep = (a[:, 2] >= near_m) | (b[:, 2] >= near_m)
    a, b, owner = a[keep], b[keep], owner[keep]
    a, b = _onto_near_plane(a, b, near_m), _onto_near_plane(b, a, near_m)
    uv_a, _ = rect_to_image(a, P)
    uv_b, _ = rect_to_image(b, P)
    return uv_a, uv_b, owner


def _onto_near_plane(p: np.ndarray, q: np.ndarray, near_m: float) -> np.ndarray:
    """(K, 3) points ``p``, those behind z = ``near_m`` moved onto it along the segment to ``q``."""
    behind = p[:, 2] < near_m
    step = np.where(behind, q[:, 2] - p[:, 2], 1.0)  # non-zero: q is in front where p is behind
    t = np.where(behind, (near_m - p[:, 2]) / step, 0.0)
    return p + t[:, None] * (q - p)


def draw_wireframes(
    image: np.ndarray, boxes: Boxes3D, P: np.ndarray, style: BoxStyle, near_m: float = 0.1
) -> None:
    """Draw the wireframes of rect ``boxes`` projected with ``P`` (3, 4) onto the (H, W, 3) BGR
    ``image`` in place, each in ``style``."""
    if len(boxes) == 0:
        return
    starts, ends, owner = project_wireframes(boxes.array7, P, near_m)
    for i, class_name in enumerate(boxes.class_name):
        mine = owner == i
        draw_segments(
            image,
            starts[mine],
            ends[mine],
            style.colour_for(str(class_name)),
            style.thickness_px,
            style.dash_px,
        )
