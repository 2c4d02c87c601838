"""What a report aggregates over its frames (:class:`Totals`): small records only, added in the
order of the frames' ids, so that a resumed report sums as a fresh one does."""

from __future__ import annotations

import heapq
from collections import Counter, defaultdict
from dataclasses import dataclass, field

from fusion_core.evaluation import FrameOverlaps
from fusion_core.evaluation.findings import Finding
from fusion_core.lint import LintFinding
from fusion_core.report.frame_job import FrameSummary
from fusion_core.report.reviews import ReviewProgress
from fusion_core.runs import FrameFailure
from fusion_core.runs.folder import RANKED
from fusion_core.whatif.margins import Call

METHODS = ("baseline", "fused")
#: The method of the reviewed labels, evaluated where the run has reviews.
REVIEWED = "reviewed"


@dataclass
class Totals:
    """What the report aggregates over frames: small records only. ``review`` None: the run
    has no reviews."""

    gallery_limit: int
    review: ReviewProgress | None = None
    overlaps: dict[str, list[FrameOverlaps]] = field(default_factory=lambda: defaultdict(list))
    review_states: dict[str, str] = field(default_factory=dict)  # frame id -> frame state
    gallery: list = field(default_factory=list)  # heap of (severity, order, entry)
    kinds: Counter = field(default_factory=Counter)
    rules: Counter = field(default_factory=Counter)  # (rule, class) -> objects
    rule_scores: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    frames: list[tuple] = field(default_factory=list)
    failed: list[FrameFailure] = field(default_factory=list)
    rendered: int = 0
    lint: list[LintFinding] = field(default_factory=list)
    calls: list[Call] = field(default_factory=list)

    def add(self, summary: FrameSummary) -> None:
        for method in (*METHODS, RANKED, REVIEWED):
            overlaps = getattr(summary, method)
            if overlaps is not None:
                self.overlaps[method].append(overlaps)
        if self.review is not None and summary.review is not None:
            self.review.add(summary.review)
            self.review_states[summary.frame_id] = summary.review.frame_state.value
        for k, (finding, views) in enumerate(
            zip(summary.findings, summary.finding_views, strict=True)
        ):
            self.kinds[finding.kind] += 1
            item = (finding.severity, -len(self.frames), -k, (finding, k, views))
            if len(self.gallery) < self.gallery_limit:
                heapq.heappush(self.gallery, item)
            elif self.gallery_limit:
                heapq.heappushpop(self.gallery, item)
        for rule, class_name, score in summary.rule_scores:
            self.rules[rule, class_name] += 1
            self.rule_scores[rule].append(score)
        self.frames.append(
            (summary.frame_id, summary.fused_count, summary.label_count, len(summary.findings))
        )
        self.rendered += summary.rendered
        self.lint += summary.lint
        self.calls.extend(summary.calls)

    @property
    def methods(self) -> tuple[str, ...]:
        return METHODS if self.review is None else (*METHODS, REVIEWED)

    def frame_rows(self) -> list[tuple]:
        return sorted(self.frames)

    def gallery_entries(self) -> list[tuple[Finding, int, tuple[str, ...]]]:
        return [item[-1] for item in sorted(self.gallery, reverse=True)]
