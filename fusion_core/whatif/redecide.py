"""A finished run's frames decided again under other settings, without the detectors.

Each frame of a run folder whose record holds its decision inputs (format version 3) becomes a
:class:`~fusion_core.fusion.recorded.RecordedFusion` (the record, the camera masks of
``camera/``, the dataset's calibration and image size), which
:func:`~fusion_core.fusion.engine.decide` decides under every setting of a sweep; the results
are paired with the labels per frame, ready for the evaluation. :class:`WhatIfPlan` is the
per-frame work of :func:`~fusion_core.runs.pool.map_frames`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from fusion_core.config import FusionConfig
from fusion_core.errors import InputFileError
from fusion_core.evaluation.overlaps import FrameOverlaps, frame_overlaps
from fusion_core.fusion.engine import decide
from fusion_core.fusion.recorded import RecordedFusion, check_redecidable
from fusion_core.kitti import KittiDataset, read_frame_labels
from fusion_core.model import FusionResult
from fusion_core.runs import RunFolder


class RecordedRun:
    """A run folder's frames, each ready to be decided again (``dataset``: where the frames'
    calibration and image size come from; default the one the manifest names)."""

    def __init__(self, folder: RunFolder, dataset: KittiDataset | None = None):
        self.folder = folder
        manifest = folder.manifest()
        self.config = manifest.fusion_config()
        self.dataset = dataset or manifest.open_dataset()
        self._checked: set[FusionConfig] = set()

    def frame(self, frame_id: str) -> RecordedFusion:
        """Frame ``frame_id`` as the run decided it, under the run's config."""
        record = self.folder.read_record(frame_id)
        if record.decision_inputs is None:
            raise InputFileError(
                self.folder.record_path(frame_id),
                "no decision_inputs (a record older than format version 3): rerun the frame "
                "with `fusion-review run --force` to decide it again",
            )
        frame = self.dataset.frame(frame_id)
        masks = self.folder.read_camera(frame).mask
        if masks is not None and len(masks) != len(record.decision_inputs.camera_score):
            raise InputFileError(
                self.folder.camera_path(frame_id),
                f"{len(masks)} detections, the record has "
                f"{len(record.decision_inputs.camera_score)}",
            )
        return RecordedFusion(frame, record.decision_inputs, masks, record.lidar, self.config)

    def decide(self, frame_id: str, configs: Sequence[FusionConfig]) -> list[FusionResult]:
        """The frame's fusion under each config (each checked to be decidable again)."""
        for config in configs:
            if config not in self._checked:
                check_redecidable(self.config, config)
                self._checked.add(config)
        fusion = self.frame(frame_id)
        return [decide(fusion.with_config(config), with_ranking=False) for config in configs]


@dataclass(frozen=True, slots=True)
class WhatIfPlan:
    """Deciding frames of the run at ``run_root`` (of the dataset at ``dataset_root``) again
    under ``configs`` and pairing each result with the frame's labels in ``labels_dir``
    (a :class:`~fusion_core.runs.pool.FramePlan`)."""

    run_root: Path
    labels_dir: Path
    dataset_root: Path
    configs: tuple[FusionConfig, ...]

    def start(self) -> WhatIfTask:
        return WhatIfTask(self)


class WhatIfTask:
    """One process's part of a :class:`WhatIfPlan`: the run opened once."""

    def __init__(self, plan: WhatIfPlan):
        self.plan = plan
        folder = RunFolder(plan.run_root)
        dataset = KittiDataset(plan.dataset_root, sequence=folder.sequence())
        self.run = RecordedRun(folder, dataset)

    def __call__(self, frame_id: str) -> list[FrameOverlaps]:
        """The frame's overlaps with its labels under each config, in order."""
        labels = read_frame_labels(self.plan.labels_dir, frame_id)
        results = self.run.decide(frame_id, self.plan.configs)
        return [frame_overlaps(frame_id, labels, result.boxes()) for result in results]
