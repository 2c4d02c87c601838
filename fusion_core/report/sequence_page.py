"""The report's sequence page (``sequence.html``) of a run over a sequence, from its
``tracks.json`` (:class:`~fusion_core.runs.sequence_tracks.SequenceTracks`):

- a timeline: a row per track, a cell per frame of its life, filled in the colour of the rule
  that made its object there, a gap (a missed frame) outlined, a flicker marked;
- a bird's-eye plot of the world frame (velo of the drive's frame 0: x forward, drawn to the
  right; y left, drawn up): the ego path and every track's trajectory, its objects as dots in
  their rule's colour;
- per track, its provenance: frames, hits and misses, the rule of each frame (and what confirmed
  a ``track-confirmed`` object), its flickers, each frame linked to its object;
- the review progress per track (:mod:`.track_review`): tracks reviewed, corrections by
  operation, track operations beside frame operations;
- the temporal lint of the fused objects (a table, and a column of each track's provenance).

Both figures are inline SVG, so the page needs no image files.

:func:`tracks_section` is the index's link to it.
"""

from __future__ import annotations

import html
from collections import Counter
from collections.abc import Sequence

import numpy as np

from fusion_core.lint import FUSED, LintFinding, most_severe_first
from fusion_core.lint.temporal import TEMPORAL_RULES
from fusion_core.model import Rule
from fusion_core.render.style import RULE_COLOURS, class_colour
from fusion_core.report import layout
from fusion_core.report.html import Raw, link, page, table, text
from fusion_core.report.pages import hex_colour as _hex
from fusion_core.report.track_review import SequenceReview
from fusion_core.runs.sequence_tracks import SequenceTracks, TrackSummary
from fusion_core.tracking.temporal import FLICKER, TRACK_CONFIRMED

GAP_COLOUR = "#9a9a9a"
FLICKER_COLOUR = "#d62728"
EGO_COLOUR = "#222222"


def sequence_page(
    tracks: SequenceTracks,
    frame_ids: Sequence[str],
    lint: Sequence[LintFinding] = (),
    review: SequenceReview | None = None,
) -> str:
    """The page; ``frame_ids``: the frames the report has pages for (their links); ``lint``:
    the run's lint findings, of which the page shows the fused objects' temporal ones;
    ``review``: the review progress per track (none shown without)."""
    pages = {int(f): f for f in frame_ids}
    temporal = [
        f for f in most_severe_first(lint) if f.subject == FUSED and f.rule in TEMPORAL_RULES
    ]
    lint_of: dict[tuple[int, int], list[LintFinding]] = {}
    for f in temporal:
        lint_of.setdefault((int(f.frame_id), f.object_id), []).append(f)
    confirmed = sum(c.rule == TRACK_CONFIRMED for c in tracks.calls)
    flickers = [c for c in tracks.calls if c.rule == FLICKER]
    t = tracks.temporal
    rule = (
        f"window {t.window_s:g} s, at least {t.min_confirming} confirming kept boxes of fused "
        f"probability ≥ {t.confident_probability:g}"
        if t.enabled
        else "off"
    )
    body = [
        f"<p>Sequence {text(tracks.sequence)}, frames {tracks.frames[0]}–{tracks.frames[-1]}: "
        f"{len(tracks.tracks)} tracks, {confirmed} object{'' if confirmed == 1 else 's'} kept by "
        f"<code>{TRACK_CONFIRMED}</code>, {len(flickers)} <code>{FLICKER}</code> findings. "
        f"Temporal rule: {text(rule)}.</p>",
        _rule_legend(),
        "<h2>Timeline</h2>",
        "<p>A row per track, a cell per frame: filled in the colour of the rule that made the "
        "track's object there, outlined grey where the track had no object (a gap), ringed red "
        "where its object flickers (seen in this frame alone among frames without it). Click a "
        "row's name for its provenance, a cell for the frame.</p>",
        timeline_svg(tracks, pages),
        "<h2>Trajectories, bird's-eye, world frame</h2>",
        "<p>The world frame is the LiDAR frame of the drive's first frame (x forward, to the "
        "right here; y left, up here; metres), the ego motion removed: the ego path in black (a "
        "dot per frame, the first ringed), each track's objects as dots in their rule's colour "
        "on a line in its class colour, a flicker ringed red.</p>",
        trajectory_svg(tracks),
        "<h2>Flicker findings</h2>",
        "<p>A kept object whose track has no box in any other frame within the window. The "
        "rule reads the tracks of every candidate, kept or not, where the object stands alone; "
        "the decisions' tracks may still join it to boxes further away (its track here).</p>",
        table(
            ["frame", "object", "track", "other frames in the window, none with its box"],
            [
                (
                    _frame_link(pages, c.frame, c.object_id),
                    c.object_id,
                    _track_link(c.track_id),
                    ", ".join(str(f) for f in c.frames),
                )
                for c in flickers
            ],
        ),
        *([] if review is None else review_section(review)),
        "<h2>Temporal lint</h2>",
        "<p>What a track's objects over time say is wrong (<code>fusion-review lint</code>, "
        "docs/lint.md, <em>Temporal rules</em>): a rigid object's size changing, a heading "
        "flipped by π, a class flip, a gap, a speed or acceleration the class cannot reach, a "
        "static object's box drifting.</p>",
        table(
            ["frame", "object", "track", "severity", "rule", "what"],
            [
                (
                    _frame_link(pages, int(f.frame_id), f.object_id),
                    f.object_id,
                    _track_link(tracks.track_of(int(f.frame_id), f.object_id)),
                    f.severity.value,
                    f.rule.value,
                    f.message,
                )
                for f in temporal
            ],
        ),
        "<h2>Tracks</h2>",
        *(_provenance(tr, pages, tracks, lint_of) for tr in tracks.tracks),
    ]
    return page(
        f"Sequence {tracks.sequence}",
        "\n".join(body),
        layout.STYLESHEET,
        [link(layout.INDEX, "index"), link(layout.GALLERY, "gallery")],
    )


