"""A sequence run decided again with its temporal rule: each setting's frames as its run's.

A setting that changes only the temporal keys (:data:`~fusion_core.tracking.temporal.
TEMPORAL_KEYS`) decides the run's recorded temporal evidence again (``tracks.json``: what the
rule read of every candidate), over the frames' own decisions: exactly what a run with that
setting keeps. A setting that changes a fusion key decides every frame again (with its ranking)
and tracks its candidates afresh, as the run's sequence pass does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.evaluation.overlaps import FrameOverlaps, frame_overlaps
from fusion_core.kitti import read_frame_labels
from fusion_core.model import Boxes3D, FusionResult
from fusion_core.runs import RunFolder, map_frames
from fusion_core.runs.backend import Backend
from fusion_core.runs.sequence_tracks import SequenceTracks
from fusion_core.tracking import world_from_rect
from fusion_core.tracking.temporal import (
    TRACK_CONFIRMED,
    TemporalEvidence,
    decide,
    kept_candidates,
    own_decisions,
    temporal_evidence,
)
from fusion_core.whatif.redecide import WhatIfPlan


def temporal_frames(
    folder: RunFolder,
    labels_dir: Path,
    configs: Sequence[FusionConfig],
    frame_ids: Sequence[str],
    tracks: SequenceTracks,
    workers: int,
    backend: Backend,
    dataset_root: str | Path | None = None,
) -> list[list[FrameOverlaps]]:
    """Per frame, its overlaps with the labels under each config, the temporal rule applied
    (``dataset_root``: the run's dataset, where it has moved since the run)."""
    manifest = folder.manifest()
    base = manifest.fusion_config()
    dataset = manifest.open_dataset(dataset_root)
    indices = [dataset.frame_index(f) for f in frame_ids]
    labels = [read_frame_labels(labels_dir, f) for f in frame_ids]
    own = [own_decisions(folder.read_record(f).result) for f in frame_ids]
    # the fusion part of each config: the run's temporal settings, which per-frame deciding ignores
    fusion_of = [replace(c, temporal=base.temporal) for c in configs]
    changed = sorted({c for c in fusion_of if c != base}, key=fusion_of.index)
    redecided: dict[FusionConfig, list[FusionResult]] = {}
    if changed:
        plan = WhatIfPlan(
            backend.shared_path(folder.root),
            backend.shared_path(labels_dir),
            backend.shared_path(dataset.root),
            tuple(changed),
            with_ranking=True,
        )
        per_frame = list(map_frames(plan, list(frame_ids), workers, True, backend=backend))
        redecided = {c: [frame[k] for frame in per_frame] for k, c in enumerate(changed)}
        poses = world_from_rect(dataset, frame_ids)
    by_setting = []
    for config, fusion in zip(configs, fusion_of, strict=True):
        if fusion == base:
            results, evidence = own, tracks.evidence
        else:
            results = redecided[fusion]
            candidates, kept = kept_candidates(results)
            _, evidence = temporal_evidence(candidates, kept, poses, indices, tracks.tracker)
        boxes = _decided(results, evidence, config, indices)
        by_setting.append(
            [
                frame_overlaps(f, label, b)
                for f, label, b in zip(frame_ids, labels, boxes, strict=True)
            ]
        )
    return [list(frame) for frame in zip(*by_setting, strict=True)]


def _decided(
    results: Sequence[FusionResult],
    evidence: Sequence[TemporalEvidence],
    config: FusionConfig,
    indices: Sequence[int],
) -> list[Boxes3D]:
    """Each frame's own decisions and the candidates the temporal rule keeps under ``config``."""
    confirmed = {i: [] for i in indices}
    for call in decide(evidence, config.temporal):
        if call.rule == TRACK_CONFIRMED and call.evidence.frame in confirmed:
            confirmed[call.evidence.frame].append(call.evidence.index)
    candidates, _ = kept_candidates(results)
    return [
        Boxes3D.concatenate([r.boxes(), c[np.asarray(confirmed[i], int)]])
        for r, c, i in zip(results, candidates, indices, strict=True)
    ]
