"""What lint knows of one frame (:class:`FrameScene`) and of each box it lints (:class:`LintBox`).

A scene holds the whole scan in rect (every point, not only those the camera sees: a box may
stand half outside the image), each point's range and angles from the sensor, the fitted ground
and, where the frame has camera detections, the points the camera sees with their pixels (for
the masks). Boxes come from a run's fused objects (:func:`fused_boxes`) or a label file
(:func:`label_boxes`); each carries the classes the streams name it by.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fusion_core.classes import DONTCARE, class_in, class_is
from fusion_core.config import LiftingConfig
from fusion_core.evaluation.rules import EVALUATED_CLASSES, NEIGHBOUR_CLASS
from fusion_core.fusion.points_in_view import PointsInView, points_in_view
from fusion_core.fusion.priors import ClassPrior
from fusion_core.geometry import ValueBins, iou_2d, project_boxes_to_image, velo_to_rect
from fusion_core.lint.beams import angles_of
from fusion_core.model import Boxes3D, Detections2D, Frame, FusionResult, Rule

#: the label classes a camera of KITTI's three classes can name: those, and their neighbours
#: (a Van is a car to it); it says nothing of a Truck, a Tram or Misc
CAMERA_NAMEABLE = (*EVALUATED_CLASSES, *NEIGHBOUR_CLASS.values())
#: the bins of the scan's indices by rect x (metres) and by azimuth (degrees): a box's
#: neighbourhood or angular window reads a few bins, not the whole scan
_X_BIN_M = 1.0
_AZIMUTH_BIN_DEG = 1.0


@dataclass(frozen=True, slots=True)
class Naming:
    """One stream's class for an object: ``stream`` ("camera", "LiDAR", "label"), its class
    and how sure it is (1.0 for a label)."""

    stream: str
    class_name: str
    score: float


@dataclass(frozen=True, slots=True, eq=False)
class LintBox:
    """One box to lint: ``box7`` (7,) rect ``[x, y, z, h, w, l, rotation_y]`` (bottom centre);
    ``camera_index`` its detection in the frame's camera detections (None without one);
    ``namings`` the two streams' classes where two streams name it (a matched pair, a label
    with its camera detection), else empty."""

    object_id: int
    class_name: str
    box7: np.ndarray
    camera_index: int | None = None
    namings: tuple[Naming, ...] = ()


@dataclass(frozen=True, eq=False)
class FrameScene:
    """One frame as lint sees it: the frame, its camera detections (None without), the
    lifting settings the run used (ground fit, mask erosion, clustering) and the class priors."""

    frame: Frame
    camera: Detections2D | None
    lifting: LiftingConfig
    priors: dict[str, ClassPrior]

    @property
    def frame_id(self) -> str:
        return self.frame.frame_id

    @cached_property
    def in_view(self) -> PointsInView:
        """The points the camera sees, their pixels and the ground plane fitted to them."""
        return points_in_view(self.frame, self.lifting)

    @cached_property
    def points_rect(self) -> np.ndarray:
        """(N, 3) every point of the scan in rect, metres."""
        return velo_to_rect(self.frame.points_velo[:, :3], self.frame.calib)

    @cached_property
    def sensor_rect(self) -> np.ndarray:
        """(3,) the LiDAR's origin in rect."""
        return velo_to_rect(np.zeros((1, 3)), self.frame.calib)[0]

    @cached_property
    def ranges_m(self) -> np.ndarray:
        """(N,) each point's range from the sensor, metres."""
        return np.linalg.norm(np.asarray(self.frame.points_velo[:, :3], np.float64), axis=1)

    @cached_property
    def angles_deg(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) elevations and (N,) azimuths of the points from the sensor, degrees (velo)."""
        return angles_of(np.asarray(self.frame.points_velo[:, :3], np.float64))

    @cached_property
    def _by_x(self) -> ValueBins:
        """The points by rect x, in bins of :data:`_X_BIN_M`, for :meth:`near`."""
        return ValueBins.of(self.points_rect[:, 0], _X_BIN_M)

    @cached_property
    def _by_azimuth(self) -> ValueBins:
        """The points by azimuth, in bins of :data:`_AZIMUTH_BIN_DEG`, for
        :meth:`in_azimuths`."""
        return ValueBins.of(self.angles_deg[1], _AZIMUTH_BIN_DEG)

    def near(self, x: float, z: float, half_side_m: float) -> np.ndarray:
        """(K,) indices of the points whose rect (x, z) lies in the square of half side
        ``half_side_m`` around (x, z), metres, by rect x (then index): the cheap first cut of a
        neighbourhood."""
        rows = self._by_x.rows(x - half_side_m, x + half_side_m)
        near_x, near_z = self.points_rect[rows, 0], self.points_rect[rows, 2]
        inside = (near_x >= x - half_side_m) & (near_x < x + half_side_m + 1e-9)
        rows = rows[inside & (np.abs(near_z - z) <= half_side_m)]
        return rows[np.argsort(self.points_rect[rows, 0], kind="stable")]

    def in_azimuths(self, centre_deg: float, half_width_deg: float) -> np.ndarray:
        """(K,) indices of the points whose azimuth lies within ``half_width_deg`` (less than
        180) of ``centre_deg`` (degrees, velo; the window may cross ±180°)."""
        low, high = centre_deg - half_width_deg, centre_deg + half_width_deg
        bins = self._by_azimuth
        parts = [bins.rows(low, high)]
        if low < -180.0:
            parts.append(bins.rows(low + 360.0, 180.0))
        if high > 180.0:
            parts.append(bins.rows(-180.0, high - 360.0))
        rows = np.concatenate(parts)  # disjoint: the window is narrower than a turn
        relative = (self.angles_deg[1][rows] - centre_deg + 180.0) % 360.0 - 180.0
        return rows[np.abs(relative) <= half_width_deg]

    @cached_property
    def heights_m(self) -> np.ndarray:
        """(N,) each point's height above the fitted ground plane, metres."""
        return self.in_view.ground.height(self.points_rect)


