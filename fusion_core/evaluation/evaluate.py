"""Evaluate a folder of KITTI result files against label_2 ground truth.

Reading the files and computing each frame's overlaps runs in ``workers`` processes; the KITTI
AP and the paper's metrics are then computed from all frames at once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from pathlib import Path

from tqdm import tqdm

from fusion_core.errors import ConfigError, DatasetError
from fusion_core.evaluation.kitti_ap import kitti_ap
from fusion_core.evaluation.overlaps import FrameOverlaps, frame_overlaps
from fusion_core.evaluation.paper_metrics import paper_metrics
from fusion_core.evaluation.results import Evaluation
from fusion_core.evaluation.rules import EVALUATED_CLASSES
from fusion_core.kitti import frame_ids_in, read_frame_labels, read_results, read_split
from fusion_core.model import Boxes3D

#: a frame's detections by frame id (picklable: frames are read in worker processes)
DetectionsReader = Callable[[str], Boxes3D]

CHUNK_FRAMES = 200


def evaluate_frames(
    frames: Sequence[FrameOverlaps],
    min_score: float = 0.0,
    classes: Sequence[str] = EVALUATED_CLASSES,
) -> Evaluation:
    """The KITTI AP and the paper's metrics of ``frames``.

    ``min_score``: detections scoring below it take no part in the paper's metrics (the KITTI
    AP always uses every detection). ``classes``: a subset of Car, Pedestrian, Cyclist.
    """
    check_classes(classes)
    return Evaluation(
        kitti_ap=kitti_ap(frames, classes),
        paper_metrics=paper_metrics(frames, classes=classes, min_score=min_score),
    )


def evaluate_folder(
    results_dir: str | Path,
    labels_dir: str | Path,
    split: str | Path | Sequence[str] | None = None,
    workers: int = 1,
    progress: bool = False,
    min_score: float = 0.0,
    classes: Sequence[str] = EVALUATED_CLASSES,
    read_detections: DetectionsReader | None = None,
) -> Evaluation:
    """Evaluate ``results_dir/NNNNNN.txt`` against ``labels_dir/NNNNNN.txt``.

    The frames are those of the ``split`` file (or the frame ids ``split`` lists), else every
    result file in ``results_dir``.
    ``read_detections``: where a frame's detections come from instead of its result file (the
    same boxes at a higher precision, such as a run's frame records).
    """
    check_classes(classes)
    results_dir, labels_dir = Path(results_dir), resolve_labels_dir(labels_dir)
    frame_ids = evaluation_frame_ids(results_dir, split)
    frames = load_frame_overlaps(
        results_dir, labels_dir, frame_ids, workers, progress, read_detections
    )
    return evaluate_frames(frames, min_score, classes)


def check_classes(classes: Sequence[str]) -> None:
    """ConfigError unless ``classes`` are among Car, Pedestrian, Cyclist."""
    unknown = sorted(set(classes) - set(EVALUATED_CLASSES))
    if unknown:
        raise ConfigError(
            f"cannot evaluate class {unknown[0]!r}: expected {', '.join(EVALUATED_CLASSES)}"
        )


def resolve_labels_dir(labels_dir: str | Path) -> Path:
    """``labels_dir`` itself, or its ``label_2`` / ``training/label_2`` subfolder if it has one;
    or a tracking label file (``label_02/SSSS.txt``), read per frame
    (:func:`~fusion_core.kitti.read_frame_labels`)."""
    labels_dir = Path(labels_dir)
    if labels_dir.is_file():
        return labels_dir
    for candidate in (labels_dir / "label_2", labels_dir / "training" / "label_2"):
        if candidate.is_dir():
            return candidate
    if not labels_dir.is_dir():
        raise DatasetError(
            f"{labels_dir}: no such label folder (label_2) or tracking label file (label_02)"
        )
    return labels_dir


def evaluation_frame_ids(results_dir: Path, split: str | Path | Sequence[str] | None) -> list[str]:
    """The split's frame ids (a split file, or the ids themselves; each must have a result
    file), else the result files' ids (files named otherwise, such as a ``readme.txt``, are not
    frames)."""
    if not results_dir.is_dir():
        raise DatasetError(f"{results_dir}: no such results folder")
    present = frame_ids_in(results_dir, ".txt")
    if split is None:
        if not present:
            raise DatasetError(f"{results_dir}: no result files (NNNNNN.txt) in it")
        return present
    chosen = isinstance(split, list | tuple)
    frame_ids = list(split) if chosen else read_split(split)
    if not frame_ids:
        raise DatasetError(f"{split}: the split lists no frames")
    available = set(present)
    missing = [frame_id for frame_id in frame_ids if frame_id not in available]
    if missing:
        which = "chosen" if chosen else f"of {split}"
        raise DatasetError(
            f"{results_dir}: no result file for {len(missing)} of the {len(frame_ids)} frames "
            f"{which} (first: {missing[0]}.txt); write an empty file for a frame without "
            "detections"
        )
    return frame_ids


def load_frame_overlaps(
    results_dir: Path,
    labels_dir: Path,
    frame_ids: Sequence[str],
    workers: int = 1,
    progress: bool = False,
    read_detections: DetectionsReader | None = None,
) -> list[FrameOverlaps]:
    """Each frame's labels and results read and paired (:func:`frame_overlaps`), in order; the
    results from ``results_dir/NNNNNN.txt`` unless ``read_detections``."""
    read = read_detections or partial(_read_result_file, results_dir)
    chunks = [
        (read, labels_dir, list(frame_ids[start : start + CHUNK_FRAMES]))
        for start in range(0, len(frame_ids), CHUNK_FRAMES)
    ]
    bar = tqdm(total=len(frame_ids), unit="frame", desc="evaluate", disable=not progress)
    frames: list[FrameOverlaps] = []
    if workers <= 1:
        parts = map(_load_chunk, chunks)
    else:
        pool = ProcessPoolExecutor(max_workers=workers)
        parts = pool.map(_load_chunk, chunks)
    try:
        for part in parts:
            frames.extend(part)
            bar.update(len(part))
    finally:
        bar.close()
        if workers > 1:
            pool.shutdown(cancel_futures=True)
    return frames


def _load_chunk(chunk: tuple[DetectionsReader, Path, list[str]]) -> list[FrameOverlaps]:
    read_detections, labels_dir, frame_ids = chunk
    return [
        frame_overlaps(frame_id, read_frame_labels(labels_dir, frame_id), read_detections(frame_id))
        for frame_id in frame_ids
    ]


def _read_result_file(results_dir: Path, frame_id: str) -> Boxes3D:
    return read_results(results_dir / f"{frame_id}.txt")
