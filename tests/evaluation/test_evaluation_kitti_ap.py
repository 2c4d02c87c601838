"""The KITTI AP against the devkit: Point-GNN's published val figures, and a plain per-frame
re-statement of the devkit's matching on synthetic three-class detections."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.evaluation.evaluate import evaluate_folder, load_frame_overlaps
from fusion_core.evaluation.kitti_ap import N_SAMPLE_POINTS, kitti_ap, score_thresholds
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.evaluation.rules import (
    MAX_OCCLUSION,
    MAX_TRUNCATION,
    MIN_HEIGHT_PX,
    MIN_OVERLAP,
    NEIGHBOUR_CLASS,
)
from fusion_core.kitti import read_label, read_split
from fusion_core.model import Boxes3D


@pytest.fixture(scope="module")
def labels_dir(shared_root):
    return shared_root / "kitti" / "labels_full" / "label_2"


@pytest.fixture(scope="module")
def val_ids(shared_root):
    return read_split(shared_root / "kitti" / "ImageSets" / "val.txt")


def test_pointgnn_car_val_reproduces_the_devkit(shared_root, labels_dir):
    """Point-GNN (Car) on the 3769 val frames: the devkit's 3D AP R11 87.89 / 78.34 / 77.38."""
    evaluation = evaluate_folder(
        shared_root / "kitti" / "detections" / "pointgnn_car_val",
        labels_dir,
        split=shared_root / "kitti" / "ImageSets" / "val.txt",
        workers=2,
    )
    car = evaluation.kitti_ap.of("Car")
    print("Point-GNN Car val AP:", car)
    assert list(car.ap_3d.r11) == pytest.approx([87.89, 78.34, 77.38], abs=0.1)
    # Sanity of the other metrics: BEV above 3D, 2D above BEV at easy, every AP falls with
    # difficulty for 3D, and R40 close to R11.
    for grid in ("R11", "R40"):
        bev, box_3d = car.ap_bev.on_grid(grid), car.ap_3d.on_grid(grid)
        assert all(b >= t for b, t in zip(bev, box_3d, strict=True))
        assert car.ap_2d.on_grid(grid).easy >= bev.easy
        assert list(box_3d) == sorted(box_3d, reverse=True)
        assert np.allclose(list(car.ap_3d.r40), list(car.ap_3d.r11), atol=5)
    assert 85 < car.ap_2d.r11.moderate < 95 and 85 < car.ap_bev.r11.moderate < 95
    # These files carry alpha = 0 for every box: AOS is about half of the 2D AP, never above it.
    assert all(0.3 * b < a < b for a, b in zip(car.aos.r11, car.ap_2d.r11, strict=True))
    assert list(evaluation.kitti_ap.of("Pedestrian").ap_3d.r11) == [0.0, 0.0, 0.0]


def test_perfect_detections_give_ap_100_and_flipped_heading_aos_0(labels_dir, val_ids):
    frames, flipped = [], []
    for frame_id in val_ids[:600]:  # enough objects: with under 40 the devkit stays below 100
        labels = read_label(labels_dir / f"{frame_id}.txt")
        dets = _with_scores(labels[np.isin(labels.class_name, ["Car", "Pedestrian", "Cyclist"])])
        frames.append(frame_overlaps(frame_id, labels, dets))
        turned = Boxes3D(**{**_fields(dets), "alpha": dets.alpha + np.pi})
        flipped.append(frame_overlaps(frame_id, labels, turned))
    ap = kitti_ap(frames)
    ap_flipped = kitti_ap(flipped)
    for class_name in ("Car", "Pedestrian", "Cyclist"):
        for _, per_metric in ap.of(class_name).by_metric():
            for grid in (per_metric.r11, per_metric.r40):
                assert list(grid) == pytest.approx([100.0] * 3)
        flipped_ap = ap_flipped.of(class_name)
        assert list(flipped_ap.ap_2d.r40) == pytest.approx([100.0] * 3)
        assert list(flipped_ap.aos.r40) == pytest.approx([0.0] * 3, abs=1e-9)


def test_score_thresholds_follow_the_recall_steps():
    # 80 counted objects, 80 true positives with distinct scores: one threshold every 2 scores.
    scores = np.linspace(1.0, 0.01, 80)
    thresholds = score_thresholds(scores, 80)
    assert len(thresholds) == N_SAMPLE_POINTS
    assert np.all(np.diff(thresholds) < 0) and thresholds[-1] == scores[-1]
    assert len(score_thresholds(np.zeros(0), 10)) == 0


