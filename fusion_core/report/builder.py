"""``build_report``: every frame of a run rendered and written as it goes, then the summary.

Frames are processed in ``workers`` processes (each with its own Open3D renderer); only each
frame's small :class:`~fusion_core.report.frame_job.FrameSummary` comes back, so memory stays
flat however many frames there are. The gallery keeps the ``gallery_limit`` most severe
findings; the per-frame pages have all of them.
"""

from __future__ import annotations

import heapq
import multiprocessing
import os
from collections import Counter, defaultdict
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from tqdm import tqdm

from fusion_core.errors import ConfigError, DatasetError
from fusion_core.evaluation import Criterion, FrameOverlaps, evaluate_frames
from fusion_core.evaluation.evaluate import resolve_labels_dir
from fusion_core.evaluation.findings import Finding, Kind
from fusion_core.evaluation.results import Comparison, write_json
from fusion_core.evaluation.tables import evaluation_markdown
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import KittiDataset
from fusion_core.report import layout
from fusion_core.report.frame_job import (
    FrameJob,
    FrameSummary,
    ReportSetup,
    current_stamp,
    process_frame,
    start_worker,
)
from fusion_core.report.html import REPORT_CSS, image, link, markdown_to_html, page, table, text
from fusion_core.report.inputs import RunFolder
from fusion_core.report.metrics import criterion_named, f1_by_range, precision_recall
from fusion_core.report.pages import gallery_page
from fusion_core.report.plots import plot_f1_by_range, plot_precision_recall, plot_score_histograms

METHODS = ("baseline", "fused")


@dataclass
class _Totals:
    """What the report aggregates over frames: small records only."""

    gallery_limit: int
    overlaps: dict[str, list[FrameOverlaps]] = field(
        default_factory=lambda: {m: [] for m in METHODS}
    )
    gallery: list = field(default_factory=list)  # heap of (severity, order, entry)
    kinds: Counter = field(default_factory=Counter)
    rules: Counter = field(default_factory=Counter)  # (rule, class) -> objects
    rule_scores: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    frames: list[tuple] = field(default_factory=list)
    rendered: int = 0

    def add(self, summary: FrameSummary) -> None:
        for method in METHODS:
            overlaps = getattr(summary, method)
            if overlaps is not None:
                self.overlaps[method].append(overlaps)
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
) -> Path:
    """Write the report of the run in ``results`` over ``dataset_root`` into ``out``; return the
    index page's path. ``labels_dir`` None: the dataset's own labels, where it has them.

    Bad input (a folder that is no run, a malformed frame record, frames the dataset lacks)
    raises a :class:`~fusion_core.errors.FusionReviewError` naming the file.
    """
    if workers < 1:
        raise ConfigError(f"--workers: expected a positive number, got {workers}")
    if gallery_limit < 0:
        raise ConfigError(f"--gallery-limit: expected 0 or more, got {gallery_limit}")
    chosen = criterion_named(criterion)
    run = RunFolder(results)
    dataset = KittiDataset(dataset_root)
    frame_ids = run.frame_ids()
    unknown = [i for i in frame_ids if i not in dataset]
    if unknown:
        raise DatasetError(
            f"{dataset.root}: {len(unknown)} frames of {run.root} are not in it "
            f"(first: {unknown[0]})"
        )
    out = Path(out)
    setup = ReportSetup(
        dataset.root,
        run.root,
        None if labels_dir is None else resolve_labels_dir(labels_dir),
        out,
        scene3d,
        force,
    )
    atomic_write_text(out / layout.STYLESHEET, REPORT_CSS)
    jobs = [
        FrameJob(
            frame_id,
            frame_ids[i - 1] if i else None,
            frame_ids[i + 1] if i + 1 < len(frame_ids) else None,
        )
        for i, frame_id in enumerate(frame_ids)
    ]
    totals = _Totals(gallery_limit)
    with tqdm(total=len(jobs), unit="frame", desc="report", disable=not progress) as bar:
        for summary in _summaries(setup, jobs, workers):
            totals.add(summary)
            bar.update()
    comparison = _write_summary(out, totals, chosen)
    entries = totals.gallery_entries()
    counts = {kind.value: totals.kinds[kind] for kind in Kind if totals.kinds[kind]}
    atomic_write_text(out / layout.GALLERY, gallery_page(entries, sum(counts.values()), counts))
    index = out / layout.INDEX
    atomic_write_text(index, _index(setup, run, totals, comparison, counts, chosen))
    return index


