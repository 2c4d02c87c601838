"""Temporal lint: per track of a sequence, what its boxes over time say is wrong.

A right track is one physical object: a rigid one keeps its size, no body turns about in a
tenth of a second, an object keeps its class, is labelled in every frame between its first and
its last, moves no faster and accelerates no harder than its class can, and a box of an object
whose LiDAR points stay put stays put too. The rules (:class:`~.findings.LintRule`):
``size-changes``, ``heading-flip``, ``class-flip``, ``track-gap``, ``speed``, ``acceleration``
and ``box-drift``. Positions and headings are compared in the sequence's world frame (velo of
the drive's frame 0: x forward, y left, z up, metres), ego motion removed; docs/lint.md argues
every threshold of :class:`TemporalThresholds`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from fusion_core.classes import DONTCARE
from fusion_core.geometry import points_in_boxes_rect, wrap_angle
from fusion_core.kitti import KittiDataset, SequenceBoxes
from fusion_core.lint.checks import FUSED, LABEL
from fusion_core.lint.findings import Flag, LintFinding, LintRule, Severity
from fusion_core.model import Boxes3D
from fusion_core.runs import RunFolder
from fusion_core.tracking.sequence import world_from_rect

#: the rules of this module, the ones that read a track over time
TEMPORAL_RULES = frozenset(
    {
        LintRule.SIZE_CHANGES,
        LintRule.HEADING_FLIP,
        LintRule.CLASS_FLIP,
        LintRule.TRACK_GAP,
        LintRule.SPEED,
        LintRule.ACCELERATION,
        LintRule.BOX_DRIFT,
    }
)
#: classes of one rigid body, whose box keeps its l × w × h
RIGID = frozenset({"Car", "Van", "Truck", "Tram"})
#: classes one of which is easily taken for the other (a class flip between them is a warning)
NEIGHBOURS = frozenset({("Car", "Van"), ("Van", "Truck"), ("Pedestrian", "Person_sitting")})


@dataclass(frozen=True, slots=True)
class MotionLimit:
    """What a class's bodies cannot exceed: ``speed_mps`` (m/s), ``acceleration_mps2``
    (braking, traction and cornering together, m/s²) and ``yaw_rate_rps`` (rad/s)."""

    speed_mps: float
    acceleration_mps2: float
    yaw_rate_rps: float


#: docs/lint.md, "Temporal rules": tyre friction bounds a vehicle's acceleration (μ ≈ 1.2 on
#: dry asphalt) and, with its turning circle, its yaw rate √(μ g / R); the fastest sprint a
#: person's (12.4 m/s); trams brake at most 3 m/s² and run at most 80 km/h
MOTION_LIMITS: dict[str, MotionLimit] = {
    "Car": MotionLimit(70.0, 12.0, 1.5),
    "Van": MotionLimit(60.0, 12.0, 1.5),
    "Truck": MotionLimit(40.0, 8.0, 0.9),
    "Tram": MotionLimit(25.0, 3.0, 0.5),
    "Cyclist": MotionLimit(25.0, 8.0, 2.0),
    "Pedestrian": MotionLimit(12.5, 10.0, 2 * np.pi),
    "Person_sitting": MotionLimit(12.5, 10.0, 2 * np.pi),
}


@dataclass(frozen=True, slots=True, kw_only=True)
class TemporalThresholds:
    """Thresholds of the temporal rules (metres, fractions, seconds, degrees, counts).

    ``size_change_warning_m`` / ``_error_m`` and ``size_change_warning`` / ``_error`` (a
    fraction): a rigid box's height, width or length may depart from its track's median by the
    larger of the two before a warning / an error. ``flip_deg``: a heading change between two
    observations this close to 180° or closer is a flip, where the class cannot turn that far
    in the time between them. ``position_slack_m``: how far a right box's centre may lie from
    its object's (the motion rules subtract it from each displacement);
    ``acceleration_window_s``: the baseline of each velocity the acceleration compares.
    ``drift_margin_m``: the first box of a track, grown by this on each side, holds the points
    whose centroid tells whether the object moves; ``static_m``: it moves less than this, the
    object is static; ``drift_warning_m`` / ``_error_m``: how much further than its points its
    box may then move;
    ``drift_min_points``: the points needed in each frame to judge it, above the box's bottom
    slab of ``clearance_m``.
    """

    size_change_warning_m: float = 0.3
    size_change_warning: float = 0.1
    size_change_error_m: float = 0.6
    size_change_error: float = 0.2
    flip_deg: float = 30.0
    position_slack_m: float = 0.3
    acceleration_window_s: float = 0.5
    drift_margin_m: float = 1.0
    static_m: float = 1.0
    drift_warning_m: float = 1.0
    drift_error_m: float = 2.0
    drift_min_points: int = 20
    clearance_m: float = 0.25


DEFAULT_TEMPORAL = TemporalThresholds()


@dataclass(frozen=True, slots=True)
class TrackedBoxes:
    """A sequence's boxes with their tracks, the input of :func:`lint_tracks`.

    ``frame_ids``: the T frames, in time order; ``time_s``: (T,) seconds; ``world_from_rect``:
    (T, 4, 4) each frame's rect → world; ``boxes[t]``: frame t's boxes (rect frame);
    ``track_ids[t]``, ``object_ids[t]``: (N_t,) int each box's track (-1: none) and its id in
    the findings; ``points_velo``: frame t → its scan (N, ≥3) velo, for ``box-drift`` (None:
    not judged), with ``velo_to_rect`` (T, 4, 4) each frame's calibration; ``subject``:
    ``"label"`` or ``"fused"``.
    """

    frame_ids: tuple[str, ...]
    time_s: np.ndarray
    world_from_rect: np.ndarray
    boxes: tuple[Boxes3D, ...]
    track_ids: tuple[np.ndarray, ...]
    object_ids: tuple[np.ndarray, ...]
    points_velo: Callable[[int], np.ndarray] | None
    subject: str
    velo_to_rect: tuple[np.ndarray, ...] = ()
    _world_points: dict[int, np.ndarray] = field(default_factory=dict, repr=False, compare=False)

    def world_points(self, t: int) -> np.ndarray:
        """(N, 3) frame ``t``'s scan in the world frame (computed once a frame)."""
        cache = self._world_points
        if t not in cache:
            velo = np.asarray(self.points_velo(t))[:, :3].astype(np.float64)
            world_from_velo = self.world_from_rect[t] @ self.velo_to_rect[t]
            cache[t] = velo @ world_from_velo[:3, :3].T + world_from_velo[:3, 3]
        return cache[t]

    def tracks(self) -> dict[int, list[tuple[int, int]]]:
        """Track id → its observations ``(t, row)`` in time order."""
        held: dict[int, list[tuple[int, int]]] = {}
        for t, ids in enumerate(self.track_ids):
            for row, track_id in enumerate(ids.tolist()):
                if track_id >= 0:
                    held.setdefault(track_id, []).append((t, row))
        return held


