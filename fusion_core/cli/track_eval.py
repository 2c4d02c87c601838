"""``fusion-review track-eval DATASET [--sequence S] [--frames 31-50] --tracks NAME=PATH ...``.

Tracks each named set of boxes over the sequence's frames (in the world frame, through the
sequence's ego poses) and scores the tracks against its ``label_02``: HOTA (DetA, AssA, LocA),
CLEAR MOT (MOTA, MOTP, ID switches, fragmentations) and IDF1 per class, with trackeval's KITTI
2D-box similarity and with the 3D boxes' IoU. PATH is a tracking result file (SSSS.txt), a
folder holding the sequence's, or a folder of per-frame KITTI result files (a run's baseline/
or fused/): LiDAR-only tracked beside fused tracked. ``--run RUN`` adds the run's decisions
tracked with the rule of each box, the same with the temporal rule (``track-confirmed``: a
candidate the frame dropped, kept because confident boxes of its track in neighbouring frames
confirm it), the run's every candidate tracked before deciding (a track kept when its boxes'
mean fused probability is at least 0.5), and the per-frame detection metrics of each. Prints
Markdown tables.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass, replace

import numpy as np

from fusion_core.cli.frames import add_frame_arguments, dataset_of, selected_ids
from fusion_core.config import read_score_calibration
from fusion_core.errors import ConfigError
from fusion_core.evaluation.evaluate import evaluate_frames
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.evaluation.results import Evaluation
from fusion_core.evaluation.tables import evaluation_markdown, tracking_table
from fusion_core.evaluation.tracking import SIMILARITIES, TRACKING_CLASSES, evaluate_tracking
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import SequenceBoxes
from fusion_core.model import Boxes3D
from fusion_core.runs.folder import RunFolder
from fusion_core.settings import load_toml
from fusion_core.tracking import (
    TrackerConfig,
    read_sequence_boxes,
    track,
    track_sequence,
    world_from_rect,
)
from fusion_core.tracking.config import CALIBRATED_TRACK_PROBABILITY
from fusion_core.tracking.temporal import (
    FLICKER,
    TRACK_CONFIRMED,
    TemporalCall,
    decide,
    kept_candidates,
    own_decisions,
    temporal_evidence,
)

#: the tracking benchmark's class → the detection evaluation's
KITTI_CLASS = {"car": "Car", "pedestrian": "Pedestrian"}
SIMILARITY_TITLES = {
    "2d": "KITTI 2D-box IoU (trackeval's KITTI evaluation)",
    "3d": "3D IoU",
    "bev": "bird's-eye IoU",
}


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "track-eval",
        help="track boxes over a sequence and score the tracks: HOTA, CLEAR MOT, IDF1",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    parser.add_argument("dataset", help="a KITTI tracking root (label_02, oxts)")
    add_frame_arguments(parser, split_help="(object layout only; tracks need a sequence)")
    parser.add_argument(
        "--tracks",
        action="append",
        required=True,
        metavar="NAME=PATH",
        type=named_path,
        help="boxes to track and score, named (repeat: e.g. lidar=DETECTIONS fused=RUN/fused)",
    )
    parser.add_argument(
        "--similarity",
        default="2d,3d",
        type=lambda text: choices(text, SIMILARITIES, "--similarity"),
        help=f"comma-separated, of {', '.join(SIMILARITIES)} (default 2d,3d)",
    )
    parser.add_argument(
        "--classes",
        default=",".join(TRACKING_CLASSES),
        type=lambda text: choices(text, TRACKING_CLASSES, "--classes"),
        help="comma-separated, of car, pedestrian (default both)",
    )
    parser.add_argument(
        "--run",
        metavar="RUN",
        help="a run over these frames: its decisions with and without the temporal rule, and "
        "its candidates tracked before deciding",
    )
    parser.add_argument(
        "--score-calibration",
        metavar="TOML",
        help="map the --tracks sets' scores to probabilities with this score calibration file "
        "(e.g. resources/calibration/lidar_pointrcnn_car_tracking.toml) and keep a track when "
        "its boxes' mean probability is at least 0.5",
    )
    parser.add_argument("--tracker-config", metavar="TOML", help="tracker settings")
    parser.add_argument("--markdown", metavar="PATH", help="also write the tables here")
    parser.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    parser.set_defaults(func=run)


def named_path(text: str) -> tuple[str, str]:
    name, equals, path = text.partition("=")
    if not equals or not name or not path:
        raise argparse.ArgumentTypeError(f"expected NAME=PATH, got {text!r}")
    return name, path


def choices(text: str, allowed: tuple[str, ...], flag: str) -> tuple[str, ...]:
    names = tuple(n.strip().lower() for n in text.split(",") if n.strip())
    wrong = [n for n in names if n not in allowed]
    if not names or wrong:
        raise argparse.ArgumentTypeError(
            f"{flag}: expected comma-separated names of {', '.join(allowed)}, got {text!r}"
        )
    return names


def run(args: argparse.Namespace) -> int:
    dataset = dataset_of(args)
    if dataset.sequence is None:
        raise ConfigError(f"{args.dataset}: track-eval needs a tracking sequence, not frames")
    frame_ids = selected_ids(dataset, args.frames)
    config = (
        TrackerConfig()
        if args.tracker_config is None
        else load_toml(args.tracker_config, TrackerConfig, "tracker config")
    )
    names = [name for name, _ in args.tracks]
    if len(set(names)) != len(names):
        raise ConfigError(f"--tracks: a name is given twice in {names}")
    labels = dataset.sequence_labels
    tracked = {}
    sets_config = config if args.score_calibration is None else _for_probabilities(config)
    for name, path in args.tracks:
        boxes = _calibrated(read_sequence_boxes(path, dataset, frame_ids), args.score_calibration)
        tracks, frames = track_sequence(dataset, frame_ids, boxes, sets_config)
        tracked[name] = tracks.tracked_boxes(frames)
    temporal = (
        None if args.run is None else _temporal(args.run, dataset, frame_ids, config, args.classes)
    )
    if temporal is not None:
        tracked.update(temporal.tracked)
    scores = {
        similarity: {
            name: evaluate_tracking({dataset.sequence: (labels, boxes)}, similarity, args.classes)
            for name, boxes in tracked.items()
        }
        for similarity in args.similarity
    }
    span = f"sequence {dataset.sequence}, frames {frame_ids[0]}–{frame_ids[-1]}"
    markdown = (
        "\n\n".join(
            f"### Tracking, {span}, {SIMILARITY_TITLES[similarity]}\n\n" + tracking_table(by_name)
            for similarity, by_name in scores.items()
        )
        + "\n"
    )
    if temporal is not None:
        markdown += temporal.markdown()
    print(markdown, end="")
    if args.markdown:
        atomic_write_text(args.markdown, markdown)
    if args.json:
        figures = {
            similarity: {
                name: {cls: asdict(s) for cls, s in by_class.items()}
                for name, by_class in by_name.items()
            }
            for similarity, by_name in scores.items()
        }
        atomic_write_text(args.json, json.dumps(figures, indent=2) + "\n")
    return 0


def _calibrated(boxes: SequenceBoxes, calibration: str | None) -> SequenceBoxes:
    """The boxes with their scores mapped by the calibration file's knots (none: as they are)."""
    if calibration is None:
        return boxes
    knots = np.array(read_score_calibration(calibration), np.float64).reshape(-1, 2)
    scores = np.interp(boxes.boxes.score, knots[:, 0], knots[:, 1])
    return replace(boxes, boxes=replace(boxes.boxes, score=scores))


