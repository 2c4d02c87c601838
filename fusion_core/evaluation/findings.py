"""What a reviewer should look at in one frame: failures against ground truth, every object
that only one stream saw (rescued, overridden), and on a sequence every object kept because its
track confirmed it (track-confirmed) or seen alone among frames without its track (flicker).

The fused boxes are associated one-to-one with the labels, class-agnostic, greedily by score
(:func:`~fusion_core.evaluation.matching.greedy_match`): a pair may associate when their
bird's-eye footprints overlap or their centres are within :data:`ASSOCIATION_DISTANCE_M`. Then

* a counted label (an evaluated class within KITTI's hard limits, in view) left alone is *missed*;
* a fused box left alone, and not in a DontCare region, is a *false positive*;
* a pair of different classes (KITTI's neighbours, Van for Car, excepted) is a *class confusion*;
* a pair of the same class with 3D IoU under KITTI's threshold (0.7 / 0.5 / 0.5) is *low IoU*.

Severity orders them for review (the report's failure gallery, the reviewer's list): the kind's
rank (in that order, then flicker, rescued, overridden, track-confirmed) plus a badness in
[0, 1): nearer for misses, more confident for false positives and confusions, lower IoU, and
less confident for flickers and for rescued, overridden and track-confirmed objects.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from fusion_core.classes import DONTCARE, class_in, class_is
from fusion_core.evaluation.matching import greedy_match
from fusion_core.evaluation.paper_metrics import HARD, in_camera_view
from fusion_core.evaluation.rules import (
    EVALUATED_CLASSES,
    MIN_OVERLAP,
    dontcare_fraction,
    neighbour_of,
    too_hard,
)
from fusion_core.geometry import bev_iou, iou_3d
from fusion_core.model import Boxes3D, FusionResult, Rule

ASSOCIATION_DISTANCE_M = 2.0
MAX_RANGE_M = 80.0  # misses nearer than this rank by distance


class Kind(StrEnum):
    MISSED = "missed"
    FALSE_POSITIVE = "false positive"
    CONFUSION = "class confusion"
    LOW_IOU = "low IoU"
    FLICKER = "flicker"
    RESCUED = "rescued"
    OVERRIDDEN = "overridden"
    TRACK_CONFIRMED = "track-confirmed"


KIND_RANK = {kind: rank for rank, kind in enumerate(reversed(Kind))}
#: the finding of an object its frame's rule alone made, by rule (matched: none)
_ONE_FRAME_KIND = {Rule.RESCUED: Kind.RESCUED, Rule.TRACK_CONFIRMED: Kind.TRACK_CONFIRMED}


@dataclass(frozen=True, slots=True)
class Finding:
    """One object to review. ``box``: the length-1 :class:`Boxes3D` shown, rect frame (the
    label for a miss, else the fused box); ``object_id``: the fused object's id, None for a
    miss; ``range_m``: bird's-eye distance from the camera; ``iou``: 3D IoU with the associated
    label, None if none."""

    frame_id: str
    kind: Kind
    severity: float
    box: Boxes3D
    range_m: float
    note: str
    score: float | None = None
    iou: float | None = None
    object_id: int | None = None

    @property
    def class_name(self) -> str:
        return str(self.box.class_name[0])


def bev_range_m(boxes: Boxes3D) -> np.ndarray:
    """(N,) bird's-eye distance of each box's location from the camera: hypot(rect x, rect z)."""
    return np.hypot(boxes.location[:, 0], boxes.location[:, 2])


def frame_findings(
    result: FusionResult,
    labels: Boxes3D | None,
    flickers: Mapping[int, Sequence[int]] | None = None,
) -> list[Finding]:
    """The frame's findings (unsorted); without ``labels`` only the objects' own (rescued,
    overridden, track-confirmed, flicker). ``flickers``: object id → the other frames within
    the temporal window, none with its track's box (a sequence run's ``flicker`` calls)."""
    fused = result.boxes()
    findings: list[Finding] = []
    outcome: dict[int, str] = {}
    if labels is not None:
        ids = [obj.object_id for obj in result.objects]
        findings, outcome = _against_labels(result.frame_id, fused, ids, labels)
    against = {row: outcome.get(row, "no label to compare with") for row in range(len(fused))}
    for row, obj in enumerate(result.objects):
        frames = (flickers or {}).get(obj.object_id)
        if frames is not None:
            seen = ", ".join(str(f) for f in frames)
            note = f"seen alone: its track has no box in frames {seen}; {against[row]}"
            findings.append(
                _finding(
                    result.frame_id,
                    Kind.FLICKER,
                    1 - obj.score,
                    fused,
                    row,
                    note,
                    object_id=obj.object_id,
                )
            )
        if obj.provenance is None or obj.provenance.rule is Rule.MATCHED:
            continue  # a box a reviewer drew is no decision of fusion's
        rule = obj.provenance.rule
        kind = _ONE_FRAME_KIND.get(rule, Kind.OVERRIDDEN)
        note = f"{rule.value}; " + against[row]
        findings.append(
            _finding(
                result.frame_id, kind, 1 - obj.score, fused, row, note, object_id=obj.object_id
            )
        )
    return findings


def _against_labels(
    frame_id: str, fused: Boxes3D, object_ids: list[int], labels: Boxes3D
) -> tuple[list[Finding], dict[int, str]]:
    """The failures of the fused (N, 7) rect boxes against the labels, and for each fused row
    in the camera's view what it is against them (``outcome``, for the rescued / overridden
    notes)."""
    names = labels.class_name
    regions = labels.box2d[class_is(names, DONTCARE)]
    gt = labels[~class_is(names, DONTCARE) & in_camera_view(labels)]
    counted = class_in(gt.class_name, EVALUATED_CLASSES) & ~too_hard(gt, HARD)
    det_rows = np.flatnonzero(in_camera_view(fused))
    det = fused[det_rows]
    overlap_bev = bev_iou(det.array7, gt.array7)  # (D, G)
    overlap_3d = iou_3d(det.array7, gt.array7)
    distance = np.linalg.norm(det.location[:, None, [0, 2]] - gt.location[None, :, [0, 2]], axis=-1)
    allowed = (overlap_bev > 0) | (distance <= ASSOCIATION_DISTANCE_M)
    match = greedy_match(overlap_bev - 1e-3 * distance, allowed, det.score, counted)
    in_dontcare = dontcare_fraction(det.box2d, regions) > 0.5
    findings = []
    outcome: dict[int, str] = {}  # fused row -> what it is against the labels
    for d, g in enumerate(match):
        row, det_class = int(det_rows[d]), str(det.class_name[d])
        if g < 0:
            outcome[row] = "no label here"
            if not in_dontcare[d]:
                findings.append(
                    _finding(
                        frame_id,
                        Kind.FALSE_POSITIVE,
                        det.score[d],
                        fused,
                        row,
                        "no label here",
                        object_id=object_ids[row],
                    )
                )
            continue
        gt_class, iou = str(gt.class_name[g]), float(overlap_3d[d, g])
        same = gt_class == det_class or bool(neighbour_of(np.array([gt_class]), det_class)[0])
        threshold = MIN_OVERLAP.get(det_class)
        if not same:
            outcome[row] = f"labelled {gt_class}"
            findings.append(
                _finding(
                    frame_id,
                    Kind.CONFUSION,
                    det.score[d],
                    fused,
                    row,
                    f"{det_class} on a labelled {gt_class}",
                    iou=iou,
                    object_id=object_ids[row],
                )
            )
        elif threshold is not None and iou < threshold:
            outcome[row] = f"3D IoU {iou:.2f} with its label"
            findings.append(
                _finding(
                    frame_id,
                    Kind.LOW_IOU,
                    1 - iou / threshold,
                    fused,
                    row,
                    f"3D IoU {iou:.2f} < {threshold:.2f}",
                    iou=iou,
                    object_id=object_ids[row],
                )
            )
        else:
            outcome[row] = f"true positive, 3D IoU {iou:.2f}"
    taken = set(int(g) for g in match if g >= 0)
    gt_range_m = bev_range_m(gt)
    for g in np.flatnonzero(counted):
        if int(g) in taken:
            continue
        range_m = float(gt_range_m[g])
        note = f"occlusion {int(gt.occluded[g])}, truncation {float(gt.truncated[g]):.2f}"
        findings.append(
            _finding(
                frame_id, Kind.MISSED, 1 - range_m / MAX_RANGE_M, gt, int(g), note, with_score=False
            )
        )
    return findings, outcome


def _finding(
    frame_id: str,
    kind: Kind,
    badness: float,
    boxes: Boxes3D,
    row: int,
    note: str,
    *,
    iou: float | None = None,
    object_id: int | None = None,
    with_score: bool = True,
) -> Finding:
    """The finding of kind ``kind`` about ``boxes[row]``, ``badness`` in [0, 1)."""
    return Finding(
        frame_id=frame_id,
        kind=kind,
        severity=KIND_RANK[kind] + float(np.clip(badness, 0.0, 0.999)),
        box=boxes[row],
        range_m=float(bev_range_m(boxes)[row]),
        note=note,
        score=float(boxes.score[row]) if with_score else None,
        iou=iou,
        object_id=object_id,
    )
