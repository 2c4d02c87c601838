"""A run's ranked output (``ranked/``, docs/formats.md) and what ``compare`` reads from it, on
frame 000134: YOLOv8n-seg-640 live + the real PointPillars outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fusion_core.cli import main
from fusion_core.kitti import read_results
from fusion_core.runs import RunFolder


@pytest.fixture(scope="module")
def run_dir(kitti_root, models_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ranked_run")
    argv = [
        "run",
        str(kitti_root / "reduced" / "training"),
        "--camera",
        f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}",
        "--lidar",
        f"file3d:zhulf0804={kitti_root / 'detections' / 'pointpillars_zhulf0804'}",
        "--frames",
        "134",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    return out


def _rows(boxes) -> set[tuple]:
    """Each box's KITTI line fields but the score, as written (rounded)."""
    return {
        (str(c), *np.round(np.r_[b2, loc, dim, ry], 2))
        for c, b2, loc, dim, ry in zip(
            boxes.class_name,
            boxes.box2d,
            boxes.location,
            boxes.dimensions,
            boxes.rotation_y,
            strict=True,
        )
    }


def test_ranked_file_is_a_superset_of_the_decisions_with_their_boxes(run_dir):
    run = RunFolder(run_dir)
    ranked = read_results(run.export_path("ranked", "000134"))
    fused = read_results(run.export_path("fused", "000134"))
    assert len(ranked) > len(fused) > 0
    assert _rows(fused) <= _rows(ranked)
    assert list(ranked.score) == sorted(ranked.score, reverse=True)
    # the frame record holds the same ranking at full precision
    recorded = run.exported_boxes("000134", "ranked")
    np.testing.assert_allclose(recorded.score, ranked.score, atol=5e-5)


def test_compare_reads_the_fusion_ap_from_the_ranking(run_dir, kitti_root, tmp_path, capsys):
    out = tmp_path / "compare.json"
    gt = kitti_root / "reduced" / "training"
    args = ["compare", str(run_dir / "baseline"), str(run_dir / "fused"), "--gt", str(gt)]
    assert main([*args, "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    data = json.loads(out.read_text())
    assert set(data) == {"baseline", "fused", "ranked"}
    assert "| Fusion (ranked) | Pedestrian |" in printed
    assert "| Fusion | Pedestrian |" in printed  # the paper's tables: the decisions
    ranked_ap = data["ranked"]["kitti_ap"]["Pedestrian"]["bev"]["R40"]
    assert f"{ranked_ap[1]:.2f}" in printed


def test_a_frame_without_its_ranked_file_is_not_done(run_dir):
    run = RunFolder(run_dir)
    assert run.frame_done("000134")
    path = run.export_path("ranked", "000134")
    kept = path.read_bytes()
    path.unlink()
    try:
        assert not run.frame_done("000134")
    finally:
        path.write_bytes(kept)
