"""Where the reviewer reads a frame from: the dataset, the run folder and the labels (Qt-free).

This module is the reviewer's one reader of a ``fusion-review run`` folder, of the report's
findings and of the lint of the labels as they stand (a sequence run's temporal lint as the run
found it, on the boxes not corrected since); everything the window shows of a frame
comes from :meth:`FrameSource.load`, which runs on a worker thread.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from fusion_core.annotation.labels import Label, labels_from_result
from fusion_core.config import FusionConfig
from fusion_core.evaluation.evaluate import resolve_labels_dir
from fusion_core.evaluation.findings import Finding, Kind, frame_findings
from fusion_core.kitti import KittiDataset
from fusion_core.lint import FUSED, LintFinding, Severity, most_severe_first, run_frame_findings
from fusion_core.lint.temporal import lint_tracks, run_tracks
from fusion_core.model import Boxes3D, Candidate, Detections2D, Frame, FusedObject, FusionResult
from fusion_core.render import ViewData
from fusion_core.runs import RunFolder, RunFrame
from fusion_core.whatif.margins import object_queue, review_order, run_frame_calls

#: the kinds of finding that are failures against the labels (flagged in the navigator)
FAILURE_KINDS = (Kind.MISSED, Kind.FALSE_POSITIVE, Kind.CONFUSION, Kind.LOW_IOU)
#: the lint flag of an object not linted yet (a frame prepared while a drive played)
LINT_PENDING = "…"


@dataclass(frozen=True, slots=True)
class ObjectRow:
    """One line of the object table: a label of the frame and what fusion knew of it.

    ``match_distance_m``: the matched pair's centre distance (None unless matched);
    ``lifted_points``: LiDAR points inside its camera mask; ``points_in_box``: scan points
    inside its box as it stands; ``state``: its review state; ``lint``: the lint findings of
    its box as it stands, most severe first (``lint_pending``: not linted yet, none known).
    """

    object_id: int
    class_name: str
    score: float
    rule: str
    match_distance_m: float | None
    lifted_points: int
    points_in_box: int
    state: str
    lint: tuple[LintFinding, ...] = ()
    lint_pending: bool = False

    @property
    def lint_severity(self) -> Severity | None:
        """The worst severity of the object's lint warnings and errors (None without)."""
        worst = self.lint[0].severity if self.lint else None
        return worst if worst is not None and worst.rank >= Severity.WARNING.rank else None

    @property
    def lint_flag(self) -> str:
        """The object's lint flag: its worst severity and the rules of its warnings and errors
        ('' for none, :data:`LINT_PENDING` while it is not linted yet)."""
        if self.lint_pending:
            return LINT_PENDING
        if self.lint_severity is None:
            return ""
        rules = [f.rule.value for f in self.lint if f.severity.rank >= Severity.WARNING.rank]
        return f"{self.lint_severity.value}: {', '.join(rules)}"

    @property
    def lint_lines(self) -> tuple[str, ...]:
        """Every lint finding of the object in words, the most severe first."""
        return tuple(f"{f.severity.value} {f.rule.value}: {f.message}" for f in self.lint)

    @property
    def lint_detail(self) -> str:
        """Every lint finding of the object, one a line."""
        return "\n".join(self.lint_lines)


@dataclass(frozen=True, eq=False)
class LoadedFrame:
    """Everything the window shows of one frame.

    ``data``: the renderers' inputs, its ``result`` the labels as fused objects (ground truth
    None without labels); ``labels``: the labels under review, in the order of
    ``data.result.objects``; ``findings``: those of the exported labels, most severe first
    (rescued and overridden objects only, without labels); ``config``: the run's fusion setup;
    ``lint``: the lint findings of the labels as they stand; ``queue``: the fused objects'
    ids by decision margin, closest first (both None until :meth:`FrameSource.completed`, for
    a frame prepared while a drive plays: no step shows them); ``world_from_rect``: (4, 4) the
    frame's rect → the drive's world (its ego pose; None without ego poses).
    """

    frame_id: str
    data: ViewData
    labels: tuple[Label, ...]
    findings: tuple[Finding, ...]
    config: FusionConfig
    lint: tuple[LintFinding, ...] | None = ()
    queue: tuple[int, ...] | None = ()
    world_from_rect: np.ndarray | None = None

    @property
    def review_order(self) -> tuple[int, ...]:
        """The label ids in the order "next object" visits them: the fused objects by their
        closest decision margin (``queue``, the run's), then the labels added by hand."""
        return review_order(self.queue or (), [lab.label_id for lab in self.labels])

    @property
    def complete(self) -> bool:
        """Whether the frame has its lint and its queue (see :meth:`FrameSource.completed`)."""
        return self.lint is not None

    @property
    def has_ground_truth(self) -> bool:
        return self.data.ground_truth is not None

    @property
    def dropped(self) -> tuple[Candidate, ...]:
        return self.data.result.dropped

    @cached_property
    def rows(self) -> tuple[ObjectRow, ...]:
        """One :class:`ObjectRow` per label."""
        counts = self.data.points_in_fused.sum(axis=0)
        lint: dict[int, list[LintFinding]] = {}
        for finding in most_severe_first(self.lint or ()):
            lint.setdefault(finding.object_id, []).append(finding)
        rows = []
        for k, label in enumerate(self.labels):
            p = label.provenance
            rows.append(
                ObjectRow(
                    object_id=label.label_id,
                    class_name=label.class_name,
                    score=float(label.box.score[0]),
                    rule="by hand" if p is None else p.rule.value,
                    match_distance_m=None if p is None else p.match_distance_m,
                    lifted_points=0 if p is None else p.lifted_points,
                    points_in_box=int(counts[k]),
                    state=label.state.value,
                    lint=tuple(lint.get(label.label_id, ())),
                    lint_pending=self.lint is None,
                )
            )
        return tuple(rows)

    @property
    def rejected_ids(self) -> frozenset[int]:
        """The labels rejected (drawn dimmed)."""
        return frozenset(lab.label_id for lab in self.labels if not lab.exported)

    def label(self, object_id: int | None) -> Label | None:
        """The label with this id, None if there is none."""
        return next((lab for lab in self.labels if lab.label_id == object_id), None)


