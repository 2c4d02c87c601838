"""``fusion-review apply RUN SCRIPT.json``: batch corrections, journalled, all or nothing."""

from __future__ import annotations

import json

from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.review_file import read_review, review_path
from fusion_core.cli import main


def _script(tmp_path, operations) -> str:
    path = tmp_path / "corrections.json"
    path.write_text(json.dumps({"operations": operations}))
    return str(path)


def test_a_script_corrects_several_frames_under_its_annotator(run_copy, tmp_path, capsys):
    script = _script(
        tmp_path,
        [
            {"frame_id": "000008", "op": "reject", "args": {"label_id": 0}},
            {"frame_id": "10", "op": "accept_where", "args": {"where": {"rules": ["matched"]}}},
            {
                "frame_id": "000008",
                "op": "set_class",
                "args": {"label_id": 1, "class_name": "Cyclist"},
            },
        ],
    )
    assert main(["apply", str(run_copy), script, "--annotator", "batch-bot"]) == 0
    assert "applied 3 operations to 2 frames" in capsys.readouterr().out
    review8 = read_review(review_path(run_copy, "000008"))
    assert [e.op for e in review8.journal] == ["reject", "set_class"]
    assert {e.annotator for e in review8.journal} == {"batch-bot"}
    assert review8.review.label(0).state is ReviewState.REJECTED
    assert review8.review.label(1).class_name == "Cyclist"
    review10 = read_review(review_path(run_copy, "000010"))
    matched = [lb for lb in review10.review.labels if lb.provenance.rule == "matched"]
    assert matched and all(lb.state is ReviewState.ACCEPTED for lb in matched)


def test_a_bad_operation_is_named_and_nothing_is_applied(run_copy, tmp_path, capsys):
    good = _script(tmp_path, [{"frame_id": "000010", "op": "reject", "args": {"label_id": 0}}])
    assert main(["apply", str(run_copy), good]) == 0
    before = review_path(run_copy, "000010").read_bytes()
    bad = _script(
        tmp_path,
        [
            {"frame_id": "000008", "op": "accept", "args": {"label_id": 0}},
            {"frame_id": "000010", "op": "accept", "args": {"label_id": 1}},
            {"frame_id": "000010", "op": "delete", "args": {"label_id": 99}},
        ],
    )
    capsys.readouterr()
    assert main(["apply", str(run_copy), bad]) == 2
    error = capsys.readouterr().err
    assert "operations[2] (frame 000010, delete)" in error and "no label 99" in error
    assert "nothing was applied" in error
    assert not review_path(run_copy, "000008").exists()
    assert review_path(run_copy, "000010").read_bytes() == before
    assert not list((run_copy / "review").glob("*.lock"))


def test_a_malformed_script_is_refused_before_anything_is_opened(run_copy, tmp_path, capsys):
    for operations, problem in (
        ([{"frame_id": "000008", "op": "acept", "args": {}}], "operations[0]: unknown operation"),
        ([{"frame_id": "8", "op": "accept", "args": {"label_id": 0}}, {"op": "accept"}],
         "operations[1]: expected"),
        ([{"frame_id": "000099", "op": "finish"}], "operations[0]: frame 000099 is not in"),
    ):  # fmt: skip
        assert main(["apply", str(run_copy), _script(tmp_path, operations)]) == 2
        assert problem in capsys.readouterr().err
    assert not (run_copy / "review").exists()


def test_export_writes_the_labels_as_reviewed(run_copy, tmp_path, capsys):
    """Corrections reach the annotation files: a rejected label is left out, a changed class is
    written, and a review made from other inputs is refused rather than exported."""
    from fusion_core.kitti import read_label

    before = tmp_path / "before"
    assert main(["export", str(run_copy), "--format", "kitti", "--out", str(before)]) == 0
    fused = read_label(before / "label_2" / "000008.txt")
    script = _script(
        tmp_path,
        [
            {"frame_id": "000008", "op": "reject", "args": {"label_id": 0}},
            {
                "frame_id": "000008",
                "op": "set_class",
                "args": {"label_id": 1, "class_name": "Cyclist"},
            },
        ],
    )
    assert main(["apply", str(run_copy), script]) == 0
    after = tmp_path / "after"
    assert main(["export", str(run_copy), "--format", "kitti", "--out", str(after)]) == 0
    reviewed = read_label(after / "label_2" / "000008.txt")
    assert len(reviewed) == len(fused) - 1
    assert list(reviewed.class_name) == ["Cyclist", *fused.class_name[2:]]
    assert (after / "label_2" / "000010.txt").read_bytes() == (
        before / "label_2" / "000010.txt"
    ).read_bytes()

    record = run_copy / "frames" / "000008.json"
    record.write_text(record.read_text().replace('"fused_score"', '"fused_score" ', 1))
    capsys.readouterr()
    stale = tmp_path / "stale"
    assert main(["export", str(run_copy), "--format", "kitti", "--out", str(stale)]) == 2
    error = capsys.readouterr().err
    assert "review/000008.json: made from other inputs" in error
    assert "frames/000008.json" in error
