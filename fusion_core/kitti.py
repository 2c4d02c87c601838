"""KITTI files: calib, velodyne scans, images, label_2 / result and tracking files, and datasets.

File formats as read here are described in docs/formats.md. Every reader raises a subclass of
:class:`~fusion_core.errors.InputFileError` naming the file (and line, key or field) on bad input.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import stat
import struct
from collections.abc import Iterator
from dataclasses import dataclass, replace
from functools import cached_property, partial
from pathlib import Path

import cv2
import numpy as np

from fusion_core.box_ranges import fields_problem
from fusion_core.errors import (
    CalibrationError,
    DatasetError,
    ImageError,
    LabelError,
    PointCloudError,
)
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti_layouts import (
    Layout,
    ObjectLayout,
    OdometryLayout,
    TrackingLayout,
    find_layout,
)
from fusion_core.kitti_layouts import frame_ids_in as frame_ids_in
from fusion_core.kitti_layouts import is_frame_id as is_frame_id
from fusion_core.model import Boxes3D, Calibration, Frame
from fusion_core.poses import (
    EgoPoses,
    poses_from_odometry,
    poses_from_oxts,
    read_odometry_poses,
    read_oxts,
    read_times,
)

logger = logging.getLogger(__name__)

#: Calibration keys and the number of values each holds (row-major matrices).
CALIB_SIZES = {
    "P0": 12,
    "P1": 12,
    "P2": 12,
    "P3": 12,
    "R0_rect": 9,
    "Tr_velo_to_cam": 12,
    "Tr_imu_to_velo": 12,
}
#: A matrix whose 3×3 part has a larger condition number is singular for our purpose (a
#: rotation has 1, a camera matrix about its focal length in pixels, ~1e3; 1e12 leaves six
#: digits of a float64 inverse).
MAX_CONDITION = 1e12
#: Other spellings of the same keys found in some KITTI copies.
CALIB_ALIASES = {
    "R_rect": "R0_rect",
    "Tr_velo_cam": "Tr_velo_to_cam",
    "Tr_imu_velo": "Tr_imu_to_velo",
    "Tr": "Tr_velo_to_cam",
}
#: The odometry calib's key for velo → rectified camera 0: a file that spells it so has no
#: R0_rect (the identity) and no Tr_imu_to_velo (the odometry benchmark has no IMU).
ODOMETRY_VELO_KEY = "Tr"

#: The columns of a label_2 / result line; the 16th (score) is optional in labels.
LABEL_FIELDS = (
    "type",
    "truncated",
    "occluded",
    "alpha",
    "bbox_left",
    "bbox_top",
    "bbox_right",
    "bbox_bottom",
    "height",
    "width",
    "length",
    "x",
    "y",
    "z",
    "rotation_y",
    "score",
)
#: Written in place of an unknown alpha (NaN), as KITTI does for DontCare rows.
UNKNOWN_ALPHA = -10.0
#: Written in place of unknown (NaN) 2D box coordinates.
UNKNOWN_BOX2D = -1.0

POINT_BYTES = 16  # float32 x, y, z, reflectance
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def read_calib(path: str | Path) -> Calibration:
    """Read a KITTI calib file (``KEY: v1 v2 ...`` lines) into a :class:`Calibration`.

    Reads the object benchmark's calib, the tracking devkit's (``R_rect``, ``Tr_velo_cam``,
    ``Tr_imu_velo`` with no colon) and the odometry benchmark's (``Tr:``, see
    :data:`ODOMETRY_VELO_KEY`). Accepts CRLF line ends, blank lines and the aliases in
    :data:`CALIB_ALIASES`; extra keys are ignored. Raises :class:`CalibrationError` for a
    missing key, a key given twice, a wrong count, a non-number, a non-finite value (NaN, inf),
    or a singular matrix (its 3×3 part has no inverse: no camera or rigid transform).
    """
    path = Path(path)
    values: dict[str, np.ndarray | None] = {}
    lines: dict[str, int] = {}  # key -> its line
    odometry = False
    for number, line in enumerate(_read_lines(path, CalibrationError), start=1):
        words = line.split(None, 1)
        if not words:
            continue
        if ":" in words[0]:
            key, _, rest = line.partition(":")
            key = key.strip()
        else:  # the tracking devkit's R_rect, Tr_velo_cam, Tr_imu_velo have no colon
            key, rest = words[0], words[1] if len(words) > 1 else ""
        odometry = odometry or key == ODOMETRY_VELO_KEY
        key = CALIB_ALIASES.get(key, key)
        if key not in CALIB_SIZES:
            continue
        if key in lines:
            raise CalibrationError(path, f"{key}: given again (first on line {lines[key]})", number)
        lines[key] = number
        texts = rest.split()
        try:
            row = np.array(texts, dtype=np.float64)
        except ValueError:
            bad = next(text for text in texts if not _is_number(text))
            raise CalibrationError(path, f"{key}: expected numbers, got {bad!r}", number) from None
        if row.size != CALIB_SIZES[key]:
            raise CalibrationError(
                path, f"{key}: expected {CALIB_SIZES[key]} values, got {row.size}", number
            )
        if not np.isfinite(row).all():
            bad = texts[int(np.flatnonzero(~np.isfinite(row))[0])]
            raise CalibrationError(path, f"{key}: expected finite numbers, got {bad!r}", number)
        if np.linalg.cond(row.reshape(3, -1)[:, :3]) > MAX_CONDITION:
            raise CalibrationError(path, f"{key}: singular (its 3×3 part has no inverse)", number)
        values[key] = row
    if odometry:
        values.setdefault("R0_rect", np.eye(3).ravel())
        values.setdefault("Tr_imu_to_velo", None)
    for key, size in CALIB_SIZES.items():
        if key not in values:
            raise CalibrationError(path, f"missing key {key} ({size} values expected)")
    return Calibration(
        **{
            key: None if row is None else row.reshape(3, 3 if key == "R0_rect" else 4)
            for key, row in values.items()
        }
    )


def read_velodyne(path: str | Path) -> np.ndarray:
    """Memory-map a velodyne ``.bin`` scan: (N, 4) float32 (x, y, z, reflectance), velo frame.

    Points with a non-finite value (NaN, inf) are left out, with a warning naming the file and
    how many; the scan is then a copy in memory.
    """
    path = Path(path)
    if velodyne_point_count(path) == 0:
        return np.zeros((0, 4), np.float32)
    points = np.memmap(path, dtype=np.float32, mode="r").reshape(-1, 4)
    if np.isfinite(points).all():  # a whole-array test: a row-wise one costs 1 ms a scan
        return points
    finite = np.isfinite(points).all(axis=1)
    logger.warning(
        "%s: %d of %d points have a non-finite value (NaN or inf); they are left out",
        path,
        len(points) - np.count_nonzero(finite),
        len(points),
    )
    return np.ascontiguousarray(points[finite])


def velodyne_point_count(path: str | Path) -> int:
    """The number of points in a velodyne scan, from its file size alone (nothing is read)."""
    path = Path(path)
    size = _file_size(path, PointCloudError)
    if size % POINT_BYTES:
        raise PointCloudError(
            path,
            f"size {size} bytes is not a multiple of {POINT_BYTES} "
            "(float32 x, y, z, reflectance per point): truncated or not a velodyne scan",
        )
    return size // POINT_BYTES


def read_image(path: str | Path) -> np.ndarray:
    """Read an image as (H, W, 3) uint8 BGR; :class:`ImageError` if missing or undecodable."""
    path = Path(path)
    _file_size(path, ImageError)
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise ImageError(path, "cannot decode the image (expected a PNG or JPEG file)")
    return image


def read_image_shape(path: str | Path) -> tuple[int, int]:
    """(height, width) of an image; from the IHDR header for a PNG, else by decoding it."""
    path = Path(path)
    try:
        with path.open("rb") as handle:
            header = handle.read(24)
    except FileNotFoundError:
        raise ImageError(path, "no such file") from None
    except OSError as error:
        raise ImageError(path, f"cannot read the image ({error.strerror})") from None
    if header[:8] == PNG_SIGNATURE and header[12:16] == b"IHDR":
        width, height = struct.unpack(">II", header[16:24])
        return height, width
    return tuple(read_image(path).shape[:2])


def read_label(path: str | Path) -> Boxes3D:
    """Read a label_2 file (15 fields a line, or 16 with a score; score 1.0 when absent).

    DontCare rows are kept with class_name "DontCare".
    """
    return _read_boxes(Path(path), uniform=False)


def read_results(path: str | Path) -> Boxes3D:
    """Read a KITTI result file: label_2 lines with the 16th field, score.

    A file with no score column at all (a label_2 file, such as an exported label folder) reads
    as results of score 1.0; one that mixes 15- and 16-field lines raises :class:`LabelError`.
    """
    return _read_boxes(Path(path), uniform=True)


def format_kitti_lines(boxes: Boxes3D, with_score: bool) -> str:
    """The boxes as label_2 (``with_score=False``) or result lines, one per box, newline-ended.

    Two decimals for every float but the score (four). Unknown alpha is written as -10 and
    unknown 2D box coordinates as -1.
    """
    alpha = np.where(np.isfinite(boxes.alpha), boxes.alpha, UNKNOWN_ALPHA)
    box2d = np.where(np.isfinite(boxes.box2d), boxes.box2d, UNKNOWN_BOX2D)
    lines = []
    for i in range(len(boxes)):
        floats = [
            alpha[i],
            *box2d[i],
            *boxes.dimensions[i],
            *boxes.location[i],
            boxes.rotation_y[i],
        ]
        fields = [
            str(boxes.class_name[i]),
            f"{boxes.truncated[i]:.2f}",
            str(int(boxes.occluded[i])),
            *(f"{v:.2f}" for v in floats),
        ]
        if with_score:
            fields.append(f"{boxes.score[i]:.4f}")
        lines.append(" ".join(fields) + "\n")
    return "".join(lines)


def write_label(path: str | Path, boxes: Boxes3D) -> Path:
    """Write boxes as a label_2 file (no score column), atomically."""
    return atomic_write_text(path, format_kitti_lines(boxes, with_score=False))


def write_results(path: str | Path, boxes: Boxes3D) -> Path:
    """Write boxes as a KITTI result file (with score), atomically."""
    return atomic_write_text(path, format_kitti_lines(boxes, with_score=True))


def read_split(path: str | Path) -> list[str]:
    """The frame ids listed in an ImageSets split file, one per line; :class:`DatasetError`
    naming the line for one that is not a frame id or that repeats an earlier one."""
    path = Path(path)
    lines: dict[str, int] = {}  # frame id -> its line
    for number, line in enumerate(_read_lines(path, DatasetError), start=1):
        frame_id = line.strip()
        if not frame_id:
            continue
        if not is_frame_id(frame_id):
            raise DatasetError(f"{path}:{number}: expected a frame id (digits), got {frame_id!r}")
        if frame_id in lines:
            raise DatasetError(
                f"{path}:{number}: frame {frame_id} is listed again (first on line "
                f"{lines[frame_id]})"
            )
        lines[frame_id] = number
    return list(lines)


@dataclass(frozen=True, slots=True, eq=False)
class SequenceBoxes:
    """The boxes of a tracking file (``label_02/SSSS.txt`` or tracking results), a line each.

    ``frame_index``: (N,) int64 the frame of each box; ``track_id``: (N,) int64 its track
    (-1: none, as DontCare rows and detections have); ``boxes``: the N boxes (rect frame of
    their frame). Tracking truncation levels 0, 1, 2 (not, partly, fully truncated) read as
    the object format's fractions 0.0, 0.5, 1.0.
    """

    frame_index: np.ndarray
    track_id: np.ndarray
    boxes: Boxes3D

    def __len__(self) -> int:
        return len(self.frame_index)

    def frame(self, index: int) -> tuple[Boxes3D, np.ndarray]:
        """The boxes of frame ``index`` (none if it has no line) and their (M,) track ids."""
        rows = np.flatnonzero(self.frame_index == index)
        return self.boxes[rows], self.track_id[rows]

    def tracks(self) -> np.ndarray:
        """The track ids (≥ 0), sorted."""
        return np.unique(self.track_id[self.track_id >= 0])


def format_tracking_lines(boxes: SequenceBoxes, with_score: bool) -> str:
    """The boxes as tracking label (``with_score=False``) or result lines: ``frame track_id``,
    then the label_2 columns as :func:`format_kitti_lines` writes them, the truncation as its
    level 0 (none), 1 (partly), 2 (fully): a fraction f as ⌈2 f⌉, so that any truncation is at
    least partly; an unknown one, negative, as -1. The inverse of :func:`read_tracking_file`."""
    fractions = boxes.boxes.truncated
    partly = np.ceil(np.round(2 * np.clip(fractions, 0, 1), 6))
    levels = np.where(fractions < 0, -1, partly).astype(int)
    lines = []
    text = format_kitti_lines(boxes.boxes, with_score).splitlines()
    for frame, track, level, line in zip(
        boxes.frame_index, boxes.track_id, levels, text, strict=True
    ):
        name, _, rest = line.split(" ", 2)
        lines.append(f"{frame} {track} {name} {level} {rest}\n")
    return "".join(lines)


def write_tracking_file(path: str | Path, boxes: SequenceBoxes, with_score: bool) -> Path:
    """Write a sequence's boxes as a tracking label or result file, atomically."""
    return atomic_write_text(path, format_tracking_lines(boxes, with_score))