def label_tracks(
    dataset: KittiDataset,
    frame_ids: Sequence[str],
    labels: SequenceBoxes | None = None,
    with_points: bool = True,
) -> TrackedBoxes:
    """A sequence's labels of ``frame_ids`` as :class:`TrackedBoxes`: ``labels`` (a tracking
    label file's boxes; default the dataset's ``label_02``), each label's id its row among its
    frame's lines (DontCare rows without a track)."""
    labels = dataset.sequence_labels if labels is None else labels
    frames = [labels.frame(dataset.frame_index(f)) for f in frame_ids]
    boxes = tuple(b for b, _ in frames)
    track_ids = tuple(np.where(b.class_name == DONTCARE, -1, ids) for b, ids in frames)
    object_ids = tuple(np.arange(len(b)) for b in boxes)
    return _tracked(dataset, frame_ids, boxes, track_ids, object_ids, LABEL, with_points)


def run_tracks(run: RunFolder, dataset: KittiDataset, with_points: bool = True) -> TrackedBoxes:
    """A sequence run's fused objects as :class:`TrackedBoxes`, each with its track id of the
    sequence pass (-1: none) and its object id."""
    frame_ids = run.frame_ids()
    boxes, track_ids, object_ids = [], [], []
    for frame_id in frame_ids:
        objects = run.read_record(frame_id).result.objects
        boxes.append(Boxes3D.concatenate([o.box for o in objects]) if objects else Boxes3D.empty())
        track_ids.append([-1 if o.track_id is None else o.track_id for o in objects])
        object_ids.append([o.object_id for o in objects])
    return _tracked(dataset, frame_ids, boxes, track_ids, object_ids, FUSED, with_points)


