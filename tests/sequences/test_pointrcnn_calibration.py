"""PointRCNN's score calibration (resources/configs/pointrcnn.toml), fitted on the 20 other
tracking sequences, holds on sequence 0001; and a config may name a score calibration file."""

from __future__ import annotations

import numpy as np
import pytest
from calibrate_lidar_scores import judged, tracking_outcomes

from fusion_core.config import PAPER_CONFIG, load_config
from fusion_core.errors import ConfigError
from fusion_core.evaluation.calibration import reliability
from fusion_core.kitti import read_tracking_file

CONFIG = PAPER_CONFIG.parent / "pointrcnn.toml"


def test_calibration_fitted_elsewhere_holds_on_0001(shared_root):
    """On 0001's 216 counted Car detections (frames 31–50) the calibrated scores' expected
    calibration error is under 0.1 — the sampling noise of a bin of ~25 detections — and their
    Brier score is well under that of the base rate, while the raw scores (−0.8 to 15) are
    not probabilities at all."""
    knots = np.array(load_config(CONFIG).decisions.lidar_score_calibration)
    tracking = shared_root / "kitti_tracking"
    found = read_tracking_file(tracking / "detections" / "pointrcnn" / "0001.txt")
    labels = read_tracking_file(tracking / "training" / "label_02" / "0001.txt")
    scores, right = [], []
    for index in range(31, 51):
        cars = found.frame(index)[0]
        cars = cars[cars.class_name == "Car"]
        counted, is_right = judged(cars, labels.frame(index)[0], "Car")
        scores.append(cars.score[counted])
        right.append(is_right[counted])
    scores, right = np.concatenate(scores), np.concatenate(right)
    assert len(scores) == 216 and scores.max() > 10
    probability = np.interp(scores, knots[:, 0], knots[:, 1])
    assert reliability(probability, right).ece < 0.1
    brier = np.mean((probability - right) ** 2)
    assert brier < 0.6 * np.mean((right.mean() - right) ** 2)


def test_calibration_refuses_the_held_out_sequence(shared_root, tmp_path):
    folder = shared_root / "kitti_tracking" / "score_calibration"
    with pytest.raises(SystemExit, match=r"held-out sequences \['0002'\]"):
        tracking_outcomes(folder / "pointrcnn", folder / "label_02", "Car", {"0002"})


def test_score_calibration_file_is_read_relative_to_the_config(tmp_path):
    (tmp_path / "knots.toml").write_text("lidar_score_calibration = [[0.0, 0.1], [5.0, 0.9]]\n")
    (tmp_path / "c.toml").write_text('[decisions]\nlidar_score_calibration = "knots.toml"\n')
    config = load_config(tmp_path / "c.toml")
    assert config.decisions.lidar_score_calibration == ((0.0, 0.1), (5.0, 0.9))
    (tmp_path / "knots.toml").write_text("other = 1\n")
    with pytest.raises(ConfigError, match=r"knots.toml: no lidar_score_calibration key"):
        load_config(tmp_path / "c.toml")
    (tmp_path / "c.toml").write_text('[decisions]\nlidar_score_calibration = "none.toml"\n')
    with pytest.raises(ConfigError, match=r"none.toml: no such score calibration file"):
        load_config(tmp_path / "c.toml")
