"""The side and front views' geometry (Qt-free): points in the box's frame, handles, drags."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.geometry import points_in_boxes_rect
from reviewer import box_sides
from reviewer.box_sides import BODY, BOTTOM, FRONT, MINUS, PLUS, SIDE, TOP

BOX = np.array([2.0, 1.6, 15.0, 1.5, 1.6, 4.0, 0.6])  # rect bottom centre, h, w, l, ry


def _front_of(box7: np.ndarray) -> np.ndarray:
    """(2,) rect (x, z) of the middle of the box's front end."""
    return box7[[0, 2]] + box7[5] / 2 * np.array([np.cos(box7[6]), -np.sin(box7[6])])


def test_points_are_projected_in_the_box_frame_and_flagged_inside_as_the_box_holds_them():
    rng = np.random.default_rng(0)
    points = BOX[[0, 1, 2]] + rng.uniform(-4, 4, (4000, 3))
    inside_truth = points_in_boxes_rect(points, BOX[None])[:, 0]
    for view in (SIDE, FRONT):
        shown, inside = box_sides.project(points, BOX, view, margin_m=10.0)
        assert len(shown) == len(points)  # a wide margin keeps them all
        assert np.array_equal(inside, inside_truth)
        assert shown[:, 1] == pytest.approx(-points[:, 1])
    x, z = _front_of(BOX)
    front = np.array([[x, BOX[1] - 0.5, z]])  # 0.5 m over the bottom of the front end
    shown, _ = box_sides.project(front, BOX, SIDE)
    assert shown[0] == pytest.approx([BOX[5] / 2, -BOX[1] + 0.5])  # the front end, to the right


def test_far_points_are_left_out():
    far = BOX[[0, 1, 2]] + np.array([[0.0, 0.0, 30.0], [0.0, -10.0, 0.0]])
    for view in (SIDE, FRONT):
        assert len(box_sides.project(far, BOX, view)[0]) == 0


@pytest.mark.parametrize(
    ("at", "handle"),
    [
        ((0.0, -1.6 + 1.5 + 0.05), TOP),
        ((0.3, -1.6 - 0.04), BOTTOM),
        ((2.0 + 0.05, -1.0), PLUS),
        ((-2.0 + 0.02, -1.0), MINUS),
        ((0.5, -1.0), BODY),
        ((5.0, -1.0), None),
        ((0.0, 3.0), None),
    ],
)
def test_a_click_means_the_nearest_edge_within_the_tolerance(at, handle):
    assert box_sides.handle_at(BOX, SIDE, at, tolerance_m=0.1) == handle


def test_dragging_the_bottom_moves_the_bottom_and_holds_the_top():
    lifted = BOX.copy()
    lifted[1] -= 0.30  # the bottom 0.30 m off the ground
    fixed = box_sides.dragged(lifted, SIDE, BOTTOM, 0.02, -0.30)
    assert fixed[1] == pytest.approx(BOX[1])
    assert -fixed[1] + fixed[3] == pytest.approx(-lifted[1] + lifted[3])  # the top held
    assert np.array_equal(fixed[[0, 2, 4, 5, 6]], lifted[[0, 2, 4, 5, 6]])


def test_the_top_changes_the_height_and_no_edge_crosses_the_other():
    assert box_sides.dragged(BOX, FRONT, TOP, 0.0, 0.4)[3] == pytest.approx(1.9)
    assert box_sides.dragged(BOX, FRONT, TOP, 0.0, -9.0)[3] == pytest.approx(0.2)
    squashed = box_sides.dragged(BOX, FRONT, BOTTOM, 0.0, 9.0)
    assert squashed[3] == pytest.approx(0.2)
    assert -squashed[1] + squashed[3] == pytest.approx(-BOX[1] + BOX[3])


@pytest.mark.parametrize("view", [SIDE, FRONT])
def test_an_end_dragged_out_lengthens_the_box_with_the_other_end_held(view):
    size, held = (5, MINUS) if view == SIDE else (4, MINUS)
    before = box_sides.extent(BOX, view)
    longer = box_sides.dragged(BOX, view, PLUS, 0.5, 0.0)
    assert longer[size] == pytest.approx(BOX[size] + 0.5)
    assert longer[3] == BOX[3] and longer[6] == BOX[6]
    across, _ = box_sides.view_axes(BOX, view)
    held_end = BOX[[0, 2]] + before.left * across
    assert longer[[0, 2]] + box_sides.extent(longer, view).left * across == pytest.approx(held_end)
    shorter = box_sides.dragged(BOX, view, held, 0.5, 0.0)
    assert shorter[size] == pytest.approx(BOX[size] - 0.5)


def test_the_body_moves_along_the_heading_in_the_side_view_and_across_it_in_the_front():
    forward = box_sides.dragged(BOX, SIDE, BODY, 1.0, 0.2)
    assert _front_of(forward) - _front_of(BOX) == pytest.approx([np.cos(BOX[6]), -np.sin(BOX[6])])
    assert forward[1] == pytest.approx(BOX[1] - 0.2)
    left = box_sides.dragged(BOX, FRONT, BODY, 1.0, 0.0)
    assert left[[0, 2]] - BOX[[0, 2]] == pytest.approx([np.sin(BOX[6]), np.cos(BOX[6])])
    assert np.array_equal(left[3:], BOX[3:])