def run_temporal_findings(
    run: RunFolder, dataset: KittiDataset, thresholds: TemporalThresholds = DEFAULT_TEMPORAL
) -> list[LintFinding]:
    """The temporal findings of a sequence run's fused objects; none for a run without
    ``tracks.json`` (object frames, a sequence pass not done)."""
    if not run.tracks_path.is_file():
        return []
    return lint_tracks(run_tracks(run, dataset), thresholds)


def _tracked(
    dataset: KittiDataset,
    frame_ids: Sequence[str],
    boxes: Sequence[Boxes3D],
    track_ids: Sequence,
    object_ids: Sequence,
    subject: str,
    with_points: bool,
) -> TrackedBoxes:
    """:class:`TrackedBoxes` of the dataset's frames; :class:`DatasetError` without ego poses."""
    world = world_from_rect(dataset, frame_ids)
    poses = dataset.ego_poses()
    frames = [dataset.frame(f) for f in frame_ids]
    return TrackedBoxes(
        tuple(frame_ids),
        np.array([poses.time(dataset.frame_index(f)) for f in frame_ids]),
        world,
        tuple(boxes),
        tuple(np.asarray(t, np.int64) for t in track_ids),
        tuple(np.asarray(o, np.int64) for o in object_ids),
        (lambda t: frames[t].points_velo) if with_points else None,
        subject,
        tuple(f.calib.velo_to_rect for f in frames),
    )


def lint_tracks(
    tracked: TrackedBoxes, thresholds: TemporalThresholds = DEFAULT_TEMPORAL
) -> list[LintFinding]:
    """Every temporal finding of ``tracked``, each on the box of the frame it names, by track."""
    findings = []
    for observations in tracked.tracks().values():
        track = _Track(tracked, observations)
        for t, row, flag in (
            *_size_flags(track, thresholds),
            *_heading_flags(track, thresholds),
            *_class_flags(track),
            *_gap_flags(track),
            *_motion_flags(track, thresholds),
            *_drift_flags(track, thresholds),
        ):
            findings.append(
                LintFinding.of(
                    flag,
                    tracked.frame_ids[t],
                    tracked.subject,
                    int(tracked.object_ids[t][row]),
                    str(tracked.boxes[t].class_name[row]),
                )
            )
    return findings


class _Track:
    """One track's observations: ``t`` (K,) frame positions, ``rows`` (K,), ``time_s`` (K,),
    ``classes`` (K,), ``hwl`` (K, 3), ``xyz`` (K, 3) bottom centres and ``yaw`` (K,) length
    axis headings, world frame; ``class_name`` the track's most frequent class."""

    def __init__(self, tracked: TrackedBoxes, observations: list[tuple[int, int]]):
        self.tracked = tracked
        self.t = np.array([t for t, _ in observations])
        self.rows = np.array([r for _, r in observations])
        self.time_s = tracked.time_s[self.t]
        picked = [tracked.boxes[t][[r]] for t, r in observations]
        self.classes = np.array([str(b.class_name[0]) for b in picked])
        self.class_name = Counter(self.classes.tolist()).most_common(1)[0][0]
        self.hwl = np.array([b.dimensions[0] for b in picked])
        location = np.array([b.location[0] for b in picked])
        ry = np.array([b.rotation_y[0] for b in picked])
        world = tracked.world_from_rect[self.t]  # (K, 4, 4)
        self.xyz = np.einsum("kij,kj->ki", world[:, :3, :3], location) + world[:, :3, 3]
        axis = np.stack([np.cos(ry), np.zeros_like(ry), -np.sin(ry)], axis=1)  # rect length axis
        axis = np.einsum("kij,kj->ki", world[:, :3, :3], axis)
        self.yaw = np.arctan2(axis[:, 1], axis[:, 0])

    def at(self, k: int) -> tuple[int, int]:
        return int(self.t[k]), int(self.rows[k])


