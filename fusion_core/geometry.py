"""Frames of reference, projection, 3D boxes and their overlaps.

Frames (see :mod:`fusion_core.model`): *velo* (x forward, y left, z up), *rect* (KITTI's
rectified camera: x right, y down, z forward) and *image* (pixels of image_2). Box arrays are
(N, 7) ``[x, y, z, h, w, l, rotation_y]`` in rect with (x, y, z) the bottom centre, the layout of
:attr:`fusion_core.model.Boxes3D.array7`; a box spans y in [y - h, y].

Bird's-eye (BEV) polygons live in the rect (x, z) plane. A box with rotation_y = θ has its length
axis along (cos θ, −sin θ) and its width axis along (sin θ, cos θ) in (x, z): in that plane it is
rotated by −θ. All geometry is float64.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.calibration import Calibration

# Box-local (length, width) offsets of the BEV corners, in units of (l/2, w/2).
_CORNER_SIGNS = np.array([[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]])
# Points per chunk of project_velo_to_image's prefilter (its float32 temporaries: 128 kB each).
_VIEW_CHUNK_POINTS = 32768
# The 12 edges of a box as pairs of indices into box_corners_rect's 8 corners.
BOX_EDGES = np.array(
    [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [0, 4], [1, 5], [2, 6], [3, 7]]
)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles (any shape), radians, wrapped into [-π, π)."""
    return (np.asarray(angle, np.float64) + np.pi) % (2 * np.pi) - np.pi


