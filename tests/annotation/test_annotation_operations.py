"""Every correction on real frames 000008 / 000010 (YOLOv8n-seg-640 + clusters): what it does,
what it refuses, and that fusion's own rules decide the labels it makes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fusion_core.annotation import operations as ops
from fusion_core.annotation.codec import review_to_dict
from fusion_core.annotation.inputs import load_inputs
from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.review import FrameReview, FrameState
from fusion_core.errors import OperationError
from fusion_core.geometry import iou_3d, wrap_angle
from fusion_core.kitti import read_label
from fusion_core.model import Rule


@pytest.fixture(scope="module")
def inputs8(review_run):
    return load_inputs(review_run, "000008")[0]


@pytest.fixture(scope="module")
def inputs10(review_run):
    return load_inputs(review_run, "000010")[0]


@pytest.fixture(scope="module")
def start8(inputs8) -> FrameReview:
    return FrameReview.start(inputs8.result)


def _matched(review: FrameReview, inputs):
    """The matched labels, the one holding the most points first."""
    labels = [lb for lb in review.labels if lb.provenance.rule is Rule.MATCHED]
    assert labels, "the test frame has matched pairs"
    return sorted(labels, key=lambda lb: -len(inputs.points_in_box(lb.box.array7[0])))


def test_the_review_starts_as_the_fusion_record(start8, inputs8):
    assert [lb.label_id for lb in start8.labels] == [o.object_id for o in inputs8.result.objects]
    assert all(lb.state is ReviewState.UNREVIEWED for lb in start8.labels)
    assert start8.state is FrameState.UNREVIEWED and start8.dropped == inputs8.result.dropped


def test_accept_and_reject_set_states_and_refuse_repeats(start8, inputs8):
    label_id = start8.labels[0].label_id
    accepted = ops.Accept(label_id).apply(start8, inputs8)
    assert accepted.label(label_id).state is ReviewState.ACCEPTED
    assert accepted.state is FrameState.IN_PROGRESS
    with pytest.raises(OperationError, match="nothing to accept"):
        ops.Accept(label_id).apply(accepted, inputs8)
    rejected = ops.Reject(label_id).apply(accepted, inputs8)
    assert not rejected.label(label_id).exported
    with pytest.raises(OperationError, match="already rejected"):
        ops.Reject(label_id).apply(rejected, inputs8)
    assert ops.Accept(label_id).apply(rejected, inputs8).label(label_id).exported
    with pytest.raises(OperationError, match="no label 99"):
        ops.Accept(99).apply(start8, inputs8)


def test_bulk_reject_takes_exactly_the_filtered_labels(start8, inputs8):
    scores = sorted(float(lb.box.score[0]) for lb in start8.labels)
    limit = scores[len(scores) // 2]
    where = ops.LabelFilter(classes=("Car",), rules=("matched",), max_score=limit)
    after = ops.RejectWhere(where).apply(start8, inputs8)
    for label in after.labels:
        expected = (
            label.class_name == "Car"
            and label.provenance.rule is Rule.MATCHED
            and label.box.score[0] <= limit
        )
        assert (label.state is ReviewState.REJECTED) == expected
    near = ops.LabelFilter(max_match_distance_m=0.0)  # no pair is that close
    with pytest.raises(OperationError, match="no label to reject"):
        ops.RejectWhere(near).apply(start8, inputs8)
    with pytest.raises(OperationError, match="where.rules"):
        ops.LabelFilter(rules=("guessed",))


def test_finish_needs_every_label_decided(start8, inputs8):
    with pytest.raises(OperationError, match="unreviewed"):
        ops.Finish().apply(start8, inputs8)
    decided = ops.AcceptWhere().apply(start8, inputs8)
    done = ops.Finish().apply(decided, inputs8)
    assert done.state is FrameState.REVIEWED
    assert ops.Reject(0).apply(done, inputs8).state is FrameState.IN_PROGRESS


def test_set_class_corrects_the_label(start8, inputs8):
    label = start8.labels[0]
    after = ops.SetClass(label.label_id, "Cyclist").apply(start8, inputs8)
    changed = after.label(label.label_id)
    assert changed.class_name == "Cyclist" and changed.state is ReviewState.CORRECTED
    np.testing.assert_array_equal(changed.box.array7, label.box.array7)
    truck = ops.SetClass(label.label_id, "Truck").apply(start8, inputs8)  # any KITTI class
    assert truck.label(label.label_id).class_name == "Truck"
    kitti = "Car, Pedestrian, Cyclist, Van, Truck, Person_sitting, Tram, Misc, DontCare"
    with pytest.raises(OperationError, match=f"expected one of {kitti}"):
        ops.SetClass(label.label_id, "Lorry").apply(start8, inputs8)
    with pytest.raises(OperationError, match="'DontCare': no size prior"):
        ops.AddFromSeed("DontCare", 0).apply(start8, inputs8)


def test_moving_a_box_moves_its_points_count_and_its_angles(start8, inputs8):
    """The camera's 2D box no longer fits a moved box: it is dropped, to be projected."""
    label = _matched(start8, inputs8)[0]
    box7 = label.box.array7[0]
    held = len(inputs8.points_in_box(box7))
    assert held > 50
    lifted = ops.SetBox(label.label_id, location=(box7[0], box7[1] - 10.0, box7[2]))
    in_the_air = lifted.apply(start8, inputs8).label(label.label_id)
    assert len(inputs8.points_in_box(in_the_air.box.array7[0])) == 0
    assert in_the_air.state is ReviewState.CORRECTED
    assert np.isfinite(label.box.box2d).all() and np.isnan(in_the_air.box.box2d).all()
    x, _, z = in_the_air.box.location[0]
    assert in_the_air.box.alpha[0] == pytest.approx(wrap_angle(box7[6] - np.arctan2(x, z)))
    grown = ops.SetBox(label.label_id, dimensions=tuple(box7[3:6] * 1.5)).apply(start8, inputs8)
    assert len(inputs8.points_in_box(grown.label(label.label_id).box.array7[0])) >= held
    with pytest.raises(OperationError, match="would not change"):
        ops.SetBox(label.label_id, rotation_y=box7[6]).apply(start8, inputs8)
    with pytest.raises(
        OperationError, match=r"dimensions\[1\] \(width\): expected a number in \(0, 50\]"
    ):
        ops.SetBox(label.label_id, dimensions=(1.5, 0.0, 4.0))
    with pytest.raises(OperationError, match="give location"):
        ops.SetBox(label.label_id)


