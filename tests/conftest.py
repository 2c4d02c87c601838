"""Shared fixtures: the sample data of ../shared, found by fusion_core.samples' rules.

Two tiers: a test that needs the sample data (any fixture built on :func:`shared_root`) is
marked ``data`` automatically; ``pytest -m "not data"`` runs the data-free tier alone, on
synthetic frames, without ``../shared``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from cli_processes import FAULT_FRAMES
from sequence_run import run_sequence, sequence_inputs

from fusion_core.kitti import KittiDataset
from fusion_core.model import Boxes3D, Detections2D, Frame
from fusion_core.sources.coco_json import write_detections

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


#: whether the GUI extra (PySide6) is installed: without it the tests that open Qt widgets are
#: not collected, and the header says so
try:
    import PySide6  # noqa: F401 - only whether it is there
except ImportError:
    HAS_QT = False
else:
    HAS_QT = True


def _opens_qt(path: Path) -> bool:
    text = path.read_text(encoding="utf-8")
    return any(word in text for word in ("PySide6", "reviewer_window", "qtbot"))


def pytest_ignore_collect(collection_path: Path, config) -> bool | None:
    if not HAS_QT and collection_path.suffix == ".py" and collection_path.name.startswith("test_"):
        return _opens_qt(collection_path) or None
    return None


def pytest_report_header(config) -> str | None:
    if HAS_QT:
        return None
    return "PySide6 missing: the reviewer's window tests are left out (pip install -e '.[gui]')"


def pytest_configure(config):
    config.addinivalue_line("markers", "data: needs the sample data of ../shared")
    config.addinivalue_line("markers", "ray: starts a local Ray instance (--backend ray)")


def pytest_collection_modifyitems(items):
    for item in items:
        if "shared_root" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.data)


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


@pytest.fixture(scope="session")
def kitti_dataset(kitti_root) -> KittiDataset:
    """The 33 complete frames of kitti/training, with ImageSets."""
    return KittiDataset(kitti_root)


@pytest.fixture(scope="session")
def tracking_dataset(shared_root) -> KittiDataset:
    """kitti_tracking: tracking training sequence 0001, frames 31–50, with label_02 and oxts."""
    return KittiDataset(shared_root / "kitti_tracking")


@pytest.fixture(scope="session")
def sequence_run_inputs(tracking_dataset, tmp_path_factory) -> dict[str, Path]:
    """``sequence_run``'s inputs: empty camera detections and label_2 files of 0001's frames."""
    return sequence_inputs(tracking_dataset, tmp_path_factory.mktemp("sequence-inputs"))


@pytest.fixture(scope="session")
def sequence_run(tracking_dataset, sequence_run_inputs, tmp_path_factory) -> Path:
    """A run over tracking 0001 frames 31–50 (PointRCNN, no camera: ``sequence_run.py``), its
    sequence pass done. Read it only; copy it to write reviews in."""
    out = tmp_path_factory.mktemp("sequence-run") / "run"
    return run_sequence(tracking_dataset, sequence_run_inputs, out)


@pytest.fixture(scope="session")
def odometry_dataset(shared_root) -> KittiDataset:
    """kitti_odometry: odometry sequence 04, frames 0–30, with poses and times, no labels."""
    return KittiDataset(shared_root / "kitti_odometry")


@pytest.fixture(scope="session")
def reduced_dataset(kitti_root) -> KittiDataset:
    """kitti/reduced/training: val frame 000134 with its camera-view-only scan."""
    return KittiDataset(kitti_root / "reduced" / "training")


@pytest.fixture(scope="session")
def frame134(reduced_dataset) -> Frame:
    """Frame 000134 (reduced scan), shared by the tests: do not modify its arrays."""
    return reduced_dataset.frame("000134")


@pytest.fixture(scope="session")
def labels134(reduced_dataset) -> Boxes3D:
    """The ground truth of frame 000134, DontCare rows included."""
    return reduced_dataset.labels("000134")


@pytest.fixture(scope="session")
def review_run(tmp_path_factory, kitti_root, models_dir) -> Path:
    """A ``fusion-review run`` folder of frames 000008 and 000010 (YOLOv8n-seg-640 live, the
    clusters detector, ``clusters.toml``): matched pairs, an override-cluster and an
    override-prior object to review. Read it only; ``run_copy`` is a copy to write reviews in."""
    from fusion_core.cli import main

    out = tmp_path_factory.mktemp("review-run") / "run"
    status = main(
        [
            "run",
            str(kitti_root),
            "--frames",
            "000008,000010",
            "--camera",
            f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}",
            "--lidar",
            "clusters",
            "--config",
            str(PROJECT_ROOT / "resources" / "configs" / "clusters.toml"),
            "--out",
            str(out),
        ]
    )
    assert status == 0
    return out


@pytest.fixture
def run_copy(review_run, tmp_path) -> Path:
    """A fresh copy of ``review_run`` for one test."""
    return Path(shutil.copytree(review_run, tmp_path / "run"))


def link_dataset(
    kitti_root: Path, into: Path, frame_ids: tuple[str, ...] | None = None
) -> tuple[Path, Path]:
    """(dataset root, camera folder): the shared frames ``frame_ids`` (all 33 by default) and
    their labels as symbolic links under ``into`` (any one replaceable by a copy) and their empty
    camera detections: with the clusters detector as LiDAR source, the cheapest whole run."""
    root = into / "kitti"
    for folder in ("image_2", "velodyne", "calib", "label_2"):
        (root / folder).mkdir(parents=True)
        for path in (kitti_root / "training" / folder).iterdir():
            if frame_ids is None or path.stem in frame_ids:
                (root / folder / path.name).symlink_to(path)
    camera = into / "camera"
    for frame in KittiDataset(root):
        shape = frame.image_shape
        write_detections(camera / f"{frame.frame_id}.json", Detections2D.empty(shape), shape)
    return root, camera


@pytest.fixture
def linked_dataset(kitti_root, tmp_path):
    """The :data:`cli_processes.FAULT_FRAMES` linked, a test's own (it may replace files)."""
    return link_dataset(kitti_root, tmp_path, FAULT_FRAMES)


@pytest.fixture(scope="module")
def shared_links(kitti_root, tmp_path_factory):
    """The :data:`cli_processes.FAULT_FRAMES` linked, shared by a module's tests (read it only)."""
    return link_dataset(kitti_root, tmp_path_factory.mktemp("links"), FAULT_FRAMES)
