"""The bird's-eye view: the rect (x, z) plane seen from above, forward (+z) up the image."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from fusion_core.geometry import bev_corners
from fusion_core.model import Boxes3D
from fusion_core.render.draw import draw_polygons, draw_segments, draw_tag, splat_points
from fusion_core.render.style import (
    BACKGROUND_COLOUR,
    GRID_COLOUR,
    MATCH_LINE_COLOUR,
    SELECTED_COLOUR,
    SELECTED_HALO_STYLE,
    TEXT_COLOUR,
    BoxStyle,
    class_colour,
    cluster_colour,
    point_colours,
)
from fusion_core.render.view_data import Layers, ViewData


@dataclass(frozen=True, slots=True)
class BevView:
    """The pixel ↔ metre mapping of a bird's-eye image.

    The image covers rect x in ``x_range_m`` (left → right) and rect z in ``z_range_m``
    (bottom → top) at ``metres_per_pixel``. Pixel coordinates follow OpenCV: (col, row), integer
    values at pixel centres, so pixel (c, r) is centred on x = x_min + (c + ½)·m/px,
    z = z_max − (r + ½)·m/px.
    """

    x_range_m: tuple[float, float] = (-30.0, 30.0)
    z_range_m: tuple[float, float] = (-2.0, 70.0)
    metres_per_pixel: float = 0.08

    @property
    def width_px(self) -> int:
        return round((self.x_range_m[1] - self.x_range_m[0]) / self.metres_per_pixel)

    @property
    def height_px(self) -> int:
        return round((self.z_range_m[1] - self.z_range_m[0]) / self.metres_per_pixel)

    def to_pixel(self, xz: np.ndarray) -> np.ndarray:
        """(N, 2) rect (x, z) metres → (N, 2) float pixel (col, row)."""
        xz = np.asarray(xz, np.float64).reshape(-1, 2)
        col = (xz[:, 0] - self.x_range_m[0]) / self.metres_per_pixel - 0.5
        row = (self.z_range_m[1] - xz[:, 1]) / self.metres_per_pixel - 0.5
        return np.column_stack([col, row])

    def to_metres(self, pixels: np.ndarray) -> np.ndarray:
        """(N, 2) pixel (col, row) → (N, 2) rect (x, z) metres; the inverse of :meth:`to_pixel`."""
        pixels = np.asarray(pixels, np.float64).reshape(-1, 2)
        x = self.x_range_m[0] + (pixels[:, 0] + 0.5) * self.metres_per_pixel
        z = self.z_range_m[1] - (pixels[:, 1] + 0.5) * self.metres_per_pixel
        return np.column_stack([x, z])


@dataclass(frozen=True, slots=True)
class BevOptions(Layers):
    """Which layers the bird's-eye view draws (:class:`Layers`, point clusters, match lines,
    the grid every ``grid_step_m``), and how."""

    clusters: bool = True
    matches: bool = True
    grid: bool = True
    grid_step_m: float = 10.0
    point_radius_px: int = 1
    heading_mark_fraction: float = 0.35


def render_bev(
    data: ViewData,
    view: BevView = BevView(),
    options: BevOptions = BevOptions(),
    base: np.ndarray | None = None,
) -> np.ndarray:
    """(view.height_px, view.width_px, 3) uint8 BGR bird's-eye image of the frame.

    Drawn bottom to top: grid, points (those inside a fused box in that object's cluster colour),
    ground truth, LiDAR proposals, fused boxes with heading marks, match lines from each lifted
    camera centre to its LiDAR box centre labelled with the distance. The selected object's box
    is drawn over a halo of the selection colour, its points larger in that colour on top.
    ``base``: :func:`render_bev_base` of the same data, view and options, drawn already (the
    rest is drawn on a copy of it: another selection need not draw the points again).
    """
    image = render_bev_base(data, view, options) if base is None else base.copy()
    for _, boxes, style in options.box_layers(data):
        draw_bev_boxes(image, boxes, view, style, options.heading_mark_fraction)
    selected = data.row_of(options.selected)
    if selected is not None and options.fused:
        box, fraction = data.fused[selected], options.heading_mark_fraction
        draw_bev_boxes(image, box, view, SELECTED_HALO_STYLE, fraction)
        draw_bev_boxes(image, box, view, options.style_of(options.selected), fraction)
    candidate = options.candidate_box(data)
    if candidate is not None:
        draw_bev_boxes(image, candidate, view, SELECTED_HALO_STYLE, options.heading_mark_fraction)
    if selected is not None and options.points:  # on top of the outline they are judged by
        in_box = data.points_rect[data.points_in_fused[:, selected]][:, [0, 2]]
        colours = np.full((len(in_box), 3), SELECTED_COLOUR, np.uint8)
        splat_points(image, view.to_pixel(in_box), colours, options.point_radius_px + 1)
    if options.matches:
        _draw_matches(image, data, view, options.dimmed)
    _draw_ego(image, view)
    return image


def render_bev_base(data: ViewData, view: BevView, options: BevOptions) -> np.ndarray:
    """The bottom of :func:`render_bev`, which neither the selection nor the chosen candidate
    changes: the grid and the points (the selected object's are drawn over them later)."""
    image = np.full((view.height_px, view.width_px, 3), BACKGROUND_COLOUR, np.uint8)
    if options.grid:
        _draw_grid(image, view, options.grid_step_m)
    if options.points:
        _draw_points(image, data, view, options)
    return image


def draw_bev_boxes(
    image: np.ndarray, boxes: Boxes3D, view: BevView, style: BoxStyle, heading_fraction: float
) -> None:
    """Draw each rect box's footprint on the bird's-eye ``image`` of ``view`` in place, with a
    heading mark: a tick from the middle of its front edge (the +length side) reaching
    ``heading_fraction`` of the way to the centre."""
    if len(boxes) == 0:
        return
    corners = bev_corners(boxes.array7)  # (N, 4, 2) rect (x, z)
    pixels = view.to_pixel(corners.reshape(-1, 2)).reshape(-1, 4, 2)
    front = (pixels[:, 0] + pixels[:, 1]) / 2
    centre = pixels.mean(axis=1)
    tick_end = front + heading_fraction * (centre - front)
    for i, class_name in enumerate(boxes.class_name):
        colour = style.colour_for(str(class_name))
        draw_polygons(image, pixels[i : i + 1], colour, style.thickness_px, style.dash_px)
        draw_segments(image, front[i : i + 1], tick_end[i : i + 1], colour, style.thickness_px)


def _draw_points(image: np.ndarray, data: ViewData, view: BevView, options: BevOptions) -> None:
    """The points in view by ``options.point_colours`` (depth, the view's own axis: grey by
    reflectance); those inside a fused box in its cluster colour."""
    xz = data.points_rect[:, [0, 2]]
    inside = (
        (xz[:, 0] >= view.x_range_m[0])
        & (xz[:, 0] < view.x_range_m[1])
        & (xz[:, 1] >= view.z_range_m[0])
        & (xz[:, 1] < view.z_range_m[1])
    )
    xz, reflectance = xz[inside], data.frame.points_velo[inside, 3]
    if options.point_colours == "depth":
        grey = (110 + 120 * np.clip(reflectance, 0, 1)).astype(np.uint8)
        colours = np.repeat(grey[:, None], 3, axis=1)
    else:
        rect = data.points_rect[inside]
        colours = point_colours(rect, reflectance, options.point_colours)
    pixels, fused = view.to_pixel(xz), data.fused
    in_any = np.zeros(len(xz), bool)
    if options.clusters and len(fused):
        owner = data.points_in_fused[inside] & ~data.rows_of(options.dimmed)  # (N, M)
        in_any = owner.any(axis=1)
        palette = np.array([cluster_colour(i) for i in range(len(fused))], np.uint8)
        colours[in_any] = palette[owner[in_any].argmax(axis=1)]
    for drawn in (~in_any, in_any):  # cluster points last, on top
        splat_points(image, pixels[drawn], colours[drawn], options.point_radius_px)


def _draw_matches(image: np.ndarray, data: ViewData, view: BevView, dimmed: frozenset[int]) -> None:
    """A dot at each lifted camera centre (rect x, z), a line to its LiDAR box's centre (not for
    dimmed objects)."""
    if data.result is None:
        return
    for obj in data.result.objects:
        prov = obj.provenance
        if prov is None or prov.lifted_center is None or obj.object_id in dimmed:
            continue
        lifted = view.to_pixel(np.array(prov.lifted_center)[[0, 2]])
        if prov.lidar_index is not None and data.lidar is not None:
            target = view.to_pixel(data.lidar.center[prov.lidar_index, [0, 2]])
            draw_segments(image, lifted, target, MATCH_LINE_COLOUR, 1)
            if prov.match_distance_m is not None:
                middle = (lifted[0] + target[0]) / 2
                draw_tag(
                    image,
                    f"{prov.match_distance_m:.2f} m",
                    (middle[0] + 4, middle[1]),
                    (60, 60, 60),
                    scale=0.35,
                )
        centre = tuple(np.rint(lifted[0]).astype(int))
        cv2.circle(image, centre, 3, class_colour(prov.camera_class or obj.class_name), -1)
        cv2.circle(image, centre, 3, MATCH_LINE_COLOUR, 1)


def _draw_grid(image: np.ndarray, view: BevView, step_m: float) -> None:
    """Lines every ``step_m`` metres of x and z, labelled along the bottom and left edges."""
    (x0, x1), (z0, z1) = view.x_range_m, view.z_range_m
    for x in np.arange(np.ceil(x0 / step_m) * step_m, x1, step_m) + 0.0:  # + 0.0: no "-0"
        ((c, _),) = view.to_pixel([x, z0])
        cv2.line(image, (round(c), 0), (round(c), view.height_px - 1), GRID_COLOUR, 1)
        _grid_label(image, f"{x:g}", (round(c) + 2, view.height_px - 4))
    for z in np.arange(np.ceil(z0 / step_m) * step_m, z1, step_m) + 0.0:
        ((_, r),) = view.to_pixel([x0, z])
        cv2.line(image, (0, round(r)), (view.width_px - 1, round(r)), GRID_COLOUR, 1)
        _grid_label(image, f"{z:g} m", (2, round(r) - 3))


def _grid_label(image: np.ndarray, text: str, origin_px: tuple[int, int]) -> None:
    cv2.putText(image, text, origin_px, cv2.FONT_HERSHEY_SIMPLEX, 0.35, TEXT_COLOUR, 1, cv2.LINE_AA)


def _draw_ego(image: np.ndarray, view: BevView) -> None:
    """A small triangle at the camera, pointing forward."""
    tip, left, right = view.to_pixel(np.array([[0.0, 2.0], [-0.9, -0.6], [0.9, -0.6]]))
    triangle = np.rint([tip, left, right]).astype(np.int32)
    cv2.fillPoly(image, [triangle], TEXT_COLOUR)