def read_tracking_file(path: str | Path) -> SequenceBoxes:
    """Read a tracking label or result file: ``frame track_id`` then the label_2 columns, and a
    score in result files (17 or 18 fields a line; score 1.0 where absent).
    :class:`LabelError` naming the line and field of a bad value."""
    path = Path(path)
    frames, tracks, names, rows = [], [], [], []
    for number, line in enumerate(_read_lines(path, LabelError), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) not in (17, 18):
            raise LabelError(
                path,
                f"expected 17 or 18 fields (frame, track_id, label_2 columns), got {len(parts)}",
                number,
            )
        for index, field in enumerate(("frame", "track_id")):
            if not (parts[index].lstrip("-").isdigit()):
                raise LabelError(
                    path,
                    f"field {index + 1} ({field}): expected an integer, got {parts[index]!r}",
                    number,
                )
        frames.append(int(parts[0]))
        tracks.append(int(parts[1]))
        names.append(parts[2])
        rows.append(_box_row(parts[2:], path, number, first_field=3))
    if not rows:
        return SequenceBoxes(np.zeros(0, np.int64), np.zeros(0, np.int64), Boxes3D.empty())
    boxes = _boxes_of(names, rows)
    level = boxes.truncated
    truncated = np.where(np.isin(level, (0.0, 1.0, 2.0)), level / 2.0, level)
    return SequenceBoxes(
        np.asarray(frames, np.int64),
        np.asarray(tracks, np.int64),
        replace(boxes, truncated=truncated),
    )


