"""The journal of a review: every gesture of its sessions, in order, and its replay.

An entry is an operation (:mod:`~fusion_core.annotation.operations`) or one of the history's
own gestures: ``undo``, ``redo``, ``begin_group`` (args ``text``), ``end_group``, and
``checkpoint`` (args ``review``: the whole review, where a journal could not be replayed any
more — e.g. after fusion's code changed — and the stored labels were kept: history starts
afresh from it). Each entry records who (``$USER`` or ``--annotator``) and when (ISO 8601, UTC).
Replaying every entry from the fusion record's labels rebuilds the review and its undo and redo
stacks exactly: a session applies an entry by the same :func:`play`.
"""

from __future__ import annotations

import getpass
import os
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

from fusion_core.annotation.codec import review_from_dict
from fusion_core.annotation.history import History
from fusion_core.annotation.inputs import ReviewInputs
from fusion_core.annotation.operations import Operation, operation_from_dict
from fusion_core.annotation.review import FrameReview
from fusion_core.errors import ConfigError, OperationError

UNDO, REDO, BEGIN_GROUP, END_GROUP, CHECKPOINT = (
    "undo",
    "redo",
    "begin_group",
    "end_group",
    "checkpoint",
)


@dataclass(frozen=True, slots=True)
class JournalEntry:
    """One gesture: ``op`` (an operation's name or a history gesture), its ``args``,
    ``annotator`` and ``time`` (ISO 8601, UTC)."""

    op: str
    args: dict[str, Any]
    annotator: str
    time: str

    @classmethod
    def now(cls, op: str, args: dict[str, Any], annotator: str) -> JournalEntry:
        return cls(op, args, annotator, datetime.now(UTC).isoformat(timespec="milliseconds"))

    @classmethod
    def of(cls, operation: Operation, annotator: str) -> JournalEntry:
        """The entry of an operation, done now."""
        data = operation.to_dict()
        return cls.now(data["op"], data["args"], annotator)

    def to_dict(self) -> dict[str, Any]:
        return {"op": self.op, "args": self.args, "annotator": self.annotator, "time": self.time}


def annotator_name(name: str | None = None) -> str:
    """Whom a session's entries are journalled under: ``name``, or when it is None ``$USER``
    (else the login name). :class:`ConfigError` for an empty name or one that is no printable
    text (such as a name of bytes that are not UTF-8, which no report could write)."""
    given = name is not None
    if not given:
        try:
            name = os.environ.get("USER") or getpass.getuser()
        except OSError:
            return "unknown"
    if not name.strip() or not name.isprintable():
        source = "annotator" if given else "annotator ($USER)"
        raise ConfigError(f"{source}: expected a name of printable text, got {name!r}")
    return name


def play(history: History, entry: JournalEntry, inputs: ReviewInputs) -> str:
    """Apply one entry to ``history``; what it did, in words. :class:`OperationError` (nothing
    changed) when it cannot be applied."""
    if entry.op == UNDO:
        return f"undo {history.undo().text}"
    if entry.op == REDO:
        return f"redo {history.redo().text}"
    if entry.op == BEGIN_GROUP:
        history.begin_group(str(entry.args.get("text", "")))
        return ""
    if entry.op == END_GROUP:
        history.end_group()
        return ""
    if entry.op == CHECKPOINT:
        try:
            history.reset(review_from_dict(entry.args["review"]))
        except (KeyError, TypeError, ValueError) as error:
            raise OperationError(f"checkpoint: not a review ({error})") from None
        return "checkpoint"
    operation = operation_from_dict({"op": entry.op, "args": entry.args})
    text = operation.describe()
    history.record(text, operation.apply(history.review, inputs))
    return text


def replay(
    entries: list[JournalEntry] | tuple[JournalEntry, ...],
    inputs: ReviewInputs,
    start: FrameReview | None = None,
) -> History:
    """The history after every entry, from ``start`` (default: the fusion record's labels); a
    group the journal leaves open stays open. :class:`OperationError` naming the entry that
    fails."""
    history = History(start if start is not None else FrameReview.start(inputs.result))
    for index, entry in enumerate(entries):
        try:
            play(history, entry, inputs)
        except OperationError as error:
            raise OperationError(f"journal[{index}] ({entry.op}): {error}") from None
    return history