def _for_probabilities(config: TrackerConfig) -> TrackerConfig:
    """For boxes scored by probabilities: keep the tracks more likely right than wrong, unless
    the tracker config names a threshold."""
    if config.min_track_probability > 0:
        return config
    return replace(config, min_track_probability=CALIBRATED_TRACK_PROBABILITY)


@dataclass(frozen=True)
class _Temporal:
    """A run's decisions tracked with and without the temporal rule, its candidates tracked
    before deciding, and the per-frame detection metrics of each."""

    tracked: dict[str, SequenceBoxes]
    evaluations: dict[str, Evaluation]
    calls: tuple[TemporalCall, ...]

    def markdown(self) -> str:
        confirmed = sum(c.rule == TRACK_CONFIRMED for c in self.calls)
        flickers = sum(c.rule == FLICKER for c in self.calls)
        return (
            f"\n{confirmed} candidates kept by {TRACK_CONFIRMED}, {flickers} {FLICKER} findings"
            "\n\n### Per-frame detection metrics of the run's decisions, frame by frame and over "
            "time\n\n" + evaluation_markdown(self.evaluations)
        )


def _temporal(
    run_dir: str, dataset, frame_ids: list[str], config: TrackerConfig, classes: tuple[str, ...]
) -> _Temporal:
    run = RunFolder(run_dir)
    # each frame's own decisions: a sequence run's temporal pass is redone here
    results = [own_decisions(run.read_record(f).result) for f in frame_ids]
    indices = [dataset.frame_index(f) for f in frame_ids]
    poses = world_from_rect(dataset, frame_ids)
    candidates, kept = kept_candidates(results)
    _, evidence = temporal_evidence(candidates, kept, poses, indices, config)
    calls = decide(evidence)
    confirmed = [
        [c.evidence.index for c in calls if c.rule == TRACK_CONFIRMED and c.evidence.frame == i]
        for i in indices
    ]
    decided = {
        "fused": [r.boxes() for r in results],
        f"fused + {TRACK_CONFIRMED}": [
            Boxes3D.concatenate([r.boxes(), boxes[np.asarray(rows, int)]])
            for r, boxes, rows in zip(results, candidates, confirmed, strict=True)
        ],
    }
    tracked = {}
    for name, frames in decided.items():
        rules = [[o.provenance.rule.value for o in r.objects] for r in results]
        rules = [
            rule + [TRACK_CONFIRMED] * (len(boxes) - len(rule))
            for rule, boxes in zip(rules, frames, strict=True)
        ]
        tracks = track(frames, poses, config, frame_ids=indices, rules=rules)
        tracked[f"run {name}"] = tracks.tracked_boxes(frames)
    # track before deciding: every candidate, each track kept by its boxes' fused probability
    by_probability = _for_probabilities(config)
    tracks = track(candidates, poses, by_probability, frame_ids=indices)
    name = f"ranked, tracks of mean probability >= {CALIBRATED_TRACK_PROBABILITY:g}"
    tracked[f"run {name}"] = tracks.tracked_boxes(candidates)
    decided[name] = [boxes[ids >= 0] for boxes, ids in zip(candidates, tracks.ids, strict=True)]
    evaluations = {
        name: evaluate_frames(
            [
                frame_overlaps(f, dataset.labels(f), boxes)
                for f, boxes in zip(frame_ids, frames, strict=True)
            ],
            classes=[KITTI_CLASS[c] for c in classes],
        )
        for name, frames in decided.items()
    }
    return _Temporal(tracked, evaluations, calls)