def test_flip_heading_turns_by_pi_and_keeps_the_footprint(start8, inputs8):
    label = start8.labels[0]
    once = ops.FlipHeading(label.label_id).apply(start8, inputs8)
    box = once.label(label.label_id).box
    assert abs(wrap_angle(box.rotation_y[0] - label.box.rotation_y[0] - np.pi)) < 1e-12
    np.testing.assert_array_equal(box.location, label.box.location)
    twice = ops.FlipHeading(label.label_id).apply(once, inputs8).label(label.label_id).box
    assert abs(wrap_angle(twice.rotation_y[0] - label.box.rotation_y[0])) < 1e-12


def test_fit_to_points_lands_where_the_points_are_not_where_the_box_was(start8, inputs8):
    label = _matched(start8, inputs8)[0]
    box7 = label.box.array7[0]
    fitted = ops.FitToPoints(label.label_id).apply(start8, inputs8).label(label.label_id)
    shifted = box7.copy()
    shifted[[0, 2]] += 0.5 * np.array([np.sin(box7[6]), np.cos(box7[6])])  # sideways, 0.5 m
    off = ops.SetBox(label.label_id, location=tuple(shifted[:3])).apply(start8, inputs8)
    again = ops.FitToPoints(label.label_id).apply(off, inputs8).label(label.label_id)
    apart = np.linalg.norm(again.box.location[0, [0, 2]] - fitted.box.location[0, [0, 2]])
    assert apart < 0.25  # the fit follows the object, not the box it started from
    assert len(inputs8.points_in_box(again.box.array7[0])) > len(inputs8.points_in_box(shifted))


