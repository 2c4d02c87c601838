"""The fit on real scans: its heading on a labelled drive, and the corrections one fit resolves."""

from __future__ import annotations

import numpy as np

from fusion_core.annotation.inputs import load_inputs
from fusion_core.annotation.operations import FitToPoints
from fusion_core.annotation.review import FrameReview
from fusion_core.config import FusionConfig
from fusion_core.errors import OperationError
from fusion_core.fusion.engine import class_priors
from fusion_core.fusion.fit import footprint, gather_points
from fusion_core.fusion.points_in_view import scan_above_ground
from fusion_core.geometry import iou_3d
from fusion_core.kitti import read_label

STRICT = {"Car": 0.7, "Pedestrian": 0.5, "Cyclist": 0.5}
LOOSE = {"Car": 0.5, "Pedestrian": 0.25, "Cyclist": 0.25}


def test_the_fitted_heading_of_a_drive_s_cars_is_within_a_few_degrees(tracking_dataset):
    # every labelled car of tracking 0001 (frames 31-50) with points enough: 132 of them, 5 to
    # 55 m away; the heading of its sides (the least-squares rectangle) against the label's,
    # modulo 180°: 3.0° median, where the closeness criterion's is 3.9°
    config = FusionConfig()
    prior = class_priors(config)["Car"]
    errors = []
    for frame_id in tracking_dataset.available_ids:
        above, _ = scan_above_ground(tracking_dataset.frame(frame_id), config.lifting)
        labels = tracking_dataset.labels(frame_id)
        for box7 in labels.array7[labels.class_name == "Car"]:
            _, kept = gather_points(box7, above, prior, config.refinement)
            if len(kept) >= config.refinement.min_points:
                error = footprint(kept, float(box7[6]), prior).yaw - box7[6]
                errors.append(abs((error + np.pi / 2) % np.pi - np.pi / 2))
    assert len(errors) > 100
    assert np.degrees(np.median(errors)) < 3.3  # the search's 0.5° step, and label noise


def test_one_fit_resolves_the_geometry_corrections_of_two_frames(review_run, kitti_root):
    # the labels of frames 000008 and 000010 that miss their object (the nearest of its class
    # within 2 m) at the strict criterion: 8, the clusters detector's boxes at the class's
    # median size; one fit_to_points brings 4 to the strict criterion and 7 to the loose one
    strict = loose = cases = 0
    for frame_id in ("000008", "000010"):
        inputs, _ = load_inputs(review_run, frame_id)
        review = FrameReview.start(inputs.result)
        truth = read_label(kitti_root / "training" / "label_2" / f"{frame_id}.txt")
        for label in review.labels:
            same = truth.array7[truth.class_name == label.class_name]
            if label.class_name not in STRICT or not len(same):
                continue
            distance = np.hypot(*(same[:, [0, 2]] - label.box.array7[0, [0, 2]]).T)
            target = same[[int(np.argmin(distance))]]
            if (
                distance.min() > 2.0
                or iou_3d(label.box.array7, target)[0, 0] >= STRICT[label.class_name]
            ):
                continue
            cases += 1
            try:
                fitted = FitToPoints(label.label_id).apply(review, inputs).label(label.label_id)
            except OperationError:
                continue
            overlap = iou_3d(fitted.box.array7, target)[0, 0]
            strict += overlap >= STRICT[label.class_name]
            loose += overlap >= LOOSE[label.class_name]
    assert cases >= 6
    # two of the eight end within 0.005 of 0.7: a tolerance of one case in eight
    assert strict / cases >= 3 / 8 and loose / cases >= 7 / 8
