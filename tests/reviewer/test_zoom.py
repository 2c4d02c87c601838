"""Zoom to the selected box (Qt-free): the camera region, the bird's-eye square, the 3D camera."""

from __future__ import annotations

import numpy as np
import pytest

from fusion_core.geometry import project_boxes_to_image
from reviewer import zoom
from reviewer.orbit import OrbitCamera

P2 = np.array([[721.5, 0.0, 609.6, 44.9], [0.0, 721.5, 172.9, 0.2], [0.0, 0.0, 1.0, 0.003]])
SHAPE = (375, 1242)
BOX = np.array([2.0, 1.6, 15.0, 1.5, 1.6, 4.0, 0.6])


def test_the_camera_region_holds_the_box_at_the_image_s_aspect_ratio():
    far = BOX + np.array([0, 0, 20.0, 0, 0, 0, 0])  # 35 m away
    c0, r0, c1, r1 = zoom.camera_region(far, P2, SHAPE)
    b0, s0, b1, s1 = project_boxes_to_image(far[None], P2, SHAPE)[0]
    assert c0 <= b0 and r0 <= s0 and c1 >= b1 and r1 >= s1
    assert (c1 - c0) / (r1 - r0) == pytest.approx(SHAPE[1] / SHAPE[0])
    assert 0 <= c0 and 0 <= r0 and c1 <= SHAPE[1] and r1 <= SHAPE[0]
    assert (c1 - c0) < SHAPE[1] / 2  # a zoom, not the whole image


def test_a_near_box_zooms_out_to_the_whole_image_and_a_box_behind_has_no_region():
    near = np.array([0.0, 1.6, 4.0, 1.5, 1.6, 4.0, 0.0])
    assert zoom.camera_region(near, P2, SHAPE) == pytest.approx((0, 0, SHAPE[1], SHAPE[0]))
    behind = np.array([0.0, 1.6, -10.0, 1.5, 1.6, 4.0, 0.0])
    assert zoom.camera_region(behind, P2, SHAPE) is None


def test_the_bird_s_eye_square_is_about_the_box_and_not_too_small():
    pedestrian = np.array([2.0, 1.6, 15.0, 1.7, 0.6, 0.8, 0.6])
    low, high = zoom.bev_region(pedestrian)
    assert (low + high) / 2 == pytest.approx(pedestrian[[0, 2]])
    assert high - low == pytest.approx([zoom.MIN_BEV_M] * 2)
    bus = BOX.copy()
    bus[5] = 12.0
    low, high = zoom.bev_region(bus)
    assert high[0] - low[0] == pytest.approx(np.hypot(1.6, 12.0) / zoom.BOX_SHARE)


def test_the_3d_camera_looks_at_the_box_s_centre_from_nearby():
    start = OrbitCamera()
    camera = zoom.orbit_on(start, BOX)
    assert camera.target_m == pytest.approx((2.0, 1.6 - 0.75, 15.0))
    assert camera.distance_m < start.distance_m
    assert (camera.azimuth_rad, camera.elevation_rad) == (start.azimuth_rad, start.elevation_rad)


def test_a_zoom_about_a_pixel_keeps_it_where_it_is_shown_and_stays_inside_the_image():
    about = (900.0, 100.0)
    region = zoom.zoomed_about(None, SHAPE, about, 2.0)
    c0, r0, c1, r1 = region
    assert (c1 - c0, r1 - r0) == pytest.approx((SHAPE[1] / 2, SHAPE[0] / 2))
    # the pixel is at the same fraction of the region as it was of the whole image
    assert ((about[0] - c0) / (c1 - c0), (about[1] - r0) / (r1 - r0)) == pytest.approx(
        (about[0] / SHAPE[1], about[1] / SHAPE[0])
    )
    deep = zoom.zoomed_about(region, SHAPE, (1240.0, 370.0), 100.0)  # at the corner
    assert deep[3] - deep[1] == pytest.approx(zoom.MIN_IMAGE_PX)
    assert deep[2] <= SHAPE[1] and deep[3] <= SHAPE[0]
    assert zoom.zoomed_about(region, SHAPE, about, 0.4) is None  # out past the whole image


def test_a_pan_moves_the_region_and_stops_at_the_image_s_edge():
    region = (100.0, 50.0, 500.0, 170.0)
    assert zoom.panned(region, SHAPE, 30.0, -20.0) == pytest.approx((130, 30, 530, 150))
    assert zoom.panned(region, SHAPE, -1000.0, 1000.0) == pytest.approx((0, 255, 400, 375))
    assert zoom.panned(None, SHAPE, 30.0, 0.0) is None
