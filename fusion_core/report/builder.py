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
import sys
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from functools import partial
from operator import attrgetter
from pathlib import Path

from fusion_core.errors import ConfigError, DatasetError, InputFileError
from fusion_core.evaluation import Criterion
from fusion_core.evaluation.evaluate import resolve_labels_dir
from fusion_core.evaluation.findings import Kind
from fusion_core.evaluation.results import Comparison
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import KittiDataset
from fusion_core.lockfile import LockHolder, folder_lock
from fusion_core.report import layout
from fusion_core.report.evaluation import (
    calibration_section,
    metrics_section,
    reliabilities,
    write_evaluation,
)
from fusion_core.report.frame_job import (
    FrameJob,
    FrameSummary,
    ReportContext,
    ReportSetup,
    current_stamp,
    process_frame,
)
from fusion_core.report.html import REPORT_CSS, page
from fusion_core.report.index_sections import (
    closest_calls_section,
    failed_section,
    findings_section,
    frames_section,
    navigation,
    overview,
    plots_section,
    rules_section,
    setup_section,
)
from fusion_core.report.lint import lint_section
from fusion_core.report.metrics import criterion_named
from fusion_core.report.pages import failed_frame_page, gallery_page
from fusion_core.report.reviews import ReviewProgress, review_progress_section, run_has_reviews
from fusion_core.report.sequence_page import sequence_page, tracks_section
from fusion_core.report.surface import surface_section
from fusion_core.report.totals import Totals
from fusion_core.runs import FrameFailure, RunFolder, map_frames
from fusion_core.runs.backend import LOCAL, Backend
from fusion_core.runs.folder import remove_temp_files
from fusion_core.runs.progress import progress_bar
from fusion_core.runs.sequence_tracks import SequenceTracks, read_tracks


@dataclass(frozen=True, slots=True)
class Report:
    """A written report: its index page, and the frames that could not be read or rendered."""

    index: Path
    failed: tuple[FrameFailure, ...]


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
    totals = Totals(gallery_limit, ReviewProgress() if setup.reviews else None)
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
    comparison = write_evaluation(out, totals, chosen)
    surface = []
    if comparison is not None:
        labelled = [overlaps.frame_id for overlaps in totals.overlaps["fused"]]
        surface = surface_section(setup, run, dataset, labelled, workers, backend)
    entries = totals.gallery_entries()
    counts = {kind.value: totals.kinds[kind] for kind in Kind if totals.kinds[kind]}
    atomic_write_text(out / layout.GALLERY, gallery_page(entries, sum(counts.values()), counts))
    tracks = read_tracks(run)
    if tracks is not None:
        atomic_write_text(out / layout.SEQUENCE, sequence_page(tracks, frame_ids))
    index = out / layout.INDEX
    text_of_index = _index(setup, run, totals, comparison, counts, chosen, surface, tracks)
    atomic_write_text(index, text_of_index)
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


def _index(
    setup: ReportSetup,
    run: RunFolder,
    totals: Totals,
    comparison: Comparison | None,
    counts: dict[str, int],
    criterion: Criterion,
    surface: list[str],
    tracks: SequenceTracks | None = None,
) -> str:
    """The index page, section by section: the overview, the setup, tracks, review progress,
    metrics and calibration, fused objects by rule, findings, lint, the closest calls, plots,
    the what-if surface, frames and the frames that failed."""
    frames = len(totals.frames)
    body = [
        *overview(frames, sum(counts.values())),
        *setup_section(setup, run, frames, totals.rendered),
    ]
    if tracks is not None:
        body += tracks_section(tracks)
    if totals.review is not None:
        body += review_progress_section(totals.review, frames)
    body += metrics_section(comparison, totals.review is not None)
    if comparison is not None:
        body += calibration_section(reliabilities(totals.overlaps))
    body += [
        *rules_section(totals.rules),
        *findings_section(counts),
        *lint_section(totals.lint),
        *closest_calls_section(totals.calls),
        *plots_section(criterion, comparison is not None),
        *surface,
        *frames_section(
            totals.frame_rows(), None if totals.review is None else totals.review_states
        ),
        *failed_section(totals.failed),
    ]
    nav = navigation(tracks is not None)
    return page("Fusion review report", "\n".join(body), layout.STYLESHEET, nav)
