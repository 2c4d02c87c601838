"""The annotator's effort: the shortest corrections script that turns a run's labels into the
ground truth, applied through review sessions, and counted frame by frame.

Per frame, the labels as they stand (as ``fusion-review export`` writes them: 2D box from the
projection, every label score 1, in label order) are matched to the ground truth as ``eval``
matches them (:mod:`.agreement`). A label the evaluation counts the same way under every
criterion is right as it is: a true positive of one object under each, or neither true nor
false positive under any (matched to an ignored object — the neighbour class, e.g. a Van for
Car, or beyond KITTI's hard limits —, in a DontCare region, outside the camera's view, or of a
class outside those under review, which is left unreviewed). The other labels and the objects
no right label takes are paired at least cost (``scipy.optimize.linear_sum_assignment``),
within reach of some criterion:

* a label paired with an object: ``set_class`` where its class is not the object's (for an
  ignored neighbour-class object: the class it neighbours), and, where its box does not meet
  every criterion with the object, ``fit_to_points`` if the fit brings it there,
  else ``set_box`` to the object's box (either one *geometry* correction);
* a label paired with nothing: ``reject`` (a false positive);
* a counted object paired with nothing: ``add_box`` with its class and box (an ignored one
  needs no label).

The pairing takes the fewest corrections, then the most labels kept (fixing a label rather than
replacing it where both cost the same), then the nearest pairs. The script is applied in a
:class:`~.session.ReviewSession` (validated and journalled as every correction) and the
labels matched again; the few labels greedy matching still counts otherwise are set to their
object's box, at most :data:`MAX_ROUNDS` times. Accepting the right labels of the classes
under review ends it (``accept``, not a correction). The LiDAR-only baseline is measured the
same way on a run folder whose fused objects are the run's LiDAR boxes
(:func:`write_baseline_run`).
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment
from tqdm import tqdm

from fusion_core.annotation.agreement import Agreement, agreement
from fusion_core.annotation.inputs import load_inputs
from fusion_core.annotation.kitti_labels import LABEL_DECIMALS, complete_boxes
from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.annotation.operations import (
    Accept,
    AddBox,
    FitToPoints,
    Operation,
    Reject,
    SetBox,
    SetClass,
    geometry_fields,
)
from fusion_core.annotation.review_file import lock_path
from fusion_core.annotation.script import ScriptStep
from fusion_core.annotation.session import ReviewSession
from fusion_core.config import FusionConfig
from fusion_core.errors import (
    ConfigError,
    FileError,
    FrameLockedError,
    OperationError,
    OutputFileError,
)
from fusion_core.kitti import read_frame_labels
from fusion_core.model import KITTI_CLASSES, Boxes3D, FusedObject, FusionResult, Provenance, Rule
from fusion_core.runs import RunFolder
from fusion_core.runs.pool import map_frames

#: who the effort's corrections are journalled under, unless told otherwise
EFFORT_ANNOTATOR = "effort"
#: the kinds of correction counted, and the operation each is
KINDS = ("reject", "class", "geometry", "add", "accept")
KIND_OF = {
    Reject.name: "reject",
    SetClass.name: "class",
    SetBox.name: "geometry",
    FitToPoints.name: "geometry",
    AddBox.name: "add",
    Accept.name: "accept",
}
#: how often the labels are matched again and what still disagrees corrected
MAX_ROUNDS = 3
#: the run record's camera of a LiDAR-only baseline run folder
BASELINE_CAMERA = "none (LiDAR-only baseline)"

# Pairing costs, in order of weight: a correction, then a label kept, then a metre of distance
# (a frame holds far fewer than 1000 labels, and pairs are a few metres apart at most).
_CORRECTION = 1000.0
_KEPT = 1.0
_PER_METRE = 0.01
_INFEASIBLE = 1e9


@dataclass(frozen=True, slots=True)
class FrameEffort:
    """What one frame's labels cost to turn into its ground truth.

    ``labels``: the labels exported before; ``objects``: the counted ground-truth objects;
    ``operations``: the script, in the order applied; ``exact``: whether the labels after it
    have precision, recall and F1 1 at every criterion.
    """

    frame_id: str
    labels: int
    objects: int
    operations: tuple[Operation, ...]
    exact: bool

    def count(self, kind: str) -> int:
        """How many operations of one of :data:`KINDS`."""
        return sum(KIND_OF[operation.name] == kind for operation in self.operations)

    @property
    def fitted(self) -> int:
        """Geometry corrections made by ``fit_to_points`` (one click, no drawing)."""
        return sum(operation.name == FitToPoints.name for operation in self.operations)

    @property
    def corrections(self) -> int:
        """Every operation but ``accept``."""
        return len(self.operations) - self.count("accept")

    def to_dict(self) -> dict:
        return {
            "labels": self.labels,
            "objects": self.objects,
            **{kind: self.count(kind) for kind in KINDS},
            "fitted": self.fitted,
            "corrections": self.corrections,
            "exact": self.exact,
        }


@dataclass(frozen=True, slots=True)
class RunEffort:
    """The effort on every frame of a run, for its LiDAR-only baseline and its fused output."""

    classes: tuple[str, ...]
    baseline: tuple[FrameEffort, ...]
    fused: tuple[FrameEffort, ...]

    def to_dict(self) -> dict:
        """The effort JSON (docs/formats.md, "Effort JSON")."""
        return {
            "classes": list(self.classes),
            **{side: _side_dict(frames) for side, frames in self.sides().items()},
        }

    def sides(self) -> dict[str, tuple[FrameEffort, ...]]:
        return {"baseline": self.baseline, "fused": self.fused}


def total(frames: Sequence[FrameEffort]) -> dict:
    """The counts of :meth:`FrameEffort.to_dict` summed over frames; ``exact``: all are."""
    counts = [frame.to_dict() for frame in frames]
    keys = ("labels", "objects", *KINDS, "fitted", "corrections")
    summed = {key: sum(count[key] for count in counts) for key in keys}
    return {**summed, "exact": all(frame.exact for frame in frames)}


def _side_dict(frames: Sequence[FrameEffort]) -> dict:
    return {"frames": {f.frame_id: f.to_dict() for f in frames}, "total": total(frames)}


def effort_steps(frames: Sequence[FrameEffort]) -> list[ScriptStep]:
    """The frames' operations as the steps of one corrections script."""
    operations = [(frame.frame_id, op) for frame in frames for op in frame.operations]
    return [ScriptStep(i, frame_id, op) for i, (frame_id, op) in enumerate(operations)]


