"""The annotator's effort with track operations: the shortest track script found, then frame by
frame.

A sequence run's labels are paired with the ground truth's tracks (``label_02``) frame by frame
(3D IoU ≥ :data:`PAIR_IOU`, Hungarian), and the frame-by-frame script
(:func:`~fusion_core.annotation.effort.measure_effort`) read for what it corrects. The first
track script (:mod:`~fusion_core.annotation.tracks`):

* ``track_delete`` of each track the frame-by-frame script rejects in every frame;
* ``track_split`` where a track's labels pair with another object's track than before, and
  ``track_merge`` of the tracks that pair with one object's track into its first; a track that
  shares frames with that one is first split down to the frames from its first to its last
  pairing with the object (and left out where it still shares one);
* ``track_set_class`` where the track's class is not its object's;
* a ``track_add`` of one keyframe (the object's box) for each box the frame-by-frame script
  adds, joining the object's track (a new one where no label holds the object): the cost of
  ``add_box``, but the box carries its track.

Then, per track in id order, the alternatives that may do with fewer (:func:`_choices`): delete
it whole, or its wrong head or tail; interpolate over a run of boxes that miss, set its size to
its object's or fit it, or draw its span of boxes that miss again from keyframes
(:func:`_redrawn`); then each run of added boxes filled from the track's own boxes or one or
two keyframes. Each alternative is tried on a copy of the run, the frames it changes corrected
again frame by frame, and a choice's best alternative kept only where it lowers the total
(greedily: each choice is tried on the script the earlier ones left; track operations by their
:attr:`~fusion_core.annotation.tracks.TrackOperation.corrections`, then the frame-by-frame
corrections still needed). A box the corrections after it still add (one a track deleted held)
is drawn into its object's track instead (:func:`_joined_adds`). Beside it, the frame-by-frame
effort on the run as it stands. Each way ends with the box track ids its corrected copy still
lacks (:func:`id_assignments`), so that both export tracks with no ID switch; both counted in
corrections (every operation but ``accept``).
"""

from __future__ import annotations

import shutil
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from fusion_core.annotation.effort import (
    EFFORT_ANNOTATOR,
    KIND_OF,
    RunEffort,
    correct_frame,
    effort_steps,
    measure_effort,
    review_classes,
    total,
)
from fusion_core.annotation.inputs import load_inputs
from fusion_core.annotation.labels import Label
from fusion_core.annotation.operations import AddBox
from fusion_core.annotation.script import ScriptStep, apply_script
from fusion_core.annotation.session import labels_as_they_stand
from fusion_core.annotation.tracks import (
    Keyframe,
    TrackAdd,
    TrackAssign,
    TrackDelete,
    TrackFitSize,
    TrackInterpolate,
    TrackMerge,
    TrackOperation,
    TrackSetClass,
    TrackSetSize,
    TrackSplit,
)
from fusion_core.classes import DONTCARE, class_is
from fusion_core.errors import FusionReviewError, InputFileError
from fusion_core.geometry import iou_3d
from fusion_core.kitti import SequenceBoxes, read_frame_labels, read_tracking_file
from fusion_core.runs import RunFolder

#: the 3D IoU at which a label is taken for an object of a ground-truth track
PAIR_IOU = 0.5


