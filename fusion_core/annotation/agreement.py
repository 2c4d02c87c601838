"""How the evaluation sees one frame's labels against its ground truth, label by label.

The paper's metrics (``fusion-review eval``) count, per class and criterion, true and false
positives and missed objects. Correcting labels into the ground truth needs to know which label
is which: the ground-truth object each label is matched to under each criterion, or why it
counts neither way. :func:`agreement` asks the evaluation's own code for it (its overlaps, its
devkit rules, its greedy matching, the three criteria) and is the one place the annotation
package calls into ``fusion_core.evaluation``.

A label *agrees* with the ground truth when the evaluation counts it the same way under every
criterion: a true positive of the same object under each, or neither a true nor a false
positive under any (matched to an ignored object, lying in a DontCare region, or of a class or
place the evaluation leaves out). A frame whose labels all agree, and whose counted objects
each have a label that is their true positive, has precision, recall and F1 1 at every
criterion.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fusion_core.classes import class_is
from fusion_core.evaluation import CRITERIA, Criterion, frame_overlaps
from fusion_core.evaluation.matching import greedy_match
from fusion_core.evaluation.paper_metrics import HARD, in_camera_view
from fusion_core.evaluation.rules import MIN_OVERLAP, neighbour_of, too_hard
from fusion_core.geometry import iou_3d
from fusion_core.model import Boxes3D

#: how a criterion's pairs are ranked and which it allows, by its ``kind``, from (G, D) 3D IoU
#: and bird's-eye centre distance (m) and its (G, 1) thresholds
_AFFINITY = {
    "iou_3d": lambda iou, distance: iou,
    "center_distance": lambda iou, distance: -distance,
}
_ALLOWED = {
    "iou_3d": lambda iou, distance, limit: iou >= limit,
    "center_distance": lambda iou, distance, limit: distance <= limit,
}


@dataclass(frozen=True, slots=True, eq=False)
class Agreement:
    """One frame's labels as the evaluation counts them, under each of its K criteria.

    ``gt``: the G ground-truth objects the evaluation looks at (the evaluated classes and their
    neighbour classes, label-file order); ``labels``: the D labels, rect frame, with the 2D
    boxes they are evaluated with. ``target_class``: (G,) the class a label needs to be matched
    to each object ("" for an object outside the classes under review or the camera's view: a
    neighbour class's object, e.g. a Van, takes the class it neighbours, Car);
    ``counted``: (G,) bool, the objects that must be found (in view, within the hard limits).
    ``matched``: (K, D) the object each label is matched to, −1 for none; ``true_positive`` and
    ``false_positive``: (K, D) bool. ``allowed``: (K, G, D) bool, whether each criterion lets
    the pair match, class aside (the object's target class gives the threshold); ``distance``:
    (G, D) bird's-eye distances of their locations, rect (x, z), m.
    """

    criteria: tuple[Criterion, ...]
    gt: Boxes3D
    labels: Boxes3D
    target_class: np.ndarray
    counted: np.ndarray
    matched: np.ndarray
    true_positive: np.ndarray
    false_positive: np.ndarray
    allowed: np.ndarray
    distance: np.ndarray

    @property
    def agrees(self) -> np.ndarray:
        """(D,) bool: labels the evaluation counts the same way under every criterion (a true
        positive of one object, or neither a true nor a false positive)."""
        same_object = (self.matched == self.matched[:1]).all(axis=0)
        true_everywhere = self.true_positive.all(axis=0) & same_object
        neutral_everywhere = ~(self.true_positive | self.false_positive).any(axis=0)
        return true_everywhere | neutral_everywhere

    @property
    def found(self) -> np.ndarray:
        """(G,) bool: objects an agreeing label is the true positive of, under every criterion."""
        found = np.zeros(len(self.gt), bool)
        rows = self.matched[0, self.agrees & self.true_positive[0]]
        found[rows] = True
        return found

    @property
    def taken(self) -> np.ndarray:
        """(G,) bool: objects an agreeing label is matched to under some criterion."""
        taken = np.zeros(len(self.gt), bool)
        rows = self.matched[:, self.agrees]
        taken[rows[rows >= 0]] = True
        return taken

    @property
    def exact(self) -> bool:
        """Whether precision, recall and F1 are 1 at every criterion (every label agrees, every
        counted object is found)."""
        return bool(self.agrees.all() and (self.found | ~self.counted).all())

    def meets_every_criterion(self, gt_row: int, box7: np.ndarray) -> bool:
        """Whether a label of box ``box7`` (7,) rect ``[x, y, z, h, w, l, ry]`` and the target
        class would be allowed to match object ``gt_row`` under every criterion."""
        target = self.gt[[gt_row]]
        iou = iou_3d(target.array7, np.asarray(box7, np.float64)[None])
        distance = _bev_distances(target.location, np.asarray(box7)[None, :3])
        return bool(_allowed(self.criteria, iou, distance, self.target_class[[gt_row]]).all())


def agreement(
    frame_id: str,
    ground_truth: Boxes3D,
    labels: Boxes3D,
    classes: Sequence[str],
    criteria: Sequence[Criterion] = CRITERIA,
) -> Agreement:
    """How the evaluation counts ``labels`` against a frame's ``ground_truth`` (its label_2
    boxes, DontCare rows included) for ``classes``, under each of ``criteria``.

    As ``fusion-review eval`` counts them, for each class: the labels of the class and the
    objects of the class and its neighbour class, in the camera's view, matched one-to-one,
    greedily by descending ``labels.score`` (ties in label order: give labels as exported,
    score 1, for what ``eval`` makes of an exported label folder); counted objects within the
    hard limits first; an unmatched label in a DontCare region is no false positive.
    """
    criteria = tuple(criteria)
    frame = frame_overlaps(frame_id, ground_truth, labels)
    gt, det = frame.gt, frame.det
    gt_in_view, det_in_view = in_camera_view(gt), in_camera_view(det)
    target_class = np.full(len(gt), "", dtype=object)
    counted = np.zeros(len(gt), bool)
    for class_name in classes:
        of_class = class_is(gt.class_name, class_name)
        target_class[gt_in_view & (of_class | neighbour_of(gt.class_name, class_name))] = class_name
        counted |= gt_in_view & of_class & ~too_hard(gt, HARD)
    distance = _bev_distances(gt.location, det.location)
    allowed = _allowed(criteria, frame.iou_3d, distance, target_class)
    shape = (len(criteria), len(det))
    matched = np.full(shape, -1)
    true_positive, false_positive = np.zeros(shape, bool), np.zeros(shape, bool)
    for class_name in classes:
        gt_rows = np.flatnonzero(target_class == class_name)
        det_rows = np.flatnonzero(det_in_view & class_is(det.class_name, class_name))
        in_dontcare = frame.dontcare_fraction[det_rows] > MIN_OVERLAP[class_name]
        for k, criterion in enumerate(criteria):
            pairs = np.ix_(gt_rows, det_rows)
            affinity = _AFFINITY[criterion.kind](frame.iou_3d[pairs], distance[pairs]).T
            match = greedy_match(
                affinity, allowed[k][pairs].T, det.score[det_rows], counted[gt_rows]
            )
            hit = match >= 0
            objects = np.full(len(det_rows), -1)
            objects[hit] = gt_rows[match[hit]]
            matched[k, det_rows] = objects
            true_positive[k, det_rows[hit]] = counted[objects[hit]]
            false_positive[k, det_rows] = ~hit & ~in_dontcare
    return Agreement(
        criteria,
        gt,
        det,
        target_class,
        counted,
        matched,
        true_positive,
        false_positive,
        allowed,
        distance,
    )


def _allowed(
    criteria: Sequence[Criterion], iou: np.ndarray, distance: np.ndarray, target_class: np.ndarray
) -> np.ndarray:
    """(K, G, D) bool: each criterion's verdict on (G, D) pairs, with the thresholds of each
    object's target class (never for an object without one)."""
    verdicts = []
    for criterion in criteria:
        limit = np.array([criterion.threshold.get(name, np.nan) for name in target_class])
        with np.errstate(invalid="ignore"):
            verdicts.append(_ALLOWED[criterion.kind](iou, distance, limit[:, None]))
    return np.array(verdicts, bool).reshape(len(criteria), *iou.shape)


def _bev_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) bird's-eye distances, rect (x, z), between (N, 3) and (M, 3) locations."""
    return np.linalg.norm(a[:, None, [0, 2]] - b[None, :, [0, 2]], axis=-1)
