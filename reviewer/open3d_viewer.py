"""Open a frame in Open3D's own interactive viewer, in a process of its own (the viewer's
event loop must own its main thread, and the reviewer's is Qt's)."""

from __future__ import annotations

import multiprocessing

import numpy as np

from fusion_core.render.scene3d import box_line_set
from fusion_core.render.style import point_colours
from fusion_core.render.view_data import Layers
from reviewer.frame_source import LoadedFrame


def open_viewer(frame: LoadedFrame, layers: Layers) -> multiprocessing.Process:
    """Start the viewer on ``frame``'s points (coloured as ``layers`` say) and the box layers of
    ``layers``, styled as in the other views; returns its process."""
    data = frame.data
    rect = data.points_rect
    reflectance = data.frame.points_velo[:, 3]
    colours = point_colours(rect, reflectance, layers.point_colours)[:, ::-1] / 255.0
    line_sets = []
    for _, boxes, style in layers.box_layers(data):
        if len(boxes):
            line_set = box_line_set(boxes, style, dash_m=0.25)
            line_sets.append(
                (
                    np.asarray(line_set.points),
                    np.asarray(line_set.lines),
                    np.asarray(line_set.colors),
                )
            )
    title = f"fusion-review: frame {frame.frame_id} (camera frame: x right, y down, z forward)"
    process = multiprocessing.get_context("spawn").Process(
        target=_show, args=(rect, colours, line_sets, title), daemon=True
    )
    process.start()
    return process


def _show(points: np.ndarray, colours: np.ndarray, line_sets: list, title: str) -> None:
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.colors = o3d.utility.Vector3dVector(colours)
    geometries = [cloud]
    for vertices, lines, line_colours in line_sets:
        line_set = o3d.geometry.LineSet(
            o3d.utility.Vector3dVector(vertices), o3d.utility.Vector2iVector(lines)
        )
        line_set.colors = o3d.utility.Vector3dVector(line_colours)
        geometries.append(line_set)
    o3d.visualization.draw_geometries(geometries, window_name=title, width=1280, height=800)