def review_classes(config: FusionConfig, requested: Sequence[str] | None = None) -> tuple[str, ...]:
    """The classes the effort is measured on: ``requested`` (default: the evaluated classes the
    run fuses); :class:`ConfigError` for one that is not evaluated or that the run does not fuse
    (no label can be given it)."""
    fused = config.decisions.classes
    if requested is None:
        return tuple(name for name in KITTI_CLASSES if name in fused)
    for name in requested:
        if name not in KITTI_CLASSES:
            raise ConfigError(f"class {name!r}: expected one of {', '.join(KITTI_CLASSES)}")
        if name not in fused:
            raise ConfigError(
                f"class {name!r}: the run does not fuse it, so no label can be given it "
                f"(decisions.classes: {', '.join(fused)})"
            )
    return tuple(requested)


# --- one frame ------------------------------------------------------------------------------


def correct_frame(
    run_root: str | Path,
    frame_id: str,
    ground_truth: Boxes3D,
    classes: Sequence[str],
    annotator: str = EFFORT_ANNOTATOR,
    dataset_root: str | Path | None = None,
) -> FrameEffort:
    """Correct one frame's review in the run folder ``run_root`` into ``ground_truth`` (its
    label_2 boxes, DontCare rows included) for ``classes``, and save it; what it took.

    The frame's review is changed in place: give it a copy of the user's run folder.
    """
    with ReviewSession.open(run_root, frame_id, annotator, dataset_root, autosave=False) as session:
        if session.read_only:
            raise FrameLockedError(
                f"{lock_path(session.path)}: held by {session.holder.describe()}"
            )
        seen = _agreement(session, ground_truth, classes)
        before = len(seen.labels)
        operations: list[Operation] = []
        for round_ in range(MAX_ROUNDS):
            if seen.exact:
                break
            for operation in _corrections(session, seen, exact_geometry=round_ > 0):
                session.apply(operation)
                operations.append(operation)
            seen = _agreement(session, ground_truth, classes)
        for label, agrees in zip(_exported(session), seen.agrees, strict=True):
            if agrees and label.state is ReviewState.UNREVIEWED and label.class_name in classes:
                operations.append(Accept(label.label_id))
                session.apply(operations[-1])
        if operations:
            session.save()
    return FrameEffort(frame_id, before, int(seen.counted.sum()), tuple(operations), seen.exact)


