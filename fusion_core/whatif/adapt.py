"""Decisions adapted to the frames already reviewed: the setting those frames would have needed
the fewest corrections under, and the frames not yet reviewed decided again with it.

The reviewed frames' labels are the truth. Each is decided again (:class:`~.redecide.
RecordedRun`, exact: the run's own recorded inputs) under every setting of a bounded grid
(:data:`DEFAULT_SWEEPS`, the thresholds a drive's streams most often disagree with: how sure a
LiDAR-only box must be to be rescued, and a camera-only object to be overridden); a setting's
*decision corrections* on a frame are its false positives and false negatives at BEV centre
distance ≤ 2 m, the rejections and additions an annotator makes (a box within 2 m is the same
object, its geometry a correction either way). The setting of fewest corrections over the
reviewed frames is learnt, the run's own winning ties. Against learning noise: at least
``min_reviewed`` frames, and the expected gain — each reviewed frame's corrections under the
run's setting less those under the setting learnt from the *other* reviewed frames
(leave-one-out), summed — must be positive, else nothing changes.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from fusion_core.errors import ConfigError
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.evaluation.paper_metrics import paper_metrics
from fusion_core.evaluation.rules import EVALUATED_CLASSES
from fusion_core.fusion.engine import decide
from fusion_core.io_utils import atomic_write_text
from fusion_core.lockfile import folder_lock
from fusion_core.model import Boxes3D, FusionResult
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


@dataclass(frozen=True, slots=True)
class Adaptation:
    """What the reviewed frames taught.

    ``settings``: the grid, the run's own setting among them at ``own``; ``reviewed``: the
    frame ids; ``corrections``: (F, S) int, each reviewed frame's decision corrections under
    each setting; ``chosen``: the setting learnt from all of them; ``expected_gain``: the
    leave-one-out gain in corrections over the reviewed frames (> 0 for a change).
    """

    settings: tuple[Setting, ...]
    own: int
    reviewed: tuple[str, ...]
    corrections: np.ndarray
    chosen: int
    expected_gain: int

    @property
    def changes(self) -> bool:
        """Whether the unreviewed frames are decided again (a positive expected gain)."""
        return self.chosen != self.own and self.expected_gain > 0

    @property
    def note(self) -> str:
        """The provenance detail of a re-decided object."""
        sets = " ".join(self.settings[self.chosen].sets)
        return f"adapted: setting {sets} from {len(self.reviewed)} reviewed frames"

    def summary(self) -> str:
        """One line: the corrections of the reviewed frames, own and learnt, and the gain."""
        totals = self.corrections.sum(axis=0)
        return (
            f"{len(self.reviewed)} reviewed frames: {totals[self.own]} decision corrections "
            f"under the run's setting, {totals[self.chosen]} under "
            f"{' '.join(self.settings[self.chosen].sets) or 'the same'}; expected gain by "
            f"leave-one-out {self.expected_gain:+d} "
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
    would have needed the fewest corrections under; ConfigError for fewer than
    ``min_reviewed`` of them."""
    if len(truths) < min_reviewed:
        raise ConfigError(
            f"adapt: {len(truths)} reviewed frames, at least min_reviewed {min_reviewed} needed"
        )
    settings, own = search_grid(run, sweeps)
    table = corrections_table(run, truths, settings, classes)
    chosen, gain = choose(table, own)
    return Adaptation(settings, own, tuple(truths), table, chosen, gain)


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


def choose(table: np.ndarray, own: int) -> tuple[int, int]:
    """The setting of fewest corrections over the (F, S) ``table``'s frames, the run's ``own``
    first among equals, and its leave-one-out expected gain: per frame, its corrections under
    ``own`` less those under the setting chosen from the other frames, summed."""
    chosen = _best(table.sum(axis=0), own)
    gain = sum(
        int(table[i, own] - table[i, _best(np.delete(table, i, 0).sum(axis=0), own)])
        for i in range(len(table))
    )
    return chosen, gain


def redecide(
    run: RecordedRun, adaptation: Adaptation, frame_ids: Sequence[str]
) -> dict[str, FusionResult]:
    """The frames ``frame_ids`` decided under the learnt setting, each object's provenance
    detail saying so; none when the adaptation :attr:`~Adaptation.changes` nothing."""
    if not adaptation.changes:
        return {}
    config = adaptation.settings[adaptation.chosen].config
    decided = {}
    for frame_id in frame_ids:
        result = decide(run.frame(frame_id).with_config(config))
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


def write_adapted(run: RecordedRun, adaptation: Adaptation, frame_ids: Sequence[str]) -> list[str]:
    """Decide ``frame_ids`` of the run again under the learnt setting and write each frame's
    fusion (record, exports, completion marker) in place, under the run folder's lock, and the
    adaptation as ``RUN/``:data:`ADAPTED`; the ids written, none without a change."""
    decided = redecide(run, adaptation, frame_ids)
    if not decided:
        return []
    folder = run.folder
    with folder_lock(folder.lock_path, "adapt", "this run folder"):
        for frame_id, result in decided.items():
            record = folder.read_record(frame_id)
            folder.write_fusion(result, record.lidar, record.decision_inputs, record.sequence)
        written = {
            "set": list(adaptation.settings[adaptation.chosen].sets),
            "reviewed": list(adaptation.reviewed),
            "frames": sorted(decided),
            "expected_gain": adaptation.expected_gain,
        }
        atomic_write_text(folder.root / ADAPTED, json.dumps(written, indent=2) + "\n")
    return sorted(decided)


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
