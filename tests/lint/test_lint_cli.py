"""``fusion-review lint`` on a run made from two shared frames (YOLOv8n-seg live, the clusters
detector): the table, the JSON, the exit status, and bad input."""

from __future__ import annotations

import json

import numpy as np

from fusion_core.classes import DONTCARE, class_is
from fusion_core.cli import main
from fusion_core.kitti import read_label
from fusion_core.runs import RunFolder


def test_lint_a_run_and_its_ground_truth(review_run, kitti_root, tmp_path, capsys):
    out = tmp_path / "lint.json"
    status = main(
        [
            "lint",
            str(review_run),
            "--gt",
            str(kitti_root / "training"),
            "--json",
            str(out),
            "--show",
            "info",
            "--fail-on",
            "info",
        ]
    )
    printed = capsys.readouterr().out
    report = json.loads(out.read_text())
    assert report["format"] == "fusion-review lint"
    assert report["frame_ids"] == ["000008", "000010"]
    run = RunFolder(review_run)
    fused = {
        f: {o.object_id for o in run.read_record(f).result.objects} for f in ("000008", "000010")
    }
    labels = {f: read_label(kitti_root / "training" / "label_2" / f"{f}.txt") for f in fused}
    counted = {
        f: np.flatnonzero(~class_is(labels[f].class_name, DONTCARE)).tolist() for f in labels
    }
    assert report["linted"] == {
        "fused": sum(map(len, fused.values())),
        "label": sum(map(len, counted.values())),
    }
    findings = report["findings"]
    assert findings, "two real frames give lint something to say"
    for f in findings:
        ids = fused if f["subject"] == "fused" else counted
        assert f["object_id"] in ids[f["frame_id"]]
        assert f["severity"] in ("info", "warning", "error") and f["values"]
    ranks = [("info", "warning", "error").index(f["severity"]) for f in findings]
    assert ranks == sorted(ranks, reverse=True)  # most severe first
    # every finding is a row of the table, and the summary counts them
    assert printed.splitlines()[0].split() == [
        "frame",
        "subject",
        "id",
        "class",
        "severity",
        "rule",
        "what",
    ]
    assert len(printed.splitlines()) == len(findings) + 3  # header, rows, summary, "wrote"
    assert f"{sum(r == 2 for r in ranks)} error" in printed
    assert status == 1
    strict = main(["lint", str(review_run), "--fail-on", "error"])
    errors = sum(f["severity"] == "error" and f["subject"] == "fused" for f in findings)
    assert strict == (1 if errors else 0)


def test_lint_says_what_is_wrong_with_its_input(review_run, kitti_root, tmp_path, capsys):
    assert main(["lint", str(tmp_path)]) == 2
    assert "not a `fusion-review run` output folder" in capsys.readouterr().err
    labels = str(kitti_root / "training" / "label_2")
    assert main(["lint", str(kitti_root), "--labels", labels, "--gt", labels]) == 2
    assert "--gt and --dataset are for a run" in capsys.readouterr().err
    assert main(["lint", str(kitti_root), "--labels", str(tmp_path)]) == 2
    assert "no label file" in capsys.readouterr().err