def _exported(session: ReviewSession) -> list[Label]:
    return [label for label in session.labels if label.exported]


def _agreement(session: ReviewSession, ground_truth: Boxes3D, classes) -> Agreement:
    """How ``eval`` counts the session's labels as ``export`` writes them (score 1 each)."""
    inputs = session.inputs
    boxes = complete_boxes(session.labels, inputs.frame, inputs.camera)
    boxes = replace(boxes, score=np.ones(len(boxes)))
    return agreement(session.frame_id, ground_truth, boxes, classes)


def _corrections(session: ReviewSession, seen: Agreement, exact_geometry: bool) -> list[Operation]:
    """The operations that make the labels that disagree agree, and add the missed objects.

    ``exact_geometry``: set a paired label's box to its object's even where it meets every
    criterion already (for the labels greedy matching still gives another object)."""
    labels = _exported(session)
    wrong = np.flatnonzero(~seen.agrees)
    free = np.flatnonzero((seen.target_class != "") & ~seen.taken)
    pairs = _cheapest_pairs(seen, wrong, free)
    operations: list[Operation] = []
    for row in wrong:
        label, gt_row = labels[row], pairs.get(int(row))
        if gt_row is None:
            operations.append(Reject(label.label_id))
            continue
        target = str(seen.target_class[gt_row])
        if label.class_name != target:
            operations.append(SetClass(label.label_id, target))
        geometry = _geometry(session, seen, label, gt_row, exact_geometry)
        if geometry is not None:
            operations.append(geometry)
    for gt_row in free:
        if seen.counted[gt_row] and gt_row not in pairs.values():
            class_name = str(seen.target_class[gt_row])
            operations.append(AddBox(class_name, **geometry_fields(seen.gt.array7[gt_row])))
    return operations


def _geometry(
    session: ReviewSession, seen: Agreement, label: Label, gt_row: int, exact: bool
) -> Operation | None:
    """The geometry correction that makes ``label`` meet every criterion with object
    ``gt_row``: none when it does already (unless ``exact``), fit to points when that reaches
    it, else its box set to the object's."""
    box7 = np.round(label.box.array7[0], LABEL_DECIMALS)
    set_box = SetBox(label.label_id, **geometry_fields(seen.gt.array7[gt_row]))
    if exact:
        return None if np.array_equal(box7, seen.gt.array7[gt_row]) else set_box
    if seen.meets_every_criterion(gt_row, box7):
        return None
    fit = FitToPoints(label.label_id)
    try:
        fitted = fit.apply(session.review, session.inputs).label(label.label_id).box.array7[0]
    except OperationError:  # refinement leaves the box as it is
        fitted = None
    if fitted is not None and seen.meets_every_criterion(gt_row, np.round(fitted, LABEL_DECIMALS)):
        return fit
    return set_box


def _cheapest_pairs(seen: Agreement, wrong: np.ndarray, free: np.ndarray) -> dict[int, int]:
    """label row → object row: the pairing of the disagreeing labels ``wrong`` with the
    objects ``free`` (those no agreeing label takes) of least cost.

    A pair costs its corrections (class, geometry) less a bonus for the label kept, plus its
    distance; a label left unpaired is rejected (one correction), a counted object left unpaired
    is added (one), an ignored one costs nothing. Only pairs some criterion could match (class
    aside) are candidates.
    """
    n, m = len(wrong), len(free)
    if not n or not m:
        return {}
    allowed = seen.allowed[:, free][:, :, wrong]  # (K, m, n)
    reachable, meets = allowed.any(axis=0).T, allowed.all(axis=0).T  # (n, m)
    class_fix = seen.labels.class_name[wrong][:, None] != seen.target_class[free][None, :]
    corrections = class_fix.astype(np.float64) + ~meets
    distance = seen.distance[np.ix_(free, wrong)].T
    cost = np.full((n + m, m + n), _INFEASIBLE)
    cost[:n, :m] = np.where(
        reachable, _CORRECTION * corrections - _KEPT + _PER_METRE * distance, _INFEASIBLE
    )
    cost[:n, m:][np.diag_indices(n)] = _CORRECTION  # reject the label
    cost[n:, :m][np.diag_indices(m)] = np.where(seen.counted[free], _CORRECTION, 0.0)  # add it
    cost[n:, m:] = 0.0
    rows, columns = linear_sum_assignment(cost)
    return {
        int(wrong[r]): int(free[c]) for r, c in zip(rows, columns, strict=True) if r < n and c < m
    }


