"""A run over a sequence ends with its sequence pass: tracks, ``track-confirmed`` objects with
their confirming frames, track ids in the records and the tracking result file, ``tracks.json``;
the pass is the same however often it runs, and the what-if decides the temporal rule as a run
with the same settings does.

The run: tracking 0001 frames 31–50, PointRCNN's boxes (pointrcnn.toml, calibrated scores) and
no camera detections (the camera is not the point: every box is LiDAR-only, rescued or dropped
by its calibrated score)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from sequence_run import POINTRCNN_CONFIG, run_sequence

from fusion_core.cli import main
from fusion_core.config import with_settings
from fusion_core.evaluation.findings import KIND_RANK, Kind, frame_findings
from fusion_core.evaluation.overlaps import frame_overlaps
from fusion_core.evaluation.paper_metrics import paper_metrics
from fusion_core.kitti import read_label, read_tracking_file
from fusion_core.model import Rule
from fusion_core.render.style import RULE_COLOURS
from fusion_core.report import build_report
from fusion_core.report.pages import hex_colour, objects_table
from fusion_core.report.sequence_page import sequence_page
from fusion_core.runs import RunFolder
from fusion_core.runs.sequence_pass import track_run
from fusion_core.runs.sequence_tracks import read_tracks
from fusion_core.whatif.sweep import Sweep, what_if


def test_confirmed_objects_are_dropped_candidates_with_their_confirming_frames(sequence_run):
    folder = RunFolder(sequence_run)
    tracks = read_tracks(folder)
    confirmed = 0
    for frame_id in folder.frame_ids():
        result = folder.read_record(frame_id).result
        dropped = [r.box for r in result.ranked if r.object_id is None]
        for obj in result.objects:
            if obj.provenance.rule is not Rule.TRACK_CONFIRMED:
                assert not obj.provenance.confirming_frames
                continue
            confirmed += 1
            frames = obj.provenance.confirming_frames
            assert len(frames) >= 2 and all(0 < abs(f - int(frame_id)) <= 3 for f in frames)
            assert any(
                box is obj.box or (box.location == obj.box.location).all() for box in dropped
            )
            assert obj.box.score[0] < 0.5 or obj.provenance.lidar_index is not None
        # the fused export is the record's decisions, track-confirmed ones included
        assert len(folder.exported_boxes(frame_id, "fused")) == len(result.objects)
    calls = [c for c in tracks.calls if c.rule == "track-confirmed"]
    assert confirmed == len(calls) > 0


def test_every_tracked_object_is_in_the_tracking_result_file(sequence_run):
    folder = RunFolder(sequence_run)
    lines = read_tracking_file(folder.tracking_path("0001"))
    tracks = read_tracks(folder)
    held = []
    for frame_id in folder.frame_ids():
        for obj in folder.read_record(frame_id).result.objects:
            assert obj.track_id == tracks.track_of(int(frame_id), obj.object_id)
            if obj.track_id is not None:
                held.append((int(frame_id), obj.track_id))
    assert sorted(held) == sorted(
        zip(lines.frame_index.tolist(), lines.track_id.tolist(), strict=True)
    )
    assert len({t for _, t in held}) == len(tracks.tracks) >= 10
    assert tracks.ego_xy.shape == (20, 2) and tracks.ego_xy[-1, 0] > 5  # the car drives forward


def test_the_pass_is_the_same_however_often_it_runs(
    sequence_run, tracking_dataset, tmp_path, capsys
):
    copy = Path(shutil.copytree(sequence_run, tmp_path / "run"))
    folder = RunFolder(copy)
    frames = folder.frame_ids()
    before = {f: folder.record_path(f).read_text() for f in frames}
    config = folder.manifest().fusion_config()
    off = with_settings(config, ["temporal.enabled=false"])
    track_run(folder, tracking_dataset, frames, off)
    rules = {o.provenance.rule for f in frames for o in folder.read_record(f).result.objects}
    assert Rule.TRACK_CONFIRMED not in rules
    track_run(folder, tracking_dataset, frames, config)
    assert {f: folder.record_path(f).read_text() for f in frames} == before
    assert all(folder.frame_done(f) for f in frames)
    tracks = folder.tracks_path.read_text()
    # a run cut off in frame 40 (its marker never written): the rerun fuses it alone, and its
    # pass over every frame gives the same records and tracks again
    folder.done_path("000040").unlink()
    capsys.readouterr()
    assert main(["run", str(tracking_dataset.root), "--frames", "31-50", *_setup(copy)]) == 0
    assert "fused 1 frames" in capsys.readouterr().out
    assert {f: folder.record_path(f).read_text() for f in frames} == before
    assert folder.tracks_path.read_text() == tracks


def _setup(run: Path) -> list[str]:
    manifest = RunFolder(run).manifest()
    return [
        "--camera",
        manifest.camera,
        "--lidar",
        manifest.lidar,
        "--config",
        str(POINTRCNN_CONFIG),
        "--out",
        str(run),
    ]


@pytest.mark.parametrize(
    "setting",
    ["temporal.min_confirming=1", "decisions.rescue_min_score=0.3"],
    ids=["temporal key", "fusion key"],
)
def test_whatif_equals_a_run_with_the_same_settings(
    sequence_run, tracking_dataset, sequence_run_inputs, tmp_path, setting
):
    key, value = setting.split("=")
    section, name = key.split(".")
    own = str(getattr(getattr(RunFolder(sequence_run).manifest().fusion_config(), section), name))
    sweeps = [Sweep.parse(f"{key}={value},{own.lower()}")]
    frames = RunFolder(sequence_run).frame_ids()
    inputs = sequence_run_inputs
    swept = what_if(RunFolder(sequence_run), inputs["labels"], sweeps, frames, classes=["Car"])
    real = RunFolder(run_sequence(tracking_dataset, inputs, tmp_path / "real", setting))
    labels = inputs["labels"]  # as the what-if reads them
    metrics = paper_metrics(
        [
            frame_overlaps(f, read_label(labels / f"{f}.txt"), real.exported_boxes(f, "fused"))
            for f in frames
        ],
        classes=["Car"],
    )
    assert swept.metrics[0].to_json() == metrics.to_json()
    assert swept.metrics[0].to_json() != swept.metrics[1].to_json()  # the setting matters here


def test_the_sequence_page_draws_every_track_and_frame_pages_link_to_them(sequence_run):
    folder = RunFolder(sequence_run)
    tracks = read_tracks(folder)
    frames = folder.frame_ids()
    text = sequence_page(tracks, frames)
    timeline = text[text.index('<svg class="timeline"') : text.index("</svg>")]
    hits = sum(len(t.frames) for t in tracks.tracks)
    assert timeline.count("<rect") >= hits + sum(len(t.flickers) for t in tracks.tracks)
    confirmed = hex_colour(RULE_COLOURS[Rule.TRACK_CONFIRMED])
    assert timeline.count(f'fill="{confirmed}"') == sum(
        t.rules.count("track-confirmed") for t in tracks.tracks
    )
    assert all(f'id="track-{t.track_id}"' in text for t in tracks.tracks)
    assert 'class="trajectories"' in text and "ego, frame 31" in text
    for frame_id in frames:
        result = folder.read_record(frame_id).result
        table = objects_table(result)
        for obj in result.objects:
            if obj.track_id is not None:
                assert f'href="../sequence.html#track-{obj.track_id}"' in table
                # the sequence page links back to the object on its frame page
                assert f'href="frames/{frame_id}.html#object-{obj.object_id}"' in text


def test_the_report_of_a_sequence_run_has_its_sequence_page(sequence_run, tmp_path):
    """Four of the frames (one with a flicker), the run's tracks.json: the index and the frame
    pages link to the sequence page, the flicker is a finding of its frame."""
    tracks = read_tracks(RunFolder(sequence_run))
    (flicker,) = [c for c in tracks.calls if c.rule == "flicker"]
    kept = {"000031", "000032", "000033", f"{flicker.frame:06d}"}
    copy = tmp_path / "run"
    shutil.copytree(sequence_run, copy)
    for record in (copy / "frames").glob("*.json"):
        if record.stem not in kept:
            record.unlink()
    out = tmp_path / "report"
    build_report(RunFolder(copy).manifest().dataset, copy, out, scene3d=False, progress=False)
    assert 'href="sequence.html"' in (out / "index.html").read_text()
    page_text = (out / "sequence.html").read_text()
    assert 'href="frames/000031.html#object-0"' in page_text
    first = (out / "frames" / "000031.html").read_text()
    assert "../sequence.html#track-" in first and 'href="../sequence.html">sequence' in first
    frame_page = (out / "frames" / f"{flicker.frame:06d}.html").read_text()
    assert (
        "kind-flicker" in frame_page and "seen alone: its track has no box in frames" in frame_page
    )
    assert "kind-flicker" in (out / "gallery.html").read_text()


def test_track_confirmed_and_flicker_objects_are_findings(sequence_run):
    folder = RunFolder(sequence_run)
    tracks = read_tracks(folder)
    for call in tracks.calls:
        result = folder.read_record(f"{call.frame:06d}").result
        flickers = {c.object_id: c.frames for c in tracks.calls if c.rule == "flicker"}
        findings = frame_findings(result, None, flickers if call.rule == "flicker" else None)
        (found,) = [f for f in findings if f.object_id == call.object_id and f.kind == call.rule]
        assert found.frame_id == f"{call.frame:06d}"
    kinds = [Kind.FLICKER, Kind.RESCUED, Kind.OVERRIDDEN, Kind.TRACK_CONFIRMED]
    assert [KIND_RANK[k] for k in kinds] == sorted((KIND_RANK[k] for k in kinds), reverse=True)


def test_kitti_tracking_export_carries_each_objects_track(sequence_run, tmp_path, capsys):
    out = tmp_path / "export"
    assert main(["export", str(sequence_run), "--format", "kitti-tracking", "--out", str(out)]) == 0
    exported = read_tracking_file(out / "label_02" / "0001.txt")
    tracked = read_tracking_file(RunFolder(sequence_run).tracking_path("0001"))
    pairs = set(zip(exported.frame_index.tolist(), exported.track_id.tolist(), strict=True))
    assert set(zip(tracked.frame_index.tolist(), tracked.track_id.tolist(), strict=True)) <= pairs
    # an object no track holds has an id of its own, used in no other frame
    own = [t for f, t in pairs if t not in set(tracked.track_id.tolist())]
    assert len(own) == len(set(own)) == len(exported) - len(tracked)
    assert "label_02" in capsys.readouterr().out