def test_fit_to_points_meets_the_strict_criterion_where_the_fused_box_does_not(
    start8, inputs8, kitti_root
):
    # the nearest car (4.7 m, partly left of the image): the clusters box takes the prior's
    # 3.9 m; the fit measures the side the LiDAR sees (3.4 m), also outside the image
    label = _matched(start8, inputs8)[0]
    gt = read_label(kitti_root / "training" / "label_2" / "000008.txt")
    cars = gt.array7[gt.class_name == "Car"]
    row = int(np.argmax(iou_3d(label.box.array7, cars)[0]))
    fitted = ops.FitToPoints(label.label_id).apply(start8, inputs8).label(label.label_id)
    assert iou_3d(label.box.array7, cars[[row]])[0, 0] < 0.7
    assert iou_3d(fitted.box.array7, cars[[row]])[0, 0] >= 0.7


def test_fit_to_points_without_points_changes_nothing(start8, inputs8):
    label = start8.labels[0]
    away = ops.SetBox(label.label_id, location=(0.0, 1.6, -30.0)).apply(start8, inputs8)
    with pytest.raises(OperationError, match="too few points"):
        ops.FitToPoints(label.label_id).apply(away, inputs8)


def test_a_fit_that_moves_the_box_by_float_noise_alone_is_refused(start8, inputs8):
    """A fit that lands where the box already is, but for float noise (1e-12 m here; refinement's
    arithmetic made ~1e-15), is no correction: refused as changing nothing."""
    refused = 0
    for label in start8.labels:
        try:
            fitted = ops.FitToPoints(label.label_id).apply(start8, inputs8)
        except OperationError:
            continue
        fit = fitted.label(label.label_id)
        box = fit.box.array7[0]
        noisy = replace(fit, box=replace(fit.box, location=fit.box.location + 1e-12))
        labels = tuple(noisy if lb.label_id == fit.label_id else lb for lb in fitted.labels)
        nudged = replace(fitted, labels=labels)  # as the float noise of an edit would leave it
        try:
            again = ops.FitToPoints(label.label_id).apply(nudged, inputs8)
        except OperationError as error:
            assert "changes nothing" in str(error)
            refused += 1
            continue
        moved = np.abs(again.label(label.label_id).box.array7[0] - box).max()
        assert moved > ops.SAME_BOX_TOLERANCE, f"label {label.label_id} corrected by {moved}"
    assert refused, "no fit of the frame came back to where it was"


def test_unmatch_decides_each_half_by_fusion_rules(start8, inputs8):
    label = _matched(start8, inputs8)[0]
    camera, lidar = label.provenance.camera_index, label.provenance.lidar_index
    after = ops.Unmatch(label.label_id).apply(start8, inputs8)
    with pytest.raises(OperationError):
        after.label(label.label_id)
    # clusters.toml disables rescue: the LiDAR half is dropped, with fusion's reason
    (lidar_half,) = [c for c in after.dropped if (c.stream, c.index) == ("lidar", lidar)]
    assert "rescue is disabled" in lidar_half.reason
    # the camera half is a confident camera object: overridden into a new unreviewed label
    (camera_half,) = [lb for lb in after.labels if lb.label_id >= start8.next_label_id]
    p = camera_half.provenance
    assert p.rule in (Rule.OVERRIDE_CLUSTER, Rule.OVERRIDE_PRIOR) and p.camera_index == camera
    assert p.lidar_index is None and p.detail.startswith("unmatched by the annotator")
    assert camera_half.state is ReviewState.UNREVIEWED
    assert after.next_label_id == start8.next_label_id + 1
    with pytest.raises(OperationError, match="not a matched pair"):
        ops.Unmatch(camera_half.label_id).apply(after, inputs8)


