"""The camera view: image_2 with masks, depth-coloured LiDAR points and projected 3D boxes."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from fusion_core.geometry import BOX_EDGES, box_corners_rect, rect_to_image
from fusion_core.model import Boxes3D, Detections2D
from fusion_core.render.draw import draw_segments, draw_tag, splat_points
from fusion_core.render.style import RULE_COLOURS, BoxStyle, class_colour, depth_colours
from fusion_core.render.view_data import Layers, ViewData


@dataclass(frozen=True, slots=True)
class CameraOptions(Layers):
    """Which layers the camera view draws (:class:`Layers`, the masks, the tags), and how;
    points farther than ``max_depth_m`` share the far colour, box edges are cut at rect
    z = ``near_m``."""

    masks: bool = True
    tags: bool = True
    mask_opacity: float = 0.45
    point_radius_px: int = 1
    max_depth_m: float = 60.0
    near_m: float = 0.1


def render_camera(data: ViewData, options: CameraOptions = CameraOptions()) -> np.ndarray:
    """(H, W, 3) uint8 BGR: the frame's image_2 with the layers of ``options`` drawn on a copy.

    Drawn bottom to top: masks, points (coloured by depth, rect z), ground truth, LiDAR
    proposals, fused boxes, tags (class, rule, score above each fused box's projection).
    """
    image = data.frame.image.copy()
    P = data.frame.calib.P2
    if options.masks and data.detections is not None:
        tint_masks(image, data.detections, options.mask_opacity)
    if options.points:
        projected = data.frame.projected
        order = np.argsort(-projected.depth)  # far first, so near points stay on top
        colours = depth_colours(projected.depth[order], options.max_depth_m)
        splat_points(image, projected.uv[order], colours, options.point_radius_px)
    for _, boxes, style in options.box_layers(data):
        draw_wireframes(image, boxes, P, style, options.near_m)
    if options.tags and data.result is not None:
        starts, ends, owner = project_wireframes(data.fused.array7, P, options.near_m)
        for i, obj in enumerate(data.result.objects):
            ends_of_box = np.concatenate([starts[owner == i], ends[owner == i]])
            if len(ends_of_box) == 0:
                continue
            u, v = ends_of_box[:, 0].min(), ends_of_box[:, 1].min()
            text = f"{obj.class_name} {obj.provenance.rule.value} {obj.score:.2f}"
            draw_tag(image, text, (u, v - 2), RULE_COLOURS[obj.provenance.rule])
    return image


def tint_masks(image: np.ndarray, detections: Detections2D, opacity: float) -> None:
    """Blend each (H, W) instance mask of ``detections`` into the (H, W, 3) BGR ``image`` in
    place, ``opacity`` of its class colour; outline it."""
    if detections.mask is None:
        return
    for mask, class_name in zip(detections.mask, detections.class_name, strict=True):
        colour = np.array(class_colour(str(class_name)), np.float64)
        pixels = image[mask].astype(np.float64)
        image[mask] = np.rint((1 - opacity) * pixels + opacity * colour).astype(np.uint8)
        contours, _ = cv2.findContours(
            mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
        )
        cv2.drawContours(image, contours, -1, class_colour(str(class_name)), 1, cv2.LINE_8)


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
