"""The window's "Adapt the frames not yet reviewed" command (:mod:`reviewer.adapting`, here only
its threads and its question): what the reviewed frames teach is learnt on a worker thread, the
leave-one-out expectation shown, and only when the annotator agrees are the frames without a
review written again, on a worker thread too.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from PySide6.QtCore import QObject, Signal
from PySide6.QtWidgets import QMessageBox

from fusion_core.whatif.adapt import MIN_REVIEWED
from reviewer.adapting import AdaptPlan, apply_plan, plan_adaptation
from reviewer.loader import error_text
from reviewer.model import ReviewerModel


class AdaptAction(QObject):
    """The command of the window ``parent`` over ``source`` (its :class:`~reviewer.
    frame_source.FrameSource`); ``min_reviewed``: the fewest reviewed frames it learns from."""

    refused = Signal(str)  # why nothing was adapted, or what failed
    done = Signal(str)  # what was done, in a line
    _answer = Signal(object, object)  # callback, result: a worker's outcome to the GUI thread

    def __init__(self, parent, model: ReviewerModel, source, min_reviewed: int = MIN_REVIEWED):
        super().__init__(parent)
        self._parent, self.model, self.source = parent, model, source
        self.min_reviewed = min_reviewed
        self.busy = False
        self._answer.connect(lambda callback, result: callback(result))

    def handlers(self) -> dict[str, Callable[[], None]]:
        return {"adapt": self.start}

    def start(self) -> None:
        """Learn from the reviewed frames, off the GUI thread (the review open saved first)."""
        if self.busy or self.source is None:
            return
        if self.model.writable:
            self.model.save()
        self.busy = True
        shown = None if self.model.frame is None else self.model.frame.frame_id
        run, dataset = self.source.run, self.source.dataset
        self._off_thread(lambda: plan_adaptation(run, dataset, shown, self.min_reviewed), self._ask)

    def _ask(self, plan: AdaptPlan) -> None:
        if not plan.changes:
            self._finish(self.refused, plan.question)
            return
        yes, no = QMessageBox.StandardButton.Yes, QMessageBox.StandardButton.No
        if QMessageBox.question(self._parent, "Adapt", plan.question, yes | no, no) != yes:
            self._finish(self.refused, "nothing adapted: " + plan.adaptation.summary())
            return
        self._off_thread(lambda: apply_plan(plan), lambda line: self._finish(self.done, line))

    def _off_thread(self, work: Callable, then: Callable) -> None:
        def run() -> None:
            try:
                result, callback = work(), then
            except Exception as error:  # shown in the window, never lost on the worker
                result, callback = error_text(error), lambda text: self._finish(self.refused, text)
            self._answer.emit(callback, result)

        threading.Thread(target=run, name="adapt", daemon=True).start()

    def _finish(self, signal, text: str) -> None:
        self.busy = False
        signal.emit(text)
