"""Decisions adapted to the frames already reviewed: the setting those frames would have needed
the fewest corrections under, and the frames not yet reviewed decided again with it.

The reviewed frames' labels are the truth. Each is decided again (:class:`~.redecide.
RecordedRun`, exact: the run's own recorded inputs) under every setting of a bounded grid
(:data:`DEFAULT_SWEEPS`, the thresholds a drive's streams most often disagree with: how sure a
LiDAR-only box must be to be rescued, and a camera-only object to be overridden); a setting's
*decision corrections* on a frame are its false positives and false negatives at BEV centre
distance ≤ 2 m, the rejections and additions an annotator makes (a box within 2 m is the same
object, its geometry a correction either way). The setting of fewest corrections over the
reviewed frames is learnt, the run's own winning ties. The LiDAR score calibration and the
streams' confirmation rates are re-estimated from the same frames (:mod:`.estimates`, shrunk
towards the shipped values), and the grid is searched twice: under the run's calibration and
under the re-estimated one (the rates change no decision, only the fused probabilities of the
ranking; they go with the setting learnt). Against learning noise: at least ``min_reviewed``
frames, and the expected gain — each block of reviewed frames' corrections under the run's
setting less those under the setting learnt, calibration re-estimated, from the *other* blocks
(leave-one-block-out), summed — must be positive, else nothing changes. A block is one frame of
an object-detection run, whose frames are independent; in a sequence run it is the reviewed
frames of one window of :data:`BLOCK_FRAMES` consecutive frames, which see the same objects
from nearly the same place (learnt from one, the others would show the same gain again).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.errors import ConfigError
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.evaluation.paper_metrics import paper_metrics
from fusion_core.evaluation.rules import EVALUATED_CLASSES
from fusion_core.fusion.engine import decide
from fusion_core.io_utils import atomic_write_text
from fusion_core.lockfile import folder_lock
from fusion_core.model import Boxes3D, FusionResult
from fusion_core.runs import RunFolder
from fusion_core.whatif.estimates import Estimates, estimate, evidence, rates_toml
from fusion_core.whatif.redecide import RecordedRun
from fusion_core.whatif.sweep import Setting, Sweep, grid

#: the bounded search: 3 × 3 × 2 settings
DEFAULT_SWEEPS = (
    "decisions.rescue=true,false",
    "decisions.rescue_min_score=0.3,0.5,0.7",
    "decisions.override_min_score=0.4,0.6,0.8",
)
#: fewer reviewed frames than this teach nothing (one frame's objects are a handful)
MIN_REVIEWED = 5
#: the file in a run folder that says what ``adapt`` changed
ADAPTED = "adapted.json"
#: the criterion under which a label is the same object as the truth (geometry aside)
CRITERION = "center_2m"
#: a sequence run's frames are left out by windows of this many (2 s at KITTI's 10 Hz): within
#: one, the same objects are seen from nearly the same place, so each frame's decisions repeat
#: its neighbours'; the next window sees them 20-30 m further on (in town), at other ranges and
#: angles, where the decisions that depend on range and visibility are other ones
BLOCK_FRAMES = 20
#: what the grid's second half sets: the calibration re-estimated from the reviewed frames
RECALIBRATED = "decisions.lidar_score_calibration=re-estimated"


@dataclass(frozen=True, slots=True)
class Adaptation:
    """What the reviewed frames taught.

    ``settings``: the grid, the run's own setting among them at ``own`` (under the re-estimated
    calibration too, :data:`RECALIBRATED`, when it differs from the run's); ``reviewed``: the
    frame ids; ``corrections``: (F, S) int, each reviewed frame's decision corrections under
    each setting; ``chosen``: the setting learnt from all of them; ``expected_gain``: the
    leave-one-block-out gain in corrections over the reviewed frames (> 0 for a change), over
    ``blocks`` blocks; ``estimates``: the calibration and rates re-estimated from all of them.
    """

    settings: tuple[Setting, ...]
    own: int
    reviewed: tuple[str, ...]
    corrections: np.ndarray
    chosen: int
    expected_gain: int
    estimates: Estimates | None = None
    blocks: int = 0

    @property
    def changes(self) -> bool:
        """Whether the unreviewed frames are decided again (a positive expected gain)."""
        return self.chosen != self.own and self.expected_gain > 0

    @property
    def note(self) -> str:
        """The provenance detail of a re-decided object."""
        sets = " ".join(self.settings[self.chosen].sets)
        estimates = self.estimates
        rates = (
            "; confirmation rates re-estimated"
            if estimates and (estimates.camera_rates or estimates.lidar_rates)
            else ""
        )
        return f"adapted: setting {sets}{rates} from {len(self.reviewed)} reviewed frames"

    def config(self, camera_rates: str = "", lidar_rates: str = "") -> FusionConfig:
        """The learnt setting's config, with the re-estimated rates files where given."""
        config = self.settings[self.chosen].config
        return replace(
            config,
            camera_rates=camera_rates or config.camera_rates,
            lidar_rates=lidar_rates or config.lidar_rates,
        )

    def summary(self) -> str:
        """One line: the corrections of the reviewed frames, own and learnt, what the estimates
        were made from, and the gain."""
        totals = self.corrections.sum(axis=0)
        estimates = self.estimates
        made = (
            f"; calibration and rates re-estimated from {estimates.boxes} LiDAR boxes and "
            f"{estimates.candidates} candidates"
            if estimates
            else ""
        )
        return (
            f"{len(self.reviewed)} reviewed frames: {totals[self.own]} decision corrections "
            f"under the run's setting, {totals[self.chosen]} under "
            f"{' '.join(self.settings[self.chosen].sets) or 'the same'}{made}; expected gain by "
            f"leave-one-out {self.expected_gain:+d} over {self.blocks} blocks "
            f"({'adapting' if self.changes else 'no change'})"
        )


