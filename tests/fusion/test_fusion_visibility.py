"""How much of a LiDAR box's image is hidden: outside the image, behind nearer camera objects."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scene import IMAGE_SHAPE, kitti_calib

from fusion_core.fusion.visibility import Occluder, box_visibility
from fusion_core.geometry import box_corners_rect, rect_to_image

PEDESTRIAN = (1.7, 0.6, 0.8)  # h, w, l


@pytest.fixture(scope="module")
def P2(kitti_root):
    return kitti_calib(kitti_root).P2


def _box(x, z, hwl=PEDESTRIAN):
    return np.array([x, 1.65, z, *hwl, 0.0])


def _image_box(box7, P2):
    uv, _ = rect_to_image(box_corners_rect(box7[None])[0], P2)
    return np.concatenate([uv.min(axis=0), uv.max(axis=0)])


def test_a_box_in_full_view_is_not_hidden_and_its_height_is_its_projection(P2):
    box = _box(1.0, 20.0)
    seen = box_visibility(box, [], P2, IMAGE_SHAPE)
    x1, y1, x2, y2 = _image_box(box, P2)
    assert seen.hidden_fraction == seen.outside_fraction == 0.0
    assert seen.height_px == pytest.approx(y2 - y1, abs=2)
    # the projected height of a 1.7 m tall box at 20 m: about f h / z
    assert seen.height_px == pytest.approx(P2[0, 0] * 1.7 / 20, rel=0.1)


def test_a_nearer_occluder_hides_what_it_covers_and_a_farther_one_nothing(P2):
    box = _box(1.0, 12.0)  # about 60 x 100 px: a pixel is < 2 % of either side
    x1, y1, x2, y2 = _image_box(box, P2)
    left_half = np.array([0.0, 0.0, (x1 + x2) / 2, IMAGE_SHAPE[0]])
    nearer = Occluder(8.0, left_half)
    assert box_visibility(box, [nearer], P2, IMAGE_SHAPE).hidden_fraction == pytest.approx(
        0.5, abs=0.03
    )
    farther = Occluder(15.0, left_half)
    assert box_visibility(box, [farther], P2, IMAGE_SHAPE).hidden_fraction == 0.0
    # with a mask, only the mask's pixels hide: a mask over the top rows of the left half
    mask = np.zeros(IMAGE_SHAPE, bool)
    mask[: int(round((y1 + y2) / 2)), :] = True
    masked = Occluder(8.0, left_half, mask)
    assert box_visibility(box, [masked], P2, IMAGE_SHAPE).hidden_fraction == pytest.approx(
        0.25, abs=0.03
    )


def test_the_part_outside_the_image_is_hidden(P2):
    # a box whose image straddles the left border: the border runs at x = -cu z / f
    z = 10.0
    border_x = -P2[0, 2] * z / P2[0, 0]
    box = _box(border_x, z)
    x1, _, x2, _ = _image_box(box, P2)
    seen = box_visibility(box, [], P2, IMAGE_SHAPE)
    assert seen.outside_fraction == pytest.approx(-x1 / (x2 - x1), abs=0.02)
    assert 0.3 < seen.outside_fraction < 0.7
    assert seen.hidden_fraction == seen.outside_fraction
    behind = box_visibility(_box(0.0, -5.0), [], P2, IMAGE_SHAPE)
    assert behind.hidden_fraction == 1.0 and behind.height_px == 0.0
