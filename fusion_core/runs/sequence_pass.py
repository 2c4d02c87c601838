"""The sequence pass of a run over a sequence: tracks and the temporal rule, after every frame.

A sequence's tracks depend on all its frames, so they come after the per-frame fusion (in
workers, as for object frames), in one pass over the frames done:

1. each frame's own decisions (:func:`~fusion_core.tracking.temporal.own_decisions`: what an
   earlier pass added taken off, so that the pass is the same however often it runs) and its
   ranking (every candidate with its fused probability) are read from the frame records;
2. every candidate is tracked in the world frame (ego motion removed, through the sequence's ego
   poses) and the temporal rule decides (:mod:`fusion_core.tracking.temporal`, the config's
   ``temporal`` section): a dropped candidate confirmed by confident boxes of its track in
   neighbouring frames becomes an object of rule ``track-confirmed``, its confirming frames in
   its provenance; a kept object seen alone among frames without its track is a ``flicker``;
3. the decisions are tracked (:class:`~fusion_core.tracking.TrackerConfig`) and every fused
   object gets its track id;
4. each frame whose record changed is written again (record, exports, completion marker), then
   the sequence's KITTI tracking result file ``tracking/SSSS.txt`` and, last, ``tracks.json``
   (:class:`~fusion_core.runs.sequence_tracks.SequenceTracks`): the tracks with their
   provenance, the ego path, each candidate's temporal evidence (what the rule read, so that
   ``whatif`` decides it again exactly) and the rule's calls. ``tracks.json`` is removed when a
   run starts fusing and written when the pass ends: where it is, it describes the frames as
   they are.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import KittiDataset, format_tracking_lines
from fusion_core.model import Candidate, FusedObject, FusionResult, Provenance, Rule
from fusion_core.runs.folder import RunFolder
from fusion_core.runs.sequence_tracks import CallRecord, SequenceTracks, TrackSummary
from fusion_core.tracking import NO_TRACK, TrackerConfig, track_results, world_from_rect
from fusion_core.tracking.temporal import (
    FLICKER,
    TRACK_CONFIRMED,
    TemporalCall,
    decide,
    kept_candidates,
    own_decisions,
    temporal_evidence,
)


def track_run(
    folder: RunFolder,
    dataset: KittiDataset,
    frame_ids: Sequence[str],
    config: FusionConfig,
    tracker: TrackerConfig | None = None,
) -> SequenceTracks:
    """The sequence pass (module docstring) over ``frame_ids`` (done frames of ``dataset``'s
    sequence, increasing) of the run in ``folder``, fused under ``config``."""
    tracker = tracker or TrackerConfig()
    records = [folder.read_record(f) for f in frame_ids]
    indices = [dataset.frame_index(f) for f in frame_ids]
    poses = world_from_rect(dataset, frame_ids)
    own = [own_decisions(r.result) for r in records]
    candidates, kept = kept_candidates(own)
    _, evidence = temporal_evidence(candidates, kept, poses, indices, tracker)
    calls = decide(evidence, config.temporal)
    confirmed = [c for c in calls if c.rule == TRACK_CONFIRMED]
    results, made = [], {}  # made: each confirming call → the object it made
    for r, i in zip(own, indices, strict=True):
        result = _with_confirmed(r, [c for c in confirmed if c.evidence.frame == i])
        added = result.objects[len(r.objects) :]
        made.update(zip([c for c in confirmed if c.evidence.frame == i], added, strict=True))
        results.append(result)
    tracks = track_results(results, poses, tracker, indices)
    results = [
        replace(r, objects=tuple(_with_track(o, t) for o, t in zip(r.objects, ids, strict=True)))
        for r, ids in zip(results, tracks.ids, strict=True)
    ]
    for record, result in zip(records, results, strict=True):
        if _pass_made(result) != _pass_made(record.result):
            folder.write_fusion(result, record.lidar, record.decision_inputs, record.sequence)
    by_frame = dict(zip(indices, results, strict=True))
    summary = SequenceTracks(
        dataset.sequence,
        tuple(indices),
        tracker,
        config.temporal,
        _summaries(tracks, by_frame, poses, calls, own, indices),
        _ego_xy(dataset, indices),
        evidence,
        tuple(_call_record(c, by_frame, own[indices.index(c.evidence.frame)], made) for c in calls),
    )
    boxes = [r.boxes() for r in results]
    atomic_write_text(
        folder.tracking_path(dataset.sequence),
        format_tracking_lines(tracks.tracked_boxes(boxes), with_score=True),
    )
    atomic_write_text(folder.tracks_path, summary.to_json())
    return summary


def _pass_made(result: FusionResult) -> tuple:
    """What the pass sets in a result: each object's track and the objects it added (their
    boxes are the frame's ranked candidates')."""
    return tuple(
        (o.object_id, o.track_id, o.provenance.rule, o.provenance.confirming_frames)
        for o in result.objects
    )


def _with_confirmed(result: FusionResult, calls: Sequence[TemporalCall]) -> FusionResult:
    """The frame's own decisions and, after them, an object for each candidate the rule keeps."""
    next_id = max((o.object_id for o in result.objects), default=-1) + 1
    added = []
    for k, call in enumerate(calls):
        candidate = result.ranked[call.evidence.index]
        frames = ", ".join(str(f) for f in call.frames)
        why = "; ".join(d.reason for d in _dropped_of(result, candidate))
        provenance = Provenance(
            Rule.TRACK_CONFIRMED,
            candidate.probability,
            camera_index=candidate.camera_index,
            camera_score=_score(result, "camera", candidate.camera_index),
            camera_class=_class(result, candidate.camera_index),
            lidar_index=candidate.lidar_index,
            lidar_score=_score(result, "lidar", candidate.lidar_index),
            detail=f"dropped by its frame ({why or 'not kept'}); confirmed by the confident "
            f"boxes of its track in frames {frames}",
            confirming_frames=call.frames,
        )
        added.append(FusedObject(next_id + k, candidate.box, provenance))
    return replace(result, objects=result.objects + tuple(added))


