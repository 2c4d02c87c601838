"""The official KITTI object detection AP: 2D, BEV, 3D and AOS at easy / moderate / hard.

Follows the KITTI devkit as its python port computes it (the evaluator OpenPCDet and most
papers use):

1. per class and difficulty, ground truth and detections are flagged counted / ignored by the
   rules of :mod:`fusion_core.evaluation.rules` (detections shorter than the minimum height are
   ignored; other classes take no part);
2. a first matching pass (each ground truth, in file order, takes the highest-scoring free
   detection overlapping it by more than the class's minimum overlap) gives the scores of the
   true positives; up to 41 score thresholds are picked from them at recall steps of 1/40;
3. at each threshold the detections scoring at least it are matched again, each ground truth
   now taking the free counted detection of largest overlap (an ignored one only when no counted
   one overlaps); unmatched counted detections are false positives, except, for the 2D metric,
   those inside a DontCare region;
4. precision (and, for the 2D metric, the orientation similarity (1 + cos Δα) / 2 summed over the
   true positives, divided by tp + fp) is made non-increasing; AP is its mean over 11 recall
   points (indices 0, 4, .., 40) or 40 (indices 1 .. 40), in percent.

The matching is vectorised over frames and thresholds at once: only frames where a ground
truth overlaps a detection take part in the greedy passes, one ground-truth slot at a time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fusion_core.classes import class_is
from fusion_core.evaluation.overlaps import FrameOverlaps
from fusion_core.evaluation.results import AveragePrecision, ByDifficulty, ClassAP, KittiAP
from fusion_core.evaluation.rules import (
    DIFFICULTIES,
    EVALUATED_CLASSES,
    MIN_HEIGHT_PX,
    MIN_OVERLAP,
    box_height_px,
    neighbour_of,
    too_hard,
)
from fusion_core.model import Boxes3D

METRICS = ("2d", "bev", "3d")
N_SAMPLE_POINTS = 41
UNKNOWN_ALPHA = -10.0


def kitti_ap(
    frames: Sequence[FrameOverlaps], classes: Sequence[str] = EVALUATED_CLASSES
) -> KittiAP:
    """The AP of each of ``classes``, percent, in that order.

    AOS is None when the detections carry no observation angle (alpha −10 or NaN, checked on the
    first detection as the devkit does). A class without counted ground truth at a difficulty
    gets AP 0 there.
    """
    with_aos = _detections_have_alpha(frames)
    per_class = []
    for class_name in classes:
        table = _ClassTable.build(frames, class_name)
        ap_2d, aos = _metric_ap(table, "2d", with_aos)
        ap_bev, _ = _metric_ap(table, "bev", False)
        ap_3d, _ = _metric_ap(table, "3d", False)
        per_class.append(ClassAP(class_name, ap_2d, ap_bev, ap_3d, aos))
    return KittiAP(tuple(per_class))


def _metric_ap(
    table: _ClassTable, metric: str, with_aos: bool
) -> tuple[AveragePrecision, AveragePrecision | None]:
    """The class's AP under ``metric`` "2d", "bev" or "3d", and its AOS if ``with_aos``."""
    precision, orientation = np.zeros((2, len(DIFFICULTIES), N_SAMPLE_POINTS))
    layout = _CandidateLayout.build(table, metric)
    for difficulty in range(len(DIFFICULTIES)):
        precision[difficulty], orientation[difficulty] = _precision_curve(
            table, layout, metric, difficulty, with_aos
        )
    return _average(precision), (_average(orientation) if with_aos else None)


def _average(curves: np.ndarray) -> AveragePrecision:
    """(3, 41) interpolated curves (easy, moderate, hard) -> their AP in percent."""
    r11 = curves[:, 0::4].sum(axis=1) / 11 * 100
    r40 = curves[:, 1:].sum(axis=1) / 40 * 100
    return AveragePrecision(
        ByDifficulty(*(float(v) for v in r11)), ByDifficulty(*(float(v) for v in r40))
    )


def _detections_have_alpha(frames: Sequence[FrameOverlaps]) -> bool:
    for frame in frames:
        if len(frame.det):
            alpha = frame.det.alpha[0]
            return bool(np.isfinite(alpha) and alpha != UNKNOWN_ALPHA)
    return False


