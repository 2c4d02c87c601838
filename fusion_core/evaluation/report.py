"""The evaluation JSON (docs/formats.md, "Evaluation JSON") and its writer."""

from __future__ import annotations

import json
from pathlib import Path

from fusion_core.io_utils import atomic_write_text


def comparison(baseline: dict, fused: dict) -> dict:
    """``{"baseline": <eval json>, "fused": <eval json>}``, what ``compare --json`` writes."""
    return {"baseline": baseline, "fused": fused}


def write_json(path: str | Path, document: dict) -> Path:
    """Write an evaluation or comparison object as indented JSON, atomically."""
    return atomic_write_text(path, json.dumps(document, indent=2) + "\n")
