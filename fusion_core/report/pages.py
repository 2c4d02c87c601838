"""The report's pages: one per frame and the failure gallery (the index is the builder's)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from fusion_core.evaluation.findings import Finding
from fusion_core.lint import LintFinding
from fusion_core.model import FusionResult
from fusion_core.render.style import CLASS_COLOURS, GROUND_TRUTH_COLOUR, Colour
from fusion_core.report import layout
from fusion_core.report.html import Raw, image, link, page, table, text
from fusion_core.report.lint import frame_lint_section
from fusion_core.report.reviews import FrameReviewSummary
from fusion_core.whatif.margins import Call


def frame_page(
    result: FusionResult,
    label_count: int | None,
    views: Sequence[str],
    findings: Sequence[Finding],
    finding_views: Sequence[Sequence[str]],
    review: FrameReviewSummary | None,
    previous_id: str | None,
    next_id: str | None,
    lint: Sequence[LintFinding] = (),
    calls: Sequence[Call] = (),
) -> str:
    """The page of one frame: its views, its fused objects with their provenance and decision
    margins (``calls``), the dropped candidates, its review (where it has a review file), its
    objects' ``lint`` findings and its
    findings with their crops. Links are relative to ``frames/``."""
    frame_id = result.frame_id
    up = layout.from_frame_page
    dropped_margins = {(c.stream, c.index): _closest(c) for c in calls if c.object_id is None}
    images = "\n".join(
        image(up(layout.view_image(frame_id, v)), layout.VIEW_TITLES[v], f"view view-{v}").markup
        for v in views
    )
    labels = "no labels" if label_count is None else f"{label_count} labelled objects"
    body = [
        f"<p>{len(result.objects)} fused objects, {len(result.dropped)} dropped candidates, "
        f"{labels}, {len(findings)} findings.</p>",
        legend(),
        f'<div class="views">{images}</div>',
        "<h2>Fused objects</h2>",
        objects_table(result, calls),
        "<h2>Dropped candidates</h2>",
        table(
            ["stream", "input", "class", "score", "closest call", "reason"],
            [
                (
                    c.stream,
                    c.index,
                    c.class_name,
                    c.score,
                    dropped_margins.get((c.stream, c.index)),
                    c.reason,
                )
                for c in result.dropped
            ],
        ),
        *(review_section(review) if review is not None and review.has_file else []),
        *frame_lint_section(lint),
        "<h2>Findings</h2>",
        '<div class="gallery">',
        *(
            finding_card(f, k, v, frame_link=False, relative=up)
            for k, (f, v) in enumerate(zip(findings, finding_views, strict=True))
        ),
        "</div>",
    ]
    nav = _frame_nav(previous_id, next_id)
    if any(o.track_id is not None for o in result.objects):
        nav.insert(2, link(up(layout.SEQUENCE), "sequence"))
    return page(f"Frame {frame_id}", "\n".join(body), up(layout.STYLESHEET), nav)


def review_section(review: FrameReviewSummary) -> list[str]:
    """A frame page's review: the frame's state, its labels' states, the corrections by whom."""
    operations = ", ".join(f"{n} {op}" for op, n in review.operations) or "none"
    annotators = ", ".join(f"{who} ({n})" for who, n in review.annotators) or "nobody"
    return [
        "<h2>Review</h2>",
        f"<p>Review state: {text(review.frame_state.value)}; journal: {text(operations)}, by "
        f"{text(annotators)}. Rejected labels are not exported.</p>",
        table(
            ["label", "class", "state"],
            [(label_id, class_name, state.value) for label_id, class_name, state in review.labels],
        ),
    ]


def failed_frame_page(
    frame_id: str, message: str, previous_id: str | None, next_id: str | None
) -> str:
    """The page of a frame that could not be read or rendered: the error, in place of its own."""
    body = f"<p>This frame could not be read or rendered:</p>\n<p><code>{text(message)}</code></p>"
    stylesheet = layout.from_frame_page(layout.STYLESHEET)
    return page(f"Frame {frame_id}", body, stylesheet, _frame_nav(previous_id, next_id))


def _frame_nav(previous_id: str | None, next_id: str | None) -> list[Raw]:
    """A frame page's links: index, gallery, the previous and next frames (relative to
    ``frames/``)."""
    up = layout.from_frame_page
    nav = [link(up(layout.INDEX), "index"), link(up(layout.GALLERY), "gallery")]
    if previous_id:
        nav.append(link(f"{previous_id}.html", f"← {previous_id}"))
    if next_id:
        nav.append(link(f"{next_id}.html", f"{next_id} →"))
    return nav


def _closest(call: Call) -> str | None:
    """A call's closest margin in words, None without margins."""
    closest = call.closest
    return None if closest is None else closest.describe()