def fused_boxes(result: FusionResult, lidar: Boxes3D) -> list[LintBox]:
    """A run frame's fused objects as boxes to lint; a matched pair is named by the camera and
    the LiDAR box it matched (``lidar`` the frame's LiDAR boxes, which ``lidar_index`` indexes).
    An object without provenance (a box a reviewer drew) is linted on its box alone."""
    boxes = []
    for obj in result.objects:
        p = obj.provenance
        if p is None:
            boxes.append(LintBox(obj.object_id, obj.class_name, obj.box.array7[0]))
            continue
        namings: tuple[Naming, ...] = ()
        if p.rule is Rule.MATCHED and p.camera_class is not None and p.lidar_index is not None:
            lidar_class = str(lidar.class_name[p.lidar_index])
            namings = (
                Naming("camera", p.camera_class, float(p.camera_score or 0.0)),
                Naming("LiDAR", lidar_class, float(p.lidar_score or 0.0)),
            )
        boxes.append(
            LintBox(obj.object_id, obj.class_name, obj.box.array7[0], p.camera_index, namings)
        )
    return boxes


def label_boxes(
    labels: Boxes3D,
    camera: Detections2D | None,
    frame: Frame,
    min_iou: float,
) -> list[LintBox]:
    """A label file's boxes (DontCare left out, ``object_id`` the line's row), each paired with
    the camera detection whose box overlaps its image box most, at 2D IoU ``min_iou`` or more
    (one detection per label, greedily by IoU); a label of :data:`CAMERA_NAMEABLE` is named by
    both. A label's image box is its 2D box where the file gives one, else its 3D box's
    projection."""
    rows = np.flatnonzero(~class_is(labels.class_name, DONTCARE))
    pairs: dict[int, int] = {}
    if camera is not None and len(camera) and len(rows):
        image_boxes = labels.box2d[rows]
        projected = project_boxes_to_image(labels.array7[rows], frame.calib.P2, frame.image_shape)
        image_boxes = np.where(
            np.isnan(image_boxes).any(axis=1, keepdims=True), projected, image_boxes
        )
        overlap = np.nan_to_num(iou_2d(image_boxes, camera.xyxy))
        for flat in np.argsort(-overlap, axis=None):
            k, d = np.unravel_index(flat, overlap.shape)
            if overlap[k, d] < min_iou:
                break
            if k not in pairs and d not in pairs.values():
                pairs[int(k)] = int(d)
    boxes = []
    for k, row in enumerate(rows):
        name = str(labels.class_name[row])
        d = pairs.get(k)
        namings: tuple[Naming, ...] = ()
        if d is not None and class_in(np.array([name]), CAMERA_NAMEABLE)[0]:
            namings = (
                Naming("camera", str(camera.class_name[d]), float(camera.score[d])),
                Naming("label", name, 1.0),
            )
        boxes.append(LintBox(int(row), name, labels.array7[row], d, namings))
    return boxes