def _size_flags(track: _Track, th: TemporalThresholds):
    """``size-changes``: a rigid track's box whose h, w or l departs from the track's median."""
    if track.class_name not in RIGID or len(track.t) < 3:
        return
    median = np.median(track.hwl, axis=0)
    for k in range(len(track.t)):
        change = np.abs(track.hwl[k] - median)
        worst = int(np.argmax(change / np.maximum(median, 1e-6)))
        severity = None
        for limit_m, limit, level in (
            (th.size_change_error_m, th.size_change_error, Severity.ERROR),
            (th.size_change_warning_m, th.size_change_warning, Severity.WARNING),
        ):
            if severity is None and change[worst] > max(limit_m, limit * median[worst]):
                severity = level
        if severity is None:
            continue
        name = "hwl"[worst]
        yield (
            *track.at(k),
            Flag(
                LintRule.SIZE_CHANGES,
                severity,
                f"{name} {track.hwl[k, worst]:.2f} m where its track's median is "
                f"{median[worst]:.2f} m: a rigid {track.class_name} keeps its size",
                (
                    ("dimension", name),
                    ("size_m", round(float(track.hwl[k, worst]), 2)),
                    ("track_median_m", round(float(median[worst]), 2)),
                    ("frames", len(track.t)),
                ),
            ),
        )


def _heading_flags(track: _Track, th: TemporalThresholds):
    """``heading-flip``: the observations whose heading is turned by about π from the track's
    majority, each flip between two observations closer in time than the class needs to turn
    about."""
    limit = MOTION_LIMITS.get(track.class_name)
    if limit is None or len(track.t) < 2:
        return
    turn = np.abs(wrap_angle(np.diff(track.yaw)))
    flips = (turn >= np.pi - np.radians(th.flip_deg)) & (
        turn > limit.yaw_rate_rps * np.diff(track.time_s)
    )
    parity = np.concatenate([[0], np.cumsum(flips) % 2])
    if not flips.any():
        return
    majority = int(parity.sum() * 2 > len(parity))  # ties: the first frames' heading
    kept = np.flatnonzero(parity == majority)
    for k in np.flatnonzero(parity != majority):
        neighbour = kept[np.argmin(np.abs(kept - k))]
        degrees = float(np.degrees(abs(wrap_angle(track.yaw[k] - track.yaw[neighbour]))))
        yield (
            *track.at(k),
            Flag(
                LintRule.HEADING_FLIP,
                Severity.ERROR,
                f"heading turned by {degrees:.0f}° from the rest of its track "
                f"(a {track.class_name} turns at most {np.degrees(limit.yaw_rate_rps):.0f}°/s)",
                (
                    ("turn_deg", round(degrees, 1)),
                    ("flipped_frames", int((parity != majority).sum())),
                    ("frames", len(track.t)),
                ),
            ),
        )


def _class_flags(track: _Track):
    """``class-flip``: the observations of another class than the track's most frequent."""
    for k in np.flatnonzero(track.classes != track.class_name):
        pair = tuple(sorted((str(track.classes[k]), track.class_name)))
        neighbours = pair in NEIGHBOURS or pair[::-1] in NEIGHBOURS
        yield (
            *track.at(k),
            Flag(
                LintRule.CLASS_FLIP,
                Severity.WARNING if neighbours else Severity.ERROR,
                f"{track.classes[k]} in a track of {track.class_name} "
                f"({int((track.classes == track.class_name).sum())} of {len(track.t)} frames)",
                (("track_class", track.class_name), ("frames", len(track.t))),
            ),
        )