@dataclass(frozen=True, slots=True)
class TrackEffort:
    """The track script, the frame-by-frame effort after it, and the frame-by-frame effort
    without it; ``corrected``: the run folder corrected by both (track ids and all).
    ``frame_by_frame_ids`` and ``track_ids``: the ``track_assign`` of single labels each way's
    corrected copy then takes for its tracks to be right (:func:`id_assignments`; the copies
    have them applied), counted in its corrections."""

    track_script: tuple[TrackOperation, ...]
    after: RunEffort
    frame_by_frame: RunEffort
    corrected: Path
    frame_by_frame_ids: tuple[TrackAssign, ...]
    track_ids: tuple[TrackAssign, ...]

    @property
    def track_corrections(self) -> int:
        """The track script's cost (a keyframe drawn is a correction)."""
        return sum(op.corrections for op in self.track_script)

    @property
    def frame_operations_after(self) -> int:
        """The corrections frame by frame after the track script."""
        return total(self.after.fused)["corrections"]

    @property
    def frame_by_frame_operations(self) -> int:
        """The corrections frame by frame without it."""
        return total(self.frame_by_frame.fused)["corrections"]

    @property
    def with_tracks(self) -> int:
        """Corrections: the track script's, the frame operations after it, the ids set."""
        return self.track_corrections + self.frame_operations_after + len(self.track_ids)

    @property
    def without_tracks(self) -> int:
        """Corrections frame by frame, then the ids set."""
        return self.frame_by_frame_operations + len(self.frame_by_frame_ids)

    def steps(self) -> list[ScriptStep]:
        """The whole correction as one corrections script: the track script, the frame
        operations after it, the box track ids; applied to the run, it leaves the labels of
        ``corrected``."""
        frame_steps = effort_steps(self.after.fused)
        operations = [
            *((None, op) for op in self.track_script),
            *((step.frame_id, step.operation) for step in frame_steps),
            *((None, op) for op in self.track_ids),
        ]
        return [ScriptStep(i, frame_id, op) for i, (frame_id, op) in enumerate(operations)]

    def to_dict(self) -> dict:
        """The effort JSON's ``tracks`` (docs/formats.md, "Effort JSON")."""
        return {
            "with_tracks": self.with_tracks,
            "frame_by_frame": self.without_tracks,
            "track_script": [op.to_dict() for op in self.track_script],
            "track_corrections": self.track_corrections,
            "frame_operations_after": self.frame_operations_after,
            "track_ids": [op.to_dict() for op in self.track_ids],
            "frame_by_frame_operations": self.frame_by_frame_operations,
            "frame_by_frame_ids": [op.to_dict() for op in self.frame_by_frame_ids],
        }


@dataclass
class _Drive:
    """What the frame-by-frame script corrects on a run, by track and by ground-truth track.

    ``frames_of``: track → its frame ids; ``pairs``: track → (frame id, ground-truth track);
    ``fixed``: track → frame id → the kinds of correction its label there gets; ``added``:
    ground-truth track → frame id → its box (7,) that ``add_box`` draws."""

    frame_ids: list[str]
    frames_of: dict[int, list[str]] = field(default_factory=lambda: defaultdict(list))
    pairs: dict[int, list[tuple[str, int]]] = field(default_factory=lambda: defaultdict(list))
    classes: dict[int, Counter] = field(default_factory=lambda: defaultdict(Counter))
    fixed: dict[int, dict[str, set[str]]] = field(default_factory=lambda: defaultdict(dict))
    added: dict[int, dict[str, np.ndarray]] = field(default_factory=lambda: defaultdict(dict))


def _drive(run_root: Path, ground_truth: SequenceBoxes, before: RunEffort) -> _Drive:
    drive = _Drive(RunFolder(run_root).frame_ids())
    operations = {frame.frame_id: frame.operations for frame in before.fused}
    for frame_id in drive.frame_ids:
        labels = [lb for lb in labels_as_they_stand(run_root, frame_id) if lb.exported]
        rows = _objects_of(ground_truth, frame_id)
        track_of = {lb.label_id: lb.track_id for lb in labels}
        for label in labels:
            if label.track_id is not None:
                drive.frames_of[label.track_id].append(frame_id)
                drive.classes[label.track_id][label.class_name] += 1
        for op in operations[frame_id]:
            kind = KIND_OF[op.name]
            if isinstance(op, AddBox) and rows.size:
                box7 = op.box7
                nearest = np.argmin(np.abs(ground_truth.boxes.array7[rows] - box7).sum(axis=1))
                drive.added[int(ground_truth.track_id[rows[nearest]])][frame_id] = box7
            elif kind != "accept" and track_of.get(getattr(op, "label_id", None)) is not None:
                kinds = drive.fixed[track_of[op.label_id]].setdefault(frame_id, set())
                kinds.add(kind)
        tracked = [lb for lb in labels if lb.track_id is not None]
        for label, gt in _paired(tracked, ground_truth, rows):
            drive.pairs[label.track_id].append((frame_id, gt))
    return drive


