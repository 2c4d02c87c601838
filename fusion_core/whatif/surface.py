"""The what-if surface of a run's own settings: each decidable key swept alone around the run's
value (x 0.5, 0.75, 1, 1.25, 1.5; scores, fractions and overlaps kept in [0, 1]; both values of a
switch; every score rule), the other keys as the run had them."""

from __future__ import annotations

import json

from fusion_core.config import SCORE_RULES, FusionConfig
from fusion_core.fusion.recorded import REDECIDABLE_KEYS
from fusion_core.whatif.sweep import Sweep

FACTORS = (0.5, 0.75, 1.0, 1.25, 1.5)
#: the decidable keys not bounded by 1
UNBOUNDED = ("matching.match_distance_m", "decisions.camera_min_height_px")


def own_setting_sweeps(config: FusionConfig) -> list[Sweep]:
    """One sweep per key of :data:`~fusion_core.fusion.recorded.REDECIDABLE_KEYS`, around
    ``config``'s value."""
    sweeps = []
    for key in REDECIDABLE_KEYS:
        section, name = key.split(".")
        value = getattr(getattr(config, section), name)
        if isinstance(value, bool):
            texts = ("true", "false")
        elif isinstance(value, str):
            texts = tuple(json.dumps(rule) for rule in SCORE_RULES)
        else:
            top = float("inf") if key in UNBOUNDED else 1.0
            values = sorted({round(min(value * f, top), 10) for f in FACTORS})
            texts = tuple(repr(v) for v in values)
        sweeps.append(Sweep(key, texts))
    return sweeps