# --- a run --------------------------------------------------------------------------------


def write_baseline_run(run_root: str | Path, out: str | Path) -> Path:
    """Write ``out``: a run folder whose fused objects are the LiDAR boxes of the run folder
    ``run_root`` (its ``baseline/`` files), every one as it is, each a ``rescued`` object; no
    camera detections. Its review is the labelling of the LiDAR stream alone."""
    run, baseline_run = RunFolder(run_root), RunFolder.create(out)
    for frame_id in run.frame_ids():
        boxes = run.exported_boxes(frame_id, "baseline")
        objects = tuple(
            FusedObject(
                i,
                boxes[i],
                Provenance(
                    Rule.RESCUED,
                    float(boxes.score[i]),
                    lidar_index=i,
                    lidar_score=float(boxes.score[i]),
                    detail="LiDAR-only baseline: the LiDAR stream's box as it is",
                ),
            )
            for i in range(len(boxes))
        )
        baseline_run.write_fusion(FusionResult(frame_id, objects, ()), boxes)
    baseline_run.write_manifest(replace(run.manifest(), camera=BASELINE_CAMERA))
    return Path(out)


def measure_effort(
    run_root: str | Path,
    labels_dir: str | Path,
    work_dir: str | Path,
    classes: Sequence[str] | None = None,
    annotator: str = EFFORT_ANNOTATOR,
    dataset_root: str | Path | None = None,
    workers: int = 1,
    progress: bool = False,
) -> RunEffort:
    """The effort on every frame of the run folder ``run_root`` against the label_2 files
    ``labels_dir/NNNNNN.txt``, for its LiDAR-only baseline and its fused output.

    The run itself is only read. ``work_dir`` (new or empty) receives the corrected copies, run
    folders with every frame's review: ``fused/`` (the run, its reviews included, as it stood)
    and ``baseline/`` (:func:`write_baseline_run`). ``classes``: see :func:`review_classes`.
    """
    run_root, labels_dir, work_dir = Path(run_root), Path(labels_dir), Path(work_dir)
    frame_ids = RunFolder(run_root).frame_ids()
    if work_dir.exists() and any(work_dir.iterdir()):
        raise OutputFileError(work_dir, "not empty: the corrected copies need a new folder")
    roots = {"baseline": work_dir / "baseline", "fused": work_dir / "fused"}
    try:
        shutil.copytree(run_root, roots["fused"], ignore=shutil.ignore_patterns("*.lock", "*.tmp"))
    except OSError as error:
        raise OutputFileError(roots["fused"], f"cannot copy the run there ({error})") from None
    write_baseline_run(run_root, roots["baseline"])
    try:
        config = load_inputs(roots["fused"], frame_ids[0], dataset_root)[0].config
        classes = review_classes(config, classes)
        plan = _EffortPlan(labels_dir, tuple(classes), annotator, dataset_root)
        jobs = [(side, root, frame_id) for side, root in roots.items() for frame_id in frame_ids]
        efforts: dict[str, list[FrameEffort]] = {side: [] for side in roots}
        done = map_frames(plan, jobs, workers, fail_fast=True, frame_id=lambda job: job[2])
        for side, effort in tqdm(
            done, total=len(jobs), unit="frame", desc="effort", disable=not progress
        ):
            efforts[side].append(effort)
    except FileError as error:
        raise _in_run(error, roots["fused"], run_root) from None
    return RunEffort(classes, tuple(efforts["baseline"]), tuple(efforts["fused"]))


def _in_run(error: FileError, copy: Path, run_root: Path) -> FileError:
    """``error`` about a file of the run's ``copy`` told of the run's own file (the copy is the
    work folder's, maybe temporary: the user fixes the run)."""
    if not error.path.is_relative_to(copy):
        return error
    return type(error)(run_root / error.path.relative_to(copy), error.problem, error.line)


@dataclass(frozen=True, slots=True)
class _EffortPlan:
    """The effort of one (side, run folder, frame id) job, in any process of the pool."""

    labels_dir: Path
    classes: tuple[str, ...]
    annotator: str
    dataset_root: str | Path | None

    def start(self):
        return self.correct

    def correct(self, job: tuple[str, Path, str]) -> tuple[str, FrameEffort]:
        side, root, frame_id = job
        ground_truth = read_frame_labels(self.labels_dir, frame_id)
        effort = correct_frame(
            root, frame_id, ground_truth, self.classes, self.annotator, self.dataset_root
        )
        return side, effort
