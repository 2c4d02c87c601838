"""Adapt the frames not yet reviewed, from the window: the work of ``fusion-review adapt`` in two
steps — what the reviewed frames teach, learnt (off the GUI thread), then, once the annotator
has read the leave-one-out expectation and agreed, the frames without a review file decided
again and written. The frame the window shows is never among them, and no review is touched.
Qt-free.
"""

from __future__ import annotations

from dataclasses import dataclass

from fusion_core.kitti import KittiDataset
from fusion_core.report.reviews import reviewed_labels
from fusion_core.runs import RunFolder
from fusion_core.whatif.adapt import MIN_REVIEWED, Adaptation, learn, unreviewed, write_adapted
from fusion_core.whatif.redecide import RecordedRun


@dataclass(frozen=True, slots=True)
class AdaptPlan:
    """What the reviewed frames of ``run`` taught (``adaptation``) and the ``pending`` frames it
    would decide again."""

    run: RecordedRun
    adaptation: Adaptation
    pending: tuple[str, ...]

    @property
    def changes(self) -> bool:
        """Whether there is anything to ask: a positive expected gain and frames to decide."""
        return self.adaptation.changes and bool(self.pending)

    @property
    def question(self) -> str:
        """The expectation, and what agreeing does (or why nothing will)."""
        summary = self.adaptation.summary()
        if not self.adaptation.changes:
            return f"{summary}.\nNothing to adapt: the frames keep their decisions."
        if not self.pending:
            return f"{summary}.\nEvery other frame has a review: nothing to decide again."
        return (
            f"{summary}.\nDecide the {len(self.pending)} frames not yet reviewed again under "
            f"it? Their objects will say \u201c{self.adaptation.note}\u201d; reviews are kept."
        )


def plan_adaptation(
    run: RunFolder, dataset: KittiDataset, shown: str | None, min_reviewed: int = MIN_REVIEWED
) -> AdaptPlan:
    """What the run's reviewed frames teach (:func:`~fusion_core.whatif.adapt.learn`) and the
    frames without a review file but ``shown`` (the window's) it would decide again;
    ConfigError for fewer than ``min_reviewed`` reviewed frames."""
    recorded = RecordedRun(run, dataset)
    adaptation = learn(recorded, reviewed_labels(run, dataset), min_reviewed=min_reviewed)
    return AdaptPlan(recorded, adaptation, tuple(unreviewed(run, [shown] if shown else [])))


def apply_plan(plan: AdaptPlan) -> str:
    """Decide the plan's pending frames again and write them; what was done, in a line."""
    written = write_adapted(plan.run, plan.adaptation, plan.pending)
    return f"{len(written)} frames not yet reviewed decided again: {plan.adaptation.note}"
