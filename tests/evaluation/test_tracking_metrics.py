"""Tracking metrics: our wrapper gives trackeval's own figures, and the 3D similarity reads
the 3D boxes."""

from __future__ import annotations

import contextlib
import io
import sys

import numpy as np
import pytest
import trackeval

from fusion_core.errors import ConfigError
from fusion_core.evaluation.tracking import counted_only, evaluate_tracking
from fusion_core.kitti import SequenceBoxes
from fusion_core.model import Boxes3D

# A hand-made 6-frame sequence: (frame, track id, class, truncated, occluded, x1, y1, x2, y2,
# x, z). Ground truth: cars 1 and 2, car 4 truncated (ignored), a Van (a Car distractor), a
# DontCare region.
GT_ROWS = (
    [
        (f, 1, "Car", 0, 0, 100 + 10 * f, 150, 220 + 10 * f, 240, -4.0 + 0.5 * f, 15.0)
        for f in range(6)
    ]
    + [(f, 2, "Car", 0, 1, 600, 170, 700, 230, 2.0, 25.0) for f in range(6)]
    + [(f, 3, "Van", 0, 0, 900, 160, 1000, 240, 8.0, 20.0) for f in range(3)]
    + [(f, 4, "Car", 1, 0, 0, 180, 60, 300, -9.0, 8.0) for f in range(2)]
    + [(f, -1, "DontCare", -1, -1, 300, 170, 360, 200, -1000.0, -1000.0) for f in range(6)]
)
# The tracker: car 1 right, car 2 switches id at frame 3 and is missed at frame 5, the van is
# called a car, so is the truncated car 4, a false car in frames 1-2 and one inside the DontCare
# region.
TRACKER_ROWS = (
    [
        (f, 7, "Car", 0, 0, 102 + 10 * f, 152, 222 + 10 * f, 238, -3.9 + 0.5 * f, 15.1)
        for f in range(6)
    ]
    + [(f, 8 if f < 3 else 9, "Car", 0, 0, 605, 172, 702, 231, 2.1, 25.2) for f in range(5)]
    + [(f, 10, "Car", 0, 0, 905, 162, 1002, 238, 8.0, 20.1) for f in range(3)]
    + [(f, 13, "Car", 0, 0, 1, 181, 61, 299, -9.0, 8.1) for f in range(2)]
    + [(f, 11, "Car", 0, 0, 400, 100, 480, 160, 10.0, 30.0) for f in (1, 2)]
    + [(f, 12, "Car", 0, 0, 305, 171, 355, 199, -2.0, 40.0) for f in range(4)]
)
SIZE = (1.5, 1.6, 4.0)


def tracked(rows) -> SequenceBoxes:
    """The rows as read from a tracking file: truncation level l as the fraction l / 2."""
    return SequenceBoxes(
        np.array([r[0] for r in rows]),
        np.array([r[1] for r in rows]),
        Boxes3D.create(
            [r[2] for r in rows],
            [[r[9], 1.7, r[10]] for r in rows],
            np.tile(SIZE, (len(rows), 1)),
            np.zeros(len(rows)),
            score=np.ones(len(rows)),
            box2d=[r[5:9] for r in rows],
            truncated=[r[3] / 2 for r in rows],
            occluded=[r[4] for r in rows],
            alpha=np.zeros(len(rows)),
        ),
    )


def kitti_line(row, score: bool) -> str:
    f, i, name, trunc, occ, x1, y1, x2, y2, x, z = row
    h, w, length = SIZE
    line = f"{f} {i} {name} {trunc} {occ} 0 {x1} {y1} {x2} {y2} {h} {w} {length} {x} 1.7 {z} 0"
    return line + (" 1" if score else "") + "\n"


def trackevals_own(tmp_path) -> dict:
    """trackeval's KITTI 2D-box evaluation of the hand-made files, as its own scripts run it."""
    gt = tmp_path / "gt"
    (gt / "label_02").mkdir(parents=True)
    (gt / "evaluate_tracking.seqmap.training").write_text("0000 empty 000000 000006\n")
    (gt / "label_02" / "0000.txt").write_text("".join(kitti_line(r, False) for r in GT_ROWS))
    data = tmp_path / "trackers" / "mine" / "data"
    data.mkdir(parents=True)
    (data / "0000.txt").write_text("".join(kitti_line(r, True) for r in TRACKER_ROWS))
    config = {
        "GT_FOLDER": str(gt),
        "TRACKERS_FOLDER": str(tmp_path / "trackers"),
        "CLASSES_TO_EVAL": ["car"],
        "PRINT_CONFIG": False,
    }
    evaluator = trackeval.Evaluator(
        {
            "PRINT_CONFIG": False,
            "PRINT_RESULTS": False,
            "OUTPUT_SUMMARY": False,
            "OUTPUT_DETAILED": False,
            "PLOT_CURVES": False,
            "TIME_PROGRESS": False,
        }
    )
    metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR(), trackeval.metrics.Identity()]
    with contextlib.redirect_stdout(io.StringIO()):
        results, _ = evaluator.evaluate([trackeval.datasets.Kitti2DBox(config)], metrics)
    return results["Kitti2DBox"]["mine"]["COMBINED_SEQ"]["car"]


