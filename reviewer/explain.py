"""The decision panel's text: why a label, a dropped candidate or a finding is what it is, in
words, from the fusion's provenance and the run's config (Qt-free).

Each explanation is a list of :class:`Section` (a heading and its lines); the panel lays them out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.annotation.labels import Label
from fusion_core.evaluation.findings import Finding
from fusion_core.model import Boxes3D, Candidate, Provenance, Rule
from reviewer.frame_source import FAILURE_KINDS, LoadedFrame

RULE_WHY = {
    Rule.MATCHED: "both streams saw it: the camera object's lifted centre lies within "
    "match_distance_m of the LiDAR box; the box is the LiDAR's, the score combines both",
    Rule.RESCUED: "only the LiDAR saw it, and its score is high enough to keep a LiDAR-only box",
    Rule.OVERRIDE_CLUSTER: "only the camera saw it, confidently: its box was fitted to the "
    "LiDAR cluster lifted from its mask",
    Rule.OVERRIDE_PRIOR: "only the camera saw it, confidently, with too little LiDAR support "
    "for a cluster: its box comes from the camera and the class size prior",
    Rule.TRACK_CONFIRMED: "its frame alone dropped it, but confident boxes of its track in "
    "neighbouring frames confirm it (the frames are in its provenance)",
}


@dataclass(frozen=True, slots=True)
class Section:
    heading: str
    lines: tuple[str, ...]


def explain_label(frame: LoadedFrame, label: Label) -> list[Section]:
    """Why ``label`` of ``frame`` exists and what became of it: camera detection, LiDAR box,
    match distance against the threshold, rule, refinement, its box now, its findings."""
    row = next(r for r in frame.rows if r.object_id == label.label_id)
    title = (
        f"Object {label.label_id}: {label.class_name}, score {row.score:.2f}, {row.rule} "
        f"(review: {row.state})"
    )
    sections = [Section(title, ())]
    p = label.provenance
    if p is None:
        sections.append(Section("Origin", ("drawn by hand: no fusion provenance",)))
    else:
        sections += [
            Section("Camera detection", _camera_lines(frame, p)),
            Section("LiDAR box", _lidar_lines(frame, p)),
            Section("Match", (_match_line(frame, p),)),
            Section(f"Rule: {p.rule.value}", _rule_lines(frame, p)),
            Section("Refinement", _refinement_lines(p)),
        ]
    box_lines = (
        *_box_lines(label.box),
        f"{row.points_in_box} scan points inside the box",
    )
    sections.append(Section("Box now", box_lines))
    findings = [f for f in frame.findings if f.object_id == label.label_id]
    if findings:
        sections.append(Section("Findings", tuple(_finding_line(f) for f in findings)))
    if row.lint:
        sections.append(Section("Lint (the box as it stands)", row.lint_lines))
    return sections


def explain_candidate(frame: LoadedFrame, candidate: Candidate) -> list[Section]:
    """Why fusion dropped ``candidate``, with the input it was."""
    title = (
        f"Dropped {candidate.stream} candidate #{candidate.index}: {candidate.class_name}, "
        f"score {candidate.score:.2f}"
    )
    if candidate.stream == "lidar":
        lines = _box_lines(frame.data.proposals[candidate.index])
    else:
        lines = _detection_lines(frame, candidate.index)
    return [
        Section(title, ()),
        Section("Why it was dropped", (candidate.reason,)),
        Section("The input", lines),
    ]


def explain_finding(finding: Finding) -> list[Section]:
    """What a finding says; for a missed label, the label."""
    title = f"{finding.kind.value.capitalize()}: {finding.class_name}, {finding.range_m:.1f} m away"
    lines = [finding.note]
    if finding.iou is not None:
        lines.append(f"3D IoU with its label {finding.iou:.2f}")
    if finding.object_id is None:
        lines += ["no fused object was associated with this label", *_box_lines(finding.box)]
    return [Section(title, tuple(lines))]


def _finding_line(finding: Finding) -> str:
    """A failure's kind and note; a rescued or overridden object's note (it starts with the
    rule) says how it fares against the labels."""
    if finding.kind in FAILURE_KINDS:
        return f"{finding.kind.value}: {finding.note}"
    return finding.note


def _camera_lines(frame: LoadedFrame, p: Provenance) -> tuple[str, ...]:
    if p.camera_index is None:
        return ("none: the camera stream did not see it",)
    lines = [f"#{p.camera_index}: {p.camera_class}, score {p.camera_score:.2f}"]
    lines += _detection_lines(frame, p.camera_index)[1:]
    if p.lifted_center is not None:
        x, y, z = p.lifted_center
        lines.append(
            f"{p.lifted_points} LiDAR points inside its mask; lifted centre "
            f"({x:.2f}, {y:.2f}, {z:.2f}) m (camera frame)"
        )
    else:
        lines.append(f"{p.lifted_points} LiDAR points inside its mask: no lifted centre")
    return tuple(lines)


def _detection_lines(frame: LoadedFrame, index: int) -> tuple[str, ...]:
    detections = frame.data.detections
    if detections is None or index >= len(detections):
        return (f"#{index}", "the run kept no camera detections (no camera/ file)")
    x1, y1, x2, y2 = detections.xyxy[index]
    lines = [
        f"#{index}: {detections.class_name[index]} (detector class "
        f"{detections.source_class[index]}), score {detections.score[index]:.2f}",
        f"2D box ({x1:.0f}, {y1:.0f})–({x2:.0f}, {y2:.0f}) px",
    ]
    if detections.mask is not None:
        lines.append(f"mask of {int(detections.mask[index].sum())} px")
    return tuple(lines)


def _lidar_lines(frame: LoadedFrame, p: Provenance) -> tuple[str, ...]:
    if p.lidar_index is None:
        return ("none: the LiDAR stream had no box for it",)
    proposals = frame.data.proposals
    lines = [f"#{p.lidar_index}: score {p.lidar_score:.2f}"]
    if p.lidar_index < len(proposals):
        lines += _box_lines(proposals[p.lidar_index])
    return tuple(lines)


def _match_line(frame: LoadedFrame, p: Provenance) -> str:
    threshold = frame.config.matching.match_distance_m
    if p.match_distance_m is not None:
        return (
            f"centre distance {p.match_distance_m:.2f} m ≤ match_distance_m {threshold:.2f} m: "
            f"matched ({threshold - p.match_distance_m:.2f} m to spare)"
        )
    if p.rule is Rule.RESCUED:
        return f"no lifted camera object within match_distance_m {threshold:.2f} m"
    return f"no compatible LiDAR box within match_distance_m {threshold:.2f} m"


def _rule_lines(frame: LoadedFrame, p: Provenance) -> tuple[str, ...]:
    lines = [RULE_WHY[p.rule]]
    if p.rule is Rule.MATCHED and p.camera_score is not None and p.lidar_score is not None:
        rule = frame.config.decisions.score_rule
        lines.append(
            f"score_rule {rule}: camera {p.camera_score:.2f}, LiDAR {p.lidar_score:.2f} "
            f"→ {p.fused_score:.2f}"
        )
    if p.detail:
        lines.append(p.detail)
    return tuple(lines)


def _refinement_lines(p: Provenance) -> tuple[str, ...]:
    r = p.refinement
    if r is None:
        return ("not refined",)
    lines = []
    if r.points_in:
        lines.append(f"{r.points_kept} of the {r.points_in} points in the enlarged box kept")
    if r.applied:
        lines.append(
            f"yaw changed {np.degrees(r.yaw_change_rad):+.1f}°, centre moved "
            f"{r.center_shift_m:.2f} m"
        )
    else:
        lines.append("the box was left as it was")
    return (*lines, r.reason)


def _box_lines(box: Boxes3D) -> tuple[str, ...]:
    """A length-1 box's centre, size and heading, camera frame."""
    x, y, z = box.center[0]
    h, w, length = box.dimensions[0]
    return (
        f"{box.class_name[0]} centred at ({x:.2f}, {y:.2f}, {z:.2f}) m (camera frame), "
        f"{np.hypot(x, z):.1f} m away",
        f"l × w × h {length:.2f} × {w:.2f} × {h:.2f} m, "
        f"rotation_y {np.degrees(box.rotation_y[0]):.1f}°",
    )