def review_section(review: SequenceReview) -> list[str]:
    """The review progress per track: tracks reviewed, each track's review states and
    corrections by operation, and the journal's track operations beside its frame operations."""

    def counts(counter) -> str:
        return ", ".join(f"{n} {name}" for name, n in sorted(counter.items())) or "none"

    rows = [
        (
            _track_link(t.track_id),
            t.class_name,
            t.frames,
            t.reviewed_frames,
            "yes" if t.reviewed else "no",
            counts(t.states),
            counts(t.corrections),
        )
        for t in review.tracks
    ]
    body = [
        "<h2>Review progress</h2>",
        f"<p>{review.reviewed_tracks} of {len(review.tracks)} tracks reviewed (every frame of "
        f"the track has its object reviewed). Journal entries: track operations "
        f"{text(counts(review.track_operations))}; frame operations "
        f"{text(counts(review.frame_operations))}; history gestures "
        f"{text(counts(review.gestures))}.</p>",
        table(["track", "class", "frames", "reviewed", "done", "states", "corrections"], rows),
    ]
    if review.unreadable:
        body.append(
            "<p>Review files not read: "
            + text("; ".join(f"{f}: {why}" for f, why in sorted(review.unreadable.items())))
            + "</p>"
        )
    return body


def _rule_legend() -> str:
    swatches = " ".join(
        f'<span class="swatch" style="background:{_hex(c)}"></span>{text(r.value)}'
        for r, c in RULE_COLOURS.items()
    )
    return (
        f"<p>Rules: {swatches}; gap "
        f'<span class="swatch" style="border:1px solid {GAP_COLOUR}"></span>; flicker '
        f'<span class="swatch" style="border:2px solid {FLICKER_COLOUR}"></span>.</p>'
    )