def learn(
    run: RecordedRun,
    truths: Mapping[str, Boxes3D],
    sweeps: Sequence[str] = DEFAULT_SWEEPS,
    classes: Sequence[str] = EVALUATED_CLASSES,
    min_reviewed: int = MIN_REVIEWED,
) -> Adaptation:
    """The setting the reviewed frames (``truths``: frame id → their labels as label_2 boxes)
    would have needed the fewest corrections under, the calibration re-estimated from them or
    not; ConfigError for fewer than ``min_reviewed`` of them."""
    if len(truths) < min_reviewed:
        raise ConfigError(
            f"adapt: {len(truths)} reviewed frames, at least min_reviewed {min_reviewed} needed"
        )
    reviewed = tuple(truths)
    settings, own = search_grid(run, sweeps)
    base = corrections_table(run, truths, settings, classes)
    evidence_of = [evidence(run, f, truths[f]) for f in reviewed]

    def recalibrated(knots) -> tuple[tuple[Setting, ...], np.ndarray]:
        """The grid under the calibration ``knots``, and the (F, 2S) corrections of both
        grids (the (F, S) of the run's where they are the run's)."""
        if knots == run.config.decisions.lidar_score_calibration:
            return (), base
        again = tuple(_with_calibration(s, knots) for s in settings)
        return again, np.hstack([base, corrections_table(run, truths, again, classes)])

    estimates = estimate(run.config, evidence_of)
    again, table = recalibrated(estimates.calibration)
    groups = blocks(run, reviewed)
    folds = [
        recalibrated(
            estimate(run.config, [e for i, e in enumerate(evidence_of) if i not in g]).calibration
        )[1]
        for g in groups
    ]
    chosen, gain = choose(table, own, groups, folds)
    return Adaptation(settings + again, own, reviewed, table, chosen, gain, estimates, len(groups))


