"""``fusion-review run``: the output folder (docs/formats.md), resuming, --force, refusing mixed
setups, and going on past a frame that cannot be read."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from cli_processes import FAULT_FRAMES

from fusion_core.cli import main
from fusion_core.kitti import KittiDataset, read_results
from fusion_core.runs import RunFolder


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
    run = RunFolder(run_dir)
    fused = read_results(run.export_path("fused", "000134"))
    baseline = read_results(run.export_path("baseline", "000134"))
    record = run.read_record("000134")
    assert len(fused) == len(record.result.objects) > 0
    assert list(fused.class_name) == [o.class_name for o in record.result.objects]
    assert len(baseline) == len(record.lidar) == 18  # the PointPillars file's boxes, all of them
    assert run.camera_path("000134").is_file()
    manifest = json.loads(run.manifest_path.read_text())
    assert manifest["frame_ids"] == ["000134"] and manifest["lidar"] == specs["lidar"]
    assert manifest["config"]["matching"]["match_distance_m"] == 2.5
    assert "failed" not in manifest


def test_the_kitti_files_are_the_records_rounded(run_dir):
    run = RunFolder(run_dir)
    record = run.read_record("000134")
    for export, boxes in (("fused", record.result.boxes()), ("baseline", record.lidar)):
        exported = read_results(run.export_path(export, "000134"))
        assert list(exported.class_name) == list(boxes.class_name)
        # KITTI files hold 2 decimals (the score 4): within half a unit of the last place
        np.testing.assert_allclose(exported.array7, boxes.array7, rtol=0, atol=0.005 + 1e-9)
        np.testing.assert_allclose(exported.score, boxes.score, rtol=0, atol=0.00005 + 1e-12)
        np.testing.assert_array_equal(run.exported_boxes("000134", export).array7, boxes.array7)


def test_eval_of_a_run_export_reads_the_frame_records(run_dir, kitti_root, tmp_path):
    """The KITTI files of a run are exports: emptied, the run is still evaluated on its
    records, while the same files outside a run folder are all there is."""
    labels = str(kitti_root / "reduced" / "training" / "label_2")
    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    for export in ("fused", "baseline"):
        RunFolder(copy).export_path(export, "000134").write_text("")
    plain = tmp_path / "plain"
    shutil.copytree(RunFolder(copy).export_path("fused", "000134").parent, plain)
    figures = {}
    for name, folder in (
        ("run", RunFolder(run_dir).export_path("fused", "000134").parent),
        ("emptied run", RunFolder(copy).export_path("fused", "000134").parent),
        ("plain", plain),
    ):
        assert main(["eval", str(folder), "--gt", labels, "--json", str(tmp_path / "e.json")]) == 0
        car = json.loads((tmp_path / "e.json").read_text())["paper_metrics"]["iou_loose"]["Car"]
        figures[name] = car
    assert figures["emptied run"] == figures["run"] and figures["run"]["tp"] > 0
    assert figures["plain"]["tp"] == 0


def test_rerun_skips_done_frames_and_force_redoes_them(run_dir, specs, capsys):
    fused = RunFolder(run_dir).export_path("fused", "000134")
    before = fused.stat().st_mtime_ns
    assert _run(specs, run_dir) == 0
    assert fused.stat().st_mtime_ns == before
    assert "fused 0 frames" in capsys.readouterr().out
    assert _run(specs, run_dir, "--force") == 0
    assert fused.stat().st_mtime_ns != before


def test_camera_json_reads_back_as_the_same_fusion(run_dir, specs, tmp_path):
    again = tmp_path / "again"
    assert _run(specs, again, camera=f"file2d:{RunFolder(run_dir).camera_dir}") == 0
    assert (
        RunFolder(again).record_path("000134").read_text()
        == RunFolder(run_dir).record_path("000134").read_text()
    )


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
    camera = f"file2d:{RunFolder(run_dir).camera_dir}"
    assert _run(specs, out, "--set", "matching.match_distance_m=1.5", camera=camera) == 0
    manifest = RunFolder(out).manifest()
    assert manifest.config["matching"]["match_distance_m"] == 1.5
    assert _run(specs, tmp_path / "bad", "--set", "decisions.rescue=1", camera=camera) == 2
    assert "settings: decisions.rescue: expected a boolean, got 1" in capsys.readouterr().err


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
        run = RunFolder(out)
        outputs[workers] = {
            p.relative_to(out).as_posix(): p.read_bytes()
            for i in frames.split(",")
            for p in [*run.written_paths(i), run.done_path(i)]
        }
        assert sorted(outputs[workers]) == sorted(
            p.relative_to(out).as_posix()
            for p in out.rglob("*")
            if p.is_file() and p != run.manifest_path
        )  # a frame's files and its marker are all there is, with the manifest
    assert len(outputs[1]) == 6 * 3  # fused, baseline, ranked, camera, frames, done per frame
    assert outputs[2] == outputs[1]
    run = RunFolder(tmp_path / "w1")
    assert sum(len(run.read_record(i).result.objects) for i in frames.split(",")) > 0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--config", "{tmp}/bad.toml"], "bad.toml: not a readable TOML file"),
        (["--config", "{tmp}/unknown.toml"], "unknown.toml: unknown key 'matching.match_distance'"),
        (["--config", "{tmp}/none.toml"], "none.toml: no such config file"),
        (["--set", "matching.match_distance_m"], "setting 'matching.match_distance_m': expected"),
        (["--set", "class_priors.x=1"], "setting 'class_priors.x=1': expected SECTION.KEY=VALUE"),
        (["--set", "matching.match_distance_m=[1"], "VALUE must be a TOML value"),
        (["--set", "matching.far=1"], "settings: unknown key 'matching.far'"),
        (["--set", 'decisions.classes=["Car","Tractor"]'], "no size prior for class 'Tractor'"),
        (["--frames", "999999"], "--frames: frame 999999 is not in"),
        (["--frames", "12a"], "--frames: expected frame ids (digits) or ranges (31-50), got '12a'"),
        (["--frames", " , "], "--frames: expected comma-separated frame ids, got ' , '"),
        (["--frames", "8,000010,000008"], "--frames: frame 000008 is given twice"),
        (["--split", "{tmp}/twice.txt"], "twice.txt:3: frame 000008 is listed again (first on"),
        (["--split", "{tmp}/elsewhere.txt"], "elsewhere.txt: lists 2 frames, none of them in"),
        (["--dataset", "{tmp}/nowhere"], "nowhere: not a KITTI dataset"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(kitti_root, tmp_path, capsys, extra, message):
    (tmp_path / "bad.toml").write_text("[lifting\n")
    (tmp_path / "unknown.toml").write_text("[matching]\nmatch_distance = 2.5\n")
    (tmp_path / "twice.txt").write_text("000008\n000010\n000008\n")
    (tmp_path / "elsewhere.txt").write_text("007000\n007001\n")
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
def test_a_broken_run_manifest_is_named(run_dir, specs, tmp_path, capsys, text):
    out = tmp_path / "broken"
    manifest = RunFolder.create(out).manifest_path
    out.mkdir()
    manifest.write_text(text)
    assert _run(specs, out, camera=f"file2d:{RunFolder(run_dir).camera_dir}") == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"{manifest}: not a run manifest" in error
    assert "redo the run (force)" in error
    assert list(out.iterdir()) == [manifest]


def test_a_truncated_scan_fails_its_frame_alone_and_a_rerun_does_only_it(
    linked_dataset, tmp_path, capsys
):
    root, camera = linked_dataset
    scan = root / "velodyne" / "000005.bin"
    original = scan.resolve()
    scan.unlink()
    scan.write_bytes(original.read_bytes()[:1000])  # 62.5 points
    out = tmp_path / "out"
    args = ["run", str(root), "--camera", f"file2d:{camera}", "--lidar", "clusters"]
    args += ["--out", str(out), "--workers", "2"]

    assert main(args) == 1
    captured = capsys.readouterr()
    assert f"fused {len(FAULT_FRAMES) - 1} frames" in captured.out
    failures = [line for line in captured.err.splitlines() if "failed:" in line]
    assert failures == [line for line in captured.err.splitlines() if str(scan) in line]
    assert len(failures) == 1 and failures[0].startswith("fusion-review: frame 000005 failed: ")
    run = RunFolder(out)
    others = [i for i in KittiDataset(root).frame_ids if i != "000005"]
    assert run.frame_ids() == others and all(run.frame_done(i) for i in others)
    assert not any(path.exists() for path in run.written_paths("000005"))
    [failed] = run.manifest().failed
    assert failed.frame_id == "000005" and failed.file == str(scan)
    assert failed.message.startswith(f"{scan}: ")

    shutil.copyfile(original, scan)
    written = {i: run.record_path(i).stat().st_mtime_ns for i in others}
    assert main(args) == 0
    assert "fused 1 frames" in capsys.readouterr().out
    assert {i: run.record_path(i).stat().st_mtime_ns for i in others} == written
    assert run.frame_done("000005") and not run.manifest().failed


def test_fail_fast_stops_at_the_bad_frame(linked_dataset, tmp_path, capsys):
    root, camera = linked_dataset
    scan = root / "velodyne" / "000001.bin"
    original = scan.resolve()
    scan.unlink()
    scan.write_bytes(original.read_bytes()[:1000])
    out = tmp_path / "out"
    args = ["run", str(root), "--camera", f"file2d:{camera}", "--lidar", "clusters"]
    assert main([*args, "--out", str(out), "--frames", "0,1,2", "--fail-fast"]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(errors) == 1 and errors[0].startswith(f"fusion-review: error: {scan}: ")
    run = RunFolder(out)
    assert run.frame_done("000000") and not run.frame_done("000002")


@pytest.mark.parametrize("name", ["fused", "frames"])
def test_a_run_folder_whose_output_folder_is_a_file_is_one_line(
    shared_links, tmp_path, capsys, name
):
    root, camera = shared_links
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text("not a folder\n")
    args = ["run", str(root), "--camera", f"file2d:{camera}", "--lidar", "clusters"]
    assert main([*args, "--frames", "000008", "--out", str(out)]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert error == [
        f"fusion-review: error: {out / name}: not a folder: the run writes its files in it"
    ]
    assert sorted(p.name for p in out.iterdir()) == [name]
