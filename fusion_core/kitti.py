"""KITTI 3D object files: calib, velodyne scans, image_2, label_2 / result files, and datasets.

File formats as read here are described in docs/formats.md. Every reader raises a subclass of
:class:`~fusion_core.errors.InputFileError` naming the file (and line, key or field) on bad input.
"""

from __future__ import annotations

import logging
import math
import os
import stat
import struct
from collections.abc import Iterator
from functools import partial
from pathlib import Path

import cv2
import numpy as np

from fusion_core.errors import (
    CalibrationError,
    DatasetError,
    ImageError,
    LabelError,
    PointCloudError,
)
from fusion_core.io_utils import atomic_write_text
from fusion_core.model import Boxes3D, Calibration, Frame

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
#: Other spellings of the same keys found in some KITTI copies.
CALIB_ALIASES = {
    "R_rect": "R0_rect",
    "Tr_velo_cam": "Tr_velo_to_cam",
    "Tr_imu_velo": "Tr_imu_to_velo",
}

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

    Accepts CRLF line ends, blank lines and the aliases in :data:`CALIB_ALIASES`; extra keys are
    ignored. Raises :class:`CalibrationError` for a missing key, a wrong count, a non-number or a
    non-finite value (NaN, inf).
    """
    path = Path(path)
    values: dict[str, np.ndarray] = {}
    for number, line in enumerate(_read_lines(path, CalibrationError), start=1):
        key, sep, rest = line.partition(":")
        key = CALIB_ALIASES.get(key.strip(), key.strip())
        if not sep or key not in CALIB_SIZES:
            continue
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
        values[key] = row
    for key, size in CALIB_SIZES.items():
        if key not in values:
            raise CalibrationError(path, f"missing key {key} ({size} values expected)")
    return Calibration(
        **{key: row.reshape(3, 3 if key == "R0_rect" else 4) for key, row in values.items()}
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
    finite = np.isfinite(points).all(axis=1)
    if finite.all():
        return points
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


def is_frame_id(text: str) -> bool:
    """Whether ``text`` is a frame id: ASCII digits (``000134``)."""
    return text.isascii() and text.isdigit()


def frame_ids_in(folder: str | Path, suffix: str) -> list[str]:
    """The sorted ids of the frame files ``folder/NNNNNN{suffix}`` (``suffix`` such as ".txt");
    other files, such as a ``readme.txt``, are not frames."""
    return sorted(p.stem for p in Path(folder).glob(f"*{suffix}") if is_frame_id(p.stem))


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


class KittiDataset:
    """KITTI frames on disk: ``root/training/{image_2,velodyne,calib,label_2}`` + ``ImageSets``.

    ``root`` may also be such a data folder itself (e.g. ``reduced/training``). The available
    frames are the scans in ``velodyne/`` (the calib files where there is no ``velodyne/``).
    ``split`` (a name in ``ImageSets/`` such as "val", or a split file path) restricts them;
    ids it lists that are not on disk are in :attr:`missing_ids`. ``labels_dir`` replaces the
    data folder's ``label_2/`` (e.g. the full-split ``labels_full/label_2``).
    """

    def __init__(
        self,
        root: str | Path,
        split: str | Path | None = None,
        labels_dir: str | Path | None = None,
    ):
        self.root = Path(root)
        self.data_dir = self.root / "training" if (self.root / "training").is_dir() else self.root
        if not (self.data_dir / "calib").is_dir():
            raise DatasetError(
                f"{self.root}: not a KITTI dataset (expected training/calib/ or calib/ in it)"
            )
        self.labels_dir = Path(labels_dir) if labels_dir is not None else self.data_dir / "label_2"
        self.available_ids = self._scan_ids()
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
        return self.data_dir / "image_2" / f"{frame_id}.png"

    def velodyne_path(self, frame_id: str) -> Path:
        return self.data_dir / "velodyne" / f"{frame_id}.bin"

    def calib_path(self, frame_id: str) -> Path:
        return self.data_dir / "calib" / f"{frame_id}.txt"

    def label_path(self, frame_id: str) -> Path:
        return self.labels_dir / f"{frame_id}.txt"

    def frame(self, frame_id: str) -> Frame:
        """The frame with this id; the calib is read now, image and scan on first access."""
        frame_id = self._check(frame_id)
        return Frame(
            frame_id,
            read_calib(self.calib_path(frame_id)),
            partial(read_image, self.image_path(frame_id)),
            partial(read_velodyne, self.velodyne_path(frame_id)),
            partial(read_image_shape, self.image_path(frame_id)),
        )

    def has_labels(self, frame_id: str) -> bool:
        return self.label_path(self._check(frame_id)).is_file()

    def labels(self, frame_id: str) -> Boxes3D:
        """The frame's ground truth, DontCare rows included."""
        return read_label(self.label_path(self._check(frame_id)))

    def __len__(self) -> int:
        return len(self.frame_ids)

    def __iter__(self) -> Iterator[Frame]:
        return (self.frame(frame_id) for frame_id in self.frame_ids)

    def __contains__(self, frame_id: object) -> bool:
        return frame_id in self._frame_set

    def __repr__(self) -> str:
        split = "" if self.split_path is None else f", split={str(self.split_path)!r}"
        return f"KittiDataset({str(self.root)!r}{split}, {len(self)} frames)"

    def _check(self, frame_id: str | int) -> str:
        frame_id = f"{frame_id:06d}" if isinstance(frame_id, int) else str(frame_id)
        if frame_id not in self._frame_set:
            where = "" if self.split_path is None else f" (split {self.split_path})"
            raise DatasetError(f"{self.root}: frame {frame_id!r} is not in the dataset{where}")
        return frame_id

    def _scan_ids(self) -> list[str]:
        velodyne = self.data_dir / "velodyne"
        if velodyne.is_dir():
            return frame_ids_in(velodyne, ".bin")
        return frame_ids_in(self.data_dir / "calib", ".txt")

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
    names, numbers = [], []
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
        row = [1.0] * 16
        for index, text in enumerate(parts[1:], start=1):
            try:
                row[index] = float(text)
            except ValueError:
                row[index] = math.nan
            if not math.isfinite(row[index]):
                raise LabelError(
                    path,
                    f"field {index + 1} ({LABEL_FIELDS[index]}): expected a finite number, "
                    f"got {text!r}",
                    number,
                )
        if not row[2].is_integer():
            raise LabelError(
                path, f"field 3 (occluded): expected an integer, got {parts[2]!r}", number
            )
        names.append(parts[0])
        numbers.append(row)
    if not names:
        return Boxes3D.empty()
    table = np.array(numbers, np.float64)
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
