"""3D detections read from files: one file per frame, ``DIR/NNNNNN.txt``, or per sequence.

Specs (the format is named, never guessed from the columns):

* ``file3d:DIR`` (or ``file3d:kitti=DIR``): KITTI result files, label_2 columns plus a score,
  rect frame (:func:`fusion_core.kitti.read_results`).
* ``file3d:zhulf0804=DIR``: LiDAR-frame boxes as written by github zhulf0804/PointPillars, one a
  line ``x y z w l h yaw score label``: (x, y, z) the bottom centre in velo, w l h KITTI's width,
  length and height, yaw equal to KITTI's rotation_y; label 0 Pedestrian, 1 Cyclist, 2 Car.
* ``file3d:openpcdet=DIR``: OpenPCDet-style LiDAR-frame boxes ``x y z dx dy dz heading score
  label``: (x, y, z) the box centre in velo, dx the length along the heading, dy the width, dz the
  height, heading about velo z (0 along +x); label OpenPCDet's 1-based index into its KITTI
  ``CLASS_NAMES``: 1 Car, 2 Pedestrian, 3 Cyclist.
* ``file3d:tracking=DIR``: KITTI tracking results, one file per *sequence*, ``DIR/SSSS.txt``:
  ``frame track_id`` then the label_2 columns and a score, rect frame
  (:func:`fusion_core.kitti.read_tracking_file`); a frame's boxes are the lines of its index in
  the file of its sequence (``Frame.sequence``), track ids ignored.

In both LiDAR formats the label may also be a class name (``Car``). Boxes come out in the rect
frame; where a file lacks them, ``box2d`` is the box of the projected corners and ``alpha`` follows
from rotation_y and the location.

Missing files: the folder must exist and hold at least one ``NNNNNN.txt`` file (``SSSS.txt``
for ``tracking``), else the spec is
refused when the source is built (a mistyped path would otherwise read as "no detections
anywhere"). A frame whose file is absent then counts as having no detections, as KITTI result
folders of many detectors leave out frames where nothing was found; each such frame is logged
as a warning so that a partial run does not pass unnoticed.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from fusion_core.errors import ConfigError, InputFileError, LabelError
from fusion_core.geometry import (
    alpha_from_rotation_y,
    boxes_lidar_bottom_to_rect,
    boxes_lidar_center_to_rect,
    project_boxes_to_image,
)
from fusion_core.kitti import SequenceBoxes, frame_ids_in, read_results, read_tracking_file
from fusion_core.model import Boxes3D, Calibration, Frame

logger = logging.getLogger(__name__)

LIDAR_FIELDS = 9  # seven box values, score, label
ToRect = Callable[[np.ndarray, Calibration], np.ndarray]
# format -> (velo boxes (N, 7) to rect boxes (N, 7), label index -> class)
_LIDAR_FORMATS: dict[str, tuple[ToRect, dict[int, str]]] = {
    "zhulf0804": (boxes_lidar_bottom_to_rect, {0: "Pedestrian", 1: "Cyclist", 2: "Car"}),
    "openpcdet": (boxes_lidar_center_to_rect, {1: "Car", 2: "Pedestrian", 3: "Cyclist"}),
}
TRACKING = "tracking"
FORMATS = ("kitti", TRACKING, *_LIDAR_FORMATS)


def read_lidar_boxes(path: str | Path, box_format: str, calib: Calibration) -> Boxes3D:
    """Read a LiDAR-frame box list (``box_format`` "zhulf0804" or "openpcdet") into rect boxes.

    ``box2d`` and ``alpha`` stay unknown (NaN); :class:`FileBoxesSource` fills them.
    Raises :class:`LabelError` naming the file and line for a malformed line.
    """
    path = Path(path)
    to_rect, label_names = _LIDAR_FORMATS[box_format]
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise LabelError(path, f"cannot read the file ({error})") from None
    names, rows = [], []
    for number, line in enumerate(lines, start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != LIDAR_FIELDS:
            raise LabelError(
                path,
                f"expected {LIDAR_FIELDS} fields ({_field_names(box_format)}), got {len(parts)}",
                number,
            )
        rows.append(_finite_numbers(parts[:8], box_format, path, number))
        names.append(_class_name(parts[8], label_names, path, number))
    if not rows:
        return Boxes3D.empty()
    table = np.asarray(rows, np.float64)
    boxes = to_rect(table[:, :7], calib)
    return Boxes3D.create(names, boxes[:, :3], boxes[:, 3:6], boxes[:, 6], score=table[:, 7])


def _finite_numbers(texts: list[str], box_format: str, path: Path, number: int) -> list[float]:
    """The first fields of a LiDAR box line as floats; :class:`LabelError` naming the field
    that is not a finite number."""
    names, values = _field_names(box_format).split(), []
    for index, text in enumerate(texts):
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise LabelError(
                path,
                f"field {index + 1} ({names[index]}): expected a finite number, got {text!r}",
                number,
            )
        values.append(value)
    return values


def _field_names(box_format: str) -> str:
    if box_format == "zhulf0804":
        return "x y z w l h yaw score label"
    return "x y z dx dy dz heading score label"


def _class_name(text: str, label_names: dict[int, str], path: Path, number: int) -> str:
    if text in label_names.values():
        return text
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not value.is_integer() or int(value) not in label_names:
        known = ", ".join(f"{k} {v}" for k, v in label_names.items())
        raise LabelError(path, f"label {text!r}: expected one of {known}", number)
    return label_names[int(value)]


class FileBoxesSource:
    """``source(frame) -> Boxes3D`` (rect) reading ``folder/FRAME_ID.txt`` in ``box_format``."""

    def __init__(self, folder: str | Path, box_format: str = "kitti"):
        folder = Path(folder)
        if box_format not in FORMATS:
            raise ConfigError(
                f"unknown 3D box file format {box_format!r}; expected one of {FORMATS}"
            )
        if not folder.is_dir():
            raise InputFileError(folder, "no such detections folder")
        if not frame_ids_in(folder, ".txt"):
            names = "SSSS.txt, one per sequence" if box_format == TRACKING else "NNNNNN.txt"
            raise InputFileError(folder, f"no detection files ({names}) in the folder")
        self.folder = folder
        self.box_format = box_format
        self._sequences: dict[str, SequenceBoxes] = {}  # tracking: each file, read once

    def path(self, frame: Frame) -> Path:
        """The file of the frame's boxes: ``NNNNNN.txt``, or its sequence's ``SSSS.txt``."""
        if self.box_format == TRACKING:
            if frame.sequence is None:
                raise ConfigError(
                    f"file3d:tracking={self.folder}: frame {frame.frame_id} is of no sequence "
                    "(tracking results are read for the frames of a tracking or odometry "
                    "dataset)"
                )
            return self.folder / f"{frame.sequence}.txt"
        return self.folder / f"{frame.frame_id}.txt"

    def __call__(self, frame: Frame) -> Boxes3D:
        path = self.path(frame)
        if not path.is_file():
            logger.warning("%s: no such file; frame %s has no detections", path, frame.frame_id)
            return Boxes3D.empty()
        if self.box_format == TRACKING:
            if frame.sequence not in self._sequences:
                self._sequences[frame.sequence] = read_tracking_file(path)
            boxes = self._sequences[frame.sequence].frame(int(frame.frame_id))[0]
        elif self.box_format == "kitti":
            boxes = read_results(path)
        else:
            boxes = read_lidar_boxes(path, self.box_format, frame.calib)
        return _fill_image_fields(boxes, frame)


def _fill_image_fields(boxes: Boxes3D, frame: Frame) -> Boxes3D:
    """Boxes with unknown box2d (NaN) or alpha (NaN or KITTI's -10) computed from the 3D box."""
    missing_box2d = np.isnan(boxes.box2d).any(axis=1)
    missing_alpha = np.isnan(boxes.alpha) | (boxes.alpha == -10)
    if not (missing_box2d.any() or missing_alpha.any()):
        return boxes
    box2d, alpha = boxes.box2d.copy(), boxes.alpha.copy()
    if missing_box2d.any():
        box2d[missing_box2d] = project_boxes_to_image(
            boxes.array7[missing_box2d], frame.calib.P2, frame.image_shape
        )
    alpha[missing_alpha] = alpha_from_rotation_y(
        boxes.rotation_y[missing_alpha], boxes.location[missing_alpha]
    )
    return replace(boxes, box2d=box2d, alpha=alpha)


def from_spec(argument: str | None) -> FileBoxesSource:
    """The source of spec ``file3d:DIR`` or ``file3d:FORMAT=DIR``."""
    if not argument:
        raise ConfigError(
            "source spec 'file3d': expected a folder: file3d:DIR, file3d:tracking=DIR, "
            "file3d:zhulf0804=DIR or file3d:openpcdet=DIR"
        )
    box_format, separator, folder = argument.partition("=")
    if separator and box_format in FORMATS:
        return FileBoxesSource(folder, box_format)
    if separator and not Path(argument).is_dir():
        raise ConfigError(
            f"source spec 'file3d:{argument}': unknown box file format {box_format!r}; "
            f"expected file3d:DIR or file3d:FORMAT=DIR with FORMAT one of {', '.join(FORMATS)}"
        )
    return FileBoxesSource(argument, "kitti")
