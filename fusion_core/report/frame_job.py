"""One frame of a report, as a worker process does it: read, evaluate, render, write.

:class:`ReportSetup` is the plan of :func:`fusion_core.runs.map_frames`; each process opens its
:class:`ReportContext` once. A frame whose page and images are up to date (same inputs, same
options, same review file; recorded in its ``frames/NNNNNN.json`` stamp, :func:`current_stamp`)
is not rendered again unless forced; its small summary is still recomputed, which is cheap.
Nothing but that summary goes back to the parent process. Every file is written atomically,
the stamp last: a frame cut off half-way has no stamp that matches it and is rendered again on
the next run.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import cv2
import numpy as np

from fusion_core.classes import DONTCARE, class_is
from fusion_core.config import FusionConfig
from fusion_core.evaluation import FrameOverlaps, frame_overlaps
from fusion_core.evaluation.findings import Finding, frame_findings
from fusion_core.io_utils import atomic_write_bytes, atomic_write_text
from fusion_core.kitti import KittiDataset, has_frame_labels, read_frame_labels
from fusion_core.lint import LintFinding, run_frame_findings
from fusion_core.lint.temporal import run_temporal_findings
from fusion_core.model import Boxes3D
from fusion_core.render import (
    BevView,
    ViewData,
    Viewpoint,
    render_bev,
    render_camera,
    render_scene3d_views,
)
from fusion_core.render.crop import bev_region, camera_region, crop
from fusion_core.report import layout
from fusion_core.report.pages import frame_page
from fusion_core.report.reviews import FrameReviewSummary, frame_review
from fusion_core.runs import RunFolder
from fusion_core.runs.sequence_tracks import read_tracks
from fusion_core.tracking.temporal import FLICKER
from fusion_core.whatif.margins import Call, run_frame_calls

STAMP_VERSION = 2  # 2: the stamp keeps the frame's lint findings
JPEG_QUALITY = 88


@dataclass(frozen=True, slots=True)
class ReportSetup:
    """What every worker needs: the dataset, the run folder, the labels, the output folder.

    ``labels_dir`` None: the dataset's own labels. ``scene3d``: render the 3D view (and 3D
    crops). ``force``: render frames that are up to date too. ``thumb_px``: (width, height) of a
    gallery crop, pixels. ``reviews``: the run has reviews; evaluate the reviewed labels of
    every frame too.
    """

    dataset_root: Path
    results: Path
    labels_dir: Path | None
    out: Path
    scene3d: bool = True
    force: bool = False
    thumb_px: tuple[int, int] = (240, 150)
    reviews: bool = False

    def start(self) -> partial[FrameSummary]:
        """The task of one process: :func:`process_frame` with this setup's context."""
        return partial(process_frame, ReportContext.open(self))


@dataclass(frozen=True, slots=True)
class ReportContext:
    """What one process reports frames with: the setup, the dataset, the run folder and its
    fusion config (the lint's ground fit and clustering)."""

    setup: ReportSetup
    dataset: KittiDataset
    run: RunFolder
    config: FusionConfig
    #: a sequence run's flicker calls: frame id → object id → the frames without its track
    flickers: dict[str, dict[int, tuple[int, ...]]]
    #: a sequence run's temporal lint findings (of its tracks), by frame id
    temporal_lint: dict[str, tuple[LintFinding, ...]] = field(default_factory=dict)

    @classmethod
    def open(cls, setup: ReportSetup) -> ReportContext:
        run = RunFolder(setup.results)
        dataset = KittiDataset(setup.dataset_root, sequence=run.sequence())
        tracks = read_tracks(run)
        flickers: dict[str, dict[int, tuple[int, ...]]] = {}
        for call in () if tracks is None else tracks.calls:
            if call.rule == FLICKER:
                frame_id = f"{call.frame:06d}"
                flickers.setdefault(frame_id, {})[call.object_id] = call.frames
        temporal: dict[str, tuple[LintFinding, ...]] = {}
        for finding in run_temporal_findings(run, dataset):
            temporal[finding.frame_id] = (*temporal.get(finding.frame_id, ()), finding)
        return cls(setup, dataset, run, run.manifest().fusion_config(), flickers, temporal)


@dataclass(frozen=True, slots=True)
class FrameJob:
    """One frame to report, with its neighbours in the report (linked from its page)."""

    frame_id: str
    previous_id: str | None
    next_id: str | None