def has_frame_labels(labels: str | Path, frame_id: str) -> bool:
    """Whether ``labels`` (a label_2 folder, or a tracking label file: see
    :func:`read_frame_labels`) holds labels of frame ``frame_id``: its file, or any line of
    the sequence (a frame of a labelled sequence without a line has no objects)."""
    labels = Path(labels)
    return labels.is_file() or (labels / f"{frame_id}.txt").is_file()


def read_frame_labels(labels: str | Path, frame_id: str) -> Boxes3D:
    """The labels of frame ``frame_id`` in ``labels``: a label_2 folder (``NNNNNN.txt``), or a
    tracking label file (``label_02/SSSS.txt``, the lines of the frame of that index; read
    once a process)."""
    labels = Path(labels)
    if labels.is_file():
        return _tracking_file(labels.resolve(), labels.stat().st_mtime_ns).frame(int(frame_id))[0]
    return read_label(labels / f"{frame_id}.txt")


@functools.lru_cache(maxsize=8)
def _tracking_file(path: Path, mtime_ns: int) -> SequenceBoxes:
    """A tracking file, read once per version of it (``mtime_ns``)."""
    return read_tracking_file(path)


class KittiDataset:
    """KITTI frames on disk, in the object, tracking or odometry layout (told by the folders:
    :func:`~fusion_core.kitti_layouts.find_layout`).

    Object layout: ``root/training/{image_2,velodyne,calib,label_2}`` + ``ImageSets``; ``root``
    may also be such a data folder itself (e.g. ``reduced/training``). The available frames are
    the scans in ``velodyne/`` (the calib files where there is no ``velodyne/``). ``split`` (a
    name in ``ImageSets/`` such as "val", or a split file path) restricts them; ids it lists
    that are not on disk are in :attr:`missing_ids`.

    Tracking and odometry layouts: one ``sequence`` of the root (its only one when None); a
    frame id is the frame's index in the sequence, six digits (``000031``), and the frames are
    the sequence's scans. :meth:`labels` and :meth:`track_ids` read ``label_02/SSSS.txt`` (a
    tracking root; an odometry root has no labels), :meth:`ego_poses` the oxts packets or the
    odometry poses.

    ``labels_dir`` replaces the dataset's own labels (:attr:`labels_dir`): a label_2 folder (e.g.
    the full-split ``labels_full/label_2``) or a tracking label file (:func:`read_frame_labels`).
    """

    def __init__(
        self,
        root: str | Path,
        split: str | Path | None = None,
        labels_dir: str | Path | None = None,
        sequence: str | int | None = None,
    ):
        self.root = Path(root)
        self.layout: Layout = find_layout(self.root, sequence)
        #: the sequence (``"0001"``, ``"04"``); None for the object layout
        self.sequence: str | None = self.layout.sequence
        if self.sequence is not None and split is not None:
            raise DatasetError(
                f"{self.root}: split applies to the object layout, not to a "
                f"{self.layout.kind} sequence"
            )
        self.data_dir = getattr(self.layout, "data_dir", self.root)
        #: where the frames' labels are: a label_2 folder, or a tracking label file
        self.labels_dir = self._own_labels() if labels_dir is None else Path(labels_dir)
        self.available_ids = self.layout.frame_ids()
        self.split_path = None if split is None else self._split_path(split)
        if self.split_path is None:
            self.frame_ids = list(self.available_ids)
            self.missing_ids: list[str] = []
        else:
            listed = read_split(self.split_path)
            present = set(self.available_ids)
            self.frame_ids = [i for i in listed if i in present]
            self.missing_ids = [i for i in listed if i not in present]
        self._frame_set = set(self.frame_ids)

    @property
    def split_files(self) -> dict[str, Path]:
        """The split files of the ``ImageSets`` folder next to the data, by name."""
        folder = self._imagesets_dir()
        return {} if folder is None else {p.stem: p for p in sorted(folder.glob("*.txt"))}

    def image_path(self, frame_id: str) -> Path:
        return self.layout.image_path(frame_id)

    def velodyne_path(self, frame_id: str) -> Path:
        return self.layout.velodyne_path(frame_id)

    def calib_path(self, frame_id: str) -> Path:
        return self.layout.calib_path(frame_id)

    def label_path(self, frame_id: str) -> Path:
        """The file holding the frame's labels: ``label_2/NNNNNN.txt``, or a tracking
        sequence's ``label_02/SSSS.txt`` (every frame's)."""
        if self.labels_dir.is_file():
            return self.labels_dir
        return self.labels_dir / f"{frame_id}.txt"

    def frame(self, frame_id: str) -> Frame:
        """The frame with this id; the calib is read now (once a sequence), image and scan on
        first access."""
        frame_id = self._check(frame_id)
        if isinstance(self.layout, ObjectLayout):
            calib = read_calib(self.calib_path(frame_id))
        else:
            calib = self._sequence_calib
        return Frame(
            frame_id,
            calib,
            partial(read_image, self.image_path(frame_id)),
            partial(read_velodyne, self.velodyne_path(frame_id)),
            partial(read_image_shape, self.image_path(frame_id)),
            self.sequence,
        )

    def has_labels(self, frame_id: str) -> bool:
        return has_frame_labels(self.labels_dir, self._check(frame_id))

    def labels(self, frame_id: str) -> Boxes3D:
        """The frame's ground truth, DontCare rows included."""
        frame_id = self._check(frame_id)
        if isinstance(self.layout, OdometryLayout) and not self.has_labels(frame_id):
            raise DatasetError(f"{self.root}: an odometry dataset has no labels")
        return read_frame_labels(self.labels_dir, frame_id)

    def track_ids(self, frame_id: str) -> np.ndarray:
        """(N,) int64 the track id of each of :meth:`labels` (-1 for DontCare); labels of a
        tracking label file only."""
        return self.sequence_labels.frame(int(self._check(frame_id)))[1]

    @property
    def sequence_labels(self) -> SequenceBoxes:
        """Every labelled box of the sequence with its frame and track (``label_02/SSSS.txt``,
        read once a process); :class:`DatasetError` where the labels are no tracking file."""
        if not self.labels_dir.is_file():
            raise DatasetError(
                f"{self.root}: a {self.layout.kind} dataset has no tracking labels (label_02)"
            )
        return _tracking_file(self.labels_dir.resolve(), self.labels_dir.stat().st_mtime_ns)

    def frame_index(self, frame_id: str) -> int:
        """The frame's index in its sequence (``"000031"`` → 31)."""
        return int(self._check(frame_id))

    def ego_poses(self) -> EgoPoses | None:
        """The sequence's ego poses (:mod:`fusion_core.poses`): from ``oxts/SSSS.txt`` and the
        calib's ``Tr_imu_to_velo`` (tracking) or ``poses/SS.txt``, ``times.txt`` and ``Tr``
        (odometry); None where the files are absent or the dataset is of the object layout."""
        return self._ego_poses

    def __len__(self) -> int:
        return len(self.frame_ids)

    def __iter__(self) -> Iterator[Frame]:
        return (self.frame(frame_id) for frame_id in self.frame_ids)

    def __contains__(self, frame_id: object) -> bool:
        return frame_id in self._frame_set

    def __repr__(self) -> str:
        split = "" if self.split_path is None else f", split={str(self.split_path)!r}"
        sequence = "" if self.sequence is None else f", sequence={self.sequence!r}"
        return f"KittiDataset({str(self.root)!r}{sequence}{split}, {len(self)} frames)"

    def _own_labels(self) -> Path:
        if isinstance(self.layout, TrackingLayout):
            return self.layout.labels_path
        return self.data_dir / "label_2"  # of an odometry root: none

    @cached_property
    def _sequence_calib(self) -> Calibration:
        return read_calib(self.layout.calib_path())

    @cached_property
    def _ego_poses(self) -> EgoPoses | None:
        layout = self.layout
        if isinstance(layout, TrackingLayout) and layout.oxts_path.is_file():
            imu_to_velo = self._sequence_calib.Tr_imu_to_velo
            return poses_from_oxts(read_oxts(layout.oxts_path), imu_to_velo)
        if isinstance(layout, OdometryLayout) and layout.poses_path.is_file():
            times = read_times(layout.times_path) if layout.times_path.is_file() else None
            return poses_from_odometry(
                read_odometry_poses(layout.poses_path), self._sequence_calib.Tr_velo_to_cam, times
            )
        return None

    def _check(self, frame_id: str | int) -> str:
        frame_id = f"{frame_id:06d}" if isinstance(frame_id, int) else str(frame_id)
        if frame_id not in self._frame_set:
            where = "" if self.split_path is None else f" (split {self.split_path})"
            if self.sequence is not None:
                where = f" (sequence {self.sequence})"
            raise DatasetError(f"{self.root}: frame {frame_id!r} is not in the dataset{where}")
        return frame_id

    def _imagesets_dir(self) -> Path | None:
        for folder in (self.root / "ImageSets", self.data_dir.parent / "ImageSets"):
            if folder.is_dir():
                return folder
        return None

    def _split_path(self, split: str | Path) -> Path:
        text = str(split)
        if isinstance(split, Path) or text.endswith(".txt") or os.sep in text or "/" in text:
            path = Path(split)
        else:
            folder = self._imagesets_dir()
            if folder is None:
                raise DatasetError(f"{self.root}: no ImageSets/ folder for split {text!r}")
            path = folder / f"{text}.txt"
        if not path.is_file():
            names = ", ".join(self.split_files) or "none"
            raise DatasetError(f"{path}: no such split file (splits available: {names})")
        return path