def _gap_flags(track: _Track):
    """``track-gap``: the first observation after frames inside the track without its box."""
    for k in np.flatnonzero(np.diff(track.t) > 1) + 1:
        first, last = int(track.t[k - 1]) + 1, int(track.t[k]) - 1
        frame_ids = track.tracked.frame_ids
        yield (
            *track.at(k),
            Flag(
                LintRule.TRACK_GAP,
                Severity.WARNING,
                f"back after {last - first + 1} frame(s) without a box "
                f"({frame_ids[first]}–{frame_ids[last]})",
                (
                    ("missing_frames", last - first + 1),
                    ("first_missing", frame_ids[first]),
                    ("last_missing", frame_ids[last]),
                ),
            ),
        )


def _motion_flags(track: _Track, th: TemporalThresholds):
    """``speed`` between consecutive observations and ``acceleration`` between the velocities
    over ``acceleration_window_s`` before and after an observation (its local maximum only:
    one displaced box raises the windows that end on it too), each displacement less the
    position slack of both ends."""
    limit = MOTION_LIMITS.get(track.class_name)
    if limit is None or len(track.t) < 2:
        return
    step = np.linalg.norm(np.diff(track.xyz[:, :2], axis=0), axis=1)
    dt = np.diff(track.time_s)
    speed = np.maximum(step - 2 * th.position_slack_m, 0) / dt
    fast = speed > limit.speed_mps
    # a box out and back (two fast steps in a row) is the one between them
    for k in np.flatnonzero(fast & ~np.concatenate([[False], fast[:-1]])) + 1:
        k_step = k - 1  # the step into it
        yield (
            *track.at(k),
            Flag(
                LintRule.SPEED,
                Severity.ERROR,
                f"moved {step[k_step]:.1f} m in {dt[k_step]:.2f} s: at least "
                f"{speed[k_step]:.0f} m/s, a {track.class_name} reaches {limit.speed_mps:.0f} m/s",
                (
                    ("step_m", round(float(step[k_step]), 2)),
                    ("dt_s", round(float(dt[k_step]), 3)),
                    ("speed_mps", round(float(speed[k_step]), 1)),
                    ("limit_mps", limit.speed_mps),
                ),
            ),
        )
    acceleration = _accelerations(track, th)
    gaps = np.abs(track.time_s[:, None] - track.time_s[None, :])
    window = gaps <= th.acceleration_window_s + 1e-6
    for k in np.flatnonzero(acceleration > limit.acceleration_mps2):
        if acceleration[k] < np.nanmax(np.where(window[k], acceleration, np.nan)):
            continue
        yield (
            *track.at(k),
            Flag(
                LintRule.ACCELERATION,
                Severity.ERROR,
                f"at least {acceleration[k]:.0f} m/s² about this frame: a {track.class_name} "
                f"reaches {limit.acceleration_mps2:.0f} m/s²",
                (
                    ("acceleration_mps2", round(float(acceleration[k]), 1)),
                    ("limit_mps2", limit.acceleration_mps2),
                    ("window_s", th.acceleration_window_s),
                ),
            ),
        )


def _accelerations(track: _Track, th: TemporalThresholds) -> np.ndarray:
    """(K,) the least acceleration (m/s²) consistent with the positions about each observation
    within their slack, between its velocities over ``acceleration_window_s`` before and after
    it (NaN at the track's ends)."""
    window_s = th.acceleration_window_s
    out = np.full(len(track.t), np.nan)
    for k in range(1, len(track.t) - 1):
        # the observations a window away, or the track's ends where it is shorter
        b = max(np.searchsorted(track.time_s, track.time_s[k] - window_s + 1e-6) - 1, 0)
        a = min(np.searchsorted(track.time_s, track.time_s[k] + window_s - 1e-6), len(track.t) - 1)
        t_before, t_after = track.time_s[k] - track.time_s[b], track.time_s[a] - track.time_s[k]
        v_before = (track.xyz[k, :2] - track.xyz[b, :2]) / t_before
        v_after = (track.xyz[a, :2] - track.xyz[k, :2]) / t_after
        slack = 2 * th.position_slack_m * (1 / t_before + 1 / t_after)
        dv = max(float(np.linalg.norm(v_after - v_before)) - slack, 0.0)
        out[k] = dv / ((t_before + t_after) / 2)
    return out


