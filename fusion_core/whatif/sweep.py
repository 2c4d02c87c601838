"""A grid of settings and the paper's metrics of a run decided again under each.

A sweep is ``KEY=SPEC`` (``a:b:step``, both ends included, or ``v1,v2,...``) over one of
:data:`~fusion_core.fusion.recorded.REDECIDABLE_KEYS`; several sweeps make the grid of their
product. Each setting's config is the run's with ``--set KEY=VALUE`` applied
(:func:`~fusion_core.config.with_settings`), so ``fusion-review run --set`` with a setting's
:attr:`Setting.sets` makes the run it stands for.
"""

from __future__ import annotations

import itertools
import json
import math
import tomllib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fusion_core.config import FusionConfig, with_settings
from fusion_core.errors import ConfigError
from fusion_core.evaluation.overlaps import FrameOverlaps
from fusion_core.evaluation.paper_metrics import paper_metrics
from fusion_core.evaluation.results import Counts, PaperMetrics
from fusion_core.evaluation.rules import EVALUATED_CLASSES
from fusion_core.fusion.recorded import REDECIDABLE_KEYS
from fusion_core.io_utils import atomic_write_text
from fusion_core.runs import RunFolder, map_frames
from fusion_core.runs.backend import LOCAL, Backend
from fusion_core.whatif.redecide import WhatIfPlan

#: a range sweep with more values than this is a typo (a step of 0.001 for 0.05)
MAX_VALUES = 1000


@dataclass(frozen=True, slots=True)
class Sweep:
    """One swept key and its values, each as the TOML text ``--set`` takes."""

    key: str
    texts: tuple[str, ...]

    @classmethod
    def parse(cls, text: str) -> Sweep:
        """The sweep of ``KEY=a:b:step`` or ``KEY=v1,v2,...``; ConfigError naming what is
        wrong (a key that cannot be swept: the keys that can)."""
        key, equals, spec = (part.strip() for part in text.partition("="))
        if not (equals and key and spec):
            raise ConfigError(f"sweep {text!r}: expected KEY=a:b:step or KEY=v1,v2,...")
        if key not in REDECIDABLE_KEYS:
            raise ConfigError(
                f"sweep {key}: cannot be decided again from a run's records (it changes the "
                "lifting, the override boxes or the refinement: rerun `fusion-review run`); "
                f"what can be swept: {', '.join(REDECIDABLE_KEYS)}"
            )
        if ":" in spec:
            return cls(key, _range_texts(text, spec))
        return cls(key, tuple(_toml_text(v.strip()) for v in spec.split(",") if v.strip()))


def _range_texts(text: str, spec: str) -> tuple[str, ...]:
    try:
        start, stop, step = (float(v) for v in spec.split(":"))
    except ValueError:
        raise ConfigError(f"sweep {text!r}: expected a:b:step, three numbers") from None
    if not (step > 0 and stop >= start and math.isfinite(stop - start)):
        raise ConfigError(f"sweep {text!r}: expected a <= b and a step > 0")
    count = math.floor((stop - start) / step + 1e-9) + 1
    if count > MAX_VALUES:
        raise ConfigError(f"sweep {text!r}: {count} values, more than {MAX_VALUES}")
    # rounded so that a value prints as typed (0.35, not 0.35000000000000003)
    return tuple(repr(round(start + k * step, 10)) for k in range(count))


def _toml_text(value: str) -> str:
    """``value`` if it is a TOML value, else the TOML string of it (``prob_or``)."""
    try:
        tomllib.loads(f"value = {value}")
    except tomllib.TOMLDecodeError:
        return json.dumps(value)
    return value


@dataclass(frozen=True, slots=True)
class Setting:
    """One point of the grid: ``sets`` the ``KEY=VALUE`` texts, ``values`` the parsed values by
    key, ``config`` the run's config with them."""

    sets: tuple[str, ...]
    values: dict[str, Any]
    config: FusionConfig


def grid(base: FusionConfig, sweeps: Sequence[Sweep]) -> list[Setting]:
    """Every combination of the sweeps' values (the last sweep varying fastest)."""
    keys = [sweep.key for sweep in sweeps]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"sweeps: a key swept twice ({', '.join(keys)})")
    settings = []
    for texts in itertools.product(*(sweep.texts for sweep in sweeps)):
        sets = tuple(f"{key}={text}" for key, text in zip(keys, texts, strict=True))
        config = with_settings(base, list(sets))
        values = {key: _value(config, key) for key in keys}
        settings.append(Setting(sets, values, config))
    return settings


def _value(config: FusionConfig, key: str) -> Any:
    section, name = key.split(".")
    return getattr(getattr(config, section), name)


@dataclass(frozen=True, slots=True)
class Best:
    """The setting of highest F1 for one criterion and class (the first of equals)."""

    criterion: str
    class_name: str
    setting: int
    counts: Counts


