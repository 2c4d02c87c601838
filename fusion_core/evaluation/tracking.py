"""Tracking metrics of a sequence's tracked boxes against its ground-truth tracks.

The metric engine is ``trackeval`` (J. Luiten's TrackEval, the code of the KITTI tracking
benchmark's HOTA): HOTA with DetA, AssA and LocA; CLEAR MOT (MOTA, MOTP, ID switches,
fragmentations); IDF1. Both sides are written in the KITTI tracking format and read by
trackeval's KITTI 2D-box dataset, which applies the benchmark's rules (Van as a Car distractor,
DontCare regions, truncated or occluded ground truth ignored, boxes under 25 px dropped). The
similarity of a tracked box to a ground-truth box is the benchmark's 2D-box IoU (``"2d"``) or,
with everything else the same, the 3D or bird's-eye IoU of the 3D boxes (``"3d"``, ``"bev"``).
"""

from __future__ import annotations

import contextlib
import io
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fusion_core.classes import DONTCARE, class_is
from fusion_core.errors import ConfigError
from fusion_core.evaluation.paper_metrics import HARD, in_camera_view
from fusion_core.evaluation.rules import too_hard
from fusion_core.geometry import bev_iou, iou_3d
from fusion_core.kitti import SequenceBoxes, format_tracking_lines

SIMILARITIES = ("2d", "3d", "bev")
#: how to install the metric engine where it is missing (its wheel asks for opencv-python, whose
#: cv2 would replace opencv-python-headless's: hence --no-deps, as the Makefile installs it)
TRACKEVAL_INSTALL = (
    "the tracking metrics need trackeval: pip install --no-deps trackeval==1.3.0 tabulate"
)
#: the classes KITTI's tracking benchmark scores
TRACKING_CLASSES = ("car", "pedestrian")
#: HOTA's localisation thresholds α (trackeval's: 0.05, 0.10, …, 0.95)
ALPHAS = tuple(round(0.05 * k, 2) for k in range(1, 20))
_SEQUENCE = "0000"
_TRACKER = "tracker"


@dataclass(frozen=True, slots=True)
class TrackingScores:
    """One class's tracking metrics (fractions in [0, 1], MOTA ≤ 1; counts as ints).

    ``hota``, ``deta``, ``assa``, ``loca``: averaged over the similarity thresholds
    :data:`ALPHAS`, 0.05 … 0.95; ``hota_alpha``: HOTA at each of them (:meth:`hota_at`);
    ``mota``, ``motp``, ``id_switches``, ``fragmentations`` at similarity 0.5, as
    ``idf1``; ``gt_boxes``, ``gt_tracks``: the ground truth that was scored.
    """

    hota: float
    deta: float
    assa: float
    loca: float
    mota: float
    motp: float
    id_switches: int
    fragmentations: int
    idf1: float
    gt_boxes: int
    gt_tracks: int
    hota_alpha: tuple[float, ...]

    def hota_at(self, alpha: float) -> float:
        """HOTA at the one localisation threshold ``alpha`` (one of :data:`ALPHAS`): its
        detections and associations counted where the similarity is ≥ ``alpha``."""
        matches = [i for i, a in enumerate(ALPHAS) if abs(a - alpha) < 1e-9]
        if not matches:
            raise ValueError(f"alpha must be one of {ALPHAS}, got {alpha!r}")
        return self.hota_alpha[matches[0]]


def evaluate_tracking(
    sequences: Mapping[str, tuple[SequenceBoxes, SequenceBoxes]],
    similarity: str = "2d",
    classes: Sequence[str] = TRACKING_CLASSES,
) -> dict[str, TrackingScores]:
    """The metrics of each class over ``sequences`` (name → (ground truth, tracked boxes),
    e.g. ``label_02`` as read by :func:`~fusion_core.kitti.read_tracking_file`), under
    ``similarity`` (one of :data:`SIMILARITIES`). A tracked box with track id -1 counts as none."""
    if similarity not in SIMILARITIES:
        raise ValueError(f"similarity must be one of {SIMILARITIES}, got {similarity!r}")
    unknown = set(classes) - set(TRACKING_CLASSES)
    if unknown:
        raise ValueError(f"classes must be among {TRACKING_CLASSES}, got {sorted(unknown)}")
    try:
        import trackeval
    except ImportError:
        raise ConfigError(TRACKEVAL_INSTALL) from None

    with tempfile.TemporaryDirectory(prefix="fusion-review-tracking-") as folder:
        root = Path(folder)
        names = sorted(sequences)
        seqmap = "".join(f"{name} empty 000000 {_length(*sequences[name]):06d}\n" for name in names)
        (root / "gt" / "label_02").mkdir(parents=True)
        (root / "trackers" / _TRACKER / "data").mkdir(parents=True)
        (root / "gt" / "evaluate_tracking.seqmap.training").write_text(seqmap)
        for name in names:
            gt, tracked = sequences[name]
            gt_lines = format_tracking_lines(gt, with_score=False)
            (root / "gt" / "label_02" / f"{name}.txt").write_text(gt_lines)
            path = root / "trackers" / _TRACKER / "data" / f"{name}.txt"
            path.write_text(format_tracking_lines(tracked, with_score=True))
        config = {
            "GT_FOLDER": str(root / "gt"),
            "TRACKERS_FOLDER": str(root / "trackers"),
            "OUTPUT_FOLDER": str(root / "out"),
            "CLASSES_TO_EVAL": list(classes),
            "PRINT_CONFIG": False,
        }
        dataset = (
            trackeval.datasets.Kitti2DBox(config)
            if similarity == "2d"
            else _kitti_3d_dataset(trackeval)(config, sequences, similarity)
        )
        metrics = [
            trackeval.metrics.HOTA({"PRINT_CONFIG": False}),
            trackeval.metrics.CLEAR({"PRINT_CONFIG": False}),
            trackeval.metrics.Identity({"PRINT_CONFIG": False}),
        ]
        metric_names = [m.get_name() for m in metrics]
        with contextlib.redirect_stdout(io.StringIO()):
            per_sequence = {
                name: trackeval.eval.eval_sequence(
                    name, dataset, _TRACKER, list(classes), metrics, metric_names
                )
                for name in names
            }
    scores = {}
    for cls in classes:
        combined = {
            metric_name: metric.combine_sequences(
                {name: per_sequence[name][cls][metric_name] for name in names}
            )
            for metric, metric_name in zip(metrics, metric_names, strict=True)
        }
        scores[cls] = _scores(combined)
    return scores


