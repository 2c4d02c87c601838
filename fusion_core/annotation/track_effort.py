"""The annotator's effort with track operations: a track script, then frame by frame.

A sequence run's labels are paired with the ground truth's tracks (``label_02``) frame by frame
(3D IoU ≥ :data:`PAIR_IOU`, Hungarian). From the pairs, a track script
(:mod:`~fusion_core.annotation.tracks`), in this order:

* ``track_delete`` for each track the frame-by-frame script rejects in every frame;
* ``track_split`` where a track's labels pair with another object's track than before;
* ``track_merge`` of the tracks that pair with one object's track (none sharing a frame);
* ``track_set_class`` where the track's class is not its object's;
* ``track_interpolate`` over each gap of the merged track inside the object's frames, each kept
  only where it lowers the corrections still needed after it (an interpolated box that misses
  its object needs a geometry correction still: nothing saved).

The script is applied to a copy of the run; :func:`~fusion_core.annotation.effort.
measure_effort` then finds the frame-by-frame corrections still needed. Beside it, the
frame-by-frame effort on the run as it stands. Both are counted in corrections (every operation
but ``accept``).
"""

from __future__ import annotations

import shutil
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from fusion_core.annotation.effort import RunEffort, measure_effort, total
from fusion_core.annotation.operations import Reject
from fusion_core.annotation.script import ScriptStep, apply_script
from fusion_core.annotation.session import labels_as_they_stand
from fusion_core.annotation.tracks import (
    TrackDelete,
    TrackInterpolate,
    TrackMerge,
    TrackOperation,
    TrackSetClass,
    TrackSplit,
)
from fusion_core.classes import DONTCARE, class_is
from fusion_core.geometry import iou_3d
from fusion_core.kitti import SequenceBoxes, read_tracking_file
from fusion_core.runs import RunFolder

#: the 3D IoU at which a label is taken for an object of a ground-truth track
PAIR_IOU = 0.5


@dataclass(frozen=True, slots=True)
class TrackEffort:
    """The track script, the frame-by-frame effort after it, and the frame-by-frame effort
    without it; ``corrected``: the run folder corrected by both (track ids and all)."""

    track_script: tuple[TrackOperation, ...]
    after: RunEffort
    frame_by_frame: RunEffort
    corrected: Path

    @property
    def with_tracks(self) -> int:
        return len(self.track_script) + total(self.after.fused)["corrections"]

    @property
    def without_tracks(self) -> int:
        return total(self.frame_by_frame.fused)["corrections"]


