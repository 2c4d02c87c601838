"""Lint over many frames: a run's fused objects (and the ground truth of its frames against the
run's camera), or a label folder of a dataset alone (label QA); :class:`LintReport` is the
result and its JSON."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from fusion_core.classes import DONTCARE, class_is
from fusion_core.config import FusionConfig
from fusion_core.errors import DatasetError
from fusion_core.evaluation.evaluate import resolve_labels_dir
from fusion_core.fusion.priors import load_class_priors
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import KittiDataset, has_frame_labels, read_frame_labels
from fusion_core.lint.beams import HDL64E
from fusion_core.lint.checks import FUSED, LABEL, lint_boxes
from fusion_core.lint.findings import LintFinding, Severity, most_severe_first
from fusion_core.lint.scene import FrameScene, fused_boxes, label_boxes
from fusion_core.lint.thresholds import DEFAULT_THRESHOLDS, LintThresholds
from fusion_core.model import Boxes3D, Frame
from fusion_core.runs import RunFolder, RunFrame

FORMAT = "fusion-review lint"
FORMAT_VERSION = 1


@dataclass(frozen=True, slots=True)
class LintReport:
    """The findings of one lint: ``source`` what was linted (a run or a label folder), the
    frames, how many objects of each subject were linted, the thresholds used."""

    source: str
    frame_ids: tuple[str, ...]
    linted: tuple[tuple[str, int], ...]
    findings: tuple[LintFinding, ...]
    thresholds: LintThresholds

    def count(self, at_least: Severity = Severity.WARNING, subject: str | None = None) -> int:
        """Findings of ``at_least`` that severity (of ``subject`` alone, where given)."""
        return sum(
            1
            for f in self.findings
            if f.severity.rank >= at_least.rank and subject in (None, f.subject)
        )

    def counts(self) -> dict[str, dict[str, int]]:
        """Findings by subject, then by ``RULE SEVERITY``."""
        by_subject: dict[str, Counter] = {}
        for f in self.findings:
            by_subject.setdefault(f.subject, Counter())[f"{f.rule.value} {f.severity.value}"] += 1
        return {subject: dict(sorted(c.items())) for subject, c in sorted(by_subject.items())}

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "source": self.source,
            "frame_ids": list(self.frame_ids),
            "linted": dict(self.linted),
            "thresholds": asdict(self.thresholds),
            "beam_model": {
                "elevations_deg": [round(e, 3) for e in HDL64E.elevations_deg],
                "azimuth_step_deg": HDL64E.azimuth_step_deg,
            },
            "counts": self.counts(),
            "findings": [f.to_dict() for f in self.findings],
        }

    def write_json(self, path: str | Path) -> None:
        """The report as JSON at ``path``, written atomically."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")


def run_frame_findings(
    frame: Frame,
    outputs: RunFrame,
    config: FusionConfig,
    labels: Boxes3D | None = None,
    thresholds: LintThresholds = DEFAULT_THRESHOLDS,
) -> list[LintFinding]:
    """One run frame's findings: its fused objects (``outputs.result``, whose ``lidar_index``
    values index ``outputs.baseline``), and ``labels`` (where given) against the run's camera
    detections (``outputs.camera``, None without)."""
    priors = load_class_priors(config.class_priors)
    scene = FrameScene(frame, outputs.camera, config.lifting, priors)
    findings = lint_boxes(scene, fused_boxes(outputs.result, outputs.baseline), FUSED, thresholds)
    if labels is not None:
        boxes = label_boxes(labels, outputs.camera, frame, thresholds.label_camera_iou)
        findings += lint_boxes(scene, boxes, LABEL, thresholds)
    return findings


def lint_run(
    run_root: str | Path,
    labels_dir: str | Path | None = None,
    dataset_root: str | Path | None = None,
    thresholds: LintThresholds = DEFAULT_THRESHOLDS,
    progress: bool = False,
) -> LintReport:
    """Lint a run folder's fused objects, and with ``labels_dir`` the labels of its frames
    (frames without a label file are linted for their fused objects alone). ``dataset_root``:
    the run's dataset where it has moved since the run (default: the manifest's)."""
    run = RunFolder(run_root)
    manifest = run.manifest()
    config = manifest.fusion_config()
    dataset = manifest.open_dataset(dataset_root)
    labels_path = None if labels_dir is None else resolve_labels_dir(labels_dir)
    frame_ids = run.frame_ids()
    findings: list[LintFinding] = []
    linted: Counter = Counter()
    for frame_id in tqdm(frame_ids, desc="lint", unit="frame", disable=not progress):
        frame = dataset.frame(frame_id)
        outputs = run.read(frame)
        labels = _labels(labels_path, frame_id)
        findings += run_frame_findings(frame, outputs, config, labels, thresholds)
        linted[FUSED] += len(outputs.result.objects)
        if labels is not None:
            linted[LABEL] += int((~class_is(labels.class_name, DONTCARE)).sum())
    return LintReport(
        source=str(run.root),
        frame_ids=tuple(frame_ids),
        linted=tuple(sorted(linted.items())),
        findings=tuple(most_severe_first(findings)),
        thresholds=thresholds,
    )


def lint_labels(
    dataset_root: str | Path,
    labels_dir: str | Path,
    thresholds: LintThresholds = DEFAULT_THRESHOLDS,
    config: FusionConfig | None = None,
    progress: bool = False,
) -> LintReport:
    """Label QA: lint the label files of ``labels_dir`` against the dataset's scans (no camera:
    the support, ground, size and heading rules), every frame of the dataset with a label file.
    ``config``: its lifting settings fit the ground and cluster the points (default: the
    paper's)."""
    config = config or FusionConfig()
    labels_path = resolve_labels_dir(labels_dir)
    dataset = KittiDataset(dataset_root)
    frame_ids = [i for i in dataset.frame_ids if has_frame_labels(labels_path, i)]
    if not frame_ids:
        raise DatasetError(f"{labels_path}: no label file of a frame of {dataset.root}")
    priors = load_class_priors(config.class_priors)
    findings: list[LintFinding] = []
    count = 0
    for frame_id in tqdm(frame_ids, desc="lint", unit="frame", disable=not progress):
        frame = dataset.frame(frame_id)
        boxes = label_boxes(read_frame_labels(labels_path, frame_id), None, frame, 1.0)
        scene = FrameScene(frame, None, config.lifting, priors)
        findings += lint_boxes(scene, boxes, LABEL, thresholds)
        count += len(boxes)
    return LintReport(
        source=str(labels_path),
        frame_ids=tuple(frame_ids),
        linted=((LABEL, count),),
        findings=tuple(most_severe_first(findings)),
        thresholds=thresholds,
    )


def _labels(labels_dir: Path | None, frame_id: str) -> Boxes3D | None:
    if labels_dir is None:
        return None
    if not has_frame_labels(labels_dir, frame_id):
        return None
    return read_frame_labels(labels_dir, frame_id)
