"""The View menu's layer switches and point colours: what the camera view draws follows them,
and views drawn before a switch (the frame prepared next to the one shown) are not shown after
it. On ``run_copy`` (frames 000008 and 000010)."""

from __future__ import annotations

import numpy as np
from reviewer_window import open_window, settle

from fusion_core.render import CameraOptions, render_camera
from reviewer.loader import TAG_SCALE
from reviewer.main_window import MainWindow


def _camera_drawn(window: MainWindow, **layers) -> np.ndarray:
    """The camera view of the frame shown, drawn afresh with ``layers`` (nothing selected)."""
    frame = window.frame
    options = CameraOptions(
        mask_colours="object", tag_scale=TAG_SCALE, dimmed=frame.rejected_ids, **layers
    )
    return render_camera(frame.data, options)


def test_switching_the_masks_off_and_the_point_colours_redraws_every_frame(
    qtbot, kitti_root, run_copy
):
    window = open_window(qtbot, kitti_root, run_copy, frame_id="000008")
    masks = window.actions["toggle_masks"]
    assert masks.isCheckable() and masks.isChecked()
    assert np.array_equal(window.camera.view.shown_image(), _camera_drawn(window))
    masks.trigger()
    settle(qtbot, window)
    assert not masks.isChecked() and not window.model.layers.masks
    assert np.array_equal(window.camera.view.shown_image(), _camera_drawn(window, masks=False))
    window.actions["point_colours"].trigger()
    settle(qtbot, window)
    assert window.actions["point_colours"].text() == "Point colours: height"
    by_height = _camera_drawn(window, masks=False, point_colours="height")
    assert np.array_equal(window.camera.view.shown_image(), by_height)
    # 000010 was prepared, its views drawn, while the masks were on: it opens from what was
    # prepared, but its views are drawn again with the layers shown now
    window.open_frame("000010")
    qtbot.waitUntil(lambda: window.frame is not None and window.frame.frame_id == "000010")
    settle(qtbot, window)
    assert window.loader.prepared_opens == 1
    by_height = _camera_drawn(window, masks=False, point_colours="height")
    assert np.array_equal(window.camera.view.shown_image(), by_height)
    assert not np.array_equal(by_height, _camera_drawn(window))
