"""Renderers shared by the GUI and the reports; each maps data to an (H, W, 3) uint8 BGR image.

* :func:`~fusion_core.render.camera.render_camera`: image_2 with masks, points and boxes;
* :func:`~fusion_core.render.bev.render_bev`: the bird's-eye view (:class:`BevView` maps pixels;
  :func:`~fusion_core.render.bev.render_bev_base`: its grid and points, drawn once for many
  selections);
* :func:`~fusion_core.render.scene3d.render_scene3d`: the Open3D offscreen 3D scene
  (:func:`~fusion_core.render.scene3d.render_scene3d_views`: several viewpoints of one scene;
  :func:`~fusion_core.render.scene3d.build_scene3d`: a scene kept for an interactive view);
* :mod:`~fusion_core.render.crop`: crops of any of them around one object.

Styles (class colours, box styles, depth colormap) live in :mod:`~fusion_core.render.style`;
the layer switches every view shares (:class:`Layers`) and its inputs in
:mod:`~fusion_core.render.view_data`.
"""

from fusion_core.render.bev import BevOptions, BevView, render_bev, render_bev_base
from fusion_core.render.camera import CameraOptions, render_camera
from fusion_core.render.scene3d import (
    Scene3D,
    SceneOptions,
    Viewpoint,
    build_scene3d,
    render_scene3d,
    render_scene3d_views,
)
from fusion_core.render.view_data import Layers, ViewData

__all__ = [
    "BevOptions",
    "BevView",
    "CameraOptions",
    "Layers",
    "Scene3D",
    "SceneOptions",
    "ViewData",
    "Viewpoint",
    "build_scene3d",
    "render_bev",
    "render_bev_base",
    "render_camera",
    "render_scene3d",
    "render_scene3d_views",
]
