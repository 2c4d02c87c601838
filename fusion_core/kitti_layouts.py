"""Where a KITTI dataset keeps its files: the object, tracking and odometry layouts.

Paths only (nothing is read here but folder listings); :class:`~fusion_core.kitti.KittiDataset`
reads through a layout. Which layout a root holds is told by its folders, never by a flag
(:func:`find_layout`):

* **odometry**: ``ROOT/sequences/SS/{image_2,velodyne}/NNNNNN.*``, ``sequences/SS/calib.txt``,
  ``sequences/SS/times.txt``, ``ROOT/poses/SS.txt``;
* **tracking**: ``ROOT[/training]/{image_02,velodyne}/SSSS/NNNNNN.*``, ``calib/SSSS.txt``,
  ``label_02/SSSS.txt``, ``oxts/SSSS.txt``;
* **object**: ``ROOT[/training]/{image_2,velodyne,calib,label_2}/NNNNNN.*``.

A sequence's frame ids are its frame indices written with six digits (``000031``), as its file
names are; the frames of a sequence are those with a scan.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fusion_core.errors import DatasetError


def is_frame_id(text: str) -> bool:
    """Whether ``text`` is a frame id: ASCII digits (``000134``)."""
    return text.isascii() and text.isdigit()


def frame_ids_in(folder: str | Path, suffix: str) -> list[str]:
    """The sorted ids of the frame files ``folder/NNNNNN{suffix}`` (``suffix`` such as ".txt");
    other files, such as a ``readme.txt``, are not frames."""
    return sorted(p.stem for p in Path(folder).glob(f"*{suffix}") if is_frame_id(p.stem))


@dataclass(frozen=True, slots=True)
class ObjectLayout:
    """The 3D object benchmark's layout: one calib and label file per frame."""

    data_dir: Path
    kind = "object"
    sequence = None

    def image_path(self, frame_id: str) -> Path:
        return self.data_dir / "image_2" / f"{frame_id}.png"

    def velodyne_path(self, frame_id: str) -> Path:
        return self.data_dir / "velodyne" / f"{frame_id}.bin"

    def calib_path(self, frame_id: str) -> Path:
        return self.data_dir / "calib" / f"{frame_id}.txt"

    def frame_ids(self) -> list[str]:
        """The scans in ``velodyne/``, or the calib files where there is no ``velodyne/``."""
        if (self.data_dir / "velodyne").is_dir():
            return frame_ids_in(self.data_dir / "velodyne", ".bin")
        return frame_ids_in(self.data_dir / "calib", ".txt")


@dataclass(frozen=True, slots=True)
class TrackingLayout:
    """The tracking benchmark's layout, one sequence ``SSSS`` of it: one calib, label and oxts
    file per sequence."""

    data_dir: Path
    sequence: str
    kind = "tracking"

    def image_path(self, frame_id: str) -> Path:
        return self.data_dir / "image_02" / self.sequence / f"{frame_id}.png"

    def velodyne_path(self, frame_id: str) -> Path:
        return self.data_dir / "velodyne" / self.sequence / f"{frame_id}.bin"

    def calib_path(self, frame_id: str | None = None) -> Path:
        return self.data_dir / "calib" / f"{self.sequence}.txt"

    @property
    def labels_path(self) -> Path:
        """``label_02/SSSS.txt``: the sequence's ground truth, every frame, with track ids."""
        return self.data_dir / "label_02" / f"{self.sequence}.txt"

    @property
    def oxts_path(self) -> Path:
        """``oxts/SSSS.txt``: one GPS/IMU packet per frame of the sequence, from frame 0."""
        return self.data_dir / "oxts" / f"{self.sequence}.txt"

    def frame_ids(self) -> list[str]:
        return frame_ids_in(self.data_dir / "velodyne" / self.sequence, ".bin")


@dataclass(frozen=True, slots=True)
class OdometryLayout:
    """The odometry benchmark's layout, one sequence ``SS`` of it (no labels)."""

    root: Path
    sequence: str
    kind = "odometry"

    @property
    def sequence_dir(self) -> Path:
        return self.root / "sequences" / self.sequence

    def image_path(self, frame_id: str) -> Path:
        return self.sequence_dir / "image_2" / f"{frame_id}.png"

    def velodyne_path(self, frame_id: str) -> Path:
        return self.sequence_dir / "velodyne" / f"{frame_id}.bin"

    def calib_path(self, frame_id: str | None = None) -> Path:
        return self.sequence_dir / "calib.txt"

    @property
    def times_path(self) -> Path:
        """``times.txt``: each frame's time in seconds, one a line from frame 0."""
        return self.sequence_dir / "times.txt"

    @property
    def poses_path(self) -> Path:
        """``poses/SS.txt``: each frame's camera 0 pose in camera 0 of frame 0, from frame 0."""
        return self.root / "poses" / f"{self.sequence}.txt"

    def frame_ids(self) -> list[str]:
        return frame_ids_in(self.sequence_dir / "velodyne", ".bin")


Layout = ObjectLayout | TrackingLayout | OdometryLayout


def find_layout(root: str | Path, sequence: str | None = None) -> Layout:
    """The layout of the dataset at ``root`` (its ``training/`` folder, where it has one).

    ``sequence`` names the sequence of a tracking or odometry root (``"0001"`` or ``1``; the
    root's only sequence when None). :class:`DatasetError` when ``root`` is no KITTI layout,
    when ``sequence`` is not in it, when a root of several sequences is given none, or when an
    object root is given one.
    """
    root = Path(root)
    if (root / "sequences").is_dir():
        return OdometryLayout(root, _sequence(root, root / "sequences", sequence, 2))
    data_dir = root / "training" if (root / "training").is_dir() else root
    if any((data_dir / name).is_dir() for name in ("image_02", "label_02", "oxts")):
        folder = data_dir / "velodyne"
        if not folder.is_dir():
            folder = data_dir / "image_02"
        return TrackingLayout(data_dir, _sequence(root, folder, sequence, 4))
    if (data_dir / "calib").is_dir():
        if sequence is not None:
            raise DatasetError(
                f"{root}: an object dataset (one file per frame) has no sequences; got "
                f"sequence {sequence!r}"
            )
        return ObjectLayout(data_dir)
    raise DatasetError(
        f"{root}: not a KITTI dataset (expected training/calib/ or calib/ (object), "
        "image_02/ and velodyne/SSSS/ (tracking) or sequences/SS/ (odometry) in it)"
    )


def sequences_in(folder: Path) -> list[str]:
    """The sequence folders (digits) in ``folder``, sorted."""
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.is_dir() and is_frame_id(p.name))


def _sequence(root: Path, folder: Path, sequence: str | int | None, digits: int) -> str:
    names = sequences_in(folder)
    if sequence is None:
        if len(names) == 1:
            return names[0]
        listed = ", ".join(names) or "none"
        raise DatasetError(
            f"{root}: {len(names)} sequences in {folder} ({listed}); name one (sequence)"
        )
    text = str(sequence).strip()
    if not is_frame_id(text):
        raise DatasetError(f"{root}: sequence: expected digits, got {text!r}")
    name = f"{int(text):0{digits}d}"
    if name not in names:
        listed = ", ".join(names) or "none"
        raise DatasetError(f"{root}: no sequence {name} in {folder} (sequences: {listed})")
    return name
