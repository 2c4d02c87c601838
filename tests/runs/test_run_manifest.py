"""A run folder works from any directory: ``run.json`` (one typed :class:`RunManifest`) keeps
the dataset absolute and relative to the run folder, every reader of it applies one policy, and
each command that reads the run's dataset takes ``--dataset``."""

from __future__ import annotations

import json
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import link_dataset

from fusion_core.annotation.inputs import load_inputs
from fusion_core.cli import main
from fusion_core.errors import InputFileError
from fusion_core.lint import lint_run
from fusion_core.runs import RunFolder
from fusion_core.whatif.redecide import RecordedRun
from reviewer.frame_source import FrameSource

PROJECT_ROOT = Path(__file__).resolve().parents[2]
FRAME = "000008"


@pytest.fixture(scope="module")
def typed_run(kitti_root, tmp_path_factory) -> Path:
    """``tree/``: a linked dataset ``kitti/``, its camera folder and a run ``run/`` of frame
    000008 made from inside ``tree`` with relative paths, as ``make demo`` makes its run."""
    tree = tmp_path_factory.mktemp("typed") / "tree"
    link_dataset(kitti_root, tree)
    args = ["run", "kitti", "--camera", "file2d:camera", "--lidar", "clusters", "--out", "run"]
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(tree)
        assert main([*args, "--frames", FRAME]) == 0
    return tree


@pytest.fixture
def tree(typed_run, tmp_path) -> Path:
    """A copy of the tree for one test (its links stay links), its run made there."""
    tree = Path(shutil.copytree(typed_run, tmp_path / "tree", symlinks=True))
    manifest = tree / "run" / "run.json"
    data = json.loads(manifest.read_text())
    manifest.write_text(json.dumps({**data, "dataset": str(tree / "kitti")}))
    return tree


def _commands_work(run: Path, out: Path, *extra: str) -> None:
    """export, lint and queue of ``run`` succeed, and a review session's inputs load."""
    assert main(["export", str(run), "--format", "kitti", "--out", str(out), *extra]) == 0
    assert (out / "label_2" / f"{FRAME}.txt").is_file()
    assert main(["lint", str(run), *extra]) in (0, 1)  # 1: findings at the failing severity
    assert main(["queue", str(run), *extra]) == 0
    inputs, _ = load_inputs(run, FRAME, extra[1] if extra else None)
    assert inputs.frame.frame_id == FRAME


def test_run_json_stores_the_dataset_absolute_and_relative_to_the_run(typed_run):
    data = json.loads((typed_run / "run" / "run.json").read_text())
    assert data["dataset"] == str(typed_run / "kitti")
    assert data["dataset_relative"] == "../kitti"


def test_a_run_made_with_relative_paths_works_from_any_directory(
    typed_run, tmp_path, monkeypatch, capsys
):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    _commands_work(typed_run / "run", tmp_path / "export")
    assert "not a KITTI dataset" not in capsys.readouterr().err


def test_a_tree_moved_whole_still_finds_its_dataset(tree, tmp_path, monkeypatch, capsys):
    moved = Path(shutil.move(tree, tmp_path / "moved"))
    monkeypatch.chdir(tmp_path)
    _commands_work(moved / "run", tmp_path / "export")
    assert "not a KITTI dataset" not in capsys.readouterr().err


def test_a_dataset_moved_alone_is_named_and_given_with_dataset(tree, tmp_path, capsys):
    dataset = Path(shutil.move(tree / "kitti", tmp_path / "kitti-moved"))
    run = tree / "run"
    capsys.readouterr()
    assert main(["queue", str(run)]) == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith(f"fusion-review: error: {run / 'run.json'}: its dataset is not found")
    _commands_work(run, tmp_path / "export", "--dataset", str(dataset))


def test_every_reader_refuses_a_run_json_without_config(tree):
    run = tree / "run"
    manifest = run / "run.json"
    data = json.loads(manifest.read_text())
    del data["config"]
    manifest.write_text(json.dumps(data))
    readers = [
        lambda: load_inputs(run, FRAME),
        lambda: lint_run(run),
        lambda: RecordedRun(RunFolder(run)),
        lambda: FrameSource(tree / "kitti", run),
    ]
    for read in readers:
        with pytest.raises(InputFileError, match=f"^{manifest}: no config"):
            read()


def test_the_reviewer_command_make_demo_prints_works_from_any_directory(tmp_path):
    printed = subprocess.run(
        ["make", "-n", "-s", "demo", "DATA=../shared", "DEMO_OUT=demo-out"],
        cwd=PROJECT_ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    (line,) = [line for line in printed.splitlines() if "open the reviewer" in line]
    command = shlex.split(shlex.split(line)[1].split(": ", 1)[1])
    program, review, dataset, results_flag, results = command
    assert review == "review" and results_flag == "--results"
    assert all(Path(p).is_absolute() for p in (program, dataset, results))
    assert Path(dataset).resolve() == (PROJECT_ROOT / "../shared/kitti").resolve()
