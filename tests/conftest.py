"""Shared fixtures: the sample data of ../shared, found by fusion_core.samples' rules."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

PROJECT_ROOT = Path(__file__).resolve().parents[1]


def _shared_root() -> Path:
    root = Path(os.environ.get("FUSION_REVIEW_DATA", PROJECT_ROOT.parent / "shared"))
    if not (root / "kitti" / "training" / "calib").is_dir():
        pytest.fail(
            f"sample data not found at {root}: these tests need ../shared (the KITTI frames and "
            "models); set FUSION_REVIEW_DATA to its folder",
            pytrace=False,
        )
    return root


@pytest.fixture(scope="session")
def shared_root() -> Path:
    """The ../shared folder (kitti/, models/)."""
    return _shared_root()


@pytest.fixture(scope="session")
def kitti_root(shared_root) -> Path:
    """KITTI root with the training/ layout and ImageSets/ (33 complete frames)."""
    return shared_root / "kitti"


@pytest.fixture(scope="session")
def models_dir(shared_root) -> Path:
    return shared_root / "models"