def _read_boxes(path: Path, uniform: bool) -> Boxes3D:
    """The boxes of a label_2 / result file; ``uniform``: every line has the first line's count."""
    names, rows = [], []
    first: tuple[int, int] | None = None  # (line number, field count) of the first line
    for number, line in enumerate(_read_lines(path, LabelError), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) not in (15, 16):
            raise LabelError(path, f"expected 15 or 16 fields, got {len(parts)}", number)
        first = first or (number, len(parts))
        if uniform and len(parts) != first[1]:
            raise LabelError(
                path,
                f"expected {first[1]} fields as on line {first[0]}, got {len(parts)} "
                "(a result file has a score on every line or on none)",
                number,
            )
        names.append(parts[0])
        rows.append(_box_row(parts, path, number))
    return _boxes_of(names, rows)


def _box_row(parts: list[str], path: Path, number: int, first_field: int = 1) -> list[float]:
    """The 16 numbers of label_2 fields ``parts`` (type first; score 1.0 when absent);
    :class:`LabelError` naming field ``first_field + i`` of the line for a bad one."""
    row = [1.0] * 16
    for index, text in enumerate(parts[1:], start=1):
        try:
            row[index] = float(text)
        except ValueError:
            row[index] = math.nan
        if not math.isfinite(row[index]):
            raise LabelError(
                path,
                f"field {index + first_field} ({LABEL_FIELDS[index]}): expected a finite "
                f"number, got {text!r}",
                number,
            )
    out = fields_problem(parts[0], dict(zip(LABEL_FIELDS[1:], row[1:], strict=True)))
    if out is None and not row[2].is_integer():  # a DontCare region's occluded too
        out = "occluded", f"expected an integer, got {parts[2]!r}"
    if out is not None:
        field, problem = out
        number_of = LABEL_FIELDS.index(field) + first_field
        raise LabelError(path, f"field {number_of} ({field}): {problem}", number)
    return row