@dataclass(frozen=True, slots=True)
class FrameFlags:
    """What the navigator says of a frame before it is opened: its failures against the
    labels by kind (None: the frame has no labels), or why it could not be read, and the state
    of its review."""

    frame_id: str
    failures: dict[str, int] | None
    error: str | None = None
    review: str = "unreviewed"

    @property
    def failure_count(self) -> int:
        return sum((self.failures or {}).values())


@dataclass(frozen=True, slots=True)
class TemporalLint:
    """A sequence run's temporal lint (:mod:`fusion_core.lint.temporal`), found on its fused
    objects as the run wrote them: ``findings`` by frame id, each with the box (7,) it was
    found on."""

    findings: dict[str, tuple[tuple[LintFinding, np.ndarray], ...]]

    @classmethod
    def of_run(cls, run: RunFolder, dataset: KittiDataset) -> TemporalLint:
        if not run.tracks_path.is_file():
            return cls({})
        tracked = run_tracks(run, dataset)
        by_frame: dict[str, tuple[tuple[LintFinding, np.ndarray], ...]] = {}
        for f in lint_tracks(tracked):
            t = tracked.frame_ids.index(f.frame_id)
            row = int(np.flatnonzero(tracked.object_ids[t] == f.object_id)[0])
            by_frame[f.frame_id] = (
                *by_frame.get(f.frame_id, ()),
                (f, tracked.boxes[t].array7[row]),
            )
        return cls(by_frame)

    def on(self, frame_id: str, labels: Sequence[Label]) -> list[LintFinding]:
        """The frame's findings on the labels whose box is still the one they were found on
        (a corrected box leaves its finding behind)."""
        boxes = {lab.label_id: lab.box.array7[0] for lab in labels}
        return [
            f
            for f, box in self.findings.get(frame_id, ())
            if f.object_id in boxes and np.array_equal(boxes[f.object_id], box)
        ]


