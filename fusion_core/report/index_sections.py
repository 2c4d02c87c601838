"""The sections of the report's index page that no other module of the report owns, each a
function of what it shows returning its HTML blocks (``list[str]``, joined by lines):
:func:`fusion_core.report.builder.build_report` composes them with the sections of
:mod:`.evaluation`, :mod:`.lint`, :mod:`.reviews`, :mod:`.sequence_page` and :mod:`.surface`."""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path

from fusion_core.evaluation import Criterion
from fusion_core.report import layout
from fusion_core.report.frame_job import ReportSetup
from fusion_core.report.html import Raw, image, link, table, text
from fusion_core.runs import FrameFailure, RunFolder
from fusion_core.whatif.margins import Call, review_queue


def overview(frames: int, findings: int) -> list[str]:
    """The index's first line: frames, findings and the link to the failure gallery."""
    return [
        f"<p>{frames} frames, {findings} findings "
        f"({link(layout.GALLERY, 'failure gallery').markup}).</p>"
    ]


def setup_section(setup: ReportSetup, run: RunFolder, frames: int, rendered: int) -> list[str]:
    """The index's setup: the folders (relative to the report's), the sources, the labels, how
    many frames and how many were rendered this time, and when."""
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
        ("frames", frames),
        ("rendered this time", rendered),
        ("written", datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")),
    ]
    return [
        "<h2>Setup</h2>",
        "<p>Folders are given relative to this report's folder.</p>",
        table(["setting", "value"], setup_rows),
    ]


def rules_section(rules: Counter) -> list[str]:
    """The index's fused objects by rule (rows) and class (columns); ``rules``: (rule, class)
    → objects."""
    classes = sorted({c for _, c in rules})
    names = sorted({r for r, _ in rules})
    rows = [(r, *(rules[r, c] for c in classes), sum(rules[r, c] for c in classes)) for r in names]
    return ["<h2>Fused objects by rule</h2>", table(["rule", *classes, "all"], rows)]


def findings_section(counts: Mapping[str, int]) -> list[str]:
    """The index's findings by kind (``counts``), and the link to the failure gallery."""
    return [
        "<h2>Findings</h2>",
        table(["kind", "count"], list(counts.items())),
        f"<p>{link(layout.GALLERY, 'Failure gallery').markup}: the most severe first.</p>",
    ]


def closest_calls_section(calls: Sequence[Call], limit: int = 20) -> list[str]:
    """The index's closest calls: the ``limit`` decisions nearest to their thresholds."""
    queue = review_queue(calls)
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


def plots_section(criterion: Criterion, evaluated: bool) -> list[str]:
    """The index's plots: the score histograms and, where frames had labels (``evaluated``),
    the precision–recall curves, the reliability diagram and F1 by range."""
    names = ["scores"]
    if evaluated:
        names = ["precision_recall", "reliability", "scores", "f1_by_range"]
    return [
        "<h2>Plots</h2>",
        f"<p>Curves under the matching criterion {text(criterion.name)} "
        f"({text(criterion.description)}).</p>",
        '<div class="plots">',
        *(image(layout.plot(n), n.replace("_", " ")).markup for n in names),
        "</div>",
    ]


def frames_section(rows: Sequence[tuple], review_states: Mapping[str, str] | None) -> list[str]:
    """The index's frames: ``rows`` of (frame id, fused objects, labelled objects, findings),
    with each one's review state where the run has reviews (``review_states`` by frame id)."""
    header = ["frame", "fused objects", "labelled objects", "findings"]
    linked = [(link(layout.frame_page(f), f), n, g, k) for f, n, g, k in rows]
    if review_states is None:
        return ["<h2>Frames</h2>", table(header, linked)]
    states = [review_states[f] for f, *_ in rows]
    return [
        "<h2>Frames</h2>",
        table([*header, "review"], [(*row, s) for row, s in zip(linked, states, strict=True)]),
    ]


def failed_section(failed: Sequence[FrameFailure]) -> list[str]:
    """The index's frames that failed (none: no section), each linked to its page."""
    if not failed:
        return []
    return [
        "<h2>Frames that failed</h2>",
        "<p>Not read or rendered, and left out above; the next report tries them again.</p>",
        table(
            ["frame", "error"],
            [(link(layout.frame_page(f.frame_id), f.frame_id), f.message) for f in failed],
        ),
    ]


def navigation(has_sequence_page: bool) -> list[Raw]:
    """The index's links to the other pages: the gallery, and the sequence page where there is
    one."""
    nav = [link(layout.GALLERY, "gallery")]
    if has_sequence_page:
        nav.append(link(layout.SEQUENCE, "sequence"))
    return nav


def _relative(path: str | Path, report_dir: Path) -> str:
    """``path`` as seen from ``report_dir``: the report names no absolute path, and stays right
    when it is moved together with its inputs."""
    try:
        return os.path.relpath(Path(path).resolve(), report_dir.resolve())
    except ValueError:  # on another drive (Windows): no relative path exists
        return str(path)
