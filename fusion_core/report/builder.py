"""``build_report``: every frame of a run rendered and written as it goes, then the summary.

Frames are processed in ``workers`` processes (each with its own Open3D renderer; the pool of
:func:`fusion_core.runs.map_frames`); only each frame's small
:class:`~fusion_core.report.frame_job.FrameSummary` comes back, so memory stays flat however
many frames there are. The gallery keeps the ``gallery_limit`` most severe findings; the
per-frame pages have all of them. A frame that cannot be read or rendered (or whose review file
is corrupt or stale), and a frame missing one of the run's files (its record, an export, one its
completion marker lists), gets a page saying why, is listed on the index, and is tried again by
the next report. Frames are aggregated in the order of their ids, whichever were rendered this
time, so a resumed report sums as a fresh one does. One report at a time writes a folder: a
second of the same setup waits for it, one of another is refused.

Where any frame of the run has a review, the index shows the review progress and
the reviewed labels are evaluated beside the baseline and the fusion.
"""

from __future__ import annotations

import hashlib
import heapq
import json
import os
import sys
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from functools import partial
from operator import attrgetter
from pathlib import Path

from fusion_core.errors import ConfigError, DatasetError, InputFileError
from fusion_core.evaluation import Criterion, FrameOverlaps, evaluate_frames
from fusion_core.evaluation.calibration import Reliability, reliability, scored_outcomes
from fusion_core.evaluation.evaluate import resolve_labels_dir
from fusion_core.evaluation.findings import Finding, Kind
from fusion_core.evaluation.results import Comparison, write_json
from fusion_core.evaluation.tables import evaluation_markdown
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import KittiDataset
from fusion_core.lint import LintFinding
from fusion_core.lockfile import LockHolder, folder_lock
from fusion_core.report import layout
from fusion_core.report.frame_job import (
    FrameJob,
    FrameSummary,
    ReportContext,
    ReportSetup,
    current_stamp,
    process_frame,
)
from fusion_core.report.html import REPORT_CSS, image, link, markdown_to_html, page, table, text
from fusion_core.report.lint import lint_section
from fusion_core.report.metrics import criterion_named, f1_by_range, precision_recall
from fusion_core.report.pages import failed_frame_page, gallery_page
from fusion_core.report.plots import (
    plot_f1_by_range,
    plot_precision_recall,
    plot_reliability,
    plot_score_histograms,
)
from fusion_core.report.reviews import ReviewProgress, run_has_reviews
from fusion_core.runs import FrameFailure, RunFolder, map_frames
from fusion_core.runs.backend import LOCAL, Backend
from fusion_core.runs.folder import RANKED, remove_temp_files
from fusion_core.runs.progress import progress_bar
from fusion_core.whatif.margins import Call, review_queue
from fusion_core.whatif.plots import plot_surface
from fusion_core.whatif.surface import own_setting_sweeps
from fusion_core.whatif.sweep import what_ifs

METHODS = ("baseline", "fused")
#: The method of the reviewed labels, evaluated where the run has reviews.
REVIEWED = "reviewed"


@dataclass(frozen=True, slots=True)
class Report:
    """A written report: its index page, and the frames that could not be read or rendered."""

    index: Path
    failed: tuple[FrameFailure, ...]


@dataclass
class _Totals:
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