class FrameSource:
    """The frames of one run: the dataset they were fused from, the run folder, the labels.

    ``labels_dir`` None: the dataset's own ``label_2`` where it has one. Raises a
    :class:`~fusion_core.errors.FusionReviewError` naming the folder or file that is wrong.
    """

    def __init__(
        self, dataset_root: str | Path, results: str | Path, labels_dir: str | Path | None = None
    ):
        labels = None if labels_dir is None else resolve_labels_dir(labels_dir)
        self.run = RunFolder(results)
        self.dataset = KittiDataset(dataset_root, labels_dir=labels, sequence=self.run.sequence())
        self.results = Path(results)
        self.frame_ids = self.run.frame_ids()
        self.config = self.run.manifest().fusion_config()

    @cached_property
    def temporal_lint(self) -> TemporalLint:
        """The run's temporal lint findings (a sequence run's tracks; none otherwise)."""
        return TemporalLint.of_run(self.run, self.dataset)

    def ground_truth(self, frame_id: str) -> Boxes3D | None:
        """The frame's labels (DontCare rows included), None where it has none."""
        return self.dataset.labels(frame_id) if self.dataset.has_labels(frame_id) else None

    def load(self, frame_id: str) -> LoadedFrame:
        """Read one frame (image, scan, fusion outputs, labels) and derive what the window
        shows, with the fusion's objects as the labels (no review)."""
        frame = self.dataset.frame(frame_id)
        outputs = self.run.read(frame)
        result = outputs.result
        return self.assemble(
            frame,
            outputs.camera,
            result,
            outputs.baseline,
            labels_from_result(result),
            result.dropped,
        )

    def assemble(
        self,
        frame: Frame,
        camera: Detections2D | None,
        result: FusionResult,
        lidar: Boxes3D,
        labels: tuple[Label, ...],
        dropped: tuple[Candidate, ...],
        queue: tuple[int, ...] | None = None,
        complete: bool = True,
    ) -> LoadedFrame:
        """What the window shows of a frame already read, with ``labels`` (a review's, or the
        fusion's own) and the inputs ``dropped``; the views' shared data derived now.
        ``queue``: the fused objects by decision margin (None: read from the run); ``complete``
        False: neither linted nor its queue read (both None: :meth:`completed`)."""
        shown = FusionResult(
            result.frame_id,
            tuple(FusedObject(lab.label_id, lab.box, lab.provenance) for lab in labels),
            dropped,
        )
        ground_truth = self.ground_truth(frame.frame_id)
        data = ViewData(frame, camera, shown, lidar, ground_truth)
        exported = replace(
            shown,
            objects=tuple(o for o, lab in zip(shown.objects, labels, strict=True) if lab.exported),
        )
        findings = sorted(frame_findings(exported, ground_truth), key=lambda f: -f.severity)
        _derive_now(data)
        if queue is None and complete:
            queue = self._queue(frame.frame_id)
        return _with_rows(
            LoadedFrame(
                frame.frame_id,
                data,
                labels,
                tuple(findings),
                self.config,
                self._lint(data, labels) if complete else None,
                queue,
                self.world_from_rect(frame),
            )
        )

    def completed(self, loaded: LoadedFrame) -> LoadedFrame:
        """``loaded`` with the lint of its labels as they stand and its queue (the same
        ``data``: its views drawn are still its own)."""
        queue = self._queue(loaded.frame_id) if loaded.queue is None else loaded.queue
        return _with_rows(replace(loaded, lint=self._lint(loaded.data, loaded.labels), queue=queue))

    def _queue(self, frame_id: str) -> tuple[int, ...]:
        """The frame's fused objects by decision margin, closest first, from the run."""
        return object_queue(run_frame_calls(self.run, self.dataset, frame_id))

    def _lint(self, data: ViewData, labels: tuple[Label, ...]) -> tuple[LintFinding, ...]:
        """The lint of ``labels`` (``data.result``'s objects): the frame's rules, and the
        run's temporal findings on the boxes not corrected since."""
        outputs = RunFrame(data.result.boxes(), data.proposals, data.result, data.detections)
        lint = run_frame_findings(data.frame, outputs, self.config)
        own = [f for f in lint if f.subject == FUSED]
        return (*own, *self.temporal_lint.on(data.frame.frame_id, labels))

    def world_from_rect(self, frame: Frame) -> np.ndarray | None:
        """(4, 4) ``frame``'s rect → the drive's world, through its ego pose (None: the dataset
        has no ego poses, or none of this frame)."""
        poses = self.dataset.ego_poses()
        if poses is None:
            return None
        index = self.dataset.frame_index(frame.frame_id)
        return poses.world_from_rect(index, frame.calib.rect_to_velo) if index in poses else None

    def relabel(
        self, loaded: LoadedFrame, labels: tuple[Label, ...], dropped: tuple[Candidate, ...]
    ) -> LoadedFrame:
        """``loaded`` with its labels changed (a correction): the frame is not read again."""
        data = loaded.data
        return self.assemble(
            data.frame, data.detections, data.result, data.proposals, labels, dropped, loaded.queue
        )

    def flags(self, frame_id: str) -> FrameFlags:
        """The frame's failures against its labels, from its fusion record alone (no scan)."""
        ground_truth = self.ground_truth(frame_id)
        if ground_truth is None:
            return FrameFlags(frame_id, None)
        result = self.run.read(self.dataset.frame(frame_id), with_camera=False).result
        kinds = Counter(f.kind for f in frame_findings(result, ground_truth))
        return FrameFlags(frame_id, {k.value: kinds[k] for k in FAILURE_KINDS if kinds[k]})


def _with_rows(loaded: LoadedFrame) -> LoadedFrame:
    """``loaded`` with its table rows made now (each box's points counted over the scan), on
    the calling (worker) thread rather than by the window showing it."""
    loaded.rows  # noqa: B018 - a cached property, computed here
    return loaded


def _derive_now(data: ViewData) -> None:
    """Decode the image and compute what every view of the frame shares now, on the calling
    (worker) thread, so that no view does it on the GUI thread."""
    for name in ("image", "projected"):
        getattr(data.frame, name)
    for name in ("points_rect", "points_in_fused"):
        getattr(data, name)