def _objects_of(ground_truth: SequenceBoxes, frame_id: str) -> np.ndarray:
    """The rows of ``ground_truth``'s objects in frame ``frame_id`` (DontCare regions left out)."""
    return np.flatnonzero(
        (ground_truth.frame_index == int(frame_id))
        & ~class_is(ground_truth.boxes.class_name, DONTCARE)
    )


def _paired(labels: list[Label], ground_truth: SequenceBoxes, rows: np.ndarray) -> list:
    """(label, object) for each of a frame's ``labels`` that pairs with one of its objects
    (``rows`` of ``ground_truth``) at 3D IoU ≥ :data:`PAIR_IOU`, one to one (Hungarian)."""
    if not labels or not rows.size:
        return []
    boxes = np.stack([lb.box.array7[0] for lb in labels])
    ious = iou_3d(boxes, ground_truth.boxes.array7[rows])
    return [
        (labels[i], int(ground_truth.track_id[rows[j]]))
        for i, j in zip(*linear_sum_assignment(-ious), strict=True)
        if ious[i, j] >= PAIR_IOU
    ]


def id_assignments(run_root: Path, ground_truth: SequenceBoxes) -> list[TrackAssign]:
    """The ``track_assign`` of single labels that give each object of ``ground_truth`` one
    track of its own: the run's exported labels paired with the objects frame by frame (3D IoU
    ≥ :data:`PAIR_IOU`, Hungarian); each object given the track holding most of its labels, no
    track given twice (Hungarian), or a new track where none is left; then every label of an
    object moved to its object's track (an object of one label and no track left as it is: its
    own track on export). In an order that applies: a label joins a track once the frame's
    label of that track has left it; where two labels of a frame would swap tracks, one goes
    to a new track first (one assignment more)."""
    paired: list[tuple[str, Label, int]] = []  # (frame id, label, object)
    holding: dict[str, dict[int, int]] = {}  # frame id → track → its exported label there
    frame_ids = RunFolder(run_root).frame_ids()
    for frame_id in frame_ids:
        labels = [lb for lb in labels_as_they_stand(run_root, frame_id) if lb.exported]
        holding[frame_id] = {lb.track_id: lb.label_id for lb in labels if lb.track_id is not None}
        rows = _objects_of(ground_truth, frame_id)
        paired += [(frame_id, lb, gt) for lb, gt in _paired(labels, ground_truth, rows)]
    objects = sorted({gt for _, _, gt in paired})
    tracks = sorted({lb.track_id for _, lb, _ in paired if lb.track_id is not None})
    counts = np.zeros((len(objects), len(tracks)))
    for _, label, gt in paired:
        if label.track_id is not None:
            counts[objects.index(gt), tracks.index(label.track_id)] += 1
    rows, cols = linear_sum_assignment(-counts)
    owner = {objects[i]: tracks[j] for i, j in zip(rows, cols, strict=True) if counts[i, j]}
    next_id = _free_track_id(run_root, frame_ids)
    moves: dict[str, list[tuple[int, int]]] = defaultdict(list)  # frame → (label, its track)
    for gt in objects:
        mine = [(f, lb) for f, lb, g in paired if g == gt]
        if gt not in owner:
            if len(mine) == 1 and mine[0][1].track_id is None:
                continue
            owner[gt], next_id = next_id, next_id + 1
        for frame_id, label in mine:
            if label.track_id != owner[gt]:
                moves[frame_id].append((label.label_id, owner[gt]))
    assignments = []
    for frame_id, pending in sorted(moves.items()):
        held = holding[frame_id]
        track_of = {label_id: t for t, label_id in held.items()}
        while pending:
            ready = [m for m in pending if m[1] not in held]
            label_id, target = (ready or pending)[0]
            if not ready:  # a swap: a new track first
                target, next_id = next_id, next_id + 1
            else:
                pending.remove((label_id, target))
            held.pop(track_of.get(label_id), None)
            held[target], track_of[label_id] = label_id, target
            assignments.append(TrackAssign(frame_id, label_id, target))
    return assignments


