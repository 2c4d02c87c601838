"""Temporal lint of a sequence run (0001 frames 31–50, PointRCNN's boxes, no camera): a defect
planted into a track of its fused objects is found; ``lint RUN``, the report (a frame page's
lint, the sequence page's table and its tracks' lint column) and the reviewer's object table
show the temporal findings. And the sequence page's review progress per track.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
from tracking_scene import write_empty_camera

from fusion_core.cli import main
from fusion_core.config import PAPER_CONFIG
from fusion_core.lint import FUSED, LintRule, Severity
from fusion_core.lint.temporal import TEMPORAL_RULES, lint_tracks, run_tracks
from fusion_core.report import build_report
from fusion_core.report.sequence_page import sequence_page
from fusion_core.report.track_review import sequence_review
from fusion_core.runs import RunFolder
from fusion_core.runs.sequence_tracks import read_tracks
from reviewer.frame_source import FrameSource


@pytest.fixture(scope="module")
def sequence_run(tracking_dataset, tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("temporal_lint_run")
    write_empty_camera(tracking_dataset, root / "camera")
    pointrcnn = tracking_dataset.root / "detections" / "pointrcnn"
    args = ["run", str(tracking_dataset.root), "--frames", "31-50"]
    args += ["--camera", f"file2d:{root / 'camera'}", "--lidar", f"file3d:tracking={pointrcnn}"]
    args += ["--config", str(PAPER_CONFIG.parent / "pointrcnn.toml"), "--out", str(root / "run")]
    assert main(args) == 0
    return root / "run"


def test_a_box_moved_10_m_in_a_runs_track_is_found(sequence_run, tracking_dataset):
    tracked = run_tracks(RunFolder(sequence_run), tracking_dataset, with_points=False)
    before = lint_tracks(tracked)
    track_id, observations = max(tracked.tracks().items(), key=lambda item: len(item[1]))
    t, row = observations[len(observations) // 2]
    location = tracked.boxes[t].location.copy()
    location[row, 2] += 10.0
    boxes = list(tracked.boxes)
    boxes[t] = replace(boxes[t], location=location)
    after = lint_tracks(replace(tracked, boxes=tuple(boxes)))
    found = [f for f in after if f.rule is LintRule.SPEED and f not in before]
    assert [(f.frame_id, f.object_id) for f in found] == [
        (tracked.frame_ids[t], int(tracked.object_ids[t][row]))
    ]


def test_lint_of_a_sequence_run_and_its_report_show_the_temporal_findings(sequence_run, tmp_path):
    """Frames 40–44 of the run (its tracks' heading flips and gaps among them), one object
    accepted: the sequence page has its review progress too."""
    copy = Path(shutil.copytree(sequence_run, tmp_path / "run"))
    for record in (copy / "frames").glob("*.json"):
        if not 40 <= int(record.stem) <= 44:
            record.unlink()
    main(["lint", str(copy), "--json", str(tmp_path / "lint.json")])
    findings = json.loads((tmp_path / "lint.json").read_text())["findings"]
    temporal = [f for f in findings if f["rule"] in TEMPORAL_RULES]
    assert temporal and all(f["subject"] == FUSED for f in temporal)
    folder = RunFolder(copy)
    for f in temporal:  # each on a tracked fused object of its frame
        objects = folder.read_record(f["frame_id"]).result.objects
        assert any(o.object_id == f["object_id"] and o.track_id is not None for o in objects)

    script = {"operations": [{"frame_id": "40", "op": "accept", "args": {"label_id": 0}}]}
    (tmp_path / "script.json").write_text(json.dumps(script))
    assert main(["apply", str(copy), str(tmp_path / "script.json")]) == 0
    out = tmp_path / "report"
    build_report(folder.manifest().dataset, copy, out, scene3d=False, progress=False)
    sequence = (out / "sequence.html").read_text()
    assert "<h2>Temporal lint</h2>" in sequence
    assert "<h2>Review progress</h2>" in sequence and "frame operations 1 accept" in sequence
    for f in temporal:
        page = (out / "frames" / f"{f['frame_id']}.html").read_text()
        assert f"<td>{f['rule']}</td>" in page
        assert f"<td>{f['rule']}</td>" in sequence
        assert f"{f['rule']} {f['severity']}" in sequence  # the track's lint column


def test_the_reviewers_object_table_flags_a_temporal_finding_until_its_box_is_corrected(
    sequence_run, tracking_dataset
):
    """The lint column of a sequence run's frame shows its objects' temporal findings; a box
    corrected since (here moved 0.5 m) is no longer the one they were found on."""
    source = FrameSource(tracking_dataset.root, sequence_run)
    finding = next(
        f
        for f in lint_tracks(run_tracks(RunFolder(sequence_run), tracking_dataset))
        if f.severity is not Severity.INFO
    )
    loaded = source.load(finding.frame_id)
    row = {r.object_id: r for r in loaded.rows}[finding.object_id]
    assert finding.rule.value in row.lint_flag and finding.message in row.lint_detail
    labels = []
    for label in loaded.labels:
        if label.label_id == finding.object_id:
            location = label.box.location.copy()
            location[0, 0] += 0.5
            label = replace(label, box=replace(label.box, location=location))
        labels.append(label)
    moved = source.relabel(loaded, tuple(labels), loaded.dropped)
    row = {r.object_id: r for r in moved.rows}[finding.object_id]
    assert finding.rule.value not in row.lint_flag


def test_the_sequence_page_counts_review_progress_per_track(sequence_run, tmp_path):
    """A script sets the class of one track's object in each of its frames (frame operations)
    and rejects another track's in one frame; a track operation, under whatever name, is the
    journal entry whose arguments name a track: counted apart, under its own name."""
    copy = Path(shutil.copytree(sequence_run, tmp_path / "run"))
    folder = RunFolder(copy)
    tracks = read_tracks(folder)
    first, second = sorted(tracks.tracks, key=lambda t: -len(t.frames))[:2]
    operations = [
        {"frame_id": str(f), "op": "set_class", "args": {"label_id": o, "class_name": "Van"}}
        for f, o in zip(first.frames, first.object_ids, strict=True)
    ]
    frame, object_id = second.frames[0], second.object_ids[0]
    operations.append({"frame_id": str(frame), "op": "reject", "args": {"label_id": object_id}})
    (tmp_path / "script.json").write_text(json.dumps({"operations": operations}))
    assert main(["apply", str(copy), str(tmp_path / "script.json")]) == 0
    # a track operation of a kind this code does not know, in the journal of the first frame
    path = folder.review_path(f"{first.frames[0]:06d}")
    document = json.loads(path.read_text())
    entry = {"op": "future_track_op", "args": {"track_id": first.track_id}}
    document["journal"].append({**entry, "annotator": "test", "time": "2026-12-24T12:00:00Z"})
    path.write_text(json.dumps(document))

    review = sequence_review(folder, tracks, folder.frame_ids())
    progress = {t.track_id: t for t in review.tracks}
    assert progress[first.track_id].reviewed and review.reviewed_tracks == 1
    assert progress[first.track_id].corrections == {
        "set_class": len(first.frames),
        "future_track_op": 1,
    }
    assert progress[second.track_id].states["rejected"] == 1
    assert not progress[second.track_id].reviewed
    assert review.frame_operations == {"set_class": len(first.frames), "reject": 1}
    assert review.track_operations == {"future_track_op": 1}

    page = sequence_page(tracks, folder.frame_ids(), review=review)
    assert "<h2>Review progress</h2>" in page and "1 of " in page
    assert "track operations 1 future_track_op; frame operations 1 reject, " in page
