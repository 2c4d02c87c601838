"""The 3D view: an Open3D offscreen scene of the points and boxes (line sets), rect frame.

Rendering runs headless (Filament on Vulkan; on machines without a GPU, Mesa's llvmpipe).
Creating a renderer costs about half a second, so each process keeps ONE, created lazily on
first use and reused; it is replaced only when another image size is asked for. A scene built
into it (:func:`build_scene3d`) can be rendered from many viewpoints, with its full or its
decimated cloud, without being built again (:class:`Scene3D`: an orbit in the reviewer).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from fusion_core.geometry import BOX_EDGES, box_corners_rect
from fusion_core.model import Boxes3D
from fusion_core.render.style import (
    BACKGROUND_COLOUR,
    FUSED_STYLE,
    SELECTED_COLOUR,
    BoxStyle,
    point_colours,
)
from fusion_core.render.view_data import Layers, ViewData

_RENDERER = None  # the process's open3d OffscreenRenderer
_RENDERER_SIZE: tuple[int, int] | None = None
_GENERATION = [0]  # counts the scenes built into it (Scene3D.render checks it)
_FULL_CLOUD, _COARSE_CLOUD = "points", "points_coarse"
# In 3D the selected box is drawn in the selection colour itself: a halo would coincide with it.
_SELECTED_STYLE = BoxStyle(FUSED_STYLE.thickness_px + 1, SELECTED_COLOUR)
_UP_RECT = (0.0, -1.0, 0.0)  # rect y points down


@dataclass(frozen=True, slots=True)
class Viewpoint:
    """A camera for the 3D view, rect frame: it sits at ``eye_m`` and looks at ``target_m``."""

    eye_m: tuple[float, float, float] = (0.0, -14.0, -10.0)
    target_m: tuple[float, float, float] = (0.0, 0.0, 22.0)
    vertical_fov_deg: float = 55.0

    @classmethod
    def chase(
        cls, target_m: Sequence[float], distance_m: float = 9.0, height_m: float = 6.0
    ) -> Viewpoint:
        """Behind and above ``target_m`` (rect x, y, z), looking at it along +z."""
        x, y, z = (float(v) for v in target_m)
        return cls((x, y - height_m, z - distance_m), (x, y, z), 50.0)

    def project(self, points_rect: np.ndarray, width_px: int, height_px: int) -> np.ndarray:
        """(N, 3) rect points → (N, 2) float pixel (col, row) in a render of ``width_px`` ×
        ``height_px`` from this viewpoint (a pinhole looking from ``eye_m`` at ``target_m``,
        rect −y up, as the renderer sets it up); NaN for points behind the eye."""
        eye = np.asarray(self.eye_m, np.float64)
        forward = np.asarray(self.target_m, np.float64) - eye
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, _UP_RECT)
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        offset = np.asarray(points_rect, np.float64).reshape(-1, 3) - eye
        depth = offset @ forward
        focal = (height_px / 2) / np.tan(np.radians(self.vertical_fov_deg) / 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            col = width_px / 2 + focal * (offset @ right) / depth
            row = height_px / 2 - focal * (offset @ up) / depth
        pixels = np.column_stack([col, row])
        pixels[depth <= 0] = np.nan
        return pixels


@dataclass(frozen=True, slots=True)
class SceneOptions(Layers):
    """Which layers the 3D view draws (:class:`Layers`), the image size, the point size, the
    depth of the far colour, the dash length of dashed box edges (metres), the most points of
    the coarse cloud that :meth:`Scene3D.render` shows while a view follows the mouse, and a
    factor of the box lines' widths."""

    width_px: int = 640
    height_px: int = 400
    point_size_px: float = 2.0
    max_depth_m: float = 60.0
    dash_m: float = 0.25
    coarse_points: int = 20_000
    line_scale: float = 1.0

    def scaled(self, share: float) -> SceneOptions:
        """These options for an image ``share`` of this one's sides (at least 16 pixels), its
        points and lines as much thinner: scaled up to this size, it looks the same."""
        return replace(
            self,
            width_px=max(16, round(self.width_px * share)),
            height_px=max(16, round(self.height_px * share)),
            point_size_px=max(1.0, self.point_size_px * share),
            line_scale=self.line_scale * share,
        )


