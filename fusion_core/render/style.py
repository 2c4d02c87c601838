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


_DEPTH_LUT = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_TURBO)[:, 0]


def depth_colours(depth_m: np.ndarray, max_depth_m: float = 60.0) -> np.ndarray:
    """(N,) depths in metres → (N, 3) uint8 BGR on the turbo colormap: near red, far blue."""
    scaled = 1.0 - np.clip(np.asarray(depth_m, np.float64) / max_depth_m, 0.0, 1.0)
    return _DEPTH_LUT[(scaled * 255).astype(np.intp)]