def test_matches_a_plain_statement_of_the_devkit(labels_dir, val_ids):
    """Vectorised AP == a per-frame loop written from the devkit's rules, on noisy synthetic
    detections of all three classes (neighbours, DontCare, small and off-class boxes included)."""
    rng = np.random.default_rng(4)
    frames = []
    for frame_id in val_ids[:250]:
        labels = read_label(labels_dir / f"{frame_id}.txt")
        frames.append(frame_overlaps(frame_id, labels, _noisy_detections(labels, rng)))
    ap = kitti_ap(frames)
    for class_name in ("Car", "Pedestrian", "Cyclist"):
        per_class = ap.of(class_name)
        for metric, per_metric in (
            ("2d", per_class.ap_2d),
            ("bev", per_class.ap_bev),
            ("3d", per_class.ap_3d),
        ):
            expected, expected_aos = _reference_curves(frames, class_name, metric)
            for grid, indices in (("R11", slice(0, None, 4)), ("R40", slice(1, None))):
                divisor = 11 if grid == "R11" else 40
                want = expected[:, indices].sum(axis=1) / divisor * 100
                assert list(per_metric.on_grid(grid)) == pytest.approx(want, abs=1e-9)
                if metric == "2d":
                    want_aos = expected_aos[:, indices].sum(axis=1) / divisor * 100
                    assert list(per_class.aos.on_grid(grid)) == pytest.approx(want_aos, abs=1e-9)
        assert 10 < per_class.ap_3d.r40.moderate < 95  # the case is not degenerate


def test_missing_result_file_for_a_split_frame_is_an_error(tmp_path, labels_dir):
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "000001.txt").write_text("")
    split = tmp_path / "split.txt"
    split.write_text("000001\n000002\n")
    from fusion_core.errors import DatasetError

    with pytest.raises(DatasetError, match=r"1 of the 2 frames.*000002\.txt"):
        evaluate_folder(tmp_path / "results", labels_dir, split=split)
    assert load_frame_overlaps(tmp_path / "results", labels_dir, ["000001"])[0].det.score.size == 0


# --- helpers -------------------------------------------------------------------------------


def _fields(boxes: Boxes3D) -> dict:
    return {name: getattr(boxes, name) for name in Boxes3D.__dataclass_fields__}


def _with_scores(boxes: Boxes3D, score=None) -> Boxes3D:
    score = np.linspace(0.99, 0.5, len(boxes)) if score is None else score
    return Boxes3D(**{**_fields(boxes), "score": np.asarray(score, float)})


def _noisy_detections(labels: Boxes3D, rng) -> Boxes3D:
    """Jittered copies of the objects (Van → Car, Person_sitting → Pedestrian, some dropped,
    some duplicated), false positives, a box on each DontCare region and a short off-class box."""
    names = labels.class_name
    keep = np.isin(names, ["Car", "Pedestrian", "Cyclist", "Van", "Person_sitting", "DontCare"])
    keep &= rng.random(len(names)) < 0.85
    src = labels[np.flatnonzero(keep)]
    src = src[
        np.concatenate([np.arange(len(src)), rng.integers(0, max(len(src), 1), 2)[: len(src)]])
    ]
    n = len(src)
    dontcare = src.class_name == "DontCare"
    name = np.where(src.class_name == "Van", "Car", src.class_name)
    name = np.where(name == "Person_sitting", "Pedestrian", name)
    name = np.where(dontcare, rng.choice(["Car", "Pedestrian", "Cyclist"], n), name)
    noise = rng.uniform(0.1, 1.5, (n, 1))  # from near-exact to well off
    location = src.location + noise * rng.normal(0, 0.12, (n, 3)) * [1, 0.3, 1]
    dims = src.dimensions * (1 + noise * rng.normal(0, 0.03, (n, 3)))
    dims = np.where(dontcare[:, None], [1.6, 1.7, 4.0], dims)
    location = np.where(dontcare[:, None], [0.0, 1.6, 30.0], location)
    box2d = src.box2d + noise * rng.normal(0, 4, (n, 4))
    detections = Boxes3D.create(
        name,
        location,
        dims,
        src.rotation_y + noise[:, 0] * rng.normal(0, 0.08, n),
        score=np.clip(1.2 - noise[:, 0] / 1.5 + rng.normal(0, 0.1, n), 0.01, 1),
        box2d=box2d,
        alpha=src.alpha + rng.normal(0, 0.4, n),
    )
    m = 3
    false = Boxes3D.create(
        rng.choice(["Car", "Pedestrian", "Cyclist", "Misc"], m),
        np.column_stack([rng.uniform(-15, 15, m), rng.uniform(1, 2, m), rng.uniform(5, 50, m)]),
        np.tile([1.6, 1.7, 4.0], (m, 1)),
        rng.uniform(-3, 3, m),
        score=rng.random(m) * 0.7,
        box2d=np.column_stack(
            [np.full(m, 100.0), np.full(m, 150.0), np.full(m, 180.0), 150 + rng.uniform(10, 80, m)]
        ),
        alpha=rng.uniform(-3, 3, m),
    )
    return Boxes3D.concatenate([detections, false])


