"""The LiDAR score calibration and the streams' confirmation rates re-estimated from reviewed
frames, shrunk towards the shipped values.

Every estimated probability (a calibration knot's probability, a detection or false-alarm rate)
is the posterior mean under a Beta prior centred on the shipped value ``q`` with the weight of
:data:`PRIOR_WEIGHT` observations: ``(W·q + Σ w·y) / (W + Σ w)`` over observations ``y`` (right
or not, matched or not) of weights ``w``. N observations move it N / (N + W) of the way from
``q`` to their own fraction. The weight is argued from the noise of those N: their fraction's
standard error is at most 0.5 / √N, of which the estimate takes N / (N + W), at most
1 / (4 √W) for any N (at N = W) — 0.046 for W = 30, so no number of reviewed frames moves a
probability by more than ~0.05 through chance alone; a real shift is followed a third of the way
after 15 observations (~5 reviewed frames of three cars) and half after 30 (~10 frames).

* **Calibration**: each LiDAR box of a reviewed frame, judged right or wrong against the
  frame's labels (:func:`~fusion_core.evaluation.calibration.judged`: 3D IoU ≥ 0.5 Car,
  0.25 Pedestrian / Cyclist), is an observation of the knots its raw score lies between, with
  the weights of the linear interpolation between them; the knots' probabilities are then made
  non-decreasing (weighted pool-adjacent-violators). A run without a calibration starts from
  the identity at the knots 0, 0.1, …, 1.
* **Rates**: each candidate of the frame's ranking that the other stream could see (a LiDAR box
  in the camera's view; a camera object with LiDAR support) is an observation of that stream's
  detection rate when it is right, of its false-alarm rate when it is wrong: matched or not.
  Pedestrian and Cyclist are pooled, as ``scripts/estimate_confirmation_rates.py`` pools them;
  only the classes the shipped rates file lists are estimated.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.evaluation.calibration import judged
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.fusion.probability import StreamRates, load_rates
from fusion_core.model import Boxes3D
from fusion_core.whatif.redecide import RecordedRun

#: the shipped value's weight, in observations (the module's docstring argues it)
PRIOR_WEIGHT = 30.0
#: the knots of a run that has no calibration: the identity at these raw scores
IDENTITY_KNOTS = tuple((k / 10, k / 10) for k in range(11))
#: rates are pooled over these groups of classes
GROUPS = {"Car": "Car", "Pedestrian": "person", "Cyclist": "person"}


@dataclass(frozen=True, slots=True)
class Evidence:
    """What one reviewed frame tells the estimates: ``scores`` (N,) the raw scores of its judged
    LiDAR boxes and ``right`` (N,) bool their outcome; ``camera`` / ``lidar``: the other
    stream's candidates that stream could see, counted by ``(group, right, matched)``."""

    scores: np.ndarray
    right: np.ndarray
    camera: Counter
    lidar: Counter


@dataclass(frozen=True, slots=True)
class Estimates:
    """The re-estimated ``calibration`` knots and ``camera_rates`` / ``lidar_rates``, and what
    they were made from: ``boxes`` judged LiDAR boxes, ``candidates`` the other stream could
    see."""

    calibration: tuple[tuple[float, float], ...]
    camera_rates: StreamRates
    lidar_rates: StreamRates
    boxes: int
    candidates: int


def evidence(run: RecordedRun, frame_id: str, truth: Boxes3D) -> Evidence:
    """The evidence of reviewed frame ``frame_id`` of ``run`` whose labels are ``truth``
    (label_2 boxes, rect)."""
    record = run.folder.read_record(frame_id)
    counted, right = judged(frame_overlaps(frame_id, truth, record.lidar))
    ranked = record.result.ranked
    _, outcome = judged(frame_overlaps(frame_id, truth, record.result.ranked_boxes()))
    camera, lidar = Counter(), Counter()
    for candidate, is_right in zip(ranked, outcome, strict=True):
        group = GROUPS.get(str(candidate.box.class_name[0]))
        if group is None:
            continue
        if candidate.lidar_index is not None and candidate.camera_view:
            camera[group, bool(is_right), candidate.camera_index is not None] += 1
        if candidate.camera_index is not None and candidate.lidar_view:
            lidar[group, bool(is_right), candidate.lidar_index is not None] += 1
    return Evidence(record.lidar.score[counted], right[counted], camera, lidar)