def build_report(
    dataset_root: str | Path,
    results: str | Path,
    out: str | Path,
    labels_dir: str | Path | None = None,
    workers: int = 1,
    force: bool = False,
    scene3d: bool = True,
    criterion: str = "iou_loose",
    gallery_limit: int = 400,
    progress: bool = True,
    fail_fast: bool = False,
    backend: Backend = LOCAL,
) -> Report:
    """Write the report of the run in ``results`` over ``dataset_root`` into ``out``.
    ``labels_dir`` None: the dataset's own labels, where it has them.

    Bad input (a folder that is no run, frames the dataset lacks) raises a
    :class:`~fusion_core.errors.FusionReviewError` naming the file; so does a frame that cannot
    be read or rendered (a malformed frame record, a frame the run did not complete) when
    ``fail_fast``, else it is reported in :attr:`Report.failed` and the other frames go on.
    The frames are rendered in ``workers`` processes, or Ray actors on a Ray ``backend``.
    """
    if workers < 1:
        raise ConfigError(f"workers: expected a positive number, got {workers}")
    if gallery_limit < 0:
        raise ConfigError(f"gallery_limit: expected 0 or more, got {gallery_limit}")
    chosen = criterion_named(criterion)
    run = RunFolder(results)
    dataset = KittiDataset(dataset_root, sequence=run.sequence())
    frame_ids = run.frame_ids()
    unknown = [i for i in frame_ids if i not in dataset]
    if unknown:
        raise DatasetError(
            f"{dataset.root}: {len(unknown)} frames of {run.root} are not in it "
            f"(first: {unknown[0]})"
        )
    out = Path(out)
    reviews = run_has_reviews(run, frame_ids)
    setup = ReportSetup(
        backend.shared_path(dataset.root),
        backend.shared_path(run.root),
        None if labels_dir is None else backend.shared_path(resolve_labels_dir(labels_dir)),
        backend.shared_path(out),
        scene3d,
        force,
        reviews=reviews,
    )
    options = {k: v for k, v in asdict(setup).items() if k != "force"}
    purpose = hashlib.sha256(json.dumps(options, default=str).encode()).hexdigest()
    with folder_lock(out / layout.LOCK, purpose, "this report folder", _tell_waiting):
        remove_temp_files(out)
        return _write_report(
            setup,
            run,
            dataset,
            frame_ids,
            workers,
            fail_fast,
            gallery_limit,
            chosen,
            progress,
            backend,
        )


def _tell_waiting(holder: LockHolder) -> None:
    print(
        f"fusion-review: waiting for the report of the same setup by {holder.describe()}",
        file=sys.stderr,
    )


def _write_report(
    setup: ReportSetup,
    run: RunFolder,
    dataset: KittiDataset,
    frame_ids: list[str],
    workers: int,
    fail_fast: bool,
    gallery_limit: int,
    chosen: Criterion,
    progress: bool,
    backend: Backend,
) -> Report:
    out = setup.out
    atomic_write_text(out / layout.STYLESHEET, REPORT_CSS)
    jobs = [
        FrameJob(
            frame_id,
            frame_ids[i - 1] if i else None,
            frame_ids[i + 1] if i + 1 < len(frame_ids) else None,
        )
        for i, frame_id in enumerate(frame_ids)
    ]
    totals = _Totals(gallery_limit, ReviewProgress() if setup.reviews else None)
    neighbours = {job.frame_id: job for job in jobs}
    with progress_bar(len(jobs), "report", progress) as bar:
        for outcome in _summaries(setup, run, jobs, workers, fail_fast, backend):
            if isinstance(outcome, FrameFailure):
                _write_failed_page(out, outcome, neighbours[outcome.frame_id])
                totals.failed.append(outcome)
                bar.set_postfix(failed=len(totals.failed), refresh=False)
            else:
                totals.add(outcome)
            bar.update()
    comparison = _write_summary(out, totals, chosen)
    surface = _write_surface(setup, run, dataset, totals, workers, backend) if comparison else []
    entries = totals.gallery_entries()
    counts = {kind.value: totals.kinds[kind] for kind in Kind if totals.kinds[kind]}
    atomic_write_text(out / layout.GALLERY, gallery_page(entries, sum(counts.values()), counts))
    index = out / layout.INDEX
    atomic_write_text(index, _index(setup, run, totals, comparison, counts, chosen, surface))
    return Report(index, tuple(totals.failed))


