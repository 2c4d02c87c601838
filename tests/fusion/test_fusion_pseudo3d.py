"""Pseudo-3D boxes from priors: the two depth cues recover a known object's depth."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scene import IMAGE_SHAPE, hull_mask, kitti_calib, solid_box

from fusion_core.config import Pseudo3DConfig
from fusion_core.fusion.priors import ClassPrior
from fusion_core.fusion.pseudo3d import fuse_cues, ground_contact_depth, height_depth, pseudo3d_box
from fusion_core.pointcloud import GroundPlane

PED = ClassPrior((1.77, 0.65, 0.88), (0.10, 0.15, 0.22))


@pytest.fixture(scope="module")
def calib(kitti_root):
    return kitti_calib(kitti_root)


@pytest.mark.parametrize("depth", [8.0, 15.0, 30.0])
def test_ground_contact_and_height_cues_find_the_depth(calib, depth):
    person = solid_box((1.0, 1.65 - 1.77 / 2, depth), PED.hwl_m, 0.0, step=0.02)
    mask = hull_mask(calib, person, grow_px=0)
    rows = np.flatnonzero(mask.any(axis=1))
    contact = ground_contact_depth(620.0, rows[-1] + 1.0, calib, GroundPlane.level(1.65), 2.0)
    # the mask's bottom row is the person's nearest bottom edge (depth - l/2)
    assert contact.depth_m == pytest.approx(depth - PED.hwl_m[2] / 2, rel=0.06)
    height = height_depth(rows[-1] + 1.0 - rows[0], PED, calib, 2.0)
    assert height.depth_m == pytest.approx(depth - PED.hwl_m[2] / 2, rel=0.08)
    # the ground cue sharpens with nearness, the height cue's error is relative
    assert contact.sigma_m < height.sigma_m or depth > 20


def test_cues_are_weighted_by_their_variance():
    from fusion_core.fusion.pseudo3d import DepthCue

    depth, sigma = fuse_cues([DepthCue("a", 10.0, 1.0), DepthCue("b", 14.0, 2.0)])
    assert depth == pytest.approx((10 / 1 + 14 / 4) / (1 + 1 / 4))
    assert sigma < 1.0


def test_no_ground_crossing_above_the_horizon(calib):
    assert ground_contact_depth(620.0, 100.0, calib, GroundPlane.level(1.65), 2.0) is None


def test_pseudo3d_box_stands_on_the_road_at_the_object(calib):
    center = np.array([-3.0, 1.65 - 1.77 / 2, 18.0])
    person = solid_box(center, PED.hwl_m, 0.0, step=0.02)
    mask = hull_mask(calib, person, grow_px=0)
    rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
    xyxy = np.array([cols[0], rows[0], cols[-1] + 1, rows[-1] + 1], float)
    box, detail = pseudo3d_box(
        xyxy, mask, PED, calib, GroundPlane.level(1.65), IMAGE_SHAPE, Pseudo3DConfig()
    )
    assert box[1] == pytest.approx(1.65, abs=0.05)
    np.testing.assert_allclose(box[[0, 2]], center[[0, 2]], atol=0.8)
    np.testing.assert_allclose(box[3:6], PED.hwl_m)
    assert "ground contact" in detail and "2D height" in detail


def test_a_box_cut_by_the_image_bottom_uses_the_height_cue_alone(calib):
    mask = np.zeros(IMAGE_SHAPE, bool)
    mask[200:375, 600:640] = True
    xyxy = np.array([600, 200, 640, 375], float)
    _, detail = pseudo3d_box(
        xyxy, mask, PED, calib, GroundPlane.level(1.65), IMAGE_SHAPE, Pseudo3DConfig()
    )
    assert "ground contact" not in detail and "2D height" in detail