@dataclass(frozen=True, slots=True, eq=False)
class _ClassTable:
    """One class's ground truth (the class and its neighbour) and all detections over all frames.

    Rows are frame-major, file order within a frame. ``pairs[metric]``: (gt row, det row,
    overlap) of every pair whose overlap exceeds the class's minimum overlap.
    """

    class_name: str
    gt: Boxes3D
    gt_frame: np.ndarray
    gt_is_class: np.ndarray
    det: Boxes3D
    det_is_class: np.ndarray
    det_frame: np.ndarray
    det_dontcare: np.ndarray
    pairs: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]

    @classmethod
    def build(cls, frames: Sequence[FrameOverlaps], class_name: str) -> _ClassTable:
        min_overlap = MIN_OVERLAP[class_name]
        gts, dets, gt_frame, det_frame, dontcare = [], [], [], [], []
        pairs = {metric: ([], [], []) for metric in METRICS}
        gt_offset = det_offset = 0
        for index, frame in enumerate(frames):
            names = frame.gt.class_name
            gt_rows = np.flatnonzero(class_is(names, class_name) | neighbour_of(names, class_name))
            gts.append(frame.gt[gt_rows])
            dets.append(frame.det)
            gt_frame.append(np.full(len(gt_rows), index))
            det_frame.append(np.full(len(frame.det), index))
            dontcare.append(frame.dontcare_fraction > min_overlap)
            if len(gt_rows) and len(frame.det):
                for metric, (pair_gt, pair_det, pair_overlap) in pairs.items():
                    overlap = frame.overlap(metric)[gt_rows]
                    g, d = np.nonzero(overlap > min_overlap)
                    pair_gt.append(g + gt_offset)
                    pair_det.append(d + det_offset)
                    pair_overlap.append(overlap[g, d])
            gt_offset += len(gt_rows)
            det_offset += len(frame.det)
        gt = Boxes3D.concatenate(gts)
        det = Boxes3D.concatenate(dets)
        return cls(
            class_name=class_name,
            gt=gt,
            gt_frame=_joined(gt_frame, int),
            gt_is_class=class_is(gt.class_name, class_name),
            det=det,
            det_is_class=class_is(det.class_name, class_name),
            det_frame=_joined(det_frame, int),
            det_dontcare=_joined(dontcare, bool),
            pairs={
                metric: (_joined(g, int), _joined(d, int), _joined(v, float))
                for metric, (g, d, v) in pairs.items()
            },
        )

    def ignored_gt(self, difficulty: int) -> np.ndarray:
        """(G,) int: 0 counted, 1 ignored (a neighbour, or beyond the difficulty's limits)."""
        return np.where(self.gt_is_class & ~too_hard(self.gt, difficulty), 0, 1)

    def ignored_det(self, difficulty: int) -> np.ndarray:
        """(D,) int: 1 for detections (of any class) shorter than the difficulty's minimum
        height, else 0 for the class's, −1 (no part) for other classes'."""
        short = np.abs(box_height_px(self.det.box2d)) < MIN_HEIGHT_PX[difficulty]
        return np.where(short, 1, np.where(self.det_is_class, 0, -1))