def _reference_curves(frames, class_name, metric):
    """(3, 41) precision and AOS curves per difficulty, one frame and one object at a time."""
    min_overlap = MIN_OVERLAP[class_name]
    precision = np.zeros((3, N_SAMPLE_POINTS))
    aos = np.zeros((3, N_SAMPLE_POINTS))
    for difficulty in range(3):
        prepared = [_reference_flags(f, class_name, difficulty) for f in frames]
        n_valid = sum(int((p[0] == 0).sum()) for p in prepared)
        scores = []
        for frame, (ig_gt, ig_det) in zip(frames, prepared, strict=True):
            scores += _reference_frame(frame, metric, ig_gt, ig_det, min_overlap, None)[4]
        thresholds = _reference_thresholds(np.array(scores), n_valid)
        pr = np.zeros((len(thresholds), 4))
        for t, thresh in enumerate(thresholds):
            for frame, (ig_gt, ig_det) in zip(frames, prepared, strict=True):
                tp, fp, fn, sim, _ = _reference_frame(
                    frame, metric, ig_gt, ig_det, min_overlap, thresh
                )
                pr[t] += [tp, fp, fn, sim]
        for t in range(len(thresholds)):
            precision[difficulty, t] = pr[t, 0] / (pr[t, 0] + pr[t, 1])
            aos[difficulty, t] = pr[t, 3] / (pr[t, 0] + pr[t, 1])
        for t in range(len(thresholds)):
            precision[difficulty, t] = precision[difficulty, t:].max()
            aos[difficulty, t] = aos[difficulty, t:].max()
    return precision, aos


def _reference_flags(frame, class_name, difficulty):
    neighbour = NEIGHBOUR_CLASS.get(class_name, "")
    ig_gt = []
    for i in range(len(frame.gt)):
        name = frame.gt.class_name[i]
        valid = 1 if name == class_name else (0 if name == neighbour else -1)
        height = frame.gt.box2d[i, 3] - frame.gt.box2d[i, 1]
        hard = (
            frame.gt.occluded[i] > MAX_OCCLUSION[difficulty]
            or frame.gt.truncated[i] > MAX_TRUNCATION[difficulty]
            or height <= MIN_HEIGHT_PX[difficulty]
        )
        ig_gt.append(0 if valid == 1 and not hard else (1 if valid == 0 or valid == 1 else -1))
    ig_det = []
    for j in range(len(frame.det)):
        height = abs(frame.det.box2d[j, 3] - frame.det.box2d[j, 1])
        if height < MIN_HEIGHT_PX[difficulty]:
            ig_det.append(1)
        else:
            ig_det.append(0 if frame.det.class_name[j] == class_name else -1)
    return np.array(ig_gt), np.array(ig_det)


def _reference_frame(frame, metric, ig_gt, ig_det, min_overlap, thresh):
    compute_fp = thresh is not None
    overlap = frame.overlap(metric)
    score = frame.det.score
    assigned = np.zeros(len(frame.det), bool)
    below = score < thresh if compute_fp else np.zeros(len(frame.det), bool)
    tp = fp = fn = 0
    similarity = 0.0
    tp_scores = []
    for i in range(len(frame.gt)):
        if ig_gt[i] == -1:
            continue
        best, found, best_overlap, took_ignored = -1, False, 0.0, False
        for j in range(len(frame.det)):
            if ig_det[j] == -1 or assigned[j] or below[j] or not overlap[i, j] > min_overlap:
                continue
            if not compute_fp:
                if not found or score[j] > score[best]:
                    best, found = j, True
            elif ig_det[j] == 0 and (overlap[i, j] > best_overlap or took_ignored):
                best, found, best_overlap, took_ignored = j, True, overlap[i, j], False
            elif ig_det[j] == 1 and not found:
                best, found, took_ignored = j, True, True
        if not found:
            fn += ig_gt[i] == 0
        elif ig_gt[i] == 1 or ig_det[best] == 1:
            assigned[best] = True
        else:
            tp += 1
            tp_scores.append(score[best])
            similarity += (1 + np.cos(frame.gt.alpha[i] - frame.det.alpha[best])) / 2
            assigned[best] = True
    if compute_fp:
        inside = (
            frame.dontcare_fraction > min_overlap if metric == "2d" else np.zeros(len(score), bool)
        )
        fp = int((~assigned & (ig_det == 0) & ~below & ~inside).sum())
    return tp, fp, fn, similarity, tp_scores


def _reference_thresholds(scores, n_valid):
    scores = np.sort(scores)[::-1]
    current, kept = 0.0, []
    for i, score in enumerate(scores):
        left = (i + 1) / n_valid
        right = (i + 2) / n_valid if i < len(scores) - 1 else left
        if (right - current) < (current - left) and i < len(scores) - 1:
            continue
        kept.append(score)
        current += 1 / (N_SAMPLE_POINTS - 1.0)
    return kept
