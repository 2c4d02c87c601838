"""The review file of a frame, ``RUN/review/NNNNNN.json``: schema, reading, migration, writing.

Version 2 (written; see docs/formats.md): what the review was made from, the review as it
stands (labels at full precision, dropped inputs, the frame's state) and the journal. Version 1,
the legacy layout (labels and journal only, other key names), is migrated on reading. A file
that is not JSON or does not fit the schema raises :class:`~fusion_core.errors.ReviewFileError`
naming the file and the field; it is never overwritten: :func:`set_aside` renames it, on request.
Writes are atomic (temp file, fsync, ``os.replace``).
"""

from __future__ import annotations

import json
import os
import stat
from contextlib import suppress
from dataclasses import asdict, dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from fusion_core.annotation.codec import review_from_dict, review_to_dict
from fusion_core.annotation.inputs import MadeFrom
from fusion_core.annotation.journal import JournalEntry
from fusion_core.annotation.review import FrameReview, FrameState
from fusion_core.errors import ReviewFileError
from fusion_core.io_utils import atomic_write_text, read_json_object
from fusion_core.runs import RunFolder

SCHEMA = "fusion-review/review"
VERSION = 2


def review_path(run_root: str | Path, frame_id: str) -> Path:
    """Where a run folder keeps the review of frame ``frame_id``."""
    return RunFolder.create(run_root).review_path(frame_id)


def lock_path(review_file: Path) -> Path:
    """The lock file beside a review file (``NNNNNN.lock``)."""
    return review_file.with_suffix(".lock")


@dataclass(frozen=True, slots=True)
class ReviewFile:
    """A review file as read. ``made_from`` is None for a file migrated from version 1, which
    did not record it; ``version`` is the schema version the file had."""

    path: Path
    made_from: MadeFrom | None
    review: FrameReview
    journal: tuple[JournalEntry, ...]
    version: int


def review_document(
    made_from: MadeFrom, review: FrameReview, journal: list[JournalEntry] | tuple
) -> str:
    """The text of a version-2 review file: JSON, one label, dropped input or journal entry a
    line."""
    head = {"schema": SCHEMA, "version": VERSION, "made_from": asdict(made_from)}
    body = review_to_dict(review)
    parts = [f" {json.dumps(k)}: {json.dumps(v)}" for k, v in head.items()]
    for key, value in body.items():
        parts.append(
            f" {json.dumps(key)}: {_lines(value) if isinstance(value, list) else json.dumps(value)}"
        )
    parts.append(f' "journal": {_lines([entry.to_dict() for entry in journal])}')
    return "{\n" + ",\n".join(parts) + "\n}\n"


def _lines(items: list) -> str:
    if not items:
        return "[]"
    return "[\n" + ",\n".join(f"  {json.dumps(item, allow_nan=False)}" for item in items) + "\n ]"


def write_review(
    path: Path, made_from: MadeFrom, review: FrameReview, journal: list[JournalEntry] | tuple
) -> None:
    """Write a review file atomically."""
    atomic_write_text(path, review_document(made_from, review, journal))


def read_review(path: str | Path) -> ReviewFile:
    """The review file at ``path``, migrated to the current schema. Only a regular file is read:
    a FIFO or a device in its place is refused, not waited on."""
    path = Path(path)
    with suppress(OSError):  # a missing file is the reader's to report
        if not stat.S_ISREG(path.stat().st_mode):
            raise ReviewFileError(path, "not a regular file: a review file must be one")
    data = read_json_object(path, ReviewFileError)
    version = data.get("version")
    if version != 1 and (version != VERSION or data.get("schema") != SCHEMA):
        raise ReviewFileError(
            path,
            f"not a review file of a known schema (schema {data.get('schema')!r}, version "
            f"{version!r}; expected {SCHEMA!r} version {VERSION}, or version 1)",
        )
    try:
        if version == 1:
            data = migrate_v1(data)
        made_from = None if version == 1 else _made_from(data["made_from"])
        review = review_from_dict(data)
        journal = tuple(_entry(entry, k) for k, entry in enumerate(data["journal"]))
    except KeyError as error:
        raise ReviewFileError(path, f"no key {error}") from None
    except (TypeError, ValueError) as error:
        raise ReviewFileError(path, str(error)) from None
    if review.frame_id != path.stem:
        raise ReviewFileError(path, f"frame_id {review.frame_id!r}: expected {path.stem!r}")
    ids = [label.label_id for label in review.labels]
    if len(set(ids)) < len(ids) or any(i >= review.next_label_id for i in ids):
        raise ReviewFileError(path, "labels: ids repeat or are not below next_label_id")
    return ReviewFile(path, made_from, review, journal, version)


def migrate_v1(data: dict[str, Any]) -> dict[str, Any]:
    """A version-1 document as version 2.

    Version 1 held ``frame_id``, ``labels`` (``id``, ``state``, ``box``, ``provenance``) and the
    ``journal`` (``operation``, ``arguments``, ``user``, ``time``). Version 2 renames those
    keys (``label_id``; ``op``, ``args``, ``annotator``) and adds ``made_from`` (None here: the
    inputs are taken as they are now), the frame's ``state`` (in progress once anything was
    done), ``next_label_id`` (on from the largest id) and ``dropped`` (empty; a session
    rebuilds it by replaying the journal).
    """
    try:
        labels = [
            {
                "label_id": label["id"],
                "state": label["state"],
                "box": label["box"],
                "provenance": label.get("provenance"),
            }
            for label in data["labels"]
        ]
        journal = [
            {
                "op": entry["operation"],
                "args": entry.get("arguments", {}),
                "annotator": entry["user"],
                "time": entry["time"],
            }
            for entry in data["journal"]
        ]
        frame_id = data["frame_id"]
    except (KeyError, TypeError) as error:
        raise ValueError(f"version 1 file without {error}") from None
    return {
        "schema": SCHEMA,
        "version": VERSION,
        "frame_id": frame_id,
        "made_from": None,
        "state": str(FrameState.IN_PROGRESS if journal else FrameState.UNREVIEWED),
        "next_label_id": max((label["label_id"] for label in labels), default=-1) + 1,
        "labels": labels,
        "dropped": [],
        "journal": journal,
    }


def set_aside(path: str | Path, why: str = "corrupt") -> Path:
    """Rename a review file out of the way (``NNNNNN.WHY-YYYYMMDDTHHMMSSZ.json``), so that the
    frame's review starts afresh; nothing is deleted. The new path."""
    path = Path(path)
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    target = path.with_name(f"{path.stem}.{why}-{stamp}.json")
    n = 1
    while target.exists():
        n += 1
        target = path.with_name(f"{path.stem}.{why}-{stamp}-{n}.json")
    os.rename(path, target)
    return target


def _made_from(data: Any) -> MadeFrom:
    if not isinstance(data, dict) or set(data) != {"camera", "lidar", "config_sha256", "files"}:
        raise ValueError("made_from: expected camera, lidar, config_sha256 and files")
    if not isinstance(data["files"], dict):
        raise ValueError("made_from.files: expected an object")
    return MadeFrom(**data)


def _entry(data: Any, index: int) -> JournalEntry:
    keys = {"op": str, "args": dict, "annotator": str, "time": str}
    if not isinstance(data, dict) or set(data) != set(keys):
        raise ValueError(f"journal[{index}]: expected the keys {', '.join(keys)}")
    for key, kind in keys.items():
        if not isinstance(data[key], kind):
            raise ValueError(f"journal[{index}].{key}: expected a {kind.__name__}")
    return JournalEntry(**data)