def counted_only(gt: SequenceBoxes) -> SequenceBoxes:
    """The ground truth with each object ``eval`` does not count (outside the camera's view,
    or beyond KITTI's hard limits: e.g. under 25 px tall, which the tracking benchmark scores)
    made a distractor, occlusion 3: trackeval then scores neither it nor a box matched to it,
    as it treats a Van for Car. DontCare rows are left as they are."""
    boxes = gt.boxes
    ignored = (~in_camera_view(boxes) | too_hard(boxes, HARD)) & ~class_is(
        boxes.class_name, DONTCARE
    )
    occluded = np.where(ignored, 3, boxes.occluded)
    return SequenceBoxes(gt.frame_index, gt.track_id, replace(boxes, occluded=occluded))


def _length(gt: SequenceBoxes, tracked: SequenceBoxes) -> int:
    return int(max([*gt.frame_index, *tracked.frame_index, -1])) + 1


def _scores(result: Mapping[str, Mapping[str, object]]) -> TrackingScores:
    hota, clear, identity = result["HOTA"], result["CLEAR"], result["Identity"]
    return TrackingScores(
        hota=float(np.mean(hota["HOTA"])),
        deta=float(np.mean(hota["DetA"])),
        assa=float(np.mean(hota["AssA"])),
        loca=float(np.mean(hota["LocA"])),
        mota=float(clear["MOTA"]),
        motp=float(clear["MOTP"]),
        id_switches=int(clear["IDSW"]),
        fragmentations=int(clear["Frag"]),
        idf1=float(identity["IDF1"]),
        gt_boxes=int(clear["CLR_TP"] + clear["CLR_FN"]),
        gt_tracks=int(clear["MT"] + clear["PT"] + clear["ML"]),
        hota_alpha=tuple(float(v) for v in hota["HOTA"]),
    )


def _kitti_3d_dataset(trackeval):
    """trackeval's KITTI 2D-box dataset with the 3D boxes' IoU as the similarity: each box is
    its 2D box (which the benchmark's ignore rules read) followed by its 3D box."""

    class Kitti3DBox(trackeval.datasets.Kitti2DBox):
        def __init__(self, config, sequences, similarity):
            super().__init__(config)
            self._overlap = iou_3d if similarity == "3d" else bev_iou
            self._boxes = {
                (name, is_gt): _boxes_by_key(sequences[name][0 if is_gt else 1])
                for name in sequences
                for is_gt in (True, False)
            }

        def _load_raw_file(self, tracker, seq, is_gt):
            raw = super()._load_raw_file(tracker, seq, is_gt)
            boxes = self._boxes[(seq, is_gt)]
            dets, ids = ("gt_dets", "gt_ids") if is_gt else ("tracker_dets", "tracker_ids")
            for t, frame_ids in enumerate(raw[ids]):
                box3d = np.array([boxes[(t, int(i))] for i in frame_ids]).reshape(-1, 7)
                raw[dets][t] = np.hstack([raw[dets][t].reshape(-1, 4), box3d])
            return raw

        @staticmethod
        def _calculate_box_ious(bboxes1, bboxes2, box_format="xywh", do_ioa=False):
            return trackeval.datasets.Kitti2DBox._calculate_box_ious(
                bboxes1[:, :4], bboxes2[:, :4], box_format, do_ioa
            )

        def _calculate_similarities(self, gt_dets_t, tracker_dets_t):
            return self._overlap(gt_dets_t[:, 4:], tracker_dets_t[:, 4:])

    return Kitti3DBox


def _boxes_by_key(sequence: SequenceBoxes) -> dict[tuple[int, int], np.ndarray]:
    """(frame, track id) → (7,) the 3D box, for every box that has a track."""
    rows = np.flatnonzero(sequence.track_id >= 0)
    return {
        (int(sequence.frame_index[r]), int(sequence.track_id[r])): sequence.boxes.array7[r]
        for r in rows
    }