def _dropped_of(result: FusionResult, candidate) -> list[Candidate]:
    return [
        d
        for d in result.dropped
        if (d.stream == "camera" and d.index == candidate.camera_index)
        or (d.stream == "lidar" and d.index == candidate.lidar_index)
    ]


def _score(result: FusionResult, stream: str, index: int | None) -> float | None:
    found = [d.score for d in result.dropped if d.stream == stream and d.index == index]
    return found[0] if index is not None and found else None


def _class(result: FusionResult, index: int | None) -> str | None:
    found = [d.class_name for d in result.dropped if d.stream == "camera" and d.index == index]
    return found[0] if index is not None and found else None


def _with_track(obj: FusedObject, track_id: int) -> FusedObject:
    return replace(obj, track_id=None if track_id == NO_TRACK else int(track_id))


def _summaries(tracks, by_frame, poses, calls, own, indices) -> tuple[TrackSummary, ...]:
    flickers = {
        (c.evidence.frame, own[indices.index(c.evidence.frame)].ranked[c.evidence.index].object_id)
        for c in calls
        if c.rule == FLICKER
    }
    summaries = []
    for t in tracks.tracks:
        objects = [by_frame[f].objects[i] for f, i in zip(t.frames, t.indices, strict=True)]
        centres = np.array(
            [
                poses[indices.index(f)] @ np.append(o.box.center[0], 1.0)
                for f, o in zip(t.frames, objects, strict=True)
            ]
        )
        summaries.append(
            TrackSummary(
                t.track_id,
                t.class_name,
                t.frames,
                tuple(o.object_id for o in objects),
                t.rules,
                t.missed,
                tuple(
                    f
                    for f, o in zip(t.frames, objects, strict=True)
                    if (f, o.object_id) in flickers
                ),
                centres[:, :2].reshape(-1, 2),
            )
        )
    return tuple(summaries)


def _call_record(call: TemporalCall, by_frame, own: FusionResult, made) -> CallRecord:
    """The call with the object it made (``made``: call → object) or names, and its track."""
    frame = call.evidence.frame
    if call.rule == TRACK_CONFIRMED:
        object_id = made[call].object_id
    else:
        object_id = own.ranked[call.evidence.index].object_id
    (obj,) = [o for o in by_frame[frame].objects if o.object_id == object_id]
    return CallRecord(call.rule, frame, object_id, obj.track_id, call.frames)


def _ego_xy(dataset: KittiDataset, indices: Sequence[int]) -> np.ndarray:
    poses = dataset.ego_poses()
    return np.array([poses.pose(i)[:2, 3] for i in indices], np.float64).reshape(-1, 2)
