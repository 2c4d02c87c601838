"""Hostile input on the review side ends in one line naming what to fix, never a traceback:
scripts, review and lock files, annotator names; on the shared frames 000008 and 000010."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fusion_core.annotation.review_file import read_review, review_path
from fusion_core.cli import main
from fusion_core.errors import ReviewFileError
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import KittiDataset
from fusion_core.report.pages import review_section
from fusion_core.report.reviews import frame_review
from fusion_core.runs import RunFolder

ACCEPT = {"frame_id": "000008", "op": "accept", "args": {"label_id": 0}}


def _script(tmp_path: Path, *operations: dict, text: str | None = None) -> str:
    path = tmp_path / "script.json"
    path.write_text(json.dumps({"operations": list(operations)}) if text is None else text)
    return str(path)


def _error(capsys) -> str:
    """The one line a failed command printed last (a progress bar may stand above it)."""
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines and lines[-1].startswith("fusion-review: error: "), lines
    assert not any("Traceback" in line for line in lines)
    return lines[-1]


def _deep(depth: int) -> str:
    return "[" * depth + "]" * depth


@pytest.mark.parametrize(
    ("operation", "expected"),
    [
        ({**ACCEPT, "frame_id": "²"}, "operations[0]: frame_id '²' is not a frame id"),
        (
            {"frame_id": "000008", "op": "add_from_points", "args": {"class_name": "Car"}}
            | {"args": {"class_name": "Car", "point_indices": [10**30]}},
            "point_indices: expected rows of the scan",
        ),
    ],
)
def test_an_impossible_script_operation_is_one_line(
    run_copy, tmp_path, capsys, operation, expected
):
    assert main(["apply", str(run_copy), _script(tmp_path, operation)]) == 2
    assert expected in _error(capsys)
    assert not review_path(run_copy, "000008").exists()


def test_json_nested_too_deep_is_one_line(run_copy, tmp_path, capsys):
    script = _script(tmp_path, text='{"operations": ' + _deep(100_000) + "}")
    assert main(["apply", str(run_copy), script]) == 2
    assert "script.json: not JSON we read: nested too deep" in _error(capsys)
    path = review_path(run_copy, "000008")
    path.parent.mkdir(exist_ok=True)
    path.write_text('{"labels": ' + _deep(100_000) + "}")
    with pytest.raises(ReviewFileError, match="nested too deep"):
        read_review(path)


def test_a_script_with_a_byte_order_mark_applies(run_copy, tmp_path):
    script = _script(tmp_path, text="\ufeff" + json.dumps({"operations": [ACCEPT]}))
    assert main(["apply", str(run_copy), script]) == 0
    assert read_review(review_path(run_copy, "000008")).journal[0].op == "accept"


@pytest.mark.parametrize(
    "content",
    [b"\xff\xfe\x00garbage\x9c", b"", b'{"user": "x", "extra": 1}', _deep(100_000).encode()],
)
def test_an_unreadable_lock_names_the_lock_file(run_copy, tmp_path, capsys, content):
    lock = run_copy / "review" / "000008.lock"
    lock.parent.mkdir(exist_ok=True)
    lock.write_bytes(content)
    assert main(["apply", str(run_copy), _script(tmp_path, ACCEPT)]) == 2
    error = _error(capsys)
    assert f"{lock}: held by an unknown holder" in error
    assert lock.read_bytes() == content


@pytest.mark.parametrize("name", ["", "   ", "bad\udcff", "two\nlines"])
def test_an_annotator_that_is_no_name_is_refused(run_copy, tmp_path, capsys, name):
    script = _script(tmp_path, ACCEPT)
    assert main(["apply", str(run_copy), script, f"--annotator={name}"]) == 2
    assert "annotator: expected a name of printable text" in _error(capsys)
    assert not review_path(run_copy, "000008").exists()


def test_a_user_name_of_bytes_that_are_not_utf8_is_refused(run_copy, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("USER", "bad\udcff")
    assert main(["apply", str(run_copy), _script(tmp_path, ACCEPT)]) == 2
    assert "annotator ($USER): expected a name of printable text" in _error(capsys)


def test_a_stored_name_that_is_no_utf8_still_reports(run_copy, kitti_root, tmp_path):
    """A review written before names were checked holds one; its report page is written."""
    assert main(["apply", str(run_copy), _script(tmp_path, ACCEPT)]) == 0
    path = review_path(run_copy, "000008")
    data = json.loads(path.read_text())
    data["journal"][0]["annotator"] = "bad\udcff"
    path.write_text(json.dumps(data))  # as json writes it: the escape \udcff
    run = RunFolder(run_copy)
    summary, _ = frame_review(run, KittiDataset(kitti_root).frame("000008"), None, kitti_root)
    page = atomic_write_text(tmp_path / "page.html", "\n".join(review_section(summary)))
    assert "by bad\\udcff (1)" in page.read_text(encoding="utf-8")


def test_effort_with_a_stale_review_names_the_runs_own_file(run_copy, kitti_root, tmp_path, capsys):
    script = _script(tmp_path, {**ACCEPT, "frame_id": "000010"})
    assert main(["apply", str(run_copy), script]) == 0
    record = run_copy / "frames" / "000010.json"
    record.write_text(json.dumps(json.loads(record.read_text()), indent=2))  # the run was redone
    gt = kitti_root / "training" / "label_2"
    assert main(["effort", str(run_copy), "--gt", str(gt)]) == 2
    error = _error(capsys)
    assert f"{run_copy / 'review' / '000010.json'}: made from other inputs" in error
    assert "fusion-review-effort-" not in error


def test_the_reviewer_refuses_an_annotator_that_is_no_name_before_it_opens(
    review_run, kitti_root, capsys
):
    args = ["review", str(kitti_root), "--results", str(review_run), "--annotator=bad\udcff"]
    assert main(args) == 2
    assert "annotator: expected a name of printable text" in _error(capsys)