@dataclass(frozen=True, slots=True)
class FrameSummary:
    """The small record of one frame that the report aggregates.

    ``fused`` / ``baseline`` / ``ranked`` / ``reviewed``: the evaluation's overlaps of the
    decisions, the LiDAR stream, the ranking of every candidate and the reviewed labels (None
    without labels; ``reviewed`` None too where the run has no reviews). ``review``: where the
    frame stands in its review (None where the run has no reviews). ``findings``: most severe
    first, with ``finding_views[k]`` the crops written for ``findings[k]``.
    ``rule_scores``: (rule, class, fused score) per fused object. ``rendered``: False when skipped.
    ``lint``: the lint findings of the fused objects and the labels.
    ``calls``: the decision margins of the frame's objects and dropped candidates.
    """

    frame_id: str
    fused: FrameOverlaps | None
    baseline: FrameOverlaps | None
    ranked: FrameOverlaps | None
    reviewed: FrameOverlaps | None
    review: FrameReviewSummary | None
    findings: tuple[Finding, ...]
    finding_views: tuple[tuple[str, ...], ...]
    rule_scores: tuple[tuple[str, str, float], ...]
    fused_count: int
    label_count: int | None
    rendered: bool
    lint: tuple[LintFinding, ...] = ()
    calls: tuple[Call, ...] = ()


def current_stamp(context: ReportContext, job: FrameJob) -> dict | None:
    """The frame's stamp if its page and images were rendered from the same inputs and options
    and are all still there (and rendering is not forced), else None."""
    setup = context.setup
    if setup.force:
        return None
    stamp = _read_stamp(setup.out / layout.frame_stamp(job.frame_id))
    if stamp.get("signature") != _signature(context, job):
        return None
    return stamp if _outputs_exist(setup.out, job.frame_id, stamp) else None


def process_frame(context: ReportContext, job: FrameJob) -> FrameSummary:
    """Summarise one frame; render its page, views and crops unless its
    :func:`current_stamp` says they are up to date."""
    setup, dataset, run = context.setup, context.dataset, context.run
    stamp = current_stamp(context, job)
    frame = dataset.frame(job.frame_id)
    rendered = stamp is None
    # masks are drawn, and lend reviewed labels their occlusion
    outputs = run.read(frame, with_camera=rendered or setup.reviews)
    labels = _labels(setup, dataset, job.frame_id)
    review, reviewed = None, None
    if setup.reviews:
        review, reviewed = frame_review(run, frame, outputs.camera, setup.dataset_root)
    label_count = None if labels is None else int((~class_is(labels.class_name, DONTCARE)).sum())
    flickers = context.flickers.get(job.frame_id)
    findings = frame_findings(outputs.result, labels, flickers)
    findings = sorted(findings, key=lambda f: -f.severity)
    calls = tuple(run_frame_calls(run, dataset, job.frame_id))
    if rendered:
        lint = run_frame_findings(frame, outputs, context.config, labels)
        lint += context.temporal_lint.get(job.frame_id, ())
        data = ViewData(frame, outputs.camera, outputs.result, outputs.baseline, labels)
        views, finding_views = _render(setup, data, findings)
        atomic_write_text(
            setup.out / layout.frame_page(job.frame_id),
            frame_page(
                outputs.result,
                label_count,
                views,
                findings,
                finding_views,
                review,
                job.previous_id,
                job.next_id,
                calls=calls,
                lint=lint,
            ),
        )
        stamp = {
            "version": STAMP_VERSION,
            "signature": _signature(context, job),
            "views": views,
            "finding_views": finding_views,
            "lint": [f.to_dict() for f in lint],
        }
        atomic_write_text(
            setup.out / layout.frame_stamp(job.frame_id), json.dumps(stamp, indent=1) + "\n"
        )
    return FrameSummary(
        frame_id=job.frame_id,
        fused=None if labels is None else frame_overlaps(job.frame_id, labels, outputs.fused),
        baseline=None if labels is None else frame_overlaps(job.frame_id, labels, outputs.baseline),
        ranked=(
            None
            if labels is None
            else frame_overlaps(job.frame_id, labels, outputs.result.ranked_boxes())
        ),
        reviewed=(
            None
            if labels is None or reviewed is None
            else frame_overlaps(job.frame_id, labels, reviewed)
        ),
        review=review,
        findings=tuple(findings),
        finding_views=tuple(tuple(v) for v in stamp["finding_views"]),
        rule_scores=tuple(
            (o.provenance.rule.value, o.class_name, o.score) for o in outputs.result.objects
        ),
        fused_count=len(outputs.result.objects),
        label_count=label_count,
        rendered=rendered,
        lint=tuple(LintFinding.from_dict(f) for f in stamp["lint"]),
        calls=calls,
    )