def track_script(
    run_root: str | Path, ground_truth: SequenceBoxes, rejected: set[tuple[str, int]]
) -> list[TrackOperation]:
    """The track operations (module docstring) from the run's labels as they stand;
    ``rejected``: the (frame id, label id) the frame-by-frame script rejects."""
    folder = RunFolder(run_root)
    frame_ids = folder.frame_ids()
    paired: dict[int, list[tuple[str, int]]] = defaultdict(list)  # track → (frame, gt track)
    frames_of: dict[int, list[str]] = defaultdict(list)
    kept: set[int] = set()  # tracks with a label the frame-by-frame script does not reject
    classes: dict[int, Counter] = defaultdict(Counter)
    for frame_id in frame_ids:
        labels = [lb for lb in labels_as_they_stand(run_root, frame_id) if lb.exported]
        for label in labels:
            if label.track_id is not None:
                frames_of[label.track_id].append(frame_id)
                if (frame_id, label.label_id) not in rejected:
                    kept.add(label.track_id)
                classes[label.track_id][label.class_name] += 1
        rows = np.flatnonzero(
            (ground_truth.frame_index == int(frame_id))
            & ~class_is(ground_truth.boxes.class_name, DONTCARE)
        )
        tracked = [lb for lb in labels if lb.track_id is not None]
        if not rows.size or not tracked:
            continue
        ious = iou_3d(
            np.stack([lb.box.array7[0] for lb in tracked]), ground_truth.boxes.array7[rows]
        )
        for i, j in zip(*linear_sum_assignment(-ious), strict=True):
            if ious[i, j] >= PAIR_IOU:
                paired[tracked[i].track_id].append((frame_id, int(ground_truth.track_id[rows[j]])))
    gone = sorted(set(frames_of) - kept)
    script: list[TrackOperation] = [TrackDelete(t) for t in gone]
    next_id = max(frames_of, default=-1) + 1
    pieces: dict[int, list[int]] = defaultdict(list)  # gt track → its tracks, in order
    for track in sorted(set(paired) - set(gone)):
        pairs = sorted(paired[track])
        current, gt = track, pairs[0][1]
        pieces[gt].append(current)
        for frame_id, other in pairs[1:]:
            if other != gt:
                script.append(TrackSplit(current, frame_id))
                current, gt, next_id = next_id, other, next_id + 1
                pieces[gt].append(current)
    gt_class = {
        int(t): str(c)
        for t, c in zip(ground_truth.track_id, ground_truth.boxes.class_name, strict=True)
    }
    for gt, tracks in pieces.items():
        first = tracks[0]
        for other in tracks[1:]:
            script.append(TrackMerge(other, first))
        majority = classes[tracks[0]].most_common(1)[0][0]
        if majority != gt_class[gt]:
            script.append(TrackSetClass(first, gt_class[gt]))
        held = sorted({f for t in tracks for f, g in paired[t] if g == gt})
        gt_frames = set(ground_truth.frame_index[ground_truth.track_id == gt].tolist())
        for a, b in zip(held, held[1:], strict=False):
            if int(b) - int(a) > 1 and any(int(a) < f < int(b) for f in gt_frames):
                script.append(TrackInterpolate(first, a, b))
    return script


def measure_track_effort(
    run_root: str | Path,
    labels_path: str | Path,
    work_dir: str | Path,
    dataset_root: str | Path | None = None,
) -> TrackEffort:
    """The effort on the run with and without track operations, against the tracking label
    file ``labels_path`` (``label_02/SSSS.txt``). ``work_dir`` (new) receives ``frames/`` (the
    frame-by-frame effort's copies) and ``tracks/N/`` for each script tried: ``run`` (the run
    after it) and ``effort`` (its corrected copies); ``tracks/0`` is the script without
    interpolations."""
    work_dir = Path(work_dir)
    ground_truth = read_tracking_file(labels_path)
    labels_dir = Path(labels_path)  # a tracking label file stands for a label_2 folder
    before = measure_effort(run_root, labels_dir, work_dir / "frames", dataset_root=dataset_root)
    rejected = {
        (frame.frame_id, op.label_id)
        for frame in before.fused
        for op in frame.operations
        if op.name == Reject.name
    }
    candidates = track_script(run_root, ground_truth, rejected)
    script = [op for op in candidates if not isinstance(op, TrackInterpolate)]
    best, where = _after(run_root, script, labels_dir, work_dir / "tracks/0", dataset_root), 0
    for n, fill in enumerate(op for op in candidates if isinstance(op, TrackInterpolate)):
        trial = _after(
            run_root, [*script, fill], labels_dir, work_dir / f"tracks/{n + 1}", dataset_root
        )
        if _corrections(trial) + 1 < _corrections(best):
            script, best, where = [*script, fill], trial, n + 1
    return TrackEffort(tuple(script), best, before, work_dir / f"tracks/{where}/effort/fused")


def _corrections(effort: RunEffort) -> int:
    return total(effort.fused)["corrections"]


def _after(run_root, script, labels_dir, work_dir: Path, dataset_root) -> RunEffort:
    """The frame-by-frame effort after the track script, on a copy in ``work_dir/run``."""
    copy = work_dir / "run"
    shutil.copytree(run_root, copy, ignore=shutil.ignore_patterns("*.lock", "*.tmp"))
    if script:
        steps = [ScriptStep(i, None, op) for i, op in enumerate(script)]
        apply_script(copy, steps, "effort", dataset_root, script="track script")
    return measure_effort(copy, labels_dir, work_dir / "effort", dataset_root=dataset_root)