def _summaries(setup: ReportSetup, jobs: list[FrameJob], workers: int) -> Iterator[FrameSummary]:
    """Each frame's summary: up-to-date frames here (no rendering), the others in workers."""
    start_worker(setup)
    todo = []
    for job in jobs:
        stamp = current_stamp(job)
        if stamp is None:
            todo.append(job)
        else:
            yield process_frame(job, stamp)
    if not todo:
        return
    if workers == 1:
        yield from map(process_frame, todo)
        return
    # spawn: each worker starts clean, with no OpenGL/Vulkan state inherited through fork
    with ProcessPoolExecutor(
        min(workers, len(todo)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=start_worker,
        initargs=(setup,),
    ) as pool:
        yield from pool.map(process_frame, todo)


def _write_summary(out: Path, totals: _Totals, criterion: Criterion) -> Comparison | None:
    """The compare JSON and the plots; None when no frame had labels."""
    scores = {m: _scores_by_class(totals.overlaps[m]) for m in METHODS}
    plot_score_histograms(scores, totals.rule_scores, out / layout.plot("scores"))
    if not totals.overlaps["fused"]:
        return None
    comparison = Comparison(
        baseline=evaluate_frames(totals.overlaps["baseline"]),
        fused=evaluate_frames(totals.overlaps["fused"]),
    )
    write_json(out / layout.SUMMARY, comparison)
    title = f"{criterion.name}: {criterion.description}"
    plot_precision_recall(
        {m: precision_recall(totals.overlaps[m], criterion) for m in METHODS},
        title,
        out / layout.plot("precision_recall"),
    )
    plot_f1_by_range(
        {m: f1_by_range(totals.overlaps[m], criterion) for m in METHODS},
        title,
        out / layout.plot("f1_by_range"),
    )
    return comparison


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


def _index(
    setup: ReportSetup,
    run: RunFolder,
    totals: _Totals,
    comparison: Comparison | None,
    counts: dict[str, int],
    criterion: Criterion,
) -> str:
    """The index page: setup, the compare tables, rule and finding counts, plots, frames."""
    record = run.run_record()
    labels = "the dataset's label_2"
    if setup.labels_dir is not None:
        labels = _relative(setup.labels_dir, setup.out)
    setup_rows = [
        ("dataset", _relative(setup.dataset_root, setup.out)),
        ("results", _relative(run.root, setup.out)),
        ("camera source", record.get("camera")),
        ("LiDAR source", record.get("lidar")),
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
    body.append("<h2>Baseline (LiDAR stream) against fusion</h2>")
    if comparison is None:
        body.append("<p>No frame has labels: no evaluation.</p>")
    else:
        body.append(f"<p>Also as JSON: {link(layout.SUMMARY, layout.SUMMARY).markup}.</p>")
        body.append(
            markdown_to_html(
                evaluation_markdown({"baseline": comparison.baseline, "fused": comparison.fused})
            )
        )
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
        "<h2>Plots</h2>",
        f"<p>Curves under the matching criterion {text(criterion.name)} "
        f"({text(criterion.description)}).</p>",
        '<div class="plots">',
    ]
    names = ["precision_recall", "scores", "f1_by_range"] if comparison else ["scores"]
    body += [image(layout.plot(n), n.replace("_", " ")).markup for n in names]
    body += [
        "</div>",
        "<h2>Frames</h2>",
        table(
            ["frame", "fused objects", "labelled objects", "findings"],
            [(link(layout.frame_page(f), f), n, g, k) for f, n, g, k in totals.frame_rows()],
        ),
    ]
    return page(
        "Fusion review report",
        "\n".join(body),
        layout.STYLESHEET,
        [link(layout.GALLERY, "gallery")],
    )