def render_scene3d(
    data: ViewData, viewpoint: Viewpoint = Viewpoint(), options: SceneOptions = SceneOptions()
) -> np.ndarray:
    """(options.height_px, options.width_px, 3) uint8 BGR render of the frame's 3D scene (rect
    frame) seen from ``viewpoint``.

    Points are coloured by ``options.point_colours`` (as in the camera view); boxes are line
    sets styled as in the other views (fused thick, LiDAR proposals dashed, ground truth in its
    fixed colour); the selected object's box and points are in the selection colour.
    """
    return render_scene3d_views(data, [viewpoint], options)[0]


def render_scene3d_views(
    data: ViewData, viewpoints: Sequence[Viewpoint], options: SceneOptions = SceneOptions()
) -> list[np.ndarray]:
    """:func:`render_scene3d` from each of ``viewpoints``, the scene built once for them all."""
    scene = build_scene3d(data, options)
    return [scene.render(viewpoint) for viewpoint in viewpoints]


@dataclass(frozen=True, slots=True)
class Scene3D:
    """A frame's 3D scene built in the process's renderer (:func:`build_scene3d`), to be seen
    from any viewpoint without being built again: an orbit only renders. It is valid until the
    next scene is built; rendering it after that raises ``RuntimeError``."""

    generation: int

    def render(self, viewpoint: Viewpoint, coarse: bool = False) -> np.ndarray:
        """(H, W, 3) uint8 BGR image of the scene from ``viewpoint``; ``coarse`` shows the
        decimated cloud instead of the full one."""
        if self.generation != _GENERATION[0] or _RENDERER is None:
            raise RuntimeError("this 3D scene was replaced by a newer one")
        scene = _RENDERER.scene
        if scene.has_geometry(_FULL_CLOUD):
            scene.show_geometry(_FULL_CLOUD, not coarse)
            scene.show_geometry(_COARSE_CLOUD, coarse)
        _RENDERER.setup_camera(
            viewpoint.vertical_fov_deg,
            list(viewpoint.target_m),
            list(viewpoint.eye_m),
            list(_UP_RECT),
        )
        rgb = np.asarray(_RENDERER.render_to_image())
        return np.ascontiguousarray(rgb[:, :, ::-1])


