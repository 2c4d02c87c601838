"""The batch report on a run folder built here from real shared frames with known outcomes.

Frame 000008 (six labelled cars, c0..c5) gets one fused object of each kind a reviewer must see:
c0 matched exactly (a too-hard label: no finding), c1 left out (missed), c2 fused as a
Pedestrian (class confusion), c3 moved 1 m sideways (low IoU), c4 rescued and c5 overridden
(both exact), and a car where nothing is labelled (false positive). Frame 000010 has every
labelled object fused exactly; frame 000001 has no fused object and only labels too hard to
count. The LiDAR stream (baseline) is the labels themselves.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

import cv2
import numpy as np
import pytest
from waiting import TIMEOUT_S

from fusion_core.cli import main
from fusion_core.config import FusionConfig, config_to_dict
from fusion_core.evaluation import frame_overlaps
from fusion_core.evaluation.findings import Kind, frame_findings
from fusion_core.evaluation.rules import EVALUATED_CLASSES
from fusion_core.kitti import KittiDataset
from fusion_core.model import Boxes3D, Detections2D, FusedObject, FusionResult, Provenance, Rule
from fusion_core.report import build_report, frame_job
from fusion_core.report.metrics import criterion_named, precision_recall, within_range
from fusion_core.runs import RunFolder, RunManifest

FRAMES = ("000001", "000008", "000010")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]


def _evaluated(labels: Boxes3D) -> Boxes3D:
    return labels[np.isin(labels.class_name, EVALUATED_CLASSES)]


def _fused_objects(frame_id: str, labels: Boxes3D) -> list[tuple[Boxes3D, Rule, int | None]]:
    """(box, rule, row of the LiDAR stream) per fused object of the scenario above."""
    gt = _evaluated(labels)
    if frame_id == "000001":
        return []
    if frame_id == "000010":
        return [(gt[i], Rule.MATCHED, i) for i in range(len(gt))]
    moved = replace(gt[3], location=gt[3].location + [1.0, 0.0, 0.0])
    confused = replace(gt[2], class_name=np.array(["Pedestrian"]))
    stray = Boxes3D.create(
        ["Car"],
        [[-8.0, 1.6, 25.0]],
        [[1.5, 1.6, 4.0]],
        [0.0],
        box2d=np.array([[300.0, 170.0, 360.0, 215.0]]),
    )
    return [
        (gt[0], Rule.MATCHED, 0),
        (confused, Rule.MATCHED, 2),
        (moved, Rule.MATCHED, 3),
        (gt[4], Rule.RESCUED, 4),
        (gt[5], Rule.OVERRIDE_CLUSTER, None),
        (stray, Rule.OVERRIDE_PRIOR, None),
    ]


def write_run(dataset: KittiDataset, out: Path) -> None:
    """A `fusion-review run` output folder for FRAMES (see the module docstring)."""
    run = RunFolder.create(out)
    for frame_id in FRAMES:
        frame, labels = dataset.frame(frame_id), dataset.labels(frame_id)
        lidar = replace(_evaluated(labels), score=np.full(len(_evaluated(labels)), 0.8))
        objects = []
        for k, (box, rule, lidar_row) in enumerate(_fused_objects(frame_id, labels)):
            box = replace(box, score=np.array([0.9 - 0.05 * k]))
            centre = tuple(float(v) for v in box.center[0] + [0.4, 0.0, 0.3])
            objects.append(
                FusedObject(
                    k,
                    box,
                    Provenance(
                        rule,
                        float(box.score[0]),
                        camera_index=None if rule is Rule.RESCUED else k,
                        camera_score=0.7,
                        camera_class=str(box.class_name[0]),
                        lidar_index=lidar_row,
                        lidar_score=None if lidar_row is None else 0.8,
                        match_distance_m=0.5 if rule is Rule.MATCHED else None,
                        lifted_points=40,
                        lifted_center=None if rule is Rule.RESCUED else centre,
                    ),
                )
            )
        result = FusionResult(frame_id, tuple(objects), ())
        run.write_frame(frame, _masks(frame, lidar), lidar, result)
    setup = {"camera": "test masks", "lidar": "test labels", "frame_ids": FRAMES}
    setup["config"] = config_to_dict(FusionConfig())
    run.write_manifest(RunManifest.of_run(run.manifest_path, dataset.root, **setup))


def _masks(frame, boxes: Boxes3D) -> Detections2D:
    height, width = frame.image_shape
    masks = np.zeros((len(boxes), height, width), bool)
    for mask, (x1, y1, x2, y2) in zip(masks, np.rint(boxes.box2d).astype(int), strict=True):
        mask[y1:y2, x1:x2] = True
    return Detections2D(boxes.class_name, np.full(len(boxes), 0.7), boxes.box2d, masks)


@pytest.fixture(scope="module")
def dataset(kitti_root):
    return KittiDataset(kitti_root)


@pytest.fixture(scope="module")
def report(dataset, tmp_path_factory):
    """(run folder, report folder, index path), the report built once, 3D view included."""
    root = tmp_path_factory.mktemp("report")
    write_run(dataset, root / "run")
    report = build_report(dataset.root, root / "run", root / "out", workers=1, progress=False)
    assert report.failed == ()
    return root / "run", root / "out", report.index


def test_findings_name_each_kind_of_failure(dataset):
    labels = dataset.labels("000008")
    gt = _evaluated(labels)
    result = FusionResult(
        "000008",
        tuple(
            FusedObject(k, replace(box, score=np.array([0.9])), Provenance(rule, 0.9))
            for k, (box, rule, _) in enumerate(_fused_objects("000008", labels))
        ),
        (),
    )
    findings = frame_findings(result, labels)
    kinds = sorted(f.kind for f in findings)
    assert kinds == sorted(
        [
            Kind.MISSED,
            Kind.CONFUSION,
            Kind.LOW_IOU,
            Kind.FALSE_POSITIVE,
            Kind.RESCUED,
            Kind.OVERRIDDEN,
            Kind.OVERRIDDEN,
        ]
    )
    by_kind = {f.kind: f for f in findings}
    assert by_kind[Kind.MISSED].box.array7[0] == pytest.approx(gt.array7[1])
    assert by_kind[Kind.CONFUSION].note == "Pedestrian on a labelled Car"
    assert by_kind[Kind.LOW_IOU].iou < 0.7 and by_kind[Kind.LOW_IOU].object_id == 2
    assert by_kind[Kind.FALSE_POSITIVE].object_id == 5
    rescued = by_kind[Kind.RESCUED]
    assert rescued.object_id == 3 and "true positive" in rescued.note
    ranks = [f.severity for f in sorted(findings, key=lambda f: -f.severity)]
    order = [f.kind for f in sorted(findings, key=lambda f: -f.severity)]
    assert order[:4] == [Kind.MISSED, Kind.FALSE_POSITIVE, Kind.CONFUSION, Kind.LOW_IOU]
    assert ranks == sorted(ranks, reverse=True)
    # Exact fusion of every label: nothing to review.
    exact = FusionResult(
        "000010",
        tuple(
            FusedObject(k, box, Provenance(Rule.MATCHED, 1.0))
            for k, (box, _, _) in enumerate(_fused_objects("000010", dataset.labels("000010")))
        ),
        (),
    )
    assert frame_findings(exact, dataset.labels("000010")) == []


def test_metrics_curves_agree_with_the_paper_metrics(dataset):
    labels = dataset.labels("000010")
    dets = replace(_evaluated(labels), score=np.linspace(0.2, 0.9, len(_evaluated(labels))))
    frames = [frame_overlaps("000010", labels, dets)]
    curves = precision_recall(frames, criterion_named("iou_strict"))
    car = curves["Car"]
    assert car.precision[0] == pytest.approx(1.0)  # every detection is its label
    assert list(car.recall) == sorted(car.recall, reverse=True)  # fewer kept, less recall
    near = within_range(frames[0], 0.0, 20.0)
    ranges = np.hypot(*_evaluated(labels).location[:, [0, 2]].T)
    assert len(near.gt) == int((ranges < 20).sum())
    assert near.iou_3d.shape == (len(near.gt), len(near.det))


def test_report_writes_pages_views_and_gallery(report):
    _, out, index = report
    html = index.read_text()
    assert "Baseline (LiDAR stream) against fusion" in html and "| " not in html
    summary = json.loads((out / "summary.json").read_text())
    fused_car = summary["fused"]["paper_metrics"]["iou_strict"]["Car"]
    baseline_car = summary["baseline"]["paper_metrics"]["iou_strict"]["Car"]
    assert baseline_car["fn"] == 0 and baseline_car["fp"] == 0  # the labels themselves
    assert fused_car["fn"] >= 2 and fused_car["fp"] >= 1  # c1 missed, c3 moved, the stray
    # records made without a ranking rank their decisions: the AP of the two agree
    assert summary["ranked"]["kitti_ap"] == summary["fused"]["kitti_ap"]
    assert "Fusion (ranked)" in html and "expected calibration error" in html
    gallery = (out / "gallery.html").read_text()
    kinds = [
        k.value
        for k in (
            Kind.MISSED,
            Kind.FALSE_POSITIVE,
            Kind.CONFUSION,
            Kind.LOW_IOU,
            Kind.RESCUED,
            Kind.OVERRIDDEN,
        )
    ]
    positions = [gallery.index(f'class="kind kind-{k.replace(" ", "-").lower()}"') for k in kinds]
    assert positions == sorted(positions)  # most severe first
    for frame_id in FRAMES:
        assert (out / "frames" / f"{frame_id}.html").is_file()
    for view in ("camera", "bev", "scene3d"):
        image = cv2.imread(str(out / "images" / "000008" / f"{view}.jpg"))
        assert image is not None and image.std() > 10
    crop = cv2.imread(str(out / "images" / "000008" / "finding-0-camera.jpg"))
    assert crop.shape == (150, 240, 3)
    for name in ("precision_recall", "reliability", "scores", "f1_by_range"):
        assert cv2.imread(str(out / "plots" / f"{name}.png")) is not None


def test_report_shows_each_objects_lint_findings(report):
    """c2, fused as a Pedestrian on a car's box that the LiDAR stream calls a Car, is linted on
    its frame page for its class and its size, and listed on the index, linked to that page.
    The scenario's masks are their objects' whole 2D boxes, so they bleed onto the background
    behind the objects: lint says so."""
    _, out, index = report
    lint = (out / "frames" / "000008.html").read_text().split("<h2>Lint</h2>")[1]
    lint = lint.split("<h2>Findings</h2>")[0]
    rows = {
        (int(object_id), rule)
        for object_id, rule in re.findall(
            r'<tr><td>fused</td><td><a href="#object-(\d+)">\d+</a></td><td>[^<]*</td>'
            r"<td>[^<]*</td><td>([a-z-]+)</td>",
            lint,
        )
    }
    assert {(1, "class-disagrees"), (1, "size-prior")} <= rows
    assert "camera says Pedestrian (0.70), LiDAR says Car (0.80)" in lint
    assert any(rule == "mask-depth" for _, rule in rows)
    section = index.read_text().split("<h2>Lint findings</h2>")[1].split("<h2>Plots</h2>")[0]
    assert 'href="frames/000008.html"' in section and "class-disagrees" in section


def test_report_resumes_and_force_renders_again(report, dataset):
    run, out, _ = report
    page = out / "frames" / "000008.html"
    image = out / "images" / "000008" / "camera.jpg"
    before = (page.stat().st_mtime_ns, image.stat().st_mtime_ns)
    build_report(dataset.root, run, out, scene3d=True, progress=False)
    assert (page.stat().st_mtime_ns, image.stat().st_mtime_ns) == before
    build_report(dataset.root, run, out, scene3d=True, force=True, progress=False)
    assert page.stat().st_mtime_ns > before[0]
    forced = page.stat().st_mtime_ns
    image.unlink()  # a frame with a lost output is rendered again
    build_report(dataset.root, run, out, scene3d=True, progress=False)
    assert image.is_file() and page.stat().st_mtime_ns > forced


def test_report_cli_with_workers_and_without_3d(dataset, report, tmp_path, capsys):
    run, _, _ = report
    code = main(
        [
            "report",
            str(dataset.root),
            "--results",
            str(run),
            "--gt",
            str(dataset.root / "training" / "label_2"),
            "--out",
            str(tmp_path / "r"),
            "--workers",
            "2",
            "--no-3d",
        ]
    )
    assert code == 0
    assert str(tmp_path / "r" / "index.html") in capsys.readouterr().out
    assert not (tmp_path / "r" / "images" / "000008" / "scene3d.jpg").exists()
    assert (tmp_path / "r" / "images" / "000008" / "bev.jpg").is_file()
    stamp = json.loads((tmp_path / "r" / "frames" / "000008.json").read_text())
    assert stamp["views"] == ["camera", "bev"]


def test_report_cli_rejects_a_folder_that_is_no_run(dataset, tmp_path, capsys):
    code = main(
        ["report", str(dataset.root), "--results", str(tmp_path), "--out", str(tmp_path / "r")]
    )
    assert code == 2
    assert f"{tmp_path}: not a `fusion-review run` output folder" in capsys.readouterr().err


class _Targets(HTMLParser):
    """The img src and a href values of a page."""

    def __init__(self):
        super().__init__()
        self.images, self.links, self.body = [], [], {}

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        elif tag == "a" and "href" in attrs:
            self.links.append(attrs["href"])
        elif tag == "body":
            self.body = attrs


def _local_target(page: Path, href: str) -> Path | None:
    parsed = urlparse(href)
    if parsed.scheme:
        pytest.fail(f"{page}: link {href!r} leaves the report (the report must work offline)")
    return (page.parent / unquote(parsed.path)).resolve() if parsed.path else None


def _chromium_dom(page: Path) -> str:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    assert browser, "chromium is not installed (Debian package `chromium`; make test installs it)"
    with tempfile.TemporaryDirectory() as profile:
        done = subprocess.run(
            [
                browser,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={profile}",
                "--dump-dom",
                page.resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            check=False,
        )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_report_loads_in_chromium_without_missing_images_or_broken_links(report):
    _, out, index = report
    pages = [index, out / "gallery.html", out / "frames" / "000008.html"]
    seen_images = 0
    for page in pages:
        parsed = _Targets()
        parsed.feed(_chromium_dom(page))
        # The page's own check ran in the browser after load: every image decoded.
        assert parsed.body.get("data-broken-images") == "0", page
        seen_images += len(parsed.images)
        for href in parsed.images + parsed.links:
            target = _local_target(page, href)
            assert target is None or target.is_file(), f"{page}: {href} is missing"
    assert seen_images >= 3 + 3 * 6  # the frame's views and its six findings' crops


def test_chromium_check_catches_a_missing_image(report, tmp_path):
    _, out, _ = report
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "images" / "000008" / "bev.jpg").unlink()
    parsed = _Targets()
    parsed.feed(_chromium_dom(copy / "frames" / "000008.html"))
    assert parsed.body.get("data-broken-images") == "1"


def _corrupt_record(run: Path) -> Path:
    path = RunFolder(run).record_path("000008")
    path.write_text('{"frame_id": "000008", "objects": [')
    return path


def _box_not_an_object(run: Path) -> Path:
    path = RunFolder(run).record_path("000008")
    record = json.loads(path.read_text())
    record["objects"][0]["box"] = [1.0, 2.0]
    path.write_text(json.dumps(record))
    return path


def _no_frames_folder(run: Path) -> Path:
    shutil.rmtree(RunFolder(run).record_path("000008").parent)
    return run


@pytest.mark.parametrize(
    ("damage", "workers", "problem"),
    [
        (_corrupt_record, "2", ":1: not JSON"),  # raised in a worker process
        (_box_not_an_object, "1", ": not a frame record"),
        (_no_frames_folder, "1", ": not a `fusion-review run` output folder"),
    ],
)
def test_report_cli_fail_fast_names_the_bad_file_in_one_line(
    dataset, report, tmp_path, capsys, damage, workers, problem
):
    run = tmp_path / "run"
    shutil.copytree(report[0], run)
    path = damage(run)
    code = main(
        ["report", str(dataset.root), "--results", str(run), "--out", str(tmp_path / "r")]
        + ["--no-3d", "--workers", workers, "--fail-fast"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert err.splitlines()[-1].startswith(f"fusion-review: error: {path}{problem}")
    if damage is _no_frames_folder:
        assert "no frames/" in err


REASON = "Expecting value"  # json's message for the cut-off record of _corrupt_record


def test_report_goes_on_past_a_bad_frame_and_retries_it(dataset, report, tmp_path, capsys):
    run, out = tmp_path / "run", tmp_path / "r"
    shutil.copytree(report[0], run)
    record = RunFolder(run).record_path("000008")
    good = record.read_text()
    _corrupt_record(run)
    args = ["report", str(dataset.root), "--results", str(run), "--out", str(out), "--no-3d"]
    assert main(args) == 1
    failures = [line for line in capsys.readouterr().err.splitlines() if "failed:" in line]
    assert failures == [f"fusion-review: frame 000008 failed: {record}:1: not JSON: {REASON}"]
    index = (out / "index.html").read_text()
    assert "Frames that failed" in index and f"{record}:1: not JSON" in index
    for frame_id in ("000001", "000010"):
        assert (out / "frames" / f"{frame_id}.json").is_file()  # rendered, stamped
    assert "could not be read" in (out / "frames" / "000008.html").read_text()
    assert not (out / "frames" / "000008.json").exists()

    record.write_text(good)  # fixed: the next report renders it
    assert main(args) == 0
    assert (out / "frames" / "000008.json").is_file()
    assert "Frames that failed" not in (out / "index.html").read_text()


def test_report_names_a_non_finite_label_in_one_line_and_leaves_out_non_finite_points(
    report, kitti_root, tmp_path, capsys, caplog
):
    data = tmp_path / "kitti" / "training"
    for folder, suffix in (("image_2", "png"), ("velodyne", "bin"), ("calib", "txt")):
        (data / folder).mkdir(parents=True)
        for frame_id in FRAMES:
            name = f"{frame_id}.{suffix}"
            shutil.copyfile(kitti_root / "training" / folder / name, data / folder / name)
    shutil.copytree(kitti_root / "training" / "label_2", data / "label_2")
    label = data / "label_2" / "000008.txt"
    lines = label.read_text().splitlines()
    lines[0] = " ".join([*lines[0].split()[:11], "nan", *lines[0].split()[12:]])
    label.write_text("\n".join(lines) + "\n")
    scan = data / "velodyne" / "000010.bin"
    points = np.fromfile(scan, np.float32).reshape(-1, 4)
    points[::500, 2] = np.inf
    points.tofile(scan)

    out = tmp_path / "r"
    code = main(["report", str(data.parent), "--results", str(report[0]), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "Traceback" not in err
    assert (
        f"fusion-review: frame 000008 failed: {label}:1: field 12 (x): "
        "expected a finite number, got 'nan'"
    ) in err.splitlines()
    bad = len(range(0, len(points), 500))
    assert any(m.startswith(f"{scan}: {bad} of {len(points)} points") for m in caplog.messages)
    assert (out / "frames" / "000010.json").is_file()


def test_report_names_no_absolute_path_and_works_when_moved(report, dataset, tmp_path):
    run, out, index = report
    pages = [index, out / "gallery.html", *sorted((out / "frames").glob("*.html"))]
    for page in pages:
        html = page.read_text()
        assert "file:" not in html
        for absolute in (str(out.parent), str(dataset.root.resolve())):
            for start in (">", '"'):  # a cell or an attribute that starts with the path
                assert start + absolute not in html, f"{page} names {absolute}"
    setup = dict(
        re.findall(r"<tr><td>(dataset|results)</td><td>([^<]*)</td></tr>", index.read_text())
    )
    assert (out / setup["dataset"]).resolve() == dataset.root.resolve()
    assert (out / setup["results"]).resolve() == run.resolve()
    moved = tmp_path / "elsewhere" / "report"
    shutil.copytree(out, moved)
    for page in [moved / "index.html", moved / "gallery.html", *(moved / "frames").glob("*.html")]:
        parsed = _Targets()
        parsed.feed(page.read_text())
        for href in parsed.images + parsed.links:
            target = _local_target(page, href)
            assert target is None or target.is_file(), f"{page}: {href} is missing once moved"


def test_a_report_cut_off_mid_frame_leaves_no_partial_page_and_resumes(
    report, dataset, tmp_path, monkeypatch
):
    run, out = report[0], tmp_path / "out"
    write_bytes = frame_job.atomic_write_bytes

    def crash_on_000008_bev(path, data):
        if path.parent.name == "000008" and path.name == "bev.jpg":
            raise KeyboardInterrupt  # as if killed half-way through the frame
        return write_bytes(path, data)

    monkeypatch.setattr(frame_job, "atomic_write_bytes", crash_on_000008_bev)
    with pytest.raises(KeyboardInterrupt):
        build_report(dataset.root, run, out, scene3d=False, progress=False)
    assert (out / "images" / "000008" / "camera.jpg").is_file()  # written before the crash
    assert not (out / "frames" / "000008.html").exists()
    assert not (out / "frames" / "000008.json").exists()
    assert not (out / "index.html").exists()
    done = out / "frames" / "000001.html"
    assert done.is_file() and (out / "frames" / "000001.json").is_file()
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    before = done.stat().st_mtime_ns
    monkeypatch.undo()
    build_report(dataset.root, run, out, scene3d=False, progress=False)
    assert done.stat().st_mtime_ns == before  # finished frames are not rendered again
    for frame_id in FRAMES:
        assert (out / "frames" / f"{frame_id}.html").is_file()
    assert cv2.imread(str(out / "images" / "000008" / "bev.jpg")) is not None
    assert (out / "index.html").is_file()