@dataclass(frozen=True, slots=True, eq=False)
class _CandidateLayout:
    """The frames where some ground truth overlaps some detection, as padded arrays.

    R rows (frames, most candidate ground truths first), Gp ground-truth slots and Dp detection
    slots per row, holding only the objects that take part in a candidate pair (file order kept).
    ``gt_index`` (R, Gp) / ``det_index`` (R, Dp): table rows, −1 in padding. ``overlap``
    (R, Gp, Dp) and ``candidate`` (R, Gp, Dp) bool. ``rows_per_slot[i]``: how many leading rows
    have a ground truth in slot i.
    """

    gt_index: np.ndarray
    det_index: np.ndarray
    overlap: np.ndarray
    candidate: np.ndarray
    rows_per_slot: np.ndarray

    @classmethod
    def build(cls, table: _ClassTable, metric: str) -> _CandidateLayout:
        pair_gt, pair_det, pair_overlap = table.pairs[metric]
        gts, gt_of_pair = np.unique(pair_gt, return_inverse=True)
        dets, det_of_pair = np.unique(pair_det, return_inverse=True)
        frames, gt_row = np.unique(table.gt_frame[gts], return_inverse=True)
        det_row = np.searchsorted(frames, table.det_frame[dets])
        gt_slot = _rank_within_groups(gt_row)
        det_slot = _rank_within_groups(det_row)
        gts_per_row = np.bincount(gt_row, minlength=len(frames))
        order = np.argsort(-gts_per_row, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        n_gt_slots = int(gts_per_row.max(initial=0))
        n_det_slots = int(np.bincount(det_row, minlength=len(frames)).max(initial=0))
        gt_index = np.full((len(frames), n_gt_slots), -1)
        gt_index[rank[gt_row], gt_slot] = gts
        det_index = np.full((len(frames), n_det_slots), -1)
        det_index[rank[det_row], det_slot] = dets
        overlap = np.zeros((len(frames), n_gt_slots, n_det_slots))
        candidate = np.zeros(overlap.shape, bool)
        where = (rank[gt_row[gt_of_pair]], gt_slot[gt_of_pair], det_slot[det_of_pair])
        overlap[where] = pair_overlap
        candidate[where] = True
        sorted_counts = gts_per_row[order]
        rows_per_slot = np.array([(sorted_counts > i).sum() for i in range(n_gt_slots)], int)
        return cls(gt_index, det_index, overlap, candidate, rows_per_slot)


def _joined(parts: list[np.ndarray], dtype) -> np.ndarray:
    """The parts concatenated (an empty array of ``dtype`` when there are none)."""
    return np.concatenate([np.zeros(0, dtype), *parts])


def _rank_within_groups(group: np.ndarray) -> np.ndarray:
    """(N,) position of each element within its run of equal values of the sorted ``group``."""
    first = np.searchsorted(group, group, side="left")
    return np.arange(len(group)) - first


def _padded(values: np.ndarray, index: np.ndarray, fill) -> np.ndarray:
    """``values[index]`` with ``fill`` where ``index`` is −1."""
    out = np.full(index.shape, fill, dtype=np.result_type(values, type(fill)))
    out[index >= 0] = values[index[index >= 0]]
    return out


@dataclass(frozen=True, slots=True)
class _Matching:
    """Outcome of one greedy pass at T score thresholds.

    ``tp``, ``fn`` (T,) counts over the candidate frames; ``assigned`` (T, R, Dp) detections
    taken by a ground truth; ``tp_scores`` the true positives' scores (first pass only);
    ``similarity`` (T,) summed (1 + cos Δα) / 2 of the true positives.
    """

    tp: np.ndarray
    fn: np.ndarray
    assigned: np.ndarray
    tp_scores: np.ndarray
    similarity: np.ndarray


def _greedy(
    layout: _CandidateLayout,
    ignored_gt: np.ndarray,
    ignored_det: np.ndarray,
    score: np.ndarray,
    gt_alpha: np.ndarray,
    det_alpha: np.ndarray,
    thresholds: np.ndarray | None,
) -> _Matching:
    """Match ground-truth slots in order; the padded inputs are (R, Gp) and (R, Dp).

    ``thresholds`` None: the first pass (no score cut, each ground truth takes its highest-scoring
    candidate). Otherwise a (T,) array: detections scoring below a threshold take no part, and a
    ground truth takes its largest-overlap counted candidate, else its first ignored one.
    """
    first_pass = thresholds is None
    cuts = np.array([-np.inf]) if first_pass else thresholds
    n_rows, n_det_slots = ignored_det.shape
    eligible = score[None] >= cuts[:, None, None]  # (T, R, Dp)
    assigned = np.zeros((len(cuts), n_rows, n_det_slots), bool)
    tp = np.zeros(len(cuts), int)
    fn = np.zeros(len(cuts), int)
    similarity = np.zeros(len(cuts))
    tp_scores = []
    for slot, n in enumerate(layout.rows_per_slot):
        det_ignored = ignored_det[:n]
        candidate = (
            layout.candidate[None, :n, slot]
            & (det_ignored != -1)
            & eligible[:, :n]
            & ~assigned[:, :n]
        )
        if first_pass:
            choice = np.where(candidate, score[None, :n], -np.inf).argmax(axis=-1)
        else:
            counted = candidate & (det_ignored == 0)
            best_counted = np.where(counted, layout.overlap[None, :n, slot], -np.inf).argmax(
                axis=-1
            )
            first_ignored = (candidate & (det_ignored == 1)).argmax(axis=-1)
            choice = np.where(counted.any(axis=-1), best_counted, first_ignored)
        found = candidate.any(axis=-1)  # (T, n)
        gt_counted = ignored_gt[:n, slot] == 0  # (n,)
        rows = np.arange(n)
        is_tp = found & gt_counted & (det_ignored[rows, choice] == 0)
        tp += is_tp.sum(axis=-1)
        fn += (~found & gt_counted).sum(axis=-1)
        t_found, r_found = np.nonzero(found)
        assigned[t_found, r_found, choice[t_found, r_found]] = True
        t_tp, r_tp = np.nonzero(is_tp)
        chosen = choice[t_tp, r_tp]
        delta = gt_alpha[r_tp, slot] - det_alpha[r_tp, chosen]
        np.add.at(similarity, t_tp, (1.0 + np.cos(delta)) / 2.0)
        if first_pass:
            tp_scores.append(score[r_tp, chosen])
    return _Matching(tp, fn, assigned, _joined(tp_scores, float), similarity)


def _precision_curve(
    table: _ClassTable, layout: _CandidateLayout, metric: str, difficulty: int, with_aos: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(41,) interpolated precision and orientation-similarity curves of one difficulty."""
    ignored_gt = table.ignored_gt(difficulty)
    ignored_det = table.ignored_det(difficulty)
    score = table.det.score
    padded = dict(
        ignored_gt=_padded(ignored_gt, layout.gt_index, -1),
        ignored_det=_padded(ignored_det, layout.det_index, -1),
        score=_padded(score, layout.det_index, -np.inf),
        gt_alpha=_padded(table.gt.alpha, layout.gt_index, 0.0),
        det_alpha=_padded(table.det.alpha, layout.det_index, 0.0),
    )
    n_counted_gt = int((ignored_gt == 0).sum())
    first = _greedy(layout, **padded, thresholds=None)
    thresholds = score_thresholds(first.tp_scores, n_counted_gt)
    precision = np.zeros(N_SAMPLE_POINTS)
    orientation = np.zeros(N_SAMPLE_POINTS)
    if len(thresholds) == 0:
        return precision, orientation
    match = _greedy(layout, **padded, thresholds=thresholds)
    # False positives: counted detections above the threshold, not taken by a ground truth and
    # (2D metric only) not inside a DontCare region.
    may_be_fp = ignored_det == 0
    if metric == "2d":
        may_be_fp &= ~table.det_dontcare
    fp_scores = np.sort(score[may_be_fp])
    above = len(fp_scores) - np.searchsorted(fp_scores, thresholds, side="left")
    may_be_fp_padded = _padded(may_be_fp, layout.det_index, False)
    taken = (match.assigned & may_be_fp_padded[None]).sum(axis=(1, 2))
    fp = above - taken
    tp = match.tp
    detected = tp + fp
    precision[: len(thresholds)] = _ratio(tp, detected)
    orientation[: len(thresholds)] = _ratio(match.similarity, detected) if with_aos else 0.0
    return _non_increasing(precision), _non_increasing(orientation)


def _ratio(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    return np.divide(numerator, denominator, out=np.zeros(len(denominator)), where=denominator > 0)


def _non_increasing(curve: np.ndarray) -> np.ndarray:
    """Each value replaced by the maximum of it and all that follow."""
    return np.maximum.accumulate(curve[::-1])[::-1]


def score_thresholds(tp_scores: np.ndarray, n_counted_gt: int) -> np.ndarray:
    """The devkit's score thresholds: walking the true-positive scores from the highest, keep a
    score each time the recall it reaches is at least as close to the next 1/40 step as the
    following score's would be (and always the last score). (K,) descending, K ≤ 41.
    """
    scores = np.sort(np.asarray(tp_scores, np.float64))[::-1]
    n = len(scores)
    if n == 0 or n_counted_gt == 0:
        return np.zeros(0)
    index = np.arange(n)
    left = (index + 1) / n_counted_gt
    right = np.where(index < n - 1, (index + 2) / n_counted_gt, left)
    kept = []
    current = 0.0
    start = 0
    while start < n:
        keep = ~((right[start:] - current) < (current - left[start:])) | (index[start:] == n - 1)
        chosen = start + int(keep.argmax())
        kept.append(scores[chosen])
        current += 1 / (N_SAMPLE_POINTS - 1.0)
        start = chosen + 1
    return np.array(kept)