def test_unmatch_with_rescue_enabled_rescues_the_lidar_half(start8, inputs8):
    config = inputs8.config
    rescuing = replace(
        config,
        decisions=replace(
            config.decisions, rescue=True, rescue_min_score=0.0, rescue_occluded_min_score=0.0
        ),
    )
    inputs = replace(inputs8, config=rescuing)
    label = _matched(start8, inputs)[0]
    after = ops.Unmatch(label.label_id).apply(start8, inputs)
    new = [lb for lb in after.labels if lb.label_id >= start8.next_label_id]
    (rescued,) = [lb for lb in new if lb.provenance.rule is Rule.RESCUED]
    assert rescued.provenance.lidar_index == label.provenance.lidar_index
    assert rescued.provenance.camera_index is None
    # a true pair split: the camera object's override box lands on the rescued box, which is
    # that object seen again, so fusion's overlap rule drops it
    (camera_half,) = [
        c for c in after.dropped if (c.stream, c.index) == ("camera", label.provenance.camera_index)
    ]
    assert "box overlaps the rescued Car" in camera_half.reason


def test_unmatch_then_match_gives_back_the_fused_pair(start8, inputs8):
    label = _matched(start8, inputs8)[0]
    p = label.provenance
    split = ops.Unmatch(label.label_id).apply(start8, inputs8)
    with pytest.raises(OperationError, match="no 3D centre|fused class"):
        ops.Match(len(inputs8.camera) + 5, p.lidar_index).apply(split, inputs8)
    matched = ops.Match(p.camera_index, p.lidar_index).apply(split, inputs8)
    (pair,) = [
        lb
        for lb in matched.labels
        if lb.provenance.rule is Rule.MATCHED and lb.provenance.camera_index == p.camera_index
    ]
    assert pair.state is ReviewState.ADDED and pair.provenance.lidar_index == p.lidar_index
    # the camera half's override label gave way to the pair
    assert not [
        lb
        for lb in matched.labels
        if lb.provenance.rule is not Rule.MATCHED and lb.provenance.camera_index == p.camera_index
    ]
    # as fusion made it, up to the 2-decimal LiDAR boxes of baseline/ (the run's input)
    np.testing.assert_allclose(pair.box.array7, label.box.array7, atol=0.02)
    assert pair.box.score[0] == pytest.approx(label.box.score[0], abs=1e-3)
    assert pair.provenance.match_distance_m == pytest.approx(p.match_distance_m, abs=0.02)
    with pytest.raises(OperationError, match="unmatch it first"):
        ops.Match(p.camera_index, p.lidar_index).apply(matched, inputs8)


def test_add_from_camera_makes_the_override_box_of_a_dropped_object(start8, inputs8):
    dropped = [c for c in start8.dropped if c.stream == "camera"]
    assert dropped, "the test frame has dropped camera objects"
    candidate = max(dropped, key=lambda c: inputs8.fusion.lifted[c.index].point_count)
    after = ops.AddFromCamera(candidate.index).apply(start8, inputs8)
    (added,) = after.labels[len(start8.labels) :]
    assert added.state is ReviewState.ADDED and added.provenance.camera_index == candidate.index
    assert added.provenance.rule in (Rule.OVERRIDE_CLUSTER, Rule.OVERRIDE_PRIOR)
    if added.provenance.rule is Rule.OVERRIDE_CLUSTER:
        assert added.provenance.detail.startswith("added by the annotator")
    assert ("camera", candidate.index) not in {(c.stream, c.index) for c in after.dropped}
    with pytest.raises(OperationError, match="is label"):
        ops.AddFromCamera(candidate.index).apply(after, inputs8)


def test_add_from_camera_without_3d_support_is_a_pseudo_3d_box(inputs10):
    start = FrameReview.start(inputs10.result)
    unsupported = [i for i, lifted in inputs10.fusion.lifted.items() if not lifted.supported]
    assert unsupported, "frame 000010 has a camera object without 3D support"
    used = {lb.provenance.camera_index for lb in start.labels}
    free = [i for i in unsupported if i not in used]
    if not free:  # fusion overrode it already: free it first
        (label,) = [lb for lb in start.labels if lb.provenance.camera_index == unsupported[0]]
        start, free = ops.Delete(label.label_id).apply(start, inputs10), unsupported[:1]
    added = ops.AddFromCamera(free[0]).apply(start, inputs10).labels[-1]
    assert added.provenance.rule is Rule.OVERRIDE_PRIOR and added.box.location[0, 2] > 0