def _boxes_of(names: list[str], rows: list[list[float]]) -> Boxes3D:
    if not names:
        return Boxes3D.empty()
    table = np.array(rows, np.float64)
    return Boxes3D.create(
        class_name=names,
        location=table[:, 11:14],
        dimensions=table[:, 8:11],
        rotation_y=table[:, 14],
        score=table[:, 15],
        box2d=table[:, 4:8],
        truncated=table[:, 1],
        occluded=table[:, 2].astype(np.int64),
        alpha=table[:, 3],
    )


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_lines(path: Path, error: type[Exception]) -> list[str]:
    """The file's lines without line ends (LF or CRLF) or a UTF-8 byte order mark; ``error`` if
    it cannot be read."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise _error(error, path, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise _error(error, path, f"cannot read the file ({exc})") from None
    return text.splitlines()


def _file_size(path: Path, error: type[Exception]) -> int:
    try:
        status = path.stat()
    except FileNotFoundError:
        raise _error(error, path, "no such file") from None
    except OSError as exc:
        raise _error(error, path, f"cannot read the file ({exc})") from None
    if not stat.S_ISREG(status.st_mode):
        kind = "a directory" if stat.S_ISDIR(status.st_mode) else "not a regular file"
        raise _error(error, path, f"{kind}, expected a file")
    return status.st_size


def _error(error: type[Exception], path: Path, problem: str) -> Exception:
    if error is DatasetError:
        return DatasetError(f"{path}: {problem}")
    return error(path, problem)