def _drift_flags(track: _Track, th: TemporalThresholds):
    """``box-drift``: a track whose points, inside its first box grown by ``drift_margin_m``,
    stay within ``static_m`` of where they were in its first frame (the bird's-eye translation
    that lays them on the first frame's, :func:`_points_shift`) while its box moves more than
    ``drift_warning_m`` further: one finding, on the observation whose box drifted most."""
    tracked = track.tracked
    if tracked.points_velo is None or len(track.t) < 2:
        return
    reference = np.concatenate([track.xyz[0], track.hwl[0], [track.yaw[0]]])
    points = [
        _points_in_world_box(tracked, int(t), reference, th.drift_margin_m, th.clearance_m)[:, :2]
        for t in track.t
    ]
    judged = np.array([len(p) >= th.drift_min_points for p in points])
    if not judged[0] or judged.sum() < 2:
        return
    shifts = np.array(
        [_points_shift(p, points[0]) if ok else 0.0 for p, ok in zip(points, judged, strict=True)]
    )
    box_moved = np.linalg.norm(track.xyz[:, :2] - track.xyz[0, :2], axis=1)
    drift = np.where(judged, box_moved - shifts.max(), 0.0)
    k = int(np.argmax(drift))
    if shifts.max() > th.static_m or drift[k] <= th.drift_warning_m:
        return
    severity = Severity.ERROR if drift[k] > th.drift_error_m else Severity.WARNING
    yield (
        *track.at(k),
        Flag(
            LintRule.BOX_DRIFT,
            severity,
            f"box {box_moved[k]:.1f} m from its track's first while its points moved "
            f"{shifts.max():.2f} m: a static object's box drifts",
            (
                ("box_moved_m", round(float(box_moved[k]), 2)),
                ("points_moved_m", round(float(shifts.max()), 2)),
                ("points", len(points[k])),
                ("since", tracked.frame_ids[int(track.t[0])]),
            ),
        ),
    )


def _points_shift(points: np.ndarray, reference: np.ndarray, iterations: int = 5) -> float:
    """How far (m) ``points`` (N, 2) lie from ``reference`` (M, 2): the length of the
    translation that lays them on it, each step the median offset to their nearest reference
    points (robust to the faces one view sees and the other does not)."""
    tree = cKDTree(reference)
    shift = np.zeros(2)
    for _ in range(iterations):
        _, nearest = tree.query(points + shift)
        shift += np.median(reference[nearest] - (points + shift), axis=0)
    return float(np.linalg.norm(shift))


def _points_in_world_box(
    tracked: TrackedBoxes, t: int, box: np.ndarray, margin_m: float, clearance_m: float
) -> np.ndarray:
    """(M, 3) frame ``t``'s scan points, world frame, inside the world box ``box`` (7,)
    ``[x, y, z, h, w, l, yaw]`` (bottom centre, yaw of the length axis about z) grown by
    ``margin_m`` along its length and width, above its bottom slab of ``clearance_m`` (the
    ground's returns, static whatever the object does)."""
    world = tracked.world_points(t)
    near = np.hypot(world[:, 0] - box[0], world[:, 1] - box[1]) <= np.hypot(
        box[4] / 2 + margin_m, box[5] / 2 + margin_m
    )
    world = world[near]
    # a rect-style frame (x, z the ground, y down) in which the world box is a rect box
    local = np.stack([world[:, 0], -world[:, 2], -world[:, 1]], axis=1)
    x, y, z, h, w, length, yaw = box
    bottom = z + clearance_m
    box7 = [x, -bottom, -y, h - clearance_m, w + 2 * margin_m, length + 2 * margin_m, yaw]
    return world[points_in_boxes_rect(local, np.array([box7]))[:, 0]]