def objects_table(result: FusionResult, calls: Sequence[Call] = ()) -> str:
    """The fused objects with their provenance and closest decision margin."""
    margins = {c.object_id: _closest(c) for c in calls if c.object_id is not None}
    tracked = any(o.track_id is not None for o in result.objects)
    header = [
        "id",
        *(["track"] if tracked else []),
        "class",
        "rule",
        "score",
        "camera",
        "LiDAR",
        "match m",
        "closest call",
        "lifted pts",
        "refinement",
        "detail",
    ]
    rows = []
    for obj in result.objects:
        p = obj.provenance
        camera = None if p.camera_score is None else f"{p.camera_class} {p.camera_score:.2f}"
        refinement = None
        if p.refinement is not None:
            r = p.refinement
            refinement = (
                f"yaw {r.yaw_change_rad:+.2f} rad, moved {r.center_shift_m:.2f} m"
                if r.applied
                else f"skipped: {r.reason}"
            )
        anchor = Raw(f'<span id="object-{obj.object_id}">{obj.object_id}</span>')
        track = () if not tracked else (_track_cell(obj.track_id),)
        rows.append(
            (
                anchor,
                *track,
                obj.class_name,
                p.rule.value,
                obj.score,
                camera,
                p.lidar_score,
                p.match_distance_m,
                margins.get(obj.object_id),
                p.lifted_points,
                refinement,
                p.detail or None,
            )
        )
    return table(header, rows)


def _track_cell(track_id: int | None) -> Raw | None:
    """A link to the object's track on the sequence page (from ``frames/``)."""
    if track_id is None:
        return None
    return link(f"{layout.from_frame_page(layout.SEQUENCE)}#track-{track_id}", track_id)


def finding_card(
    finding: Finding,
    index: int,
    views: Sequence[str],
    frame_link: bool,
    relative: Callable[[str], str] = str,
) -> str:
    """A gallery card: kind, what it is, and one crop per view (a grey box where none);
    ``relative`` maps a report-relative path to one relative to the page the card is on."""
    kind = finding.kind.value
    css_kind = "kind-" + kind.replace(" ", "-").lower()
    where = f"frame {finding.frame_id}"
    if frame_link:
        where = link(f"{layout.frame_page(finding.frame_id)}#finding-{index}", where).markup
    facts = [f"{finding.class_name}", f"{finding.range_m:.1f} m"]
    if finding.score is not None:
        facts.append(f"score {finding.score:.2f}")
    if finding.object_id is not None:
        facts.append(f"object {finding.object_id}")
    crops = []
    for view in layout.VIEWS:
        if view in views:
            crops.append(
                image(
                    relative(layout.finding_image(finding.frame_id, index, view)),
                    f"{kind} {layout.VIEW_TITLES[view]}",
                ).markup
            )
        else:
            crops.append(f'<span class="missing">no {layout.VIEW_TITLES[view]} view</span>')
    return (
        f'<div class="card" id="finding-{index}">'
        f'<span class="kind {css_kind}">{text(kind)}</span>{where} · '
        f"{text(', '.join(facts))} · {text(finding.note)}"
        f"<div>{''.join(crops)}</div></div>"
    )


def gallery_page(
    entries: Sequence[tuple[Finding, int, Sequence[str]]], total: int, counts: Mapping[str, int]
) -> str:
    """``entries``: (finding, its index in its frame, its crop views), most severe first."""
    summary = ", ".join(f"{n} {kind}" for kind, n in counts.items()) or "none"
    shown = f"the {len(entries)} most severe of {total}" if len(entries) < total else f"all {total}"
    body = [
        f"<p>Findings: {text(summary)}. Shown: {shown}, most severe first (missed labels, "
        "false positives, class confusions, low-IoU matches, flickers, then every rescued, "
        "overridden and track-confirmed object; within a kind, the worst first).</p>",
        legend(),
        '<div class="gallery">',
        *(finding_card(f, k, v, frame_link=True) for f, k, v in entries),
        "</div>",
    ]
    return page(
        "Failure gallery", "\n".join(body), layout.STYLESHEET, [link(layout.INDEX, "index")]
    )


def legend() -> str:
    swatches = " ".join(
        f'<span class="swatch" style="background:{hex_colour(c)}"></span>{text(name)}'
        for name, c in CLASS_COLOURS.items()
        if name != "DontCare"
    )
    return (
        f"<p>Boxes: fused thick solid and LiDAR proposals dashed, both in the class colour "
        f"({swatches}); ground truth thin solid "
        f'<span class="swatch" style="background:{hex_colour(GROUND_TRUTH_COLOUR)}"></span>. '
        "Camera-view points are coloured by depth (near red, far blue); bird's-eye points "
        "inside a fused box take that object's cluster colour, and a white line joins each "
        "lifted camera centre (dot) to the LiDAR box it matched, labelled with the distance.</p>"
    )


def hex_colour(bgr: Colour) -> str:
    """A BGR colour as CSS ``#rrggbb``."""
    b, g, r = bgr
    return f"#{r:02x}{g:02x}{b:02x}"