def _transform(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(N, 3) points through a (4, 4) or (3, 4) homogeneous transform -> (N, 3) float64.

    Column arithmetic rather than a matrix product: BLAS threads badly on such thin matrices
    (tens of ms for 120k points on a busy machine against about one).
    """
    points = np.asarray(points).reshape(-1, 3)
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    out = np.empty((len(points), 3))
    for i, (a, b, c, d) in enumerate(matrix[:3, :4]):
        out[:, i] = a * x + b * y + c * z + d
    return out


def velo_to_rect(points: np.ndarray, calib: Calibration) -> np.ndarray:
    """(N, 3) velo-frame points -> (N, 3) rect-frame points, metres."""
    return _transform(points, calib.velo_to_rect)


def rect_to_velo(points: np.ndarray, calib: Calibration) -> np.ndarray:
    """(N, 3) rect-frame points -> (N, 3) velo-frame points, metres."""
    return _transform(points, calib.rect_to_velo)


def rect_to_image(points_rect: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project (N, 3) rect points with a (3, 4) camera matrix.

    Returns ``(uv, depth)``: (N, 2) pixels and (N,) the rect z (meaningless uv where depth ≤ 0).
    """
    points_rect = np.asarray(points_rect, np.float64).reshape(-1, 3)
    uvw = _transform(points_rect, P)
    return uvw[:, :2] / uvw[:, 2:3], points_rect[:, 2].copy()


def image_to_rect(uv: np.ndarray, depth: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Back-project (N, 2) pixels at (N,) rect depths z through a (3, 4) camera matrix -> (N, 3).

    The exact inverse of :func:`rect_to_image` for any P (the baseline term included).
    """
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    z = np.asarray(depth, np.float64).reshape(-1)
    u, v = uv[:, 0], uv[:, 1]
    # u * (P[2] · p) = P[0] · p and v * (P[2] · p) = P[1] · p, linear in the unknown (x, y).
    a = np.empty((len(z), 2, 2))
    a[:, 0, 0] = P[0, 0] - u * P[2, 0]
    a[:, 0, 1] = P[0, 1] - u * P[2, 1]
    a[:, 1, 0] = P[1, 0] - v * P[2, 0]
    a[:, 1, 1] = P[1, 1] - v * P[2, 1]
    w = P[2, 2] * z + P[2, 3]
    b = np.stack([u * w - P[0, 2] * z - P[0, 3], v * w - P[1, 2] * z - P[1, 3]], axis=1)
    xy = np.linalg.solve(a, b[:, :, None])[:, :, 0]
    return np.column_stack([xy, z])


@dataclass(frozen=True, slots=True, eq=False)
class ProjectedPoints:
    """A scan's points that lie in front of the camera and inside the image.

    ``index``: (M,) int64 rows of the frame's ``points_velo`` that were kept.
    ``uv``: (M, 2) float64 image pixels. ``points_rect``: (M, 3) float64 rect-frame coordinates
    (``points_rect[:, 2]`` is the depth).
    """

    index: np.ndarray
    uv: np.ndarray
    points_rect: np.ndarray

    @property
    def depth(self) -> np.ndarray:
        """(M,) depth along the camera z axis, metres."""
        return self.points_rect[:, 2]


def project_velo_to_image(
    points_velo: np.ndarray,
    calib: Calibration,
    image_shape: tuple[int, int],
    min_depth: float = 0.1,
) -> ProjectedPoints:
    """Project (N, 3) velo points into image_2 (camera matrix P2).

    Keeps the points with rect depth > ``min_depth`` metres whose pixel lies in
    [0, W) × [0, H) for ``image_shape`` = (H, W).
    """
    points_velo = np.asarray(points_velo).reshape(-1, 3)
    index = np.flatnonzero(_maybe_in_view(points_velo, calib, image_shape, min_depth))
    points_rect = velo_to_rect(points_velo[index], calib)
    uv, depth = rect_to_image(points_rect, calib.P2)
    height, width = image_shape
    keep = (depth > min_depth) & (uv[:, 0] >= 0) & (uv[:, 0] < width)
    keep &= (uv[:, 1] >= 0) & (uv[:, 1] < height)
    return ProjectedPoints(
        index=index[keep].astype(np.int64), uv=uv[keep], points_rect=points_rect[keep]
    )


def _maybe_in_view(
    points_velo: np.ndarray, calib: Calibration, image_shape: tuple[int, int], min_depth: float
) -> np.ndarray:
    """(N,) bool, a cheap float32 superset of the points in front of image_2 and inside it.

    Tested with homogeneous pixels (no division) and a margin of 1 pixel and 1 mm, far beyond
    float32 rounding; :func:`project_velo_to_image` applies the exact float64 test to the rest.
    Runs over chunks of :data:`_VIEW_CHUNK_POINTS` so that the temporaries stay in cache.
    """
    rows = np.vstack([calib.velo_to_rect[2], calib.P2 @ calib.velo_to_rect]).astype(np.float32)
    height, width = image_shape
    maybe = np.empty(len(points_velo), bool)
    for start in range(0, len(points_velo), _VIEW_CHUNK_POINTS):
        chunk = points_velo[start : start + _VIEW_CHUNK_POINTS]
        x, y, z = chunk[:, 0], chunk[:, 1], chunk[:, 2]
        depth, u, v, w = (a * x + b * y + c * z + d for a, b, c, d in rows)
        inside = (depth > min_depth - 1e-3) & (w > 0)
        inside &= (u > -w) & (u < (width + 1) * w) & (v > -w) & (v < (height + 1) * w)
        maybe[start : start + len(chunk)] = inside
    return maybe


def _as_boxes(boxes: np.ndarray) -> np.ndarray:
    return np.asarray(boxes, np.float64).reshape(-1, 7)


def bev_corners(boxes: np.ndarray) -> np.ndarray:
    """(N, 7) rect boxes -> (N, 4, 2) footprints in rect (x, z), counter-clockwise.

    Counter-clockwise means a positive signed (shoelace) area in (x, z); the corners are
    :func:`box_corners_rect`'s bottom corners 0, 3, 2, 1.
    """
    return _footprints(_as_boxes(boxes))[:, [0, 3, 2, 1]]


def _footprints(boxes: np.ndarray) -> np.ndarray:
    """(N, 7) boxes -> (N, 4, 2) BEV corners in box_corners_rect's order (clockwise)."""
    half_l = boxes[:, 5, None] / 2 * _CORNER_SIGNS[:, 0]  # (N, 4)
    half_w = boxes[:, 4, None] / 2 * _CORNER_SIGNS[:, 1]
    cos, sin = np.cos(boxes[:, 6, None]), np.sin(boxes[:, 6, None])
    x = boxes[:, 0, None] + half_l * cos + half_w * sin
    z = boxes[:, 2, None] - half_l * sin + half_w * cos
    return np.stack([x, z], axis=-1)


def box_corners_rect(boxes: np.ndarray) -> np.ndarray:
    """(N, 7) rect boxes -> (N, 8, 3) corners in rect.

    Corners 0-3 are the bottom (y = location y), 4-7 the top (y - h), corner k + 4 above corner
    k; in the box's (length, width) axes they are (+l/2, +w/2), (+l/2, −w/2), (−l/2, −w/2),
    (−l/2, +w/2).
    """
    boxes = _as_boxes(boxes)
    footprint = _footprints(boxes)
    corners = np.empty((len(boxes), 8, 3))
    corners[:, :, [0, 2]] = np.concatenate([footprint, footprint], axis=1)
    corners[:, :4, 1] = boxes[:, 1, None]
    corners[:, 4:, 1] = (boxes[:, 1] - boxes[:, 3])[:, None]
    return corners


def boxes_lidar_center_to_rect(boxes: np.ndarray, calib: Calibration) -> np.ndarray:
    """OpenPCDet-style velo boxes -> (N, 7) rect boxes.

    Input (N, 7) ``[x, y, z, dx, dy, dz, heading]``: the centre in velo, dx the length along the
    heading, dy the width, dz the height, heading about velo z with 0 along +x.
    """
    boxes = _as_boxes(boxes)
    bottom = boxes[:, :3].copy()
    bottom[:, 2] -= boxes[:, 5] / 2
    location = velo_to_rect(bottom, calib)
    rotation_y = wrap_angle(-boxes[:, 6] - np.pi / 2)
    return np.column_stack([location, boxes[:, [5, 4, 3]], rotation_y])


def boxes_rect_to_lidar_center(boxes: np.ndarray, calib: Calibration) -> np.ndarray:
    """(N, 7) rect boxes -> OpenPCDet-style (N, 7) velo boxes; inverse of
    :func:`boxes_lidar_center_to_rect`."""
    boxes = _as_boxes(boxes)
    center = rect_to_velo(boxes[:, :3], calib)
    center[:, 2] += boxes[:, 3] / 2
    heading = wrap_angle(-boxes[:, 6] - np.pi / 2)
    return np.column_stack([center, boxes[:, [5, 4, 3]], heading])


def boxes_lidar_bottom_to_rect(boxes: np.ndarray, calib: Calibration) -> np.ndarray:
    """zhulf0804-style velo boxes -> (N, 7) rect boxes.

    Input (N, 7) ``[x, y, z, w, l, h, yaw]``: the bottom centre in velo, KITTI's width, length and
    height, and yaw equal to KITTI's rotation_y.
    """
    boxes = _as_boxes(boxes)
    location = velo_to_rect(boxes[:, :3], calib)
    return np.column_stack([location, boxes[:, [5, 3, 4]], boxes[:, 6]])


def boxes_rect_to_lidar_bottom(boxes: np.ndarray, calib: Calibration) -> np.ndarray:
    """(N, 7) rect boxes -> zhulf0804-style (N, 7) velo boxes ``[x, y, z, w, l, h, yaw]``."""
    boxes = _as_boxes(boxes)
    bottom = rect_to_velo(boxes[:, :3], calib)
    return np.column_stack([bottom, boxes[:, [4, 5, 3]], boxes[:, 6]])


def points_in_boxes_rect(points_rect: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(N, M) bool: whether rect point n lies in box m (boundary included)."""
    points = np.asarray(points_rect, np.float64).reshape(-1, 3)
    boxes = _as_boxes(boxes)
    dx = points[:, 0, None] - boxes[:, 0]  # (N, M)
    dz = points[:, 2, None] - boxes[:, 2]
    cos, sin = np.cos(boxes[:, 6]), np.sin(boxes[:, 6])
    along_length = dx * cos - dz * sin
    along_width = dx * sin + dz * cos
    below_bottom = points[:, 1, None] - boxes[:, 1]  # ≤ 0 inside, ≥ -h inside
    return (
        (np.abs(along_length) <= boxes[:, 5] / 2)
        & (np.abs(along_width) <= boxes[:, 4] / 2)
        & (below_bottom <= 0)
        & (below_bottom >= -boxes[:, 3])
    )


@dataclass(frozen=True, slots=True, eq=False)
class ValueBins:
    """(N,) values grouped into bins ``width`` wide, to find the rows whose value lies in a
    range without scanning them all: a counting sort of the bins (int16), far cheaper than
    sorting the values themselves (a scan of 120k points: about 1 ms against 7)."""

    width: float
    order: np.ndarray  # (N,) the rows, by bin (rows of one bin ascending)
    sorted_bins: np.ndarray  # (N,) int16 their bins, ascending

    @classmethod
    def of(cls, values: np.ndarray, width: float) -> ValueBins:
        bins = np.clip(np.floor(np.asarray(values) / width), -32768, 32767).astype(np.int16)
        order = np.argsort(bins, kind="stable")
        return cls(width, order, bins[order])

    def rows(self, low: float, high: float) -> np.ndarray:
        """(K,) the rows of every bin that meets [``low``, ``high``], and of one more bin
        either side (a value on a bin's edge may round into the next): a superset of the rows
        whose value lies in the range, to be tested exactly by the caller."""
        first = np.searchsorted(self.sorted_bins, np.floor(low / self.width) - 1, "left")
        last = np.searchsorted(self.sorted_bins, np.floor(high / self.width) + 1, "right")
        return self.order[first:last]


def mask_bounds(mask: np.ndarray) -> np.ndarray | None:
    """(4,) image box (x1, y1, x2, y2) of an (H, W) bool mask's pixels, x2 and y2 past its last
    column and row, pixels; None for an empty mask."""
    rows, columns = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return None
    return np.array([columns[0], rows[0], columns[-1] + 1, rows[-1] + 1], np.float64)


def project_boxes_extent(boxes: np.ndarray, P: np.ndarray, min_depth: float = 0.1) -> np.ndarray:
    """(N, 7) rect boxes -> (N, 4) image boxes (x1, y1, x2, y2) of their whole projections, pixels,
    not clipped to any image.

    The box is first cut at the plane z = ``min_depth``, so boxes partly behind the camera get
    the box of their part in front of it (which grows without bound as ``min_depth`` → 0).
    Rows of boxes wholly behind that plane are NaN.
    """
    corners = box_corners_rect(boxes)  # (N, 8, 3)
    start, end = corners[:, BOX_EDGES[:, 0]], corners[:, BOX_EDGES[:, 1]]  # (N, 12, 3)
    crosses = (start[..., 2] > min_depth) != (end[..., 2] > min_depth)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (min_depth - start[..., 2]) / (end[..., 2] - start[..., 2])
    cuts = start + np.where(crosses, t, 0.0)[..., None] * (end - start)
    points = np.concatenate([corners, cuts], axis=1)  # (N, 20, 3)
    keep = np.concatenate([corners[..., 2] > min_depth, crosses], axis=1)
    points[..., 2] = np.where(keep, points[..., 2], 1.0)  # dropped points: any finite depth
    uv, _ = rect_to_image(points.reshape(-1, 3), P)
    uv = np.where(keep.reshape(-1, 1), uv, np.nan).reshape(keep.shape + (2,))
    result = np.full((len(corners), 4), np.nan)
    visible = keep.any(axis=1)
    uv = uv[visible]
    result[visible, :2] = np.nanmin(uv, axis=1)
    result[visible, 2:] = np.nanmax(uv, axis=1)
    return result


def clip_boxes_to_image(box2d: np.ndarray, image_shape: tuple[int, int]) -> np.ndarray:
    """(N, 4) image boxes (x1, y1, x2, y2) clipped to [0, W − 1] × [0, H − 1] for
    ``image_shape`` = (H, W); NaN rows stay NaN."""
    height, width = image_shape
    box2d = np.asarray(box2d, np.float64).reshape(-1, 4)
    return np.clip(box2d, 0, [width - 1, height - 1, width - 1, height - 1])


def project_boxes_to_image(
    boxes: np.ndarray, P: np.ndarray, image_shape: tuple[int, int], min_depth: float = 0.1
) -> np.ndarray:
    """(N, 7) rect boxes -> (N, 4) image boxes (x1, y1, x2, y2) of their projections, pixels.

    :func:`project_boxes_extent` clipped to the image (:func:`clip_boxes_to_image`); rows of
    boxes wholly behind the plane z = ``min_depth`` are NaN.
    """
    return clip_boxes_to_image(project_boxes_extent(boxes, P, min_depth), image_shape)


def alpha_from_rotation_y(rotation_y: np.ndarray, location: np.ndarray) -> np.ndarray:
    """(N,) observation angles alpha = rotation_y − atan2(x, z) of (N, 3) rect locations,
    wrapped into [-π, π)."""
    location = np.asarray(location, np.float64).reshape(-1, 3)
    return wrap_angle(np.asarray(rotation_y) - np.arctan2(location[:, 0], location[:, 2]))


def rotation_y_from_alpha(alpha: np.ndarray, location: np.ndarray) -> np.ndarray:
    """(N,) rotation_y = alpha + atan2(x, z) of (N, 3) rect locations, wrapped into [-π, π)."""
    location = np.asarray(location, np.float64).reshape(-1, 3)
    return wrap_angle(np.asarray(alpha) + np.arctan2(location[:, 0], location[:, 2]))


def iou_2d(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) IoU of (N, 4) and (M, 4) axis-aligned boxes (x1, y1, x2, y2); 0 for empty unions."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    width = np.minimum(a[:, None, 2], b[:, 2]) - np.maximum(a[:, None, 0], b[:, 0])
    height = np.minimum(a[:, None, 3], b[:, 3]) - np.maximum(a[:, None, 1], b[:, 1])
    inter = np.clip(width, 0, None) * np.clip(height, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def greedy_nms(suppresses: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Greedy non-maximum suppression: the indices kept, best ``score`` (N,) first.

    ``suppresses``: (N, N) bool, True where box i, once kept, removes a lower-scored box j (for
    instance ``iou > 0.5`` of one class). Ties in score keep the input order.
    """
    order = np.argsort(-np.asarray(score), kind="stable")
    overlaps = np.asarray(suppresses, bool)[np.ix_(order, order)]
    suppressed = np.zeros(len(order), bool)
    for i in range(len(order)):
        if not suppressed[i]:
            suppressed[i + 1 :] |= overlaps[i, i + 1 :]
    return order[~suppressed]


def _clip_convex(subject: np.ndarray, clip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sutherland–Hodgman clipping of P convex polygons by P convex clip polygons at once.

    ``subject``: (P, K, 2) counter-clockwise vertices; ``clip``: (P, C, 2) counter-clockwise.
    Returns ``(vertices, count)``: (P, K', 2) the intersection polygons, each padded after its
    ``count`` (P,) vertices with copies of its first vertex (so a fixed-width shoelace sum over
    all K' slots gives its area), and zeros where it is empty.
    """
    pairs = np.arange(len(subject))
    polygon = subject
    valid = np.ones(subject.shape[:2], bool)
    for j in range(clip.shape[1]):
        edge_start = clip[:, j, None, :]  # (P, 1, 2)
        edge = clip[:, (j + 1) % clip.shape[1], None, :] - edge_start
        # Signed distance (times the edge length) to the left of the edge: ≥ 0 is inside.
        offset = polygon - edge_start
        side = edge[..., 0] * offset[..., 1] - edge[..., 1] * offset[..., 0]  # (P, K)
        following = np.roll(polygon, -1, axis=1)
        side_following = np.roll(side, -1, axis=1)
        inside = side >= 0
        crosses = valid & (inside != (side_following >= 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(crosses, side / (side - side_following), 0.0)
        crossing = polygon + t[..., None] * (following - polygon)
        # Emit, per vertex, the vertex if inside and then the crossing on its outgoing edge.
        emitted = np.stack([polygon, crossing], axis=2).reshape(len(pairs), -1, 2)
        emit = np.stack([valid & inside, crosses], axis=2).reshape(len(pairs), -1)
        count = emit.sum(axis=1)
        width = max(int(count.max(initial=0)), 1)
        first = emitted[pairs, emit.argmax(axis=1)] * (count > 0)[:, None]
        polygon = np.repeat(first[:, None, :], width, axis=1)
        rows, slots = np.nonzero(emit)
        polygon[rows, (np.cumsum(emit, axis=1) - 1)[rows, slots]] = emitted[rows, slots]
        valid = np.arange(width) < count[:, None]
    return polygon, valid.sum(axis=1)


def _polygon_area(vertices: np.ndarray) -> np.ndarray:
    """(P, K, 2) closed polygons -> (P,) signed shoelace areas (positive counter-clockwise)."""
    following = np.roll(vertices, -1, axis=1)
    cross = vertices[..., 0] * following[..., 1] - following[..., 0] * vertices[..., 1]
    return cross.sum(axis=1) / 2


def _candidate_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of (N, 7) and (M, 7) boxes whose footprints may overlap.

    Pairs whose circumscribed circles in (x, z) are apart, or where either footprint is empty,
    cannot intersect and are left out.
    """
    radius_a = np.hypot(a[:, 4], a[:, 5]) / 2
    radius_b = np.hypot(b[:, 4], b[:, 5]) / 2
    distance = np.hypot(a[:, None, 0] - b[:, 0], a[:, None, 2] - b[:, 2])
    near = distance < radius_a[:, None] + radius_b
    near &= (a[:, 4] * a[:, 5] > 0)[:, None] & (b[:, 4] * b[:, 5] > 0)
    return np.nonzero(near)


def bev_intersection_area(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) exact area, m², of the intersection of the (x, z) footprints of (N, 7) and (M, 7)
    rect boxes (rotated rectangles, clipped against each other)."""
    a, b = _as_boxes(a), _as_boxes(b)
    area = np.zeros((len(a), len(b)))
    i, j = _candidate_pairs(a, b)
    if len(i):
        polygon, _ = _clip_convex(bev_corners(a)[i], bev_corners(b)[j])
        area[i, j] = np.clip(_polygon_area(polygon), 0, None)
    return area


def bev_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) bird's-eye IoU of (N, 7) and (M, 7) rect boxes (footprints in (x, z))."""
    a, b = _as_boxes(a), _as_boxes(b)
    inter = bev_intersection_area(a, b)
    union = (a[:, 4] * a[:, 5])[:, None] + b[:, 4] * b[:, 5] - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)


def iou_3d(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) 3D IoU of (N, 7) and (M, 7) rect boxes, KITTI's convention.

    Intersection = BEV intersection area × overlap of the height ranges y ∈ [y − h, y].
    """
    a, b = _as_boxes(a), _as_boxes(b)
    top = np.maximum(a[:, None, 1] - a[:, None, 3], b[:, 1] - b[:, 3])
    bottom = np.minimum(a[:, None, 1], b[:, 1])
    inter = bev_intersection_area(a, b) * np.clip(bottom - top, 0, None)
    volume_a = a[:, 3] * a[:, 4] * a[:, 5]
    volume_b = b[:, 3] * b[:, 4] * b[:, 5]
    union = volume_a[:, None] + volume_b - inter
    return np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