def _render(
    setup: ReportSetup, data: ViewData, findings: list[Finding]
) -> tuple[list[str], list[list[str]]]:
    """Write the frame's views and each finding's crops; return which views were written, for
    the frame and for each finding (in :data:`layout.VIEWS` order)."""
    frame_id = data.frame.frame_id
    bev_view = BevView()
    boxes = [f.box for f in findings]
    images = {"camera": render_camera(data), "bev": render_bev(data, bev_view)}
    chases: list[np.ndarray] = []
    if setup.scene3d:  # one scene, seen whole and from behind each finding's box
        viewpoints = [Viewpoint(), *(Viewpoint.chase(box.center[0]) for box in boxes)]
        images["scene3d"], *chases = render_scene3d_views(data, viewpoints)
    for view, pixels in images.items():
        _write_jpeg(setup.out / layout.view_image(frame_id, view), pixels)
    finding_views = []
    for k, box in enumerate(boxes):
        crops = {"bev": crop(images["bev"], bev_region(box, bev_view), setup.thumb_px)}
        region = camera_region(box, data.frame.calib.P2, data.frame.image_shape)
        if region is not None:
            crops["camera"] = crop(images["camera"], region, setup.thumb_px)
        if chases:
            chase = chases[k]
            height, width = chase.shape[:2]
            centre = np.array([0.2 * width, 0.2 * height, 0.8 * width, 0.8 * height])
            crops["scene3d"] = crop(chase, centre, setup.thumb_px, margin=0.0)
        for view, pixels in crops.items():
            _write_jpeg(setup.out / layout.finding_image(frame_id, k, view), pixels)
        finding_views.append([v for v in layout.VIEWS if v in crops])
    return [v for v in layout.VIEWS if v in images], finding_views


def _label_path(setup: ReportSetup, dataset: KittiDataset, frame_id: str) -> Path:
    if setup.labels_dir is None:
        return dataset.label_path(frame_id)
    if setup.labels_dir.is_file():  # a tracking label file
        return setup.labels_dir
    return setup.labels_dir / f"{frame_id}.txt"


def _labels(setup: ReportSetup, dataset: KittiDataset, frame_id: str) -> Boxes3D | None:
    """The frame's labels: of ``labels_dir``, else the dataset's own (a tracking sequence's
    label_02 too); None without."""
    if setup.labels_dir is None:
        return dataset.labels(frame_id) if dataset.has_labels(frame_id) else None
    if not has_frame_labels(setup.labels_dir, frame_id):
        return None
    return read_frame_labels(setup.labels_dir, frame_id)


def _signature(context: ReportContext, job: FrameJob) -> str:
    """A digest of everything the frame's page depends on: options, neighbours, input files
    (its review file among them, where it has one), its flicker calls and temporal lint
    findings (a sequence run's)."""
    setup, run = context.setup, context.run
    label_path = _label_path(setup, context.dataset, job.frame_id)
    inputs = [*run.input_paths(job.frame_id), label_path, run.review_path(job.frame_id)]
    files = [(str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in inputs if p.is_file()]
    # whether the run has reviews changes the summary only, not a frame's page
    ignored = ("force", "out", "reviews")
    options = {k: v for k, v in asdict(setup).items() if k not in ignored}
    parts = [STAMP_VERSION, options, asdict(job), files]
    flickers = sorted(context.flickers.get(job.frame_id, {}).items())
    temporal = [f.to_dict() for f in context.temporal_lint.get(job.frame_id, ())]
    extra = ([flickers] if flickers else []) + ([temporal] if temporal else [])
    document = json.dumps(parts + extra, default=str)
    return hashlib.sha256(document.encode()).hexdigest()


def _read_stamp(path: Path) -> dict:
    try:
        stamp = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}  # absent or unreadable: render again
    return stamp if isinstance(stamp, dict) else {}


def _outputs_exist(out: Path, frame_id: str, stamp: dict) -> bool:
    paths = [layout.frame_page(frame_id)]
    paths += [layout.view_image(frame_id, v) for v in stamp.get("views", [])]
    paths += [
        layout.finding_image(frame_id, k, v)
        for k, views in enumerate(stamp.get("finding_views", []))
        for v in views
    ]
    return all((out / p).is_file() for p in paths)


def _write_jpeg(path: Path, pixels: np.ndarray) -> None:
    """(H, W, 3) uint8 BGR ``pixels`` as a JPEG file, atomically."""
    ok, encoded = cv2.imencode(".jpg", pixels, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise RuntimeError(f"{path}: JPEG encoding failed")
    atomic_write_bytes(path, encoded.tobytes())
