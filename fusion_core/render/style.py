"""Colours and line styles shared by every view (camera, bird's-eye, 3D), all BGR uint8.

The three kinds of box are styled apart the same way in every view:

* *fused* objects: solid, thick, in their class colour;
* *LiDAR proposals* (the LiDAR stream's input boxes): dashed, thin, in their class colour;
* *ground truth*: solid, thin, in one fixed colour (:data:`GROUND_TRUTH_COLOUR`).

The *selected* object (the reviewer's selection) is drawn over a halo of
:data:`SELECTED_COLOUR`, and the points inside its box take that colour; *dimmed* objects (a
review's rejected labels) are thin, dotted and grey, without tag or cluster colour.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from fusion_core.model import Rule

Colour = tuple[int, int, int]

CLASS_COLOURS: dict[str, Colour] = {
    "Car": (255, 160, 0),  # azure
    "Van": (255, 90, 120),  # violet blue
    "Truck": (200, 120, 255),  # pink
    "Pedestrian": (64, 64, 255),  # red
    "Person_sitting": (120, 40, 200),  # crimson
    "Cyclist": (0, 200, 255),  # amber
    "Tram": (180, 180, 0),  # teal
    "Misc": (160, 160, 160),
    "DontCare": (90, 90, 90),
}
OTHER_CLASS_COLOUR: Colour = (200, 200, 200)
GROUND_TRUTH_COLOUR: Colour = (0, 255, 0)
BACKGROUND_COLOUR: Colour = (28, 24, 24)
GRID_COLOUR: Colour = (70, 66, 66)
TEXT_COLOUR: Colour = (255, 255, 255)
MATCH_LINE_COLOUR: Colour = (255, 255, 255)
SELECTED_COLOUR: Colour = (255, 255, 255)
UNUSED_MASK_COLOUR: Colour = (150, 150, 150)  # a camera detection no fused object came from
DIMMED_COLOUR: Colour = (140, 140, 140)
HAND_MADE_TAG_COLOUR: Colour = (200, 200, 200)  # the tag of a review label drawn by hand
RULE_COLOURS: dict[Rule, Colour] = {  # the tags' plates: each rule its own hue
    Rule.MATCHED: (0, 255, 255),  # yellow
    Rule.RESCUED: (0, 140, 255),  # orange
    Rule.OVERRIDE_CLUSTER: (255, 0, 255),  # magenta
    Rule.OVERRIDE_PRIOR: (255, 60, 150),  # violet
    Rule.TRACK_CONFIRMED: (0, 255, 128),  # chartreuse
}
#: what each role's colour means, as a view's legend says it
ROLE_COLOURS: dict[str, Colour] = {
    "ground truth": GROUND_TRUTH_COLOUR,
    **{rule.value: colour for rule, colour in RULE_COLOURS.items()},
    "drawn by hand": HAND_MADE_TAG_COLOUR,
    "selected": SELECTED_COLOUR,
}
#: the least hue difference between a mask or cluster colour and a role colour, degrees
ROLE_HUE_MARGIN_DEG = 20.0
# Distinct colours for point clusters and masks (one per fused object), cycled; none of them
# near a role colour's hue, so that an outline or tag never vanishes on a mask.
CLUSTER_PALETTE: tuple[Colour, ...] = (
    (75, 25, 230),  # crimson
    (200, 130, 0),  # steel blue
    (240, 240, 70),  # cyan
    (240, 110, 70),  # royal blue
    (150, 200, 0),  # teal
    (40, 40, 255),  # red
    (170, 80, 255),  # pink
    (255, 190, 120),  # sky blue
)


@dataclass(frozen=True, slots=True)
class BoxStyle:
    """How one kind of box is drawn: ``colour`` None means the class colour; ``dash_px`` None
    means solid, else the dash and gap length in pixels; ``thickness_px`` the line width."""

    thickness_px: int
    colour: Colour | None = None
    dash_px: int | None = None

    def colour_for(self, class_name: str) -> Colour:
        return self.colour if self.colour is not None else class_colour(class_name)


FUSED_STYLE = BoxStyle(thickness_px=2)
LIDAR_STYLE = BoxStyle(thickness_px=1, dash_px=6)
GROUND_TRUTH_STYLE = BoxStyle(thickness_px=1, colour=GROUND_TRUTH_COLOUR)
DIMMED_STYLE = BoxStyle(thickness_px=1, colour=DIMMED_COLOUR, dash_px=3)
SELECTED_HALO_STYLE = BoxStyle(thickness_px=FUSED_STYLE.thickness_px + 2, colour=SELECTED_COLOUR)


def class_colour(class_name: str) -> Colour:
    """BGR colour of a class name (KITTI classes; anything else gets a neutral grey)."""
    return CLASS_COLOURS.get(class_name, OTHER_CLASS_COLOUR)


def cluster_colour(index: int) -> Colour:
    """BGR colour of the ``index``-th point cluster."""
    return CLUSTER_PALETTE[index % len(CLUSTER_PALETTE)]


#: (256, 3) uint8 BGR: the turbo colormap every point colouring reads, low blue to high red
COLOUR_SCALE = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_TURBO)[:, 0]

#: what points may be coloured by: rect z, height above the camera (rect −y), the scan's
#: reflectance column, distance from the camera (rect x, y, z); the first is the default
POINT_COLOUR_MODES = ("depth", "height", "intensity", "distance")
HEIGHT_RANGE_M = (-2.0, 1.0)  # rect −y coloured from blue (below the road) to red (above roofs)


def depth_colours(depth_m: np.ndarray, max_depth_m: float = 60.0) -> np.ndarray:
    """(N,) depths in metres → (N, 3) uint8 BGR on the turbo colormap: near red, far blue."""
    return _on_scale(1.0 - np.asarray(depth_m, np.float64) / max_depth_m)


def point_colours(
    points_rect: np.ndarray, reflectance: np.ndarray, mode: str, max_depth_m: float = 60.0
) -> np.ndarray:
    """(N, 3) rect points and their (N,) reflectance (0 … 1) → (N, 3) uint8 BGR coloured by
    ``mode`` (one of :data:`POINT_COLOUR_MODES`): depth and distance near red, far blue (beyond
    ``max_depth_m`` all blue); height (over :data:`HEIGHT_RANGE_M`) and intensity high red."""
    if mode == "depth":
        return depth_colours(points_rect[:, 2], max_depth_m)
    if mode == "distance":
        return depth_colours(np.linalg.norm(points_rect, axis=1), max_depth_m)
    if mode == "height":
        low, high = HEIGHT_RANGE_M
        return _on_scale((-points_rect[:, 1] - low) / (high - low))
    if mode == "intensity":
        return _on_scale(np.asarray(reflectance, np.float64))
    raise ValueError(f"mode: expected one of {', '.join(POINT_COLOUR_MODES)}, got {mode!r}")


def _on_scale(fraction: np.ndarray) -> np.ndarray:
    """(N,) values, 0 … 1 (clipped) → (N, 3) uint8 BGR along :data:`COLOUR_SCALE`."""
    return COLOUR_SCALE[(np.clip(fraction, 0.0, 1.0) * 255).astype(np.intp)]