@dataclass(frozen=True, slots=True)
class WhatIf:
    """The paper's metrics of a run decided again under each setting of a grid; ``own``: the
    setting equal to the run's config, if the grid holds it."""

    run: str
    keys: tuple[str, ...]
    settings: tuple[Setting, ...]
    metrics: tuple[PaperMetrics, ...]
    own: int | None

    def best(self) -> list[Best]:
        """The best setting per criterion and class, by F1."""
        first = self.metrics[0]
        found = []
        for criterion in first.criteria:
            for class_name in first.classes:
                f1 = [m.of(criterion, class_name).f1 for m in self.metrics]
                index = max(range(len(f1)), key=f1.__getitem__)
                counts = self.metrics[index].of(criterion, class_name)
                found.append(Best(criterion, class_name, index, counts))
        return found

    def to_json(self) -> dict:
        return {
            "run": self.run,
            "keys": list(self.keys),
            "own_setting": self.own,
            "min_score": self.metrics[0].min_score if self.metrics else 0.0,
            "settings": [
                {"set": list(s.sets), "values": s.values, "paper_metrics": m.to_json()}
                for s, m in zip(self.settings, self.metrics, strict=True)
            ],
            "best": [
                {
                    "criterion": b.criterion,
                    "class": b.class_name,
                    "setting": b.setting,
                    "set": list(self.settings[b.setting].sets),
                    **b.counts.to_json(),
                }
                for b in self.best()
            ],
        }

    def write_json(self, path: str | Path) -> Path:
        return atomic_write_text(path, json.dumps(self.to_json(), indent=2) + "\n")


def what_if(
    folder: RunFolder,
    labels_dir: Path,
    sweeps: Sequence[Sweep],
    frame_ids: Sequence[str],
    classes: Sequence[str] = EVALUATED_CLASSES,
    min_score: float = 0.0,
    workers: int = 1,
    backend: Backend = LOCAL,
    dataset_root: str | Path | None = None,
) -> WhatIf:
    """Decide ``frame_ids`` of the run in ``folder`` again under every setting of the sweeps'
    grid and evaluate each against ``labels_dir`` as ``fusion-review compare`` evaluates the
    run's ``fused/``, in ``workers`` processes or Ray actors (``backend``); ``dataset_root``:
    the run's dataset, where it has moved since the run. A frame that cannot be decided again
    raises its error."""
    [result] = what_ifs(
        folder, labels_dir, [sweeps], frame_ids, classes, min_score, workers, backend, dataset_root
    )
    return result


def what_ifs(
    folder: RunFolder,
    labels_dir: Path,
    grids: Sequence[Sequence[Sweep]],
    frame_ids: Sequence[str],
    classes: Sequence[str] = EVALUATED_CLASSES,
    min_score: float = 0.0,
    workers: int = 1,
    backend: Backend = LOCAL,
    dataset_root: str | Path | None = None,
) -> list[WhatIf]:
    """:func:`what_if` of each grid of ``grids`` (the sweeps of one grid), all decided in one
    pass over the frames: one pool of workers, each frame read once."""
    base = folder.manifest().fusion_config()
    settings_of = [grid(base, sweeps) for sweeps in grids]
    every = [setting for settings in settings_of for setting in settings]
    frames = list(
        frames_by_setting(folder, labels_dir, every, frame_ids, workers, backend, dataset_root)
    )
    metrics = [
        paper_metrics([frame[k] for frame in frames], classes=classes, min_score=min_score)
        for k in range(len(every))
    ]
    results, start = [], 0
    for sweeps, settings in zip(grids, settings_of, strict=True):
        own = next((k for k, s in enumerate(settings) if s.config == base), None)
        keys = tuple(sweep.key for sweep in sweeps)
        of_grid = tuple(metrics[start : start + len(settings)])
        results.append(WhatIf(str(folder.root), keys, tuple(settings), of_grid, own))
        start += len(settings)
    return results


def frames_by_setting(
    folder: RunFolder,
    labels_dir: Path,
    settings: Sequence[Setting],
    frame_ids: Sequence[str],
    workers: int = 1,
    backend: Backend = LOCAL,
    dataset_root: str | Path | None = None,
) -> Iterator[list[FrameOverlaps]]:
    """Per frame, its overlaps with the labels under each setting (``dataset_root``: the run's
    dataset, where it has moved since the run)."""
    plan = WhatIfPlan(
        backend.shared_path(folder.root),
        backend.shared_path(labels_dir),
        backend.shared_path(folder.manifest().dataset_root(dataset_root)),
        tuple(s.config for s in settings),
    )
    yield from map_frames(plan, list(frame_ids), workers, fail_fast=True, backend=backend)
