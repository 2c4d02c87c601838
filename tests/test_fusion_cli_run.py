"""``fusion-review run``: the output folder (docs/formats.md), resuming, --force and refusing
mixed setups."""

from __future__ import annotations

import json

import pytest

from fusion_core.cli import main
from fusion_core.fusion import result_from_dict
from fusion_core.kitti import read_results


@pytest.fixture(scope="module")
def specs(kitti_root, models_dir):
    return {
        "dataset": str(kitti_root / "reduced" / "training"),
        "camera": f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}",
        "lidar": f"file3d:zhulf0804={kitti_root / 'detections' / 'pointpillars_zhulf0804'}",
    }


def _run(specs, out, *extra, camera=None):
    return main(
        [
            "run",
            specs["dataset"],
            "--camera",
            camera or specs["camera"],
            "--lidar",
            specs["lidar"],
            "--frames",
            "134",
            "--out",
            str(out),
            *extra,
        ]
    )


@pytest.fixture(scope="module")
def run_dir(specs, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert _run(specs, out) == 0
    return out


def test_run_writes_the_output_contract(run_dir, specs):
    fused = read_results(run_dir / "fused" / "000134.txt")
    baseline = read_results(run_dir / "baseline" / "000134.txt")
    record = result_from_dict(json.loads((run_dir / "frames" / "000134.json").read_text()))
    assert len(fused) == len(record.objects) > 0
    assert list(fused.class_name) == [o.class_name for o in record.objects]
    assert len(baseline) == 18  # the PointPillars file's boxes, all of them
    assert (run_dir / "camera" / "000134.json").is_file()
    run = json.loads((run_dir / "run.json").read_text())
    assert run["frame_ids"] == ["000134"] and run["lidar"] == specs["lidar"]
    assert run["config"]["matching"]["match_distance_m"] == 2.5


def test_rerun_skips_done_frames_and_force_redoes_them(run_dir, specs, capsys):
    fused = run_dir / "fused" / "000134.txt"
    before = fused.stat().st_mtime_ns
    assert _run(specs, run_dir) == 0
    assert fused.stat().st_mtime_ns == before
    assert "fused 0 frames" in capsys.readouterr().out
    assert _run(specs, run_dir, "--force") == 0
    assert fused.stat().st_mtime_ns != before


def test_camera_json_reads_back_as_the_same_fusion(run_dir, specs, tmp_path):
    again = tmp_path / "again"
    assert _run(specs, again, camera=f"file2d:{run_dir / 'camera'}") == 0
    assert (again / "fused" / "000134.txt").read_text() == (
        run_dir / "fused" / "000134.txt"
    ).read_text()


def test_another_setup_in_the_same_folder_is_refused(run_dir, specs, tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("[matching]\nmatch_distance_m = 1.5\n")
    assert _run(specs, run_dir, "--config", str(config)) == 2
    assert "run.json: this folder holds a run with another config" in capsys.readouterr().err


def test_bad_spec_fails_before_writing(specs, tmp_path, capsys):
    out = tmp_path / "out"
    assert _run(specs, out, camera="yolo:/nonexistent.onnx") == 2
    assert not out.exists()
    assert capsys.readouterr().err.startswith("fusion-review: error:")


def test_set_overrides_one_config_value(run_dir, specs, tmp_path, capsys):
    out = tmp_path / "set"
    camera = f"file2d:{run_dir / 'camera'}"
    assert _run(specs, out, "--set", "matching.match_distance_m=1.5", camera=camera) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["config"]["matching"]["match_distance_m"] == 1.5
    assert _run(specs, tmp_path / "bad", "--set", "decisions.rescue=1", camera=camera) == 2
    assert "--set: decisions.rescue: expected a boolean, got 1" in capsys.readouterr().err


def test_two_workers_write_what_one_does(kitti_root, models_dir, tmp_path):
    frames = "000000,000001,000002"
    outputs = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        args = [
            "run",
            str(kitti_root / "training"),
            "--camera",
            f"yolo:{models_dir / 'yolov8n-seg-640.onnx'}",
            "--lidar",
            "clusters",
            "--frames",
            frames,
            "--out",
            str(out),
            "--workers",
            str(workers),
        ]
        assert main(args) == 0
        outputs[workers] = {
            p.relative_to(out).as_posix(): p.read_bytes()
            for p in sorted(out.rglob("*"))
            if p.is_file() and p.name != "run.json"
        }
    assert len(outputs[1]) == 4 * 3  # fused, baseline, camera, frames for each frame
    assert outputs[2] == outputs[1]
    fused = [read_results(tmp_path / "w1" / "fused" / f"{i}.txt") for i in frames.split(",")]
    assert sum(len(f) for f in fused) > 0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--config", "{tmp}/bad.toml"], "bad.toml: not a readable TOML file"),
        (["--config", "{tmp}/unknown.toml"], "unknown.toml: unknown key 'matching.match_distance'"),
        (["--config", "{tmp}/none.toml"], "none.toml: no such config file"),
        (["--set", "matching.match_distance_m"], "--set 'matching.match_distance_m': expected"),
        (["--set", "class_priors.x=1"], "--set 'class_priors.x=1': expected SECTION.KEY=VALUE"),
        (["--set", "matching.match_distance_m=[1"], "VALUE must be a TOML value"),
        (["--set", "matching.far=1"], "--set: unknown key 'matching.far'"),
        (["--set", 'decisions.classes=["Car","Tractor"]'], "no size prior for class 'Tractor'"),
        (["--frames", "999999"], "--frames: frame 999999 is not in"),
        (["--frames", "12a"], "--frames: expected frame ids (digits), got '12a'"),
        (["--frames", " , "], "--frames: expected comma-separated frame ids, got ' , '"),
        (["--dataset", "{tmp}/nowhere"], "nowhere: not a KITTI dataset"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(kitti_root, tmp_path, capsys, extra, message):
    (tmp_path / "bad.toml").write_text("[lifting\n")
    (tmp_path / "unknown.toml").write_text("[matching]\nmatch_distance = 2.5\n")
    extra = [e.format(tmp=tmp_path) for e in extra]
    dataset = str(kitti_root / "training")
    if extra[0] == "--dataset":
        dataset, extra = extra[1], extra[2:]
    out = tmp_path / "out"
    # the sources are never built: every check here comes first
    code = main(["run", dataset, "--camera", "x", "--lidar", "y", "--out", str(out), *extra])
    error = capsys.readouterr().err
    assert code == 2
    assert error.startswith("fusion-review: error:") and error.count("\n") == 1
    assert message in error
    assert not out.exists()


@pytest.mark.parametrize("text", ["{not json", "[1, 2]"])
def test_a_broken_run_record_is_named(run_dir, specs, tmp_path, capsys, text):
    out = tmp_path / "broken"
    out.mkdir()
    (out / "run.json").write_text(text)
    assert _run(specs, out, camera=f"file2d:{run_dir / 'camera'}") == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"{out / 'run.json'}: not a run record" in error
    assert not (out / "fused").exists()