def build_scene3d(data: ViewData, options: SceneOptions = SceneOptions()) -> Scene3D:
    """Build the frame's scene (points full and decimated to ``options.coarse_points``, box
    line sets) into the process's renderer, replacing the scene it held."""
    import open3d as o3d
    from open3d.visualization import rendering

    renderer = _renderer(options.width_px, options.height_px)
    scene = renderer.scene
    scene.clear_geometry()
    _GENERATION[0] += 1
    if options.points:
        rect = data.points_rect
        reflectance = data.frame.points_velo[:, 3]
        bgr = point_colours(rect, reflectance, options.point_colours, options.max_depth_m)
        selected = data.row_of(options.selected)
        if selected is not None:
            bgr[data.points_in_fused[:, selected]] = SELECTED_COLOUR
        material = rendering.MaterialRecord()
        material.shader = "defaultUnlit"
        material.point_size = options.point_size_px
        step = max(1, -(-len(rect) // max(options.coarse_points, 1)))
        for name, rows in ((_FULL_CLOUD, slice(None)), (_COARSE_CLOUD, slice(None, None, step))):
            cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(rect[rows]))
            cloud.colors = o3d.utility.Vector3dVector(bgr[rows, ::-1] / 255.0)
            scene.add_geometry(name, cloud, material)
    layers = options.box_layers(data, without_selected=True)
    selected = data.row_of(options.selected)
    if selected is not None and options.fused:
        layers.append(("selected", data.fused[selected], _SELECTED_STYLE))
    for name, boxes, style in layers:
        if len(boxes):
            line_set = box_line_set(boxes, style, options.dash_m)
            material = rendering.MaterialRecord()
            material.shader = "unlitLine"
            material.line_width = max(1.0, 2.0 * style.thickness_px * options.line_scale)
            scene.add_geometry(name, line_set, material)
    return Scene3D(_GENERATION[0])


def box_line_set(boxes: Boxes3D, style: BoxStyle, dash_m: float):
    """An ``open3d.geometry.LineSet`` of the rect boxes' 12 edges each (dashed, ``dash_m`` on
    and off, when ``style`` is), coloured by ``style``."""
    import open3d as o3d

    corners = box_corners_rect(boxes.array7).reshape(-1, 8, 3)
    starts = corners[:, BOX_EDGES[:, 0]].reshape(-1, 3)
    ends = corners[:, BOX_EDGES[:, 1]].reshape(-1, 3)
    owner = np.repeat(np.arange(len(boxes)), len(BOX_EDGES))
    if style.dash_px is not None:
        starts, ends, owner = _dashes(starts, ends, owner, dash_m)
    points = np.concatenate([starts, ends])
    lines = np.column_stack([np.arange(len(starts)), np.arange(len(starts)) + len(starts)])
    palette = np.array([style.colour_for(str(c)) for c in boxes.class_name], np.float64)
    line_set = o3d.geometry.LineSet(
        o3d.utility.Vector3dVector(points), o3d.utility.Vector2iVector(lines)
    )
    line_set.colors = o3d.utility.Vector3dVector(palette[owner][:, ::-1] / 255.0)
    return line_set


def _dashes(starts, ends, owner, dash_m):
    """Split K segments ``starts[k] → ends[k]`` ((K, 3) rect, ``owner`` (K,) their boxes) into
    dashes of ``dash_m`` with gaps of the same length: (D, 3) starts, (D, 3) ends, (D,) owners."""
    length = np.linalg.norm(ends - starts, axis=1)
    count = np.maximum(np.ceil(length / (2 * dash_m)).astype(int), 1)
    segment = np.repeat(np.arange(len(starts)), count)
    k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    t0 = (2 * dash_m * k) / np.maximum(length[segment], 1e-9)
    t1 = np.minimum(t0 + dash_m / np.maximum(length[segment], 1e-9), 1.0)
    direction = ends[segment] - starts[segment]
    return (
        starts[segment] + t0[:, None] * direction,
        starts[segment] + t1[:, None] * direction,
        owner[segment],
    )


def _renderer(width_px: int, height_px: int):
    """The process's one OffscreenRenderer, created on first use (or when the size changes)."""
    global _RENDERER, _RENDERER_SIZE
    if _RENDERER is None or _RENDERER_SIZE != (width_px, height_px):
        import open3d as o3d
        from open3d.visualization import rendering

        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
        _release_renderer()  # the old one goes before its successor is made
        atexit.register(_release_renderer)
        with _native_output_captured():
            _RENDERER = rendering.OffscreenRenderer(width_px, height_px)
        _RENDERER_SIZE = (width_px, height_px)
        # Without post-processing, geometry colours come out exactly as given; the background
        # alone is read as sRGB and linearised, so it is passed sRGB-encoded.
        _RENDERER.scene.view.set_post_processing(False)
        # Unlit points and lines need no ambient occlusion or shadows; the ambient occlusion
        # pass also leaks about 4 MB a render (Filament on Vulkan/llvmpipe, Open3D 0.20).
        _RENDERER.scene.view.set_ambient_occlusion(False)
        _RENDERER.scene.view.set_shadowing(False)
        rgb = np.array(BACKGROUND_COLOUR[::-1]) / 255.0
        _RENDERER.scene.set_background([*_linear_to_srgb(rgb), 1.0])
    return _RENDERER


def _release_renderer() -> None:
    """Release the process's renderer, its scene's geometry first: Filament aborts the process
    when a material goes while a line set still uses it, as at interpreter exit."""
    global _RENDERER
    if _RENDERER is not None:
        _RENDERER.scene.clear_geometry()
        _RENDERER = None


def _linear_to_srgb(value: np.ndarray) -> list[float]:
    """The sRGB encoding of linear intensities in [0, 1]."""
    encoded = np.where(value <= 0.0031308, 12.92 * value, 1.055 * value ** (1 / 2.4) - 0.055)
    return [float(v) for v in encoded]


@contextlib.contextmanager
def _native_output_captured():
    """Divert what the C++ engine prints straight to fds 1 and 2 (its start-up chatter) to a
    temporary file; if the block fails, raise with that text attached, as it says why."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as log:
        try:
            os.dup2(log.fileno(), 1)
            os.dup2(log.fileno(), 2)
            yield
        except Exception as error:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            log.seek(0)
            native = log.read().decode(errors="replace")
            raise RuntimeError(f"Open3D offscreen renderer failed: {error}\n{native}") from error
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
