"""The 3D rendering process: another selection of the frame it holds sends only the scene's
options, and draws what a scene built afresh draws; a build not waited for gives way to the
next; a preview server draws the same picture from fewer pixels (on ``review_run``'s frame
000008)."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from fusion_core.render import SceneOptions, Viewpoint
from reviewer.frame_source import FrameSource
from reviewer.scene_server import SceneServer


@pytest.fixture
def server():
    servers = []

    def make() -> SceneServer:
        servers.append(SceneServer())
        return servers[-1]

    yield make
    for one in servers:
        one.close()


def test_another_selection_of_the_same_frame_draws_as_built_afresh(server, kitti_root, review_run):
    data = FrameSource(kitti_root, review_run).load("000008").data
    first, second = (o.object_id for o in data.result.objects[:2])
    small = dict(width_px=320, height_px=192)
    viewpoint = Viewpoint()
    reused = server()
    reused.build(data, SceneOptions(selected=first, **small))
    before = reused.render(viewpoint, coarse=False)
    reused.build(data, SceneOptions(selected=second, **small))  # only the options sent
    after = reused.render(viewpoint, coarse=False)
    fresh = server()
    fresh.build(data, SceneOptions(selected=second, **small))
    assert not np.array_equal(after, before)  # the other object is highlighted now
    assert np.array_equal(after, fresh.render(viewpoint, coarse=False))


def test_a_build_not_waited_for_is_replaced_by_the_next(server, kitti_root, review_run):
    data = FrameSource(kitti_root, review_run).load("000008").data
    first, second = (o.object_id for o in data.result.objects[:2])
    small = dict(width_px=320, height_px=192)
    quick = server()
    quick.send_build(data, SceneOptions(selected=first, **small))
    quick.send_build(data, SceneOptions(selected=second, **small))  # a selection right after
    fresh = server()
    fresh.build(data, SceneOptions(selected=second, **small))
    assert np.array_equal(quick.render(Viewpoint()), fresh.render(Viewpoint()))


def test_a_preview_is_a_smaller_render_scaled_up_to_the_same_picture(
    server, kitti_root, review_run
):
    """While the view moves, the preview server draws the boxes where the full render does,
    at the size asked for, from a quarter of the pixels, and the decimated cloud."""
    data = FrameSource(kitti_root, review_run).load("000008").data
    options = SceneOptions(width_px=320, height_px=192)
    viewpoint = Viewpoint()
    full, preview = server(), SceneServer(preview_share=0.5)
    try:
        for one in (full, preview):
            one.build(data, replace(options, points=False))
        boxes, boxes_preview = full.render(viewpoint), preview.render(viewpoint)
        assert boxes_preview.shape == boxes.shape == (192, 320, 3)
        background = boxes[0, 0]
        drawn = np.any(boxes != background, axis=-1)
        drawn_preview = np.abs(boxes_preview.astype(int) - background).sum(-1) > 60
        near = cv2.dilate(drawn.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert drawn_preview.sum() > 0.5 * drawn.sum()
        assert (drawn_preview & near).sum() >= 0.97 * drawn_preview.sum()
        # the points: about as much of the picture as the full server's decimated cloud
        for one in (full, preview):
            one.build(data, options)
        coarse = np.any(full.render(viewpoint, coarse=True) != background, axis=-1).mean()
        with_points = np.abs(preview.render(viewpoint).astype(int) - background).sum(-1) > 60
        assert 0.5 * coarse < with_points.mean() < 2 * coarse
    finally:
        preview.close()