def _summaries(
    setup: ReportSetup,
    run: RunFolder,
    jobs: list[FrameJob],
    workers: int,
    fail_fast: bool,
    backend: Backend,
) -> Iterator[FrameSummary | FrameFailure]:
    """Each frame's summary or failure, in the order of ``jobs``: frames missing a file of the
    run fail, up-to-date frames are summarised here (no rendering), the others in workers on
    ``backend`` (where a damaged file is named by its reader)."""
    context = ReportContext.open(setup)
    here = partial(process_frame, context)
    gaps = []
    for job in jobs:
        try:
            run.check_present(job.frame_id)
        except InputFileError as error:
            if fail_fast:
                raise
            gaps.append(FrameFailure.of(job.frame_id, error))
    complete = [job for job in jobs if job.frame_id not in {f.frame_id for f in gaps}]
    stamped = {job.frame_id for job in complete if current_stamp(context, job) is not None}
    fresh = [job for job in complete if job.frame_id in stamped]
    todo = [job for job in complete if job.frame_id not in stamped]
    name = attrgetter("frame_id")
    position = {job.frame_id: k for k, job in enumerate(jobs)}
    yield from heapq.merge(
        gaps,
        map_frames(setup, fresh, 1, fail_fast, frame_id=name, task=here),
        map_frames(setup, todo, workers, fail_fast, frame_id=name, task=here, backend=backend),
        key=lambda outcome: position[outcome.frame_id],
    )


def _write_failed_page(out: Path, failure: FrameFailure, job: FrameJob) -> None:
    """The page of a frame that failed, in place of its own (so its neighbours' links hold);
    without a stamp, the next report tries the frame again."""
    (out / layout.frame_stamp(failure.frame_id)).unlink(missing_ok=True)
    page_text = failed_frame_page(failure.frame_id, failure.message, job.previous_id, job.next_id)
    atomic_write_text(out / layout.frame_page(failure.frame_id), page_text)


def _write_summary(out: Path, totals: _Totals, criterion: Criterion) -> Comparison | None:
    """The compare JSON and the plots; None when no frame had labels."""
    methods = totals.methods
    scores = {m: _scores_by_class(totals.overlaps[m]) for m in methods}
    plot_score_histograms(scores, totals.rule_scores, out / layout.plot("scores"))
    if not totals.overlaps["fused"]:
        return None
    comparison = Comparison(
        baseline=evaluate_frames(totals.overlaps["baseline"]),
        fused=evaluate_frames(totals.overlaps["fused"]),
        reviewed=evaluate_frames(totals.overlaps[REVIEWED]) if REVIEWED in methods else None,
        ranked=evaluate_frames(totals.overlaps[RANKED]),
    )
    write_json(out / layout.SUMMARY, comparison)
    title = f"{criterion.name}: {criterion.description}"
    ranking = ["baseline", RANKED, *methods[len(METHODS) :]]
    plot_precision_recall(
        {m: precision_recall(totals.overlaps[m], criterion) for m in ranking},
        title,
        out / layout.plot("precision_recall"),
    )
    plot_reliability(_reliabilities(totals), out / layout.plot("reliability"))
    plot_f1_by_range(
        {m: f1_by_range(totals.overlaps[m], criterion) for m in methods},
        title,
        out / layout.plot("f1_by_range"),
    )
    return comparison


def _write_surface(
    setup: ReportSetup,
    run: RunFolder,
    dataset: KittiDataset,
    totals: _Totals,
    workers: int,
    backend: Backend,
) -> list[str]:
    """The what-if surface of the run's own settings over the frames with labels: a plot per
    decidable key (F1 along it), or why there is none; the index's section."""
    frame_ids = [overlaps.frame_id for overlaps in totals.overlaps["fused"]]
    labels_dir = setup.labels_dir or dataset.label_path(frame_ids[0])  # a sequence: label_02
    if setup.labels_dir is None and dataset.sequence is None:
        labels_dir = labels_dir.parent  # label_2/
    body = [
        "<h2>What-if: the run's own settings</h2>",
        f"<p>The run decided again over its {len(frame_ids)} frames with labels, one setting "
        "moved at a time around the run's value (dotted), without the detectors "
        "(<code>fusion-review whatif</code>): F1 per criterion and class.</p>",
    ]
    try:
        config = run.manifest().fusion_config()
        plots = []
        sweeps = own_setting_sweeps(config)
        results = what_ifs(
            run,
            labels_dir,
            [[sweep] for sweep in sweeps],
            frame_ids,
            workers=workers,
            backend=backend,
            dataset_root=setup.dataset_root,
        )
        for sweep, result in zip(sweeps, results, strict=True):
            name = f"whatif_{sweep.key}"
            plot_surface(result, sweep.key, setup.out / layout.plot(name))
            plots.append(image(layout.plot(name), sweep.key).markup)
    except InputFileError as error:
        return [*body[:1], f"<p>No what-if: {text(str(error))}.</p>"]
    return [*body, '<div class="plots">', *plots, "</div>"]


