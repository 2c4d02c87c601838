"""Undo and redo of a review: a stack of steps, each the review before and after it.

A step is one operation, or a group of them that one gesture makes (a drag is many
``set_box`` operations and one step). Reviews are immutable values, so undoing a step is
going back to the exact review before it, and redoing it going forward to the exact one after.
"""

from __future__ import annotations

from dataclasses import dataclass

from fusion_core.annotation.review import FrameReview
from fusion_core.errors import OperationError


@dataclass(frozen=True, slots=True)
class Step:
    """One undoable step: ``text`` says what it did."""

    text: str
    before: FrameReview
    after: FrameReview


@dataclass(frozen=True, slots=True)
class Mark:
    """A history's whole state, to go back to (an operation whose save failed)."""

    review: FrameReview
    undo: tuple[Step, ...]
    redo: tuple[Step, ...]
    group: tuple[str, int, bool] | None


class History:
    """The review of one frame with its undo and redo stacks.

    ``begin_group(text)`` … ``end_group()`` make the operations between them one step (groups
    nest: the outermost counts); undo or redo ends an open group first.
    """

    def __init__(self, review: FrameReview):
        self.reset(review)

    def reset(self, review: FrameReview) -> None:
        """Start afresh at ``review``: nothing to undo or redo, no group open."""
        self.review = review
        self._undo: list[Step] = []
        self._redo: list[Step] = []
        self._group: tuple[str, int, bool] | None = None  # text, depth, has a step yet

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    @property
    def undo_text(self) -> str:
        """What undo would undo ("" when nothing)."""
        return self._undo[-1].text if self._undo else ""

    @property
    def redo_text(self) -> str:
        return self._redo[-1].text if self._redo else ""

    @property
    def in_group(self) -> bool:
        return self._group is not None

    def record(self, text: str, after: FrameReview) -> None:
        """An operation (described by ``text``) took the review to ``after``."""
        self._redo.clear()
        if self._group is None:
            self._undo.append(Step(text, self.review, after))
        else:
            group_text, depth, started = self._group
            if started:
                self._undo[-1] = Step(group_text, self._undo[-1].before, after)
            else:
                self._undo.append(Step(group_text, self.review, after))
                self._group = group_text, depth, True
        self.review = after

    def begin_group(self, text: str) -> None:
        if self._group is None:
            self._group = text, 1, False
        else:
            group_text, depth, started = self._group
            self._group = group_text, depth + 1, started

    def end_group(self) -> None:
        if self._group is None:
            raise OperationError("end_group: no group is open")
        text, depth, started = self._group
        self._group = None if depth == 1 else (text, depth - 1, started)

    def undo(self) -> Step:
        """Go back one step; the step undone."""
        self._group = None
        if not self._undo:
            raise OperationError("nothing to undo")
        step = self._undo.pop()
        self._redo.append(step)
        self.review = step.before
        return step

    def redo(self) -> Step:
        """Go forward one step; the step redone."""
        self._group = None
        if not self._redo:
            raise OperationError("nothing to redo")
        step = self._redo.pop()
        self._undo.append(step)
        self.review = step.after
        return step

    def mark(self) -> Mark:
        return Mark(self.review, tuple(self._undo), tuple(self._redo), self._group)

    def restore(self, mark: Mark) -> None:
        self.review, self._group = mark.review, mark.group
        self._undo, self._redo = list(mark.undo), list(mark.redo)