def timeline_svg(tracks: SequenceTracks, pages: dict[int, str]) -> str:
    """Tracks as bars over the frames (SVG)."""
    frames = list(tracks.frames)
    cell, row, left, top = max(14, min(28, 900 // max(len(frames), 1))), 16, 110, 22
    width = left + cell * len(frames) + 10
    height = top + row * len(tracks.tracks) + 10
    column = {f: k for k, f in enumerate(frames)}
    parts = [f'<svg class="timeline" width="{width}" height="{height}" role="img">']
    for f in frames:
        x = left + column[f] * cell
        if f % 5 == 0 or f == frames[0]:
            parts.append(
                f'<text x="{x + cell / 2}" y="14" font-size="11" text-anchor="middle">{f}</text>'
            )
            parts.append(f'<line x1="{x}" y1="17" x2="{x}" y2="{height - 8}" stroke="#e4e4e4"/>')
    for k, tr in enumerate(tracks.tracks):
        y = top + k * row
        label = html.escape(f"track {tr.track_id} {tr.class_name}")
        parts.append(
            f'<a href="#track-{tr.track_id}"><text x="4" y="{y + row - 4}" font-size="11">'
            f"{label}</text></a>"
        )
        for f in tr.missed:
            if f in column and tr.frames[0] < f < tr.frames[-1]:
                x = left + column[f] * cell
                parts.append(
                    f'<rect x="{x + 1}" y="{y + 2}" width="{cell - 2}" height="{row - 4}" '
                    f'fill="none" stroke="{GAP_COLOUR}" stroke-dasharray="2,2">'
                    f"<title>track {tr.track_id}: no object in frame {f}</title></rect>"
                )
        for f, rule, object_id in zip(tr.frames, tr.rules, tr.object_ids, strict=True):
            x = left + column[f] * cell
            title = html.escape(f"track {tr.track_id}, frame {f}: object {object_id}, {rule}")
            rect = (
                f'<rect x="{x + 1}" y="{y + 2}" width="{cell - 2}" height="{row - 4}" '
                f'fill="{_rule_hex(rule)}"><title>{title}</title></rect>'
            )
            href = _frame_href(pages, f, object_id)
            parts.append(f'<a href="{href}">{rect}</a>' if href else rect)
            if f in tr.flickers:
                parts.append(
                    f'<rect x="{x}" y="{y + 1}" width="{cell}" height="{row - 2}" fill="none" '
                    f'stroke="{FLICKER_COLOUR}" stroke-width="2"/>'
                )
    parts.append("</svg>")
    return "\n".join(parts)


def trajectory_svg(tracks: SequenceTracks, size: tuple[int, int] = (1100, 600)) -> str:
    """The ego path and the tracks' trajectories in the world frame, seen from above (SVG at
    most ``size`` pixels, one scale on both axes): forward (world x) to the right, left (world
    y) up."""
    points = [tracks.ego_xy, *(t.world_xy for t in tracks.tracks)]
    xy = np.concatenate([p for p in points if len(p)])
    low, high = xy.min(axis=0) - 5.0, xy.max(axis=0) + 5.0
    margin = 30
    span = high - low
    scale = min((size[0] - 2 * margin) / span[0], (size[1] - 2 * margin) / span[1])
    width, height = (int(np.ceil(v * scale)) + 2 * margin for v in span)

    def at(p: np.ndarray) -> tuple[float, float]:
        # screen x grows with world x, screen y downwards (world −y)
        return margin + (p[0] - low[0]) * scale, margin + (high[1] - p[1]) * scale

    parts = [f'<svg class="trajectories" width="{width}" height="{height}" role="img">']
    parts.append(f'<rect width="{width}" height="{height}" fill="#fafafa" stroke="#ccc"/>')
    parts += _grid(low, high, at, width, height)
    for tr in tracks.tracks:
        screen = [at(p) for p in tr.world_xy]
        colour = _hex(class_colour(tr.class_name))
        if len(screen) > 1:
            parts.append(
                f'<polyline points="{_points(screen)}" fill="none" stroke="{colour}" '
                'stroke-width="1.5"/>'
            )
        for (x, y), f, rule in zip(screen, tr.frames, tr.rules, strict=True):
            ring = f' stroke="{FLICKER_COLOUR}" stroke-width="2"' if f in tr.flickers else ""
            parts.append(
                f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3" fill="{_rule_hex(rule)}"{ring}>'
                f"<title>track {tr.track_id}, frame {f}, {html.escape(rule)}</title></circle>"
            )
        x, y = screen[-1]
        parts.append(
            f'<a href="#track-{tr.track_id}"><text x="{x + 5:.1f}" y="{y - 4:.1f}" '
            f'font-size="11">{tr.track_id}</text></a>'
        )
    ego = [at(p) for p in tracks.ego_xy]
    parts.append(
        f'<polyline points="{_points(ego)}" fill="none" stroke="{EGO_COLOUR}" stroke-width="2"/>'
    )
    parts += [f'<circle cx="{x:.1f}" cy="{y:.1f}" r="2" fill="{EGO_COLOUR}"/>' for x, y in ego]
    x, y = ego[0]
    parts.append(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="5" fill="none" stroke="{EGO_COLOUR}"/>')
    first = tracks.frames[0]
    parts.append(f'<text x="{x - 4:.1f}" y="{y + 16:.1f}" font-size="11">ego, frame {first}</text>')
    parts.append("</svg>")
    return "\n".join(parts)


def _grid(low, high, at, width: int, height: int) -> list[str]:
    """Grid lines every 10 m, labelled with world x (forward) and y (left)."""
    lines = []
    for gx in np.arange(np.ceil(low[0] / 10) * 10, high[0], 10):
        x, _ = at(np.array([gx, high[1]]))
        lines.append(f'<line x1="{x:.1f}" y1="0" x2="{x:.1f}" y2="{height}" stroke="#e4e4e4"/>')
        lines.append(
            f'<text x="{x + 2:.1f}" y="{height - 4}" font-size="10" fill="#888">x {gx:g} m</text>'
        )
    for gy in np.arange(np.ceil(low[1] / 10) * 10, high[1], 10):
        _, y = at(np.array([high[0], gy]))
        lines.append(f'<line x1="0" y1="{y:.1f}" x2="{width}" y2="{y:.1f}" stroke="#e4e4e4"/>')
        lines.append(f'<text x="3" y="{y - 2:.1f}" font-size="10" fill="#888">y {gy:g}</text>')
    return lines


def _provenance(
    tr: TrackSummary,
    pages: dict[int, str],
    tracks: SequenceTracks,
    lint_of: dict[tuple[int, int], list[LintFinding]],
) -> str:
    """One track's provenance: its frames with the rule of each, its gaps and flickers, the
    temporal lint of each frame's object."""
    confirmed = {
        c.frame: c.frames
        for c in tracks.calls
        if c.rule == TRACK_CONFIRMED and c.track_id == tr.track_id
    }
    rules = ", ".join(f"{n} {r}" for r, n in Counter(tr.rules).most_common())
    gaps = [f for f in tr.missed if tr.frames[0] < f < tr.frames[-1]]
    rows = []
    for f, rule, object_id in zip(tr.frames, tr.rules, tr.object_ids, strict=True):
        why = None
        if f in confirmed:
            why = "confirmed by frames " + ", ".join(str(g) for g in confirmed[f])
        if f in tr.flickers:
            why = "flicker: alone among frames without this track"
        flags = ", ".join(
            f"{x.rule.value} {x.severity.value}" for x in lint_of.get((f, object_id), ())
        )
        rows.append((_frame_link(pages, f, object_id), object_id, rule, why, flags or None))
    return "\n".join(
        [
            f'<h3 id="track-{tr.track_id}">Track {tr.track_id}: {text(tr.class_name)}</h3>',
            f"<p>Frames {tr.frames[0]}–{tr.frames[-1]}: {len(tr.frames)} hits, "
            f"{len(gaps)} gaps ({text(', '.join(str(g) for g in gaps) or 'none')}); "
            f"rules: {text(rules)}.</p>",
            table(["frame", "object", "rule", "why", "lint"], rows),
        ]
    )


def _frame_href(pages: dict[int, str], frame: int, object_id: int) -> str | None:
    frame_id = pages.get(frame)
    return None if frame_id is None else f"{layout.frame_page(frame_id)}#object-{object_id}"


def _frame_link(pages: dict[int, str], frame: int, object_id: int) -> Raw | int:
    href = _frame_href(pages, frame, object_id)
    return frame if href is None else link(href, frame)


def _track_link(track_id: int | None) -> Raw | None:
    return None if track_id is None else link(f"#track-{track_id}", track_id)


def _rule_hex(rule: str) -> str:
    try:
        return _hex(RULE_COLOURS[Rule(rule)])
    except (KeyError, ValueError):
        return "#777777"


def _points(screen: Sequence[tuple[float, float]]) -> str:
    return " ".join(f"{x:.1f},{y:.1f}" for x, y in screen)


def tracks_section(tracks: SequenceTracks) -> list[str]:
    """The index's tracks: how many, their flickers, and the link to the sequence page."""
    flickers = sum(c.rule == FLICKER for c in tracks.calls)
    return [
        "<h2>Tracks</h2>",
        f"<p>{len(tracks.tracks)} tracks over the sequence, {flickers} flicker findings: "
        f"{link(layout.SEQUENCE, 'the sequence page').markup} (timeline, trajectories, "
        "each track's provenance).</p>",
    ]