def track_script(drive: _Drive, ground_truth: SequenceBoxes) -> tuple[list, dict[int, int]]:
    """The first track script (module docstring) and the track each ground-truth track is
    held by after it."""
    gone = sorted(
        t
        for t, frames in drive.frames_of.items()
        if all("reject" in drive.fixed[t].get(f, ()) for f in frames)
    )
    script: list[TrackOperation] = [TrackDelete(t) for t in gone]
    next_id = max(drive.frames_of, default=-1) + 1
    pieces: dict[int, list[_Piece]] = defaultdict(list)  # gt track → its tracks' pieces, in order
    for track in sorted(set(drive.pairs) - set(gone)):
        pairs = sorted(drive.pairs[track])
        piece = _Piece(track, track, pairs[0][1], list(drive.frames_of[track]), [pairs[0][0]])
        for frame_id, other in pairs[1:]:
            if other == piece.gt:
                piece.paired.append(frame_id)
                continue
            script.append(TrackSplit(piece.track, frame_id))
            later = [f for f in piece.frames if f >= frame_id]
            piece.frames = [f for f in piece.frames if f < frame_id]
            pieces[piece.gt].append(piece)
            piece, next_id = _Piece(next_id, track, other, later, [frame_id]), next_id + 1
        pieces[piece.gt].append(piece)
    gt_class = _gt_classes(ground_truth)
    held_by = {}
    for gt, tracks in pieces.items():
        first = tracks[0]
        held_by[gt], taken = first.track, set(first.frames)
        for other in tracks[1:]:
            if taken & set(other.frames):  # cut off the frames it holds for no one
                head = [f for f in other.frames if f < other.paired[0]]
                tail = [f for f in other.frames if f > other.paired[-1]]
                if head:
                    script.append(TrackSplit(other.track, other.paired[0]))
                    other.track, next_id = next_id, next_id + 1
                if tail:
                    script.append(TrackSplit(other.track, tail[0]))
                    next_id += 1
                other.frames = [f for f in other.frames if f not in head and f not in tail]
            if not taken & set(other.frames):
                script.append(TrackMerge(other.track, first.track))
                taken |= set(other.frames)
        majority = drive.classes[first.source].most_common(1)[0][0]
        if majority != gt_class[gt]:
            script.append(TrackSetClass(first.track, gt_class[gt]))
    for gt, boxes in sorted(drive.added.items()):
        if gt not in held_by:
            held_by[gt], next_id = next_id, next_id + 1
        for frame_id, box7 in sorted(boxes.items()):
            script.append(_drawn(frame_id, frame_id, [(frame_id, box7)], held_by[gt], gt_class[gt]))
    return script, held_by


@dataclass
class _Piece:
    """A run of the frames (frame ids, in order) of the run's track ``source``, taken for
    ground-truth track ``gt`` and held by track ``track``: ``paired``, the frames where its
    label pairs with it."""

    track: int
    source: int
    gt: int
    frames: list[str]
    paired: list[str]


def _gt_classes(ground_truth: SequenceBoxes) -> dict[int, str]:
    """Ground-truth track → its class."""
    names = ground_truth.boxes.class_name
    return {int(t): str(c) for t, c in zip(ground_truth.track_id, names, strict=True)}


def _drawn(start, end, keyframes, track_id, class_name) -> TrackAdd:
    keys = tuple(Keyframe(f, tuple(float(v) for v in box)) for f, box in keyframes)
    return TrackAdd(start, end, keys, track_id, class_name)


@dataclass(frozen=True, slots=True)
class _Choice:
    """Alternatives for track ``track`` to the script's operations ``replaced``: each a list of
    operations put in their place (at the end of the script)."""

    track: int
    replaced: tuple[TrackOperation, ...]
    alternatives: tuple[tuple[TrackOperation, ...], ...]