def _closest_calls(totals: _Totals, limit: int = 20) -> list[str]:
    """The index's closest calls: the decisions nearest to their thresholds."""
    queue = review_queue(totals.calls)
    rows = [
        (
            link(f"{layout.frame_page(c.frame_id)}#object-{c.object_id}", c.frame_id)
            if c.object_id is not None
            else link(layout.frame_page(c.frame_id), c.frame_id),
            c.name,
            c.class_name,
            c.outcome,
            c.closest.describe(),
        )
        for c in queue[:limit]
    ]
    return [
        "<h2>Closest calls</h2>",
        f"<p>The {len(rows)} of {len(queue)} decisions nearest to their thresholds "
        "(<code>fusion-review queue</code> lists them all): the quantity that decided each "
        "against its threshold, and the margin as a fraction of the threshold.</p>",
        table(["frame", "input", "class", "outcome", "closest margin"], rows),
    ]


def _reliabilities(totals: _Totals) -> dict[str, Reliability]:
    """The reliability of the LiDAR stream's scores (as the source gave them) and of the fused
    probabilities of the ranking, over every labelled frame."""
    return {m: reliability(*scored_outcomes(totals.overlaps[m])) for m in ("baseline", RANKED)}


def _calibration_table(totals: _Totals) -> str:
    rows = [(method, r.count, f"{r.ece:.3f}") for method, r in _reliabilities(totals).items()]
    return table(["scores of", "detections", "expected calibration error"], rows)


def _scores_by_class(frames: list[FrameOverlaps]) -> dict[str, list[float]]:
    scores: dict[str, list[float]] = defaultdict(list)
    for frame in frames:
        for class_name, score in zip(frame.det.class_name, frame.det.score, strict=True):
            scores[str(class_name)].append(float(score))
    return scores


def _relative(path: str | Path, report_dir: Path) -> str:
    """``path`` as seen from ``report_dir``: the report names no absolute path, and stays right
    when it is moved together with its inputs."""
    try:
        return os.path.relpath(Path(path).resolve(), report_dir.resolve())
    except ValueError:  # on another drive (Windows): no relative path exists
        return str(path)


def _review_progress(progress: ReviewProgress, frames: int) -> list[str]:
    """The index's review section: frames by state, labels by state, corrections, annotators."""
    rest = ""
    if progress.reviewed_frames < frames:
        rest = "; the rest stand unreviewed, their labels the fused objects"
    return [
        "<h2>Review</h2>",
        f"<p>{progress.reviewed_frames} of {frames} frames have a review{rest}. Corrections are "
        "the review journals' entries, by operation.</p>",
        '<div class="tables">',
        table(["frame state", "frames"], sorted(progress.frame_states.items())),
        table(["label state", "labels"], sorted(progress.label_states.items())),
        table(["correction", "count"], progress.operations.most_common()),
        table(["annotator", "operations"], progress.annotators.most_common()),
        "</div>",
    ]


def _frames_table(totals: _Totals) -> str:
    """The index's frames, with each one's review state where the run has reviews."""
    header = ["frame", "fused objects", "labelled objects", "findings"]
    rows = [(link(layout.frame_page(f), f), n, g, k) for f, n, g, k in totals.frame_rows()]
    if totals.review is None:
        return table(header, rows)
    states = [totals.review_states[f] for f, *_ in totals.frame_rows()]
    return table([*header, "review"], [(*row, s) for row, s in zip(rows, states, strict=True)])


