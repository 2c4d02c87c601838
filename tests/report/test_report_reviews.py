"""Reviews reach the report: progress on the index and the frame pages, the reviewed labels
evaluated beside the fused ones, a changed review re-rendering its frame, a bad review named."""

from __future__ import annotations

import json
import re

import numpy as np

from fusion_core.cli import main
from fusion_core.evaluation import frame_overlaps
from fusion_core.kitti import KittiDataset
from fusion_core.report import build_report, layout
from fusion_core.runs import RunFolder


def _apply(run, tmp_path, annotator, operations) -> None:
    script = tmp_path / f"{annotator}.json"
    script.write_text(json.dumps({"operations": operations}))
    assert main(["apply", str(run), str(script), "--annotator", annotator]) == 0


def _report(kitti_root, run, out):
    return build_report(kitti_root, run, out, scene3d=False, progress=False)


def _isolated_true_positive(kitti_root, run, frame_id) -> int:
    """The id of a fused object of the frame that overlaps exactly one label, which no other
    fused object overlaps: rejecting it turns one true positive into a false negative (or, under
    a criterion it does not meet, removes one false positive)."""
    dataset, folder = KittiDataset(kitti_root), RunFolder(run)
    result = folder.read_record(frame_id).result
    overlaps = frame_overlaps(frame_id, dataset.labels(frame_id), result.boxes())
    touching = overlaps.iou_3d > 0
    for det, obj in enumerate(result.objects):
        labels = np.flatnonzero(touching[:, det])
        if len(labels) == 1 and touching[labels[0]].sum() == 1:
            if overlaps.iou_3d[labels[0], det] >= 0.5:
                return obj.object_id
    raise AssertionError(f"frame {frame_id}: no isolated true positive to reject")


def _table(index_html: str, header: str) -> dict[str, str]:
    """The rows of the index table whose first column is ``header``, as {first cell: second}."""
    start = index_html.index(f"<th>{header}</th>")
    body = index_html[start : index_html.index("</table>", start)]
    return dict(re.findall(r"<tr><td>([^<]*)</td><td>([^<]*)</td></tr>", body))


def test_reviews_reach_the_index_frame_pages_and_summary(run_copy, kitti_root, tmp_path):
    out = tmp_path / "report"
    _report(kitti_root, run_copy, out)
    summary = json.loads((out / layout.SUMMARY).read_text())
    assert list(summary) == ["baseline", "fused", "ranked"]  # no reviews: no reviewed figures
    index = (out / layout.INDEX).read_text()
    assert "<h2>Review</h2>" not in index

    rejected = _isolated_true_positive(kitti_root, run_copy, "000008")
    _apply(
        run_copy,
        tmp_path,
        "alice",
        [
            {"frame_id": "000008", "op": "reject", "args": {"label_id": rejected}},
            {"frame_id": "000008", "op": "accept", "args": {"label_id": 0 if rejected else 1}},
        ],
    )
    stamp10 = (out / layout.frame_stamp("000010")).read_bytes()
    _report(kitti_root, run_copy, out)
    index = (out / layout.INDEX).read_text()
    assert "1 of 2 frames have a review" in index
    assert _table(index, "frame state") == {"in-progress": "1", "unreviewed": "1"}
    fused_count = len(RunFolder(run_copy).read_record("000010").result.objects)
    labels8 = len(RunFolder(run_copy).read_record("000008").result.objects)
    assert _table(index, "label state") == {
        "accepted": "1",
        "rejected": "1",
        "unreviewed": str(labels8 - 2 + fused_count),
    }
    assert _table(index, "correction") == {"reject": "1", "accept": "1"}
    assert _table(index, "annotator") == {"alice": "2"}
    assert "evaluated over every frame" in index
    # the changed review re-rendered frame 000008's page; 000010's stands
    page8 = (out / layout.frame_page("000008")).read_text()
    assert "<h2>Review</h2>" in page8 and "Review state: in-progress" in page8
    assert f"<tr><td>{rejected}</td><td>Car</td><td>rejected</td></tr>" in page8
    assert "<h2>Review</h2>" not in (out / layout.frame_page("000010")).read_text()
    assert (out / layout.frame_stamp("000010")).read_bytes() == stamp10

    summary = json.loads((out / layout.SUMMARY).read_text())
    assert list(summary) == ["baseline", "fused", "ranked", "reviewed"]
    fused, reviewed = summary["fused"]["paper_metrics"], summary["reviewed"]["paper_metrics"]
    drops = []
    for criterion, classes in fused.items():
        for class_name, counts in classes.items():
            mine = reviewed[criterion][class_name]
            assert mine["tp"] + mine["fn"] == counts["tp"] + counts["fn"]  # same ground truth
            removed = (counts["tp"] - mine["tp"]) + (counts["fp"] - mine["fp"])
            assert removed == (class_name == "Car"), (criterion, class_name)
            drops.append(counts["tp"] - mine["tp"])
    assert max(drops) == 1 and min(drops) == 0


def test_a_finished_review_and_its_annotators_are_counted(run_copy, kitti_root, tmp_path):
    _apply(
        run_copy,
        tmp_path,
        "alice",
        [{"frame_id": "000008", "op": "reject", "args": {"label_id": 0}}],
    )
    _apply(
        run_copy,
        tmp_path,
        "bob",
        [
            {"frame_id": "000010", "op": "accept_where", "args": {"where": {}}},
            {"frame_id": "000010", "op": "finish", "args": {}},
        ],
    )
    out = tmp_path / "report"
    _report(kitti_root, run_copy, out)
    index = (out / layout.INDEX).read_text()
    assert _table(index, "frame state") == {"in-progress": "1", "reviewed": "1"}
    assert _table(index, "annotator") == {"bob": "2", "alice": "1"}
    assert "Review state: reviewed" in (out / layout.frame_page("000010")).read_text()


def test_a_corrupt_review_is_a_failed_frame_not_a_silent_gap(run_copy, kitti_root, tmp_path):
    _apply(
        run_copy,
        tmp_path,
        "alice",
        [{"frame_id": "000008", "op": "reject", "args": {"label_id": 0}}],
    )
    review = RunFolder(run_copy).review_path("000010")
    review.write_text("{ not json")
    set_aside = review.with_name("000008.corrupt-20260101.json")  # beside it, not a review
    set_aside.write_text("{ not json either")
    report = _report(kitti_root, run_copy, tmp_path / "report")
    assert [f.frame_id for f in report.failed] == ["000010"]
    assert str(review) in report.failed[0].message and "not JSON" in report.failed[0].message
    index = report.index.read_text()
    assert "Frames that failed" in index and "000010.json" in index

    record = RunFolder(run_copy).record_path("000008")  # the run changed under the review
    record.write_text(record.read_text() + "\n")
    RunFolder(run_copy).mark_done("000008")  # as the run that rewrote it does
    report = _report(kitti_root, run_copy, tmp_path / "report")
    assert sorted(f.frame_id for f in report.failed) == ["000008", "000010"]
    messages = {f.frame_id: f.message for f in report.failed}
    assert "made from other inputs" in messages["000008"]
