"""Tracks of the real drive: KITTI tracking 0001, frames 31-50, PointRCNN's detections."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.errors import DatasetError
from fusion_core.evaluation.tracking import evaluate_tracking
from fusion_core.kitti import (
    KittiDataset,
    SequenceBoxes,
    format_tracking_lines,
    read_tracking_file,
)
from fusion_core.model import Boxes3D
from fusion_core.tracking import track_sequence

FRAMES = [f"{i:06d}" for i in range(31, 51)]


@pytest.fixture(scope="module")
def pointrcnn(shared_root) -> SequenceBoxes:
    return read_tracking_file(shared_root / "kitti_tracking/detections/pointrcnn/0001.txt")


def one_track_per_box(frames) -> SequenceBoxes:
    """Every box its own track: detection without association."""
    frame_index = np.repeat(np.arange(31, 51), [len(b) for b in frames])
    return SequenceBoxes(frame_index, np.arange(len(frame_index)), Boxes3D.concatenate(frames))


def test_tracks_in_the_world_frame_follow_the_labelled_cars(tracking_dataset, pointrcnn):
    tracks, frames = track_sequence(tracking_dataset, FRAMES, pointrcnn)
    gt = tracking_dataset.sequence_labels
    tracked = evaluate_tracking({"0001": (gt, tracks.tracked_boxes(frames))}, "3d", ["car"])
    unlinked = evaluate_tracking({"0001": (gt, one_track_per_box(frames))}, "3d", ["car"])
    car, alone = tracked["car"], unlinked["car"]
    # association is what tracking adds: same detections, far better identities
    assert car.assa > alone.assa + 0.4 and car.idf1 > alone.idf1 + 0.4
    # a parked car stays put in the world: the tracks' speeds are those of the labelled cars
    speeds = [np.hypot(*t.states[-1, [7, 9]]) for t in tracks.tracks if t.hits >= 10]
    assert np.median(speeds) < 1.0


def test_a_sequence_without_ego_poses_is_refused(odometry_dataset, tmp_path, pointrcnn):
    # the odometry sample has poses; a copy of its folders without them has none
    root = tmp_path / "odometry"
    sequence = next((odometry_dataset.root / "sequences").iterdir())
    (root / "sequences").mkdir(parents=True)
    (root / "sequences" / sequence.name).symlink_to(sequence)
    dataset = KittiDataset(root)
    with pytest.raises(DatasetError, match="no ego poses"):
        track_sequence(dataset, dataset.frame_ids[:3], pointrcnn)


def test_label_02_written_back_reads_the_same(tracking_dataset, tmp_path):
    labels = tracking_dataset.sequence_labels
    path = tmp_path / "0001.txt"
    path.write_text(format_tracking_lines(labels, with_score=False))
    again = read_tracking_file(path)
    assert np.array_equal(again.frame_index, labels.frame_index)
    assert np.array_equal(again.track_id, labels.track_id)
    assert np.array_equal(again.boxes.class_name, labels.boxes.class_name)
    assert np.array_equal(again.boxes.truncated, labels.boxes.truncated)
    assert np.array_equal(again.boxes.occluded, labels.boxes.occluded)
    assert np.allclose(again.boxes.array7, labels.boxes.array7, atol=0.005)
