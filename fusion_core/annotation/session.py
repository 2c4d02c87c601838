"""A review session: one frame's corrections, undo and redo, saved after every gesture.

The Qt-free model a reviewer GUI is a view on (as napari's layers are models its Qt views
observe): state queries (:attr:`ReviewSession.labels`, :attr:`~ReviewSession.state`,
:meth:`~ReviewSession.point_count`, undo and redo availability and text), commands
(:meth:`~ReviewSession.apply`, :meth:`~ReviewSession.undo`, :meth:`~ReviewSession.redo`,
:meth:`~ReviewSession.group`), and :attr:`~ReviewSession.changed`, a list of callbacks told of
every change. Scripts (``fusion-review apply``) use the same class.

Opening a frame takes its lock (:mod:`fusion_core.lockfile`); a frame another live session
holds opens read-only, saying who holds it, unless taken over, and so does a frame whose lock
cannot be written (a read-only run folder), saying why. An existing review file is read,
its inputs checked against the run folder's, and its journal replayed, which restores the undo
and redo stacks; every gesture is journalled and the file rewritten atomically at once.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fusion_core.annotation import batch
from fusion_core.annotation.codec import review_to_dict
from fusion_core.annotation.history import History
from fusion_core.annotation.inputs import MadeFrom, ReviewInputs, fingerprint, load_inputs
from fusion_core.annotation.journal import (
    BEGIN_GROUP,
    CHECKPOINT,
    END_GROUP,
    REDO,
    UNDO,
    JournalEntry,
    annotator_name,
    play,
    replay,
)
from fusion_core.annotation.labels import Label
from fusion_core.annotation.operations import Operation
from fusion_core.annotation.review import FrameReview, FrameState
from fusion_core.annotation.review_file import (
    VERSION,
    ReviewFile,
    lock_path,
    read_review,
    review_document,
    review_path,
    write_review,
)
from fusion_core.errors import FrameLockedError, OperationError, OutputFileError, StaleReviewError
from fusion_core.lockfile import LockFile, LockHolder
from fusion_core.model import Candidate
from fusion_core.runs import RunFolder


@dataclass(frozen=True, slots=True)
class ReviewEvent:
    """What changed: ``kind`` is ``applied``, ``undone``, ``redone``, ``reloaded`` (read again
    from the file, after a take-over) or ``read-only`` (another session took the lock);
    ``text`` says what was done; ``label_ids`` the labels replaced, added or removed."""

    kind: str
    text: str
    label_ids: frozenset[int]


class Signal:
    """Callbacks called with every event, in the order they were connected."""

    def __init__(self):
        self._callbacks: list[Callable[[ReviewEvent], None]] = []

    def connect(self, callback: Callable[[ReviewEvent], None]) -> Callable[[ReviewEvent], None]:
        self._callbacks.append(callback)
        return callback

    def disconnect(self, callback: Callable[[ReviewEvent], None]) -> None:
        self._callbacks.remove(callback)

    def emit(self, event: ReviewEvent) -> None:
        for callback in list(self._callbacks):
            callback(event)


class ReviewSession:
    """The review of one frame of a run folder. Open it with :meth:`open`; close it (or use it
    as a context manager) to give the lock back."""

    def __init__(
        self,
        inputs: ReviewInputs,
        made_from: MadeFrom,
        path: Path,
        annotator: str,
        lock: LockFile,
        holder: LockHolder | None,
        autosave: bool,
        unwritable: str | None = None,
    ):
        self.inputs, self.made_from, self.path = inputs, made_from, path
        self.annotator, self.autosave = annotator, autosave
        self.changed = Signal()
        #: who holds the frame's lock when this session may only read it, else None
        self.holder = holder
        self._unwritable = unwritable
        #: False when the journal did not replay into the stored labels (fusion's code changed
        #: since): the stored labels were kept, and undo starts from them
        self.history_restored = True
        self._lock = lock
        self._history = History(FrameReview.start(inputs.result))
        self._journal: list[JournalEntry] = []
        self._unsaved = False

    @classmethod
    def open(
        cls,
        run_root: str | Path,
        frame_id: str,
        annotator: str | None = None,
        dataset_root: str | Path | None = None,
        take_over: bool = False,
        autosave: bool = True,
    ) -> ReviewSession:
        """The review of frame ``frame_id`` of the run folder ``run_root``, by ``annotator``
        (default ``$USER``). Read-only when another live session holds the frame, unless
        ``take_over``, or when its lock cannot be written (:attr:`why_read_only` says why).
        ``autosave``: save after every gesture (else :meth:`save`).

        Raises :class:`~fusion_core.errors.ReviewFileError` for a corrupt review file and
        :class:`~fusion_core.errors.StaleReviewError` for one made from other inputs; the file
        is left as it is (:func:`~fusion_core.annotation.review_file.set_aside` moves it).
        """
        inputs, made_from = load_inputs(run_root, frame_id, dataset_root)
        path = review_path(run_root, frame_id)
        annotator = annotator_name(annotator)
        lock = LockFile(lock_path(path), annotator)
        holder, unwritable = None, None
        try:
            holder = lock.acquire(take_over)
        except OutputFileError as error:
            unwritable = f"{error}: the review can only be read"
        session = cls(inputs, made_from, path, annotator, lock, holder, autosave, unwritable)
        try:
            session._load()
        except BaseException:
            session.close()
            raise
        return session

    # --- state --------------------------------------------------------------------------

    @property
    def frame_id(self) -> str:
        return self.inputs.frame.frame_id

    @property
    def review(self) -> FrameReview:
        return self._history.review

    @property
    def labels(self) -> tuple[Label, ...]:
        return self._history.review.labels

    def label(self, label_id: int) -> Label:
        return self._history.review.label(label_id)

    @property
    def dropped(self) -> tuple[Candidate, ...]:
        return self._history.review.dropped

    @property
    def state(self) -> FrameState:
        return self._history.review.state

    @property
    def journal(self) -> tuple[JournalEntry, ...]:
        return tuple(self._journal)

    @property
    def why_read_only(self) -> str | None:
        """Why this session may only read the review (None: it may write it)."""
        if self.holder is not None:
            return f"held by {self.holder.describe()}"
        return self._unwritable

    @property
    def read_only(self) -> bool:
        return self.why_read_only is not None

    @property
    def can_undo(self) -> bool:
        return not self.read_only and self._history.can_undo

    @property
    def can_redo(self) -> bool:
        return not self.read_only and self._history.can_redo

    @property
    def undo_text(self) -> str:
        return self._history.undo_text

    @property
    def redo_text(self) -> str:
        return self._history.redo_text

    def point_indices(self, label_id: int) -> np.ndarray:
        """(K,) rows of the frame's ``points_velo`` inside the label's box."""
        return self.inputs.points_in_box(self.label(label_id).box.array7[0])

    def point_count(self, label_id: int) -> int:
        """How many scan points the label's box holds (it follows every change of the box)."""
        return len(self.point_indices(label_id))

    # --- commands -----------------------------------------------------------------------

    def apply(self, operation: Operation) -> None:
        """Apply a correction (journalled, saved); :class:`~fusion_core.errors.OperationError`
        when it cannot be applied, and nothing changes."""
        self._perform(JournalEntry.of(operation, self.annotator), "applied", save=True)

    def undo(self) -> None:
        """Undo the last step (an operation or a group)."""
        self._perform(JournalEntry.now(UNDO, {}, self.annotator), "undone", save=True)

    def redo(self) -> None:
        self._perform(JournalEntry.now(REDO, {}, self.annotator), "redone", save=True)

    def begin_group(self, text: str) -> None:
        """Make the operations until :meth:`end_group` one undo step, called ``text``."""
        # saved with the group's first operation
        self._perform(JournalEntry.now(BEGIN_GROUP, {"text": text}, self.annotator), save=False)

    def end_group(self) -> None:
        if self._journal and self._journal[-1].op == BEGIN_GROUP:  # nothing in it: forget it
            self._check_writable()
            self._history.end_group()
            self._journal.pop()
            return
        self._perform(JournalEntry.now(END_GROUP, {}, self.annotator), save=True)

    @contextmanager
    def group(self, text: str) -> Iterator[None]:
        """``with session.group("drag label 3"): ...``: one undo step."""
        self.begin_group(text)
        try:
            yield
        finally:
            self.end_group()

    def save(self) -> None:
        """Write the review file (atomically); refused when the lock is no longer ours."""
        self._check_lock()
        write_review(self.path, self.made_from, self._history.review, self._journal)
        self._unsaved = False

    def pending(self) -> tuple[Path, str]:
        """(review file, its text) as :meth:`save` would write it now, for a batch of frames
        written as one (:mod:`~fusion_core.annotation.batch`); refused as :meth:`save` is."""
        self._check_lock()
        return self.path, review_document(self.made_from, self._history.review, self._journal)

    def _check_lock(self) -> None:
        """:class:`FrameLockedError` when this session is read-only or its lock was taken over
        (it then becomes read-only, telling its observers)."""
        self._check_writable()
        if not self._lock.holds():
            holder = self._lock_lost()
            raise FrameLockedError(
                f"{self.path}: the review was taken over by {holder}; what was not saved is "
                "dropped: this session shows the file's review, read-only"
            )

    def take_over(self) -> None:
        """Take the lock from the session holding it and read the review as it saved it."""
        self._lock.acquire(take_over=True)
        self.holder = None
        before = self._history.review
        self._load()
        self.changed.emit(
            ReviewEvent("reloaded", "taken over", before.changed_ids(self._history.review))
        )

    def close(self) -> None:
        """Save what is unsaved (with autosave) and give the lock back."""
        if self._unsaved and self.autosave and not self.read_only:
            self.save()
        if not self.read_only:
            self._lock.release()

    def __enter__(self) -> ReviewSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- internals ----------------------------------------------------------------------

    def _check_writable(self) -> None:
        if self.holder is not None:
            raise FrameLockedError(
                f"{lock_path(self.path)}: held by {self.holder.describe()}; this session is "
                "read-only "
                "(take over to edit)"
            )
        if self._unwritable is not None:
            raise FrameLockedError(f"{self.path}: read-only: {self._unwritable}")

    def _perform(self, entry: JournalEntry, kind: str = "", save: bool = True) -> None:
        """Play one journal entry, journal it and (with autosave) save it; all undone if the save
        fails. ``kind``: the event to emit, if any."""
        self._check_writable()
        mark, before = self._history.mark(), self._history.review
        text = play(self._history, entry, self.inputs)
        self._journal.append(entry)
        self._unsaved = True
        if save and self.autosave:
            try:
                self.save()
            except BaseException:
                if not self.read_only:  # else the lock was lost: the file's review is read
                    self._history.restore(mark)
                    self._journal.pop()
                raise
        if kind:
            self.changed.emit(ReviewEvent(kind, text, before.changed_ids(self._history.review)))

    def _lock_lost(self) -> str:
        """Another session took the lock: this one becomes read-only and shows the review as
        the file holds it (what was not saved is dropped, and the event says so); the holder
        in words."""
        self.holder = self._lock.holder()
        holder = self.holder.describe() if self.holder else "another session"
        before = self._history.review
        self._load()
        self._unsaved = False
        self.changed.emit(
            ReviewEvent(
                "read-only",
                f"the lock was taken over by {holder}: the last edit was not saved",
                before.changed_ids(self._history.review),
            )
        )
        return holder

    def _load(self) -> None:
        """Read the review file, if there is one, and replay its journal."""
        self._history = History(FrameReview.start(self.inputs.result))
        self._journal, self.history_restored = [], True
        # the lock was free, or its holder is dead: none of the holder's writes is in flight
        replaced = self._lock.replaced
        dead = not self.read_only and (replaced is None or replaced.is_stale())
        if not self.read_only:
            batch.settle(self.path)
        source = batch.current(self.path)
        if not source.exists():
            return
        stored = read_review(source)
        _check_made_from(stored, self.made_from)
        self._journal = list(stored.journal)
        try:
            self._history = replay(self._journal, self.inputs)
            self.history_restored = _replayed(self._history.review, stored)
        except OperationError:
            self.history_restored = False
        if not self.history_restored:
            self._history = History(stored.review)
            self._append(CHECKPOINT, {"review": review_to_dict(stored.review)})
        if self._history.in_group:  # the last session ended in the middle of a gesture
            self._history.end_group()
            self._append(END_GROUP, {})
        if stored.version != VERSION and not self.read_only:  # saved migrated, the original kept
            shutil.copy2(self.path, self.path.with_name(f"{self.frame_id}.v{stored.version}.json"))
            self._unsaved = True
        if dead:  # a save cut off
            for leftover in self.path.parent.glob(f".{self.path.name}.*.tmp"):
                leftover.unlink(missing_ok=True)
        if not self.read_only:
            if self._unsaved and self.autosave:
                self.save()

    def _append(self, op: str, args: dict) -> None:
        self._journal.append(JournalEntry.now(op, args, self.annotator))
        self._unsaved = True