def test_our_2d_figures_are_trackevals_own(tmp_path):
    ours = evaluate_tracking({"0000": (tracked(GT_ROWS), tracked(TRACKER_ROWS))}, "2d", ["car"])
    theirs = trackevals_own(tmp_path)
    car = ours["car"]
    assert car.hota == pytest.approx(np.mean(theirs["HOTA"]["HOTA"]))
    assert car.deta == pytest.approx(np.mean(theirs["HOTA"]["DetA"]))
    assert car.assa == pytest.approx(np.mean(theirs["HOTA"]["AssA"]))
    assert car.mota == pytest.approx(theirs["CLEAR"]["MOTA"])
    assert car.motp == pytest.approx(theirs["CLEAR"]["MOTP"])
    assert car.idf1 == pytest.approx(theirs["Identity"]["IDF1"])
    assert (car.id_switches, car.fragmentations) == (
        theirs["CLEAR"]["IDSW"],
        theirs["CLEAR"]["Frag"],
    )
    # the case is not trivial: an id switch, misses and false positives all count
    assert car.id_switches == 1 and 0 < car.hota < 0.9 and car.mota < 0.9
    # car 2 is occluded 1 (scored), the truncated car 4, the van and the DontCare region are
    # not: 12 boxes, 2 tracks
    assert (car.gt_boxes, car.gt_tracks) == (12, 2)


@pytest.mark.parametrize("similarity", ["2d", "3d", "bev"])
def test_a_perfect_tracker_scores_one(similarity):
    gt = tracked(GT_ROWS)
    perfect = tracked([r for r in GT_ROWS if r[2] == "Car" and r[3] == 0])
    car = evaluate_tracking({"0000": (gt, perfect)}, similarity, ["car"])["car"]
    assert (car.hota, car.assa, car.mota, car.idf1, car.id_switches) == (1.0, 1.0, 1.0, 1.0, 0)


def test_the_3d_similarity_reads_the_3d_boxes():
    # the right 2D boxes, every 3D box 2 m too far
    gt = tracked(GT_ROWS)
    far = tracked([r[:10] + (r[10] + 2.0,) for r in GT_ROWS if r[2] == "Car" and r[3] == 0])
    scores = {s: evaluate_tracking({"0000": (gt, far)}, s, ["car"])["car"] for s in ("2d", "3d")}
    assert scores["2d"].hota == 1.0
    assert scores["3d"].hota < 0.5


def test_an_unknown_similarity_or_class_is_refused():
    gt = tracked(GT_ROWS)
    with pytest.raises(ValueError, match="similarity must be one of"):
        evaluate_tracking({"0000": (gt, gt)}, "giou")
    with pytest.raises(ValueError, match="classes must be among"):
        evaluate_tracking({"0000": (gt, gt)}, "2d", ["van"])


def test_without_trackeval_the_error_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "trackeval", None)  # as if not installed
    with pytest.raises(ConfigError, match="pip install --no-deps trackeval"):
        evaluate_tracking({}, "2d", ("car",))


def test_hota_at_one_threshold_counts_boxes_above_it_alone():
    gt = tracked(GT_ROWS)
    # cars 1 and 2 found by one track each, every 2D box 10 px off: IoU 0.82–0.85
    shifted = tracked(
        [
            r[:5] + (r[5] + 10, r[6], r[7] + 10) + r[8:]
            for r in GT_ROWS
            if r[2] == "Car" and r[3] == 0
        ]
    )
    car = evaluate_tracking({"0000": (gt, shifted)}, "2d", ["car"])["car"]
    assert car.hota_at(0.7) == 1.0 and car.hota_at(0.8) == 1.0
    assert car.hota_at(0.9) == 0.0 and car.hota < 0.9
    assert car.hota == pytest.approx(np.mean(car.hota_alpha))
    with pytest.raises(ValueError, match="alpha must be one of"):
        car.hota_at(0.72)


def test_counted_only_leaves_out_an_object_eval_does_not_count():
    # a car 20 px tall: under the hard limit of eval (25 px) but scored by the tracking benchmark
    small = [(f, 5, "Car", 0, 0, 750, 180, 790, 200, 12.0, 60.0) for f in range(6)]
    gt = tracked(GT_ROWS + small)
    perfect = tracked([r for r in GT_ROWS if r[2] == "Car" and r[3] == 0])
    everything = evaluate_tracking({"0000": (gt, perfect)}, "2d", ["car"])["car"]
    counted = evaluate_tracking({"0000": (counted_only(gt), perfect)}, "2d", ["car"])["car"]
    assert everything.hota < 1.0 and everything.gt_tracks == 3
    assert (counted.hota, counted.id_switches, counted.gt_tracks) == (1.0, 0, 2)
    # a box on it is no false positive either
    found = tracked([r for r in GT_ROWS if r[2] == "Car" and r[3] == 0] + small)
    assert evaluate_tracking({"0000": (counted_only(gt), found)}, "2d", ["car"])["car"].hota == 1.0