def test_add_from_points_and_seed_box_the_cluster(start8, inputs8):
    """The car's points above the road, or one of them to grow the cluster from."""
    label = _matched(start8, inputs8)[0]
    inside = inputs8.points_in_box(label.box.array7[0])
    clearance = inputs8.config.lifting.ground_clearance_m
    inside = inside[inputs8.fusion.in_view.ground.height(inputs8.points_rect[inside]) > clearance]
    from_points = ops.AddFromPoints("Car", tuple(int(i) for i in inside)).apply(start8, inputs8)
    seed = int(inside[len(inside) // 2])
    from_seed = ops.AddFromSeed("Car", seed).apply(start8, inputs8)
    for after in (from_points, from_seed):
        added = after.labels[-1]
        assert added.provenance is None and added.state is ReviewState.ADDED
        assert np.linalg.norm(added.box.location[0, [0, 2]] - label.box.location[0, [0, 2]]) < 1.0
    with pytest.raises(OperationError, match="rows of the scan"):
        ops.AddFromPoints("Car", (-1,)).apply(start8, inputs8)


def test_add_box_by_hand_and_delete(start8, inputs8):
    added = ops.AddBox("Pedestrian", (2.0, 1.6, 15.0), (1.7, 0.6, 0.8), 0.5).apply(start8, inputs8)
    label = added.labels[-1]
    assert label.label_id == start8.next_label_id and added.next_label_id == label.label_id + 1
    assert label.provenance is None and label.box.score[0] == 1.0
    x, _, z = label.box.location[0]
    assert label.box.alpha[0] == pytest.approx(wrap_angle(0.5 - np.arctan2(x, z)))
    gone = ops.Delete(label.label_id).apply(added, inputs8)
    assert [lb.label_id for lb in gone.labels] == [lb.label_id for lb in start8.labels]
    assert gone.next_label_id == added.next_label_id  # ids are never reused


def test_an_operation_leaves_the_review_it_was_given_unchanged(start8, inputs8):
    before = review_to_dict(start8)
    label = _matched(start8, inputs8)[0]
    for operation in (
        ops.FitToPoints(label.label_id),
        ops.FlipHeading(label.label_id),
        ops.Unmatch(label.label_id),
        ops.SetClass(label.label_id, "Cyclist"),
    ):
        try:
            operation.apply(start8, inputs8)
        except OperationError:
            pass
    assert review_to_dict(start8) == before


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        ({"op": "paint", "args": {}}, "unknown operation 'paint'"),
        ({"op": "accept", "args": {}}, "missing argument 'label_id'"),
        ({"op": "accept", "args": {"label_id": "3"}}, "label_id: expected an integer"),
        ({"op": "accept", "args": {"label_id": 3, "why": 1}}, "unknown argument 'why'"),
        ({"op": "set_box", "args": {"label_id": 3, "location": [1, 2]}}, "expected 3 values"),
        ({"op": "set_box", "args": {"label_id": 3, "rotation_y": float("nan")}}, "finite"),
        ({"op": "reject_where", "args": {"where": {"min_score": "high"}}}, "where.min_score"),
    ],
)
def test_malformed_operations_say_what_is_wrong(data, problem):
    with pytest.raises(OperationError, match=problem):
        ops.operation_from_dict(data)


def test_every_operation_reads_back_from_its_journal_form():
    where = ops.LabelFilter(classes=("Car",), min_score=0.5, max_match_distance_m=1.0)
    for operation in (
        ops.Accept(1),
        ops.RejectWhere(where),
        ops.SetBox(2, location=(1.0, 1.5, 9.25), rotation_y=0.1),
        ops.AddFromPoints("Car", (4, 5, 6)),
        ops.AddBox("Car", (1.0, 1.6, 10.0), (1.5, 1.6, 3.9), -1.5),
        ops.Match(3, 4),
        ops.Finish(),
    ):
        assert ops.operation_from_dict(operation.to_dict()) == operation
