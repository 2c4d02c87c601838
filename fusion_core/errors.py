"""The exceptions fusion-review raises for bad input.

Every reader that meets bad input raises a subclass of :class:`FusionReviewError` whose message
names the file, the line or field, and what was expected. The CLI turns them into one line on
stderr and a non-zero exit code; the GUI shows them and keeps the user's work.
"""

from __future__ import annotations

from pathlib import Path


class FusionReviewError(Exception):
    """Base of every error caused by input the user gave us (files, specs, configs)."""


class FileError(FusionReviewError):
    """Something is wrong with one file; the message reads ``PATH[:LINE]: WHAT`` so that
    editors and terminals can jump to it."""

    def __init__(self, path: str | Path, problem: str, line: int | None = None):
        self.path = Path(path)
        self.problem = problem
        self.line = line
        where = f"{self.path}:{line}" if line is not None else str(self.path)
        super().__init__(f"{where}: {problem}")

    def __reduce__(self):
        # Rebuilt from (path, problem, line), so that it crosses process boundaries (--workers).
        return type(self), (self.path, self.problem, self.line)


class InputFileError(FileError):
    """A file we read is missing, unreadable or malformed."""


class CalibrationError(InputFileError):
    """A KITTI calib file lacks a key or has the wrong number of values."""


class PointCloudError(InputFileError):
    """A velodyne scan is truncated or not a float32 (x, y, z, reflectance) array."""


class ImageError(InputFileError):
    """An image is missing or cannot be decoded."""


class LabelError(InputFileError):
    """A label_2 / result line has the wrong number of fields or a non-number."""


class OpenLabelError(InputFileError):
    """An OpenLABEL file breaks the 1.0 schema, or refers to a coordinate system, stream, object
    or frame it does not declare, or holds a value of the wrong length."""


class ModelFileError(InputFileError):
    """A model file is not what its source expects (not ONNX, other inputs or outputs, a bad
    checkpoint)."""


class OutputFileError(FileError):
    """A file the user asked for cannot be written (its folder is a file, no space, read-only)."""


class DatasetError(FusionReviewError):
    """A dataset root lacks a folder, or a frame id is not in it."""


class ConfigError(FusionReviewError):
    """A configuration file or source spec string is invalid."""


class ChecksumError(InputFileError):
    """A downloaded or cached sample file does not match its manifest checksum."""


class ReviewFileError(InputFileError):
    """A review file (``RUN/review/NNNNNN.json``) is corrupt, of an unknown schema, or its journal
    does not replay."""


class StaleReviewError(ReviewFileError):
    """A review file was made from other inputs than its run folder now holds (the run was
    redone); the message lists what differs."""


class FrameLockedError(FusionReviewError):
    """Another session holds the frame's review lock: this one may read it, not change it."""


class FolderInUseError(FileError):
    """A run or report folder that another process, of another setup, is writing; the path is
    its lock file."""


class OperationError(FusionReviewError):
    """A correction that cannot be applied to the review as it stands (an unknown label, an
    argument out of range); nothing was changed."""


class WorkerLostError(FusionReviewError):
    """The worker doing a frame died (killed, out of memory, its node lost) each time the frame
    was tried; the frame is recorded as failed, and tried again by the next run."""

    def __init__(self, deaths: int):
        self.deaths = deaths
        super().__init__(
            f"the worker doing it died {deaths} times (killed, out of memory, or its node lost)"
        )

    def __reduce__(self):
        return type(self), (self.deaths,)


class WorkerDiedError(Exception):
    """A worker process ended while it processed a frame (killed: the out-of-memory killer, a
    signal): not bad input, so no :class:`FusionReviewError`; the CLI prints it as one line and
    exits with status 1. ``frame_ids``: the frames it may have been on."""

    def __init__(self, message: str, frame_ids: tuple[str, ...]):
        super().__init__(message)
        self.frame_ids = frame_ids
