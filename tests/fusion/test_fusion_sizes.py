"""The class's joint sizes and the size of best expected 3D IoU under them."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.errors import ConfigError
from fusion_core.fusion.priors import ClassPrior
from fusion_core.fusion.sizes import SIZES_HEADER, ClassSizes, class_sizes, load_class_sizes


def _expected_iou(size: np.ndarray, sizes: ClassSizes, weights: np.ndarray) -> float:
    """The expected 3D IoU of a box of (3,) ``size`` with the object, one size at a time: the
    two share a corner, so they overlap by the smaller size along each axis."""
    total = 0.0
    for other, weight in zip(sizes.hwl_m, weights, strict=True):
        overlap = np.prod(np.minimum(size, other))
        total += weight * overlap / (np.prod(size) + np.prod(other) - overlap)
    return total / weights.sum()


def test_the_best_size_maximises_the_expected_iou_not_the_mean():
    # a class of short and long objects: its mean lies between the two and overlaps neither well
    sizes = ClassSizes.sample(
        np.array([[1.5, 1.6, 3.0], [1.5, 1.6, 3.4], [1.5, 1.6, 5.0], [1.5, 1.6, 5.4]]),
        np.array([3.0, 2.0, 2.0, 2.0]),
    )
    best = sizes.best_size(np.ones(4))
    scores = [_expected_iou(s, sizes, sizes.count) for s in sizes.hwl_m]
    np.testing.assert_allclose(best, sizes.hwl_m[int(np.argmax(scores))])
    mean = sizes.count @ sizes.hwl_m / sizes.count.sum()
    assert max(scores) > _expected_iou(mean, sizes, sizes.count) + 0.02
    # what is seen weighs the sizes: a seen length of at least 4.5 m leaves only the long ones
    seen = sizes.best_size((sizes.hwl_m[:, 2] >= 4.5).astype(float))
    assert seen[2] >= 5.0


def test_an_evidence_no_size_explains_leaves_the_class_s_distribution():
    sizes = ClassSizes.sample(np.array([[1.5, 1.6, 3.0], [1.5, 1.6, 4.0]]), np.array([1.0, 3.0]))
    np.testing.assert_allclose(sizes.best_size(np.zeros(2)), sizes.best_size(np.ones(2)))


def test_a_class_the_labels_lack_takes_the_normal_of_its_prior():
    prior = ClassPrior((2.0, 1.0, 3.0), (0.1, 0.05, 0.2))
    sizes = class_sizes("Hovercraft", prior)
    np.testing.assert_allclose(sizes.best_size(np.ones(len(sizes.count))), prior.hwl_m)


def test_the_labels_sizes_hold_the_evaluated_classes_and_their_kernels():
    sizes = load_class_sizes()
    assert {"Car", "Pedestrian", "Cyclist"} <= set(sizes)
    car = sizes["Car"]
    assert car.count.sum() > 20000  # the 7481 frames' cars, bar the sample pack's
    np.testing.assert_allclose(
        np.median(np.repeat(car.hwl_m, car.count.astype(int), 0), 0), [1.5, 1.63, 3.88], atol=0.02
    )
    # Scott's rule: a few centimetres across, a tenth of a metre along a car
    assert np.all(car.bandwidth_m > 0.01) and car.bandwidth_m[2] < 0.2


@pytest.mark.parametrize(
    ("rows", "problem"),
    [
        ("class,h,w,l,n\n", ":1: expected the header"),
        (f"{SIZES_HEADER}\nCar,1.5,1.6\n", ":2: expected 5 fields, got 3"),
        (
            f"{SIZES_HEADER}\nCar,1.5,1.6,3.9,2\nCar,1.5,wide,3.9,1\n",
            ":3: w_m: expected a positive",
        ),
        (f"{SIZES_HEADER}\nCar,1.5,1.6,3.9,0\n", ":2: count: expected a positive number, got '0'"),
    ],
)
def test_a_malformed_sizes_file_names_its_line_and_field(tmp_path, rows, problem):
    path = tmp_path / "sizes.csv"
    path.write_text(rows)
    with pytest.raises(ConfigError, match=problem):
        load_class_sizes(path)