def labels_as_they_stand(
    run_root: str | Path, frame_id: str, dataset_root: str | Path | None = None
) -> tuple[Label, ...]:
    """The labels of one frame of a run: its review's, or one unreviewed label per fused object
    where it has none. Reads without locking; a review made from other inputs than the run folder
    holds now raises :class:`~fusion_core.errors.StaleReviewError`."""
    path = batch.current(review_path(run_root, frame_id))
    if not path.exists():
        return FrameReview.start(RunFolder(run_root).read_record(frame_id).result).labels
    stored = read_review(path)
    if stored.made_from is not None:
        _check_made_from(stored, fingerprint(run_root, frame_id, dataset_root))
    return stored.review.labels


def _check_made_from(stored: ReviewFile, current: MadeFrom) -> None:
    """:class:`StaleReviewError` when ``stored`` was made from other inputs than ``current``."""
    differences = [] if stored.made_from is None else stored.made_from.differences(current)
    if differences:
        raise StaleReviewError(
            stored.path,
            "made from other inputs than the run folder holds now (was the run redone?): "
            + "; ".join(differences),
        )


def _replayed(replayed: FrameReview, stored: ReviewFile) -> bool:
    """Whether a replay rebuilt the stored review (its labels only, for a file migrated from a
    schema that did not store the rest; their track ids only where the file holds some: a file
    written before labels kept their tracks takes the replay's)."""
    mine, theirs = review_to_dict(replayed), review_to_dict(stored.review)
    if not any("track_id" in label for label in theirs["labels"]):
        for label in mine["labels"]:
            label.pop("track_id", None)
    if stored.version != VERSION:
        return mine["labels"] == theirs["labels"]
    return mine == theirs