def estimate(
    config: FusionConfig, frames: Sequence[Evidence], weight: float = PRIOR_WEIGHT
) -> Estimates:
    """The calibration and rates of ``config`` re-estimated from the evidence of ``frames``,
    each shipped value weighing ``weight`` observations."""
    scores = np.concatenate([np.zeros(0), *(f.scores for f in frames)])
    right = np.concatenate([np.zeros(0, bool), *(f.right for f in frames)])
    camera = sum((f.camera for f in frames), Counter())
    lidar = sum((f.lidar for f in frames), Counter())
    knots = config.decisions.lidar_score_calibration or IDENTITY_KNOTS
    return Estimates(
        calibration_estimate(knots, scores, right, weight),
        rates_estimate(load_rates(config.camera_rates), camera, weight),
        rates_estimate(load_rates(config.lidar_rates), lidar, weight),
        len(scores),
        (camera + lidar).total(),
    )


def calibration_estimate(
    knots: Sequence[Sequence[float]], scores: np.ndarray, right: np.ndarray, weight: float
) -> tuple[tuple[float, float], ...]:
    """The (raw, probability) ``knots`` with each probability shrunk towards what the (N,) raw
    ``scores`` and their (N,) bool outcomes ``right`` say of it, non-decreasing."""
    raw, shipped = np.asarray(knots, np.float64).T
    basis = np.eye(len(raw))
    # (N, K): each score's weight on each knot, as np.interp spreads it (clamped outside)
    weights = np.stack([np.interp(scores, raw, basis[k]) for k in range(len(raw))], axis=1)
    seen = weights.sum(axis=0)
    estimate = (weight * shipped + weights.T @ right.astype(np.float64)) / (weight + seen)
    probability = _non_decreasing(estimate, weight + seen)
    return tuple((float(x), round(float(p), 4)) for x, p in zip(raw, probability, strict=True))


def rates_estimate(shipped: StreamRates, counts: Counter, weight: float) -> StreamRates:
    """Each class's rates of ``shipped`` shrunk towards the ``counts`` of its group's
    candidates by ``(group, right, matched)``; ``right`` / ``wrong`` add those counted."""
    estimated = {}
    for name, rates in shipped.items():
        group = GROUPS.get(name, name)
        hits, alarms = counts[group, True, True], counts[group, False, True]
        right = hits + counts[group, True, False]
        wrong = alarms + counts[group, False, False]
        estimated[name] = replace(
            rates,
            detection_rate=_shrunk(rates.detection_rate, hits, right, weight),
            false_alarm_rate=_shrunk(rates.false_alarm_rate, alarms, wrong, weight),
            right=rates.right + right,
            wrong=rates.wrong + wrong,
        )
    return estimated


def rates_toml(rates: StreamRates, head: str) -> str:
    """A rates file's text (``head`` its comment line) of ``rates``."""
    tables = [
        f"[{name}]\ndetection_rate = {r.detection_rate:.4f}\n"
        f"false_alarm_rate = {r.false_alarm_rate:.4f}\nright = {r.right}\nwrong = {r.wrong}\n"
        for name, r in rates.items()
    ]
    return f"# {head}\n\n" + "\n".join(tables)


def _shrunk(shipped: float, hits: int, seen: int, weight: float) -> float:
    """The posterior mean of a rate of prior ``shipped`` (``weight`` observations) after
    ``hits`` of ``seen``, to the 4 decimals of a rates file; kept below 1, as a rate must be."""
    return min(round((weight * shipped + hits) / (weight + seen), 4), 0.9999)


def _non_decreasing(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The weighted least-squares non-decreasing fit of ``values`` (pool adjacent violators)."""
    blocks: list[list[float]] = []  # [mean, weight, count]
    for value, w in zip(values, weights, strict=True):
        blocks.append([float(value), float(w), 1])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            (m2, w2, n2), (m1, w1, n1) = blocks.pop(), blocks.pop()
            blocks.append([(m1 * w1 + m2 * w2) / (w1 + w2), w1 + w2, n1 + n2])
    return np.concatenate([np.full(n, m) for m, _, n in blocks])