def _index(
    setup: ReportSetup,
    run: RunFolder,
    totals: _Totals,
    comparison: Comparison | None,
    counts: dict[str, int],
    criterion: Criterion,
    surface: list[str],
) -> str:
    """The index page: setup, the compare tables, rule and finding counts, the closest calls,
    plots, the what-if surface, frames."""
    record = run.manifest()
    sequence = record.sequence
    labels = "the dataset's label_2" if sequence is None else f"label_02 of sequence {sequence}"
    if setup.labels_dir is not None:
        labels = _relative(setup.labels_dir, setup.out)
    setup_rows = [
        ("dataset", _relative(setup.dataset_root, setup.out)),
        ("results", _relative(run.root, setup.out)),
        ("camera source", record.camera),
        ("LiDAR source", record.lidar),
        ("labels", labels),
        ("frames", len(totals.frames)),
        ("rendered this time", totals.rendered),
        ("written", datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")),
    ]
    findings = sum(counts.values())
    body = [
        f"<p>{len(totals.frames)} frames, {findings} findings "
        f"({link(layout.GALLERY, 'failure gallery').markup}).</p>",
        "<h2>Setup</h2>",
        "<p>Folders are given relative to this report's folder.</p>",
        table(["setting", "value"], setup_rows),
    ]
    if totals.review is not None:
        body += _review_progress(totals.review, len(totals.frames))
    if totals.review is None:
        body.append("<h2>Baseline (LiDAR stream) against fusion</h2>")
    else:
        body.append("<h2>Baseline (LiDAR stream), fusion and reviewed labels</h2>")
    if comparison is None:
        body.append("<p>No frame has labels: no evaluation.</p>")
    else:
        body.append(f"<p>Also as JSON: {link(layout.SUMMARY, layout.SUMMARY).markup}.</p>")
        if comparison.reviewed is not None:
            body.append(
                "<p>The reviewed labels are those <code>fusion-review export --format kitti"
                "</code> writes, evaluated over every frame: a frame without a review counts "
                "with its fused objects as they stand.</p>"
            )
        methods = {"baseline": comparison.baseline, "fused": comparison.fused}
        if comparison.reviewed is not None:
            methods[REVIEWED] = comparison.reviewed
        body.append(
            "<p>The paper's metrics count the decisions (<code>fused/</code>); the KITTI AP, the "
            "precision–recall curves and the calibration rank every candidate by its fused "
            "probability (<code>ranked/</code>).</p>"
        )
        body.append(markdown_to_html(evaluation_markdown(methods, comparison.ap_methods())))
        body += [
            "<h3>Calibration</h3>",
            "<p>Scores read as probabilities against right (3D IoU ≥ 0.5 / 0.25 / 0.25) and "
            "wrong detections: the LiDAR stream's scores as its source gave them and the fused "
            "probabilities; the reliability diagram is under Plots.</p>",
            _calibration_table(totals),
        ]
    classes = sorted({c for _, c in totals.rules})
    rules = sorted({r for r, _ in totals.rules})
    body += [
        "<h2>Fused objects by rule</h2>",
        table(
            ["rule", *classes, "all"],
            [
                (
                    r,
                    *(totals.rules[r, c] for c in classes),
                    sum(totals.rules[r, c] for c in classes),
                )
                for r in rules
            ],
        ),
        "<h2>Findings</h2>",
        table(["kind", "count"], list(counts.items())),
        f"<p>{link(layout.GALLERY, 'Failure gallery').markup}: the most severe first.</p>",
        *lint_section(totals.lint),
        *_closest_calls(totals),
        "<h2>Plots</h2>",
        f"<p>Curves under the matching criterion {text(criterion.name)} "
        f"({text(criterion.description)}).</p>",
        '<div class="plots">',
    ]
    names = ["scores"]
    if comparison:
        names = ["precision_recall", "reliability", "scores", "f1_by_range"]
    body += [image(layout.plot(n), n.replace("_", " ")).markup for n in names]
    body += [
        "</div>",
        *surface,
        "<h2>Frames</h2>",
        _frames_table(totals),
    ]
    failed = totals.failed
    if failed:
        body += [
            "<h2>Frames that failed</h2>",
            "<p>Not read or rendered, and left out above; the next report tries them again.</p>",
            table(
                ["frame", "error"],
                [(link(layout.frame_page(f.frame_id), f.frame_id), f.message) for f in failed],
            ),
        ]
    return page(
        "Fusion review report",
        "\n".join(body),
        layout.STYLESHEET,
        [link(layout.GALLERY, "gallery")],
    )
