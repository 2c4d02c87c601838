"""The 3D rendering process: another selection of the frame it holds sends only the scene's
options, and draws what a scene built afresh draws (on ``review_run``'s frame 000008)."""

from __future__ import annotations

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