def blocks(run: RecordedRun, reviewed: Sequence[str]) -> list[list[int]]:
    """The positions in ``reviewed`` left out together: each frame alone, or in a sequence
    run the frames of each window of :data:`BLOCK_FRAMES` consecutive frames."""
    if run.folder.manifest().sequence is None:
        return [[i] for i in range(len(reviewed))]
    windows: dict[int, list[int]] = {}
    for i, frame_id in enumerate(reviewed):
        windows.setdefault(int(frame_id) // BLOCK_FRAMES, []).append(i)
    return list(windows.values())


def search_grid(run: RecordedRun, sweeps: Sequence[str]) -> tuple[tuple[Setting, ...], int]:
    """The settings of the sweeps' grid, each sweep holding the run's own value, and the index
    of the run's own setting."""
    settings = tuple(grid(run.config, [_with_own_value(Sweep.parse(s), run) for s in sweeps]))
    return settings, next(k for k, s in enumerate(settings) if s.config == run.config)


def corrections_table(
    run: RecordedRun,
    truths: Mapping[str, Boxes3D],
    settings: Sequence[Setting],
    classes: Sequence[str] = EVALUATED_CLASSES,
) -> np.ndarray:
    """(F, S) int: the decision corrections of each frame of ``truths`` (in its order) under
    each setting."""
    configs = [s.config for s in settings]
    return np.array(
        [
            [
                _corrections(frame_overlaps(f, truths[f], r.boxes()), classes)
                for r in run.decide(f, configs)
            ]
            for f in truths
        ],
        dtype=np.int64,
    ).reshape(len(truths), len(settings))


def choose(
    table: np.ndarray,
    own: int,
    groups: Sequence[Sequence[int]] | None = None,
    folds: Sequence[np.ndarray] | None = None,
) -> tuple[int, int]:
    """The setting of fewest corrections over the (F, S) ``table``'s frames, the run's ``own``
    first among equals, and its expected gain, leaving out each of ``groups`` (rows; default
    each frame alone) in turn: its corrections under ``own`` less those under the setting of
    fewest corrections over the other rows, summed; each group's ``folds`` table (F, S'), what
    was learnt without it (a calibration estimated from the other rows), replaces ``table``
    there (default ``table`` itself)."""
    groups = [[i] for i in range(len(table))] if groups is None else groups
    gain = 0
    for fold, group in zip(folds or [table] * len(groups), groups, strict=True):
        rows = list(group)
        pick = _best(np.delete(fold, rows, axis=0).sum(axis=0), own)
        gain += int(fold[rows, own].sum() - fold[rows, pick].sum())
    return _best(table.sum(axis=0), own), gain


def redecide(
    run: RecordedRun,
    adaptation: Adaptation,
    frame_ids: Sequence[str],
    rates_paths: tuple[str, str] = ("", ""),
) -> dict[str, FusionResult]:
    """The frames ``frame_ids`` decided under the learnt setting (with the camera and LiDAR
    rates files ``rates_paths`` where given), each object's provenance detail saying so; none
    when the adaptation :attr:`~Adaptation.changes` nothing."""
    if not adaptation.changes:
        return {}
    config = adaptation.config(*rates_paths)
    decided = {}
    for frame_id in frame_ids:
        result = decide(run.frame(frame_id).with_config(config))  # ranked: the rates' probabilities
        objects = tuple(
            replace(
                o,
                provenance=replace(
                    o.provenance, detail=_noted(o.provenance.detail, adaptation.note)
                ),
            )
            for o in result.objects
        )
        decided[frame_id] = replace(result, objects=objects)
    return decided


def unreviewed(folder: RunFolder, keep: Sequence[str] = ()) -> list[str]:
    """The frames of the run ``folder`` without a review file (none of ``keep``, e.g. a frame
    open in the reviewer): those ``adapt`` decides again."""
    return [f for f in folder.frame_ids() if f not in keep and not folder.review_path(f).is_file()]


def write_adapted(run: RecordedRun, adaptation: Adaptation, frame_ids: Sequence[str]) -> list[str]:
    """Decide ``frame_ids`` of the run again under the learnt setting and write each frame's
    fusion (record, exports, completion marker) in place, under the run folder's lock, with the
    re-estimated rates files beside them and the adaptation as ``RUN/``:data:`ADAPTED`; the ids
    written, none without a change."""
    if not adaptation.changes:
        return []
    folder = run.folder
    with folder_lock(folder.lock_path, "adapt", "this run folder"):
        paths = write_rates(folder.root, adaptation.estimates)
        decided = redecide(run, adaptation, frame_ids, paths)
        for frame_id, result in decided.items():
            record = folder.read_record(frame_id)
            folder.write_fusion(result, record.lidar, record.decision_inputs, record.sequence)
        config = adaptation.config(*paths)
        written = {
            "set": list(adaptation.settings[adaptation.chosen].sets),
            "lidar_score_calibration": [list(k) for k in config.decisions.lidar_score_calibration],
            "camera_rates": config.camera_rates,
            "lidar_rates": config.lidar_rates,
            "reviewed": list(adaptation.reviewed),
            "frames": sorted(decided),
            "expected_gain": adaptation.expected_gain,
        }
        atomic_write_text(folder.root / ADAPTED, json.dumps(written, indent=2) + "\n")
    return sorted(decided)


def write_rates(root: Path, estimates: Estimates | None) -> tuple[str, str]:
    """The camera and LiDAR rates files of ``estimates`` written in ``root`` ("" for none), each
    named by its content (the rates are read once per path)."""
    if estimates is None:
        return "", ""
    paths = []
    for stream, rates in (("camera", estimates.camera_rates), ("lidar", estimates.lidar_rates)):
        if not rates:
            paths.append("")
            continue
        text = rates_toml(
            rates, f"{stream} confirmation rates re-estimated by `fusion-review adapt`"
        )
        path = root / f"adapted_{stream}_rates_{hashlib.sha256(text.encode()).hexdigest()[:8]}.toml"
        atomic_write_text(path, text)
        paths.append(str(path))
    return paths[0], paths[1]


def _with_calibration(setting: Setting, knots: tuple[tuple[float, float], ...]) -> Setting:
    """``setting`` under the calibration ``knots``."""
    config = setting.config
    return Setting(
        (*setting.sets, RECALIBRATED),
        setting.values,
        replace(config, decisions=replace(config.decisions, lidar_score_calibration=knots)),
    )


def _noted(detail: str, note: str) -> str:
    return f"{detail}; {note}" if detail else note


def _corrections(overlaps, classes: Sequence[str]) -> int:
    """False positives and negatives of one frame at :data:`CRITERION`."""
    metrics = paper_metrics([overlaps], classes=classes)
    return sum(metrics.of(CRITERION, c).fp + metrics.of(CRITERION, c).fn for c in classes)


def _best(totals: np.ndarray, own: int) -> int:
    """The setting of fewest corrections, the run's own first among equals."""
    best = int(np.argmin(totals))
    return own if totals[own] == totals[best] else best


def _with_own_value(sweep: Sweep, run: RecordedRun) -> Sweep:
    """The sweep with the run's own value of its key among its values (first, if added)."""
    section, name = sweep.key.split(".")
    own = json.dumps(getattr(getattr(run.config, section), name))
    return sweep if own in sweep.texts else Sweep(sweep.key, (own, *sweep.texts))