def _choices(drive: _Drive, ground_truth: SequenceBoxes, held_by) -> Iterator[_Choice]:
    """The per-track alternatives to try (module docstring): the tracks' own, then the runs of
    added boxes."""
    object_of = {t: g for g, t in held_by.items()}
    for track, frames in sorted(drive.frames_of.items()):
        fixed = drive.fixed[track]
        rejected = ["reject" in fixed.get(f, ()) for f in frames]
        if len(fixed) < 2 or all(rejected):  # all: deleted by the first script
            continue
        options = [(TrackDelete(track),)]
        head, tail = rejected.index(False), rejected[::-1].index(False)
        if head >= 2:
            options.append((TrackDelete(track, None, frames[head - 1]),))
        if tail >= 2:
            options.append((TrackDelete(track, frames[-tail], None),))
        geometry = [f for f in frames if "geometry" in fixed.get(f, ())]
        if len(geometry) >= 2:
            options.append((TrackFitSize(track),))
            if track in object_of:
                rows = ground_truth.track_id == object_of[track]
                size = np.median(ground_truth.boxes.array7[rows][:, [5, 4, 3]], axis=0)  # l w h
                options.append((TrackSetSize(track, tuple(float(v) for v in size)),))
        for run in _runs(geometry, frames):
            at = frames.index(run[0]), frames.index(run[-1])
            if len(run) >= 2 and at[0] > 0 and at[1] + 1 < len(frames):
                options.append((TrackInterpolate(track, frames[at[0] - 1], frames[at[1] + 1]),))
        if len(geometry) >= 3 and track in object_of:
            options += _redrawn(track, frames, geometry, object_of[track], ground_truth)
        yield _Choice(track, (), tuple(options))
    class_of = _gt_classes(ground_truth)
    for gt, boxes in sorted(drive.added.items()):
        track = held_by[gt]
        for run in _runs(sorted(boxes), drive.frame_ids):
            if len(run) < 2:
                continue
            first, last = run[0], run[-1]
            singles = tuple(_drawn(f, f, [(f, boxes[f])], track, class_of[gt]) for f in run)
            options = [
                (_drawn(first, last, keys, track, class_of[gt]),)
                for keys in (
                    [(first, boxes[first])],
                    [(last, boxes[last])],
                    [(run[len(run) // 2], boxes[run[len(run) // 2]])],
                    [(first, boxes[first]), (last, boxes[last])],
                )
            ]
            if track in drive.frames_of:
                options.insert(0, (_drawn(first, last, [], track, class_of[gt]),))
            yield _Choice(track, singles, tuple(options))


#: frames between the keyframes of a span redrawn (half a second of a 10 Hz drive)
REDRAW_STEP = 5


def _redrawn(track, frames, geometry, gt, ground_truth) -> list[tuple[TrackOperation, ...]]:
    """The track's boxes from its first to its last box that misses, drawn again: the span's
    labels rejected, then filled from keyframes of the object's boxes (its first, last, both, or
    every :data:`REDRAW_STEP` frames with its last) and the track's boxes either side."""
    rows = np.flatnonzero(ground_truth.track_id == gt)
    box_of = {f"{ground_truth.frame_index[i]:06d}": ground_truth.boxes.array7[i] for i in rows}
    span = frames[frames.index(geometry[0]) : frames.index(geometry[-1]) + 1]
    drawn = [f for f in span if f in box_of]
    if len(drawn) < 2:
        return []
    every = sorted({*drawn[::REDRAW_STEP], drawn[-1]})
    keys = {(drawn[0],), (drawn[-1],), (drawn[0], drawn[-1]), tuple(every)}
    class_name = str(ground_truth.boxes.class_name[rows[0]])
    return [
        (
            TrackDelete(track, span[0], span[-1]),
            _drawn(span[0], span[-1], [(f, box_of[f]) for f in k], track, class_name),
        )
        for k in sorted(keys, key=len)
    ]


def _runs(frames: list[str], order: list[str]) -> list[list[str]]:
    """``frames`` in runs of neighbours in ``order``."""
    runs: list[list[str]] = []
    for frame_id in frames:
        if runs and order.index(frame_id) == order.index(runs[-1][-1]) + 1:
            runs[-1].append(frame_id)
        else:
            runs.append([frame_id])
    return runs


class _Trials:
    """Scripts tried on copies of the run (``work/N``): the cost of each, the frames whose
    labels it leaves otherwise than the best so far corrected again frame by frame."""

    def __init__(self, run_root: Path, labels_path: Path, work: Path, dataset_root):
        self.run_root, self.work, self.dataset_root = run_root, work, dataset_root
        self.ground_truth = {
            f: read_frame_labels(labels_path, f) for f in RunFolder(run_root).frame_ids()
        }
        config = load_inputs(run_root, next(iter(self.ground_truth)), dataset_root)[0].config
        self.classes = review_classes(config)
        self.where = {"annotator": EFFORT_ANNOTATOR, "dataset_root": dataset_root}
        self.tried = 0
        self.refusal = ""  # why the last script that failed did
        self.labels: dict[str, tuple] = {}  # the best's labels, per frame
        self.cost: dict[str, int] = {}  # the best's frame-by-frame corrections, per frame

    def run(self, script: list[TrackOperation]) -> tuple[int, dict, dict] | None:
        """(total corrections, labels, frame costs) after ``script``; None where it fails."""
        copy = self.work / str(self.tried)
        self.tried += 1
        shutil.copytree(self.run_root, copy, ignore=shutil.ignore_patterns("*.lock", "*.tmp"))
        try:
            _apply(copy, script, self.dataset_root)
        except InputFileError as error:  # an alternative that cannot be done here
            self.refusal = str(error)
            shutil.rmtree(copy)
            return None
        labels, cost = {}, dict(self.cost)
        for frame_id in self.ground_truth:
            labels[frame_id] = _signature(copy, frame_id)
            if self.labels.get(frame_id) != labels[frame_id]:
                truth = self.ground_truth[frame_id]
                corrected = correct_frame(copy, frame_id, truth, self.classes, **self.where)
                cost[frame_id] = corrected.corrections
        shutil.rmtree(copy)
        return sum(op.corrections for op in script) + sum(cost.values()), labels, cost

    def keep(self, result: tuple[int, dict, dict]) -> int:
        total_, self.labels, self.cost = result
        return total_


def _signature(run_root: Path, frame_id: str) -> tuple:
    return tuple(
        (lb.label_id, lb.state, lb.class_name, lb.track_id, tuple(lb.box.array7[0].round(6)))
        for lb in labels_as_they_stand(run_root, frame_id)
    )


def _apply(run_root: Path, script, dataset_root) -> None:
    if script:
        steps = [ScriptStep(i, None, op) for i, op in enumerate(script)]
        apply_script(run_root, steps, EFFORT_ANNOTATOR, dataset_root, script="track script")


def _corrected(run_root: Path, script, labels_dir: Path, work: Path, dataset_root) -> RunEffort:
    """The frame-by-frame effort on the run after ``script``: ``work/run``, the run's copy the
    script was applied to, and ``work/effort``, its corrected copies."""
    copy = work / "run"
    shutil.copytree(run_root, copy, ignore=shutil.ignore_patterns("*.lock", "*.tmp"))
    _apply(copy, script, dataset_root)
    return measure_effort(copy, labels_dir, work / "effort", dataset_root=dataset_root)


def _free_track_id(run_root: Path, frame_ids: list[str]) -> int:
    """A track id no label of the run's frames has, rejected ones included (a deleted track
    keeps its id), as :meth:`~fusion_core.annotation.tracks.SequenceView.next_track_id`."""
    ids = [
        lb.track_id
        for f in frame_ids
        for lb in labels_as_they_stand(run_root, f)
        if lb.track_id is not None
    ]
    return max(ids, default=-1) + 1


def _joined_adds(run_root: Path, ground_truth: SequenceBoxes, effort: RunEffort) -> list:
    """A ``track_add`` of one keyframe for each box ``effort`` adds to the run (one that a
    track deleted held), joining the track that pairs with its object most often (a new one
    where none does): the cost of ``add_box``, and the box carries its object's track."""
    drive = _drive(run_root, ground_truth, effort)
    holders: Counter = Counter()  # (object, track) → frames paired
    for track, pairs in drive.pairs.items():
        holders.update((gt, track) for _, gt in pairs)
    owner = {}
    for (gt, track), _ in holders.most_common()[::-1]:  # the most frames paired last, and kept
        owner[gt] = track
    next_id, class_of = _free_track_id(run_root, drive.frame_ids), _gt_classes(ground_truth)
    adds = []
    for gt, boxes in sorted(drive.added.items()):
        if gt not in owner:
            owner[gt], next_id = next_id, next_id + 1
        adds += [
            _drawn(f, f, [(f, box)], owner[gt], class_of[gt]) for f, box in sorted(boxes.items())
        ]
    return adds


def measure_track_effort(
    run_root: str | Path,
    labels_path: str | Path,
    work_dir: str | Path,
    dataset_root: str | Path | None = None,
) -> TrackEffort:
    """The effort on the run with and without track operations, against the tracking label
    file ``labels_path`` (``label_02/SSSS.txt``). ``work_dir`` (new) receives ``frames/`` (the
    frame-by-frame effort's copies), ``trials/`` (emptied as it goes) and ``tracks/``: ``run``
    (the run after the track script found) and ``effort`` (its corrected copies)."""
    run_root, work_dir = Path(run_root), Path(work_dir)
    if RunFolder(run_root).manifest().sequence is None:
        raise FusionReviewError(f"run_root: {run_root} is a run over object frames, no sequence")
    if not Path(labels_path).is_file():
        raise FusionReviewError(
            f"labels_path: {labels_path} is no tracking label file (label_02/SSSS.txt)"
        )
    ground_truth = read_tracking_file(labels_path)
    labels_dir = Path(labels_path)  # a tracking label file stands for a label_2 folder
    before = measure_effort(run_root, labels_dir, work_dir / "frames", dataset_root=dataset_root)
    drive = _drive(run_root, ground_truth, before)
    script, held_by = track_script(drive, ground_truth)
    trials = _Trials(run_root, labels_dir, work_dir / "trials", dataset_root)
    first = trials.run(script)
    if first is None:  # a drawn box that cannot join its track: the script without adds
        script = [op for op in script if not isinstance(op, TrackAdd)]
        first = trials.run(script)
    if first is None:
        raise FusionReviewError(f"{run_root}: the first track script fails: {trials.refusal}")
    best = trials.keep(first)
    for choice in _choices(drive, ground_truth, held_by):
        if TrackDelete(choice.track) in script:  # deleted whole by an earlier choice
            continue
        base = [op for op in script if op not in choice.replaced]
        tried = [(option, trials.run([*base, *option])) for option in choice.alternatives]
        tried = [(option, result) for option, result in tried if result is not None]
        if tried:
            option, result = min(tried, key=lambda t: t[1][0])
            if result[0] < best:
                script, best = [*base, *option], trials.keep(result)
    after = _corrected(run_root, script, labels_dir, work_dir / "tracks", dataset_root)
    joined = _joined_adds(work_dir / "tracks/run", ground_truth, after)
    if joined:  # boxes a track deleted left to add: drawn into their object's track instead
        shutil.rmtree(work_dir / "tracks")
        script = [*script, *joined]
        after = _corrected(run_root, script, labels_dir, work_dir / "tracks", dataset_root)
    ids = {}
    for path, corrected in (("frames/fused", "by frame"), ("tracks/effort/fused", "tracks")):
        assignments = id_assignments(work_dir / path, ground_truth)
        _apply(work_dir / path, assignments, dataset_root)
        ids[corrected] = tuple(assignments)
    return TrackEffort(
        tuple(script),
        after,
        before,
        work_dir / "tracks/effort/fused",
        ids["by frame"],
        ids["tracks"],
    )
