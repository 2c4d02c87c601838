"""Renderers on real shared KITTI frames: what is drawn lands where the geometry says."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from fusion_core.geometry import box_corners_rect, points_in_boxes_rect, rect_to_image
from fusion_core.kitti import KittiDataset
from fusion_core.model import Boxes3D, Detections2D, FusedObject, FusionResult, Provenance, Rule
from fusion_core.render import (
    BevOptions,
    BevView,
    CameraOptions,
    SceneOptions,
    ViewData,
    Viewpoint,
    build_scene3d,
    render_bev,
    render_bev_base,
    render_camera,
    render_scene3d,
    render_scene3d_views,
    scene3d,
)
from fusion_core.render.crop import bev_region, camera_region, crop
from fusion_core.render.style import (
    CLUSTER_PALETTE,
    COLOUR_SCALE,
    DIMMED_COLOUR,
    GROUND_TRUTH_COLOUR,
    HAND_MADE_TAG_COLOUR,
    HEIGHT_RANGE_M,
    ROLE_COLOURS,
    ROLE_HUE_MARGIN_DEG,
    RULE_COLOURS,
    SELECTED_COLOUR,
    UNUSED_MASK_COLOUR,
    class_colour,
    cluster_colour,
    point_colours,
)

FRAME_ID = "000008"  # six labelled cars at 5–35 m
ONLY_GROUND_TRUTH = CameraOptions(masks=False, points=False, lidar=False, fused=False, tags=False)
NOTHING = CameraOptions(
    masks=False, points=False, lidar=False, fused=False, ground_truth=False, tags=False
)


@pytest.fixture(scope="module")
def dataset(kitti_root):
    return KittiDataset(kitti_root)


@pytest.fixture(scope="module")
def frame(dataset):
    return dataset.frame(FRAME_ID)


@pytest.fixture(scope="module")
def cars(dataset):
    labels = dataset.labels(FRAME_ID)
    return labels[labels.class_name == "Car"]


@pytest.fixture(scope="module")
def clear_car(cars):
    """The nearest car that is neither occluded nor truncated (about 20 m ahead)."""
    clear = cars[(cars.occluded == 0) & (cars.truncated == 0)]
    return clear[int(np.argmin(clear.location[:, 2]))]


def _is_colour(image: np.ndarray, colour) -> np.ndarray:
    return np.all(image == np.array(colour, np.uint8), axis=-1)


def test_ground_truth_corners_carry_the_ground_truth_colour(frame, cars):
    image = render_camera(ViewData(frame, ground_truth=cars), ONLY_GROUND_TRUTH)
    uv, depth = rect_to_image(box_corners_rect(cars.array7).reshape(-1, 3), frame.calib.P2)
    height, width = frame.image_shape
    pixels = np.rint(uv).astype(int)
    inside = (depth > 1) & (pixels[:, 0] >= 0) & (pixels[:, 0] < width)
    inside &= (pixels[:, 1] >= 0) & (pixels[:, 1] < height)
    assert inside.sum() >= 20  # most corners of the six cars are in view
    coloured = _is_colour(image, GROUND_TRUTH_COLOUR)
    assert coloured[pixels[inside, 1], pixels[inside, 0]].all()
    # The camera image itself has almost no pixel of that pure green: the colour is the drawing.
    assert _is_colour(frame.image, GROUND_TRUTH_COLOUR).sum() < 0.001 * coloured.sum() + 5


def test_layers_toggle_and_proposals_are_dashed(frame, cars, clear_car):
    plain = render_camera(ViewData(frame, lidar=cars, ground_truth=cars), NOTHING)
    assert np.array_equal(plain, frame.image)
    proposals = render_camera(
        ViewData(frame, lidar=cars), CameraOptions(masks=False, points=False, tags=False)
    )
    # Sample one bottom edge (corner 3 → 2) of a car in full view densely: a dashed line.
    corners = box_corners_rect(clear_car.array7)[0]
    t = np.linspace(0.1, 0.9, 200)[:, None]
    uv, _ = rect_to_image(corners[3] + t * (corners[2] - corners[3]), frame.calib.P2)
    cols, rows = np.rint(uv).astype(int).T
    on_edge = _is_colour(proposals, class_colour("Car"))[rows, cols]
    assert 0.3 < on_edge.mean() < 0.8


def test_mask_pixels_are_tinted_in_the_class_colour(frame, clear_car):
    height, width = frame.image_shape
    x1, y1, x2, y2 = np.rint(clear_car.box2d[0]).astype(int)
    mask = np.zeros((1, height, width), bool)
    mask[0, y1:y2, x1:x2] = True
    detections = Detections2D(
        np.array(["Pedestrian"]), np.array([0.9]), clear_car.box2d.astype(float), mask
    )
    opacity = 0.45
    image = render_camera(
        ViewData(frame, detections=detections),
        CameraOptions(
            points=False,
            fused=False,
            lidar=False,
            ground_truth=False,
            tags=False,
            mask_opacity=opacity,
        ),
    )
    interior = cv2.erode(mask[0].astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    colour = np.array(class_colour("Pedestrian"))
    expected = (1 - opacity) * frame.image[interior] + opacity * colour
    assert np.abs(image[interior].astype(float) - expected).max() <= 1.0
    outside = ~cv2.dilate(mask[0].astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert np.array_equal(image[outside], frame.image[outside])


def test_points_are_drawn_where_they_project(frame):
    image = render_camera(
        ViewData(frame), CameraOptions(masks=False, fused=False, lidar=False, ground_truth=False)
    )
    changed = np.any(image != frame.image, axis=-1)
    cols, rows = np.rint(frame.projected.uv).astype(int).T
    inside = (rows < changed.shape[0]) & (cols < changed.shape[1])
    assert changed[rows[inside], cols[inside]].mean() > 0.95
    assert changed.mean() < 0.5  # points, not a wash over the whole image


def test_bev_box_centre_pixel_lies_inside_its_drawn_outline(frame, cars):
    view = BevView()
    options = BevOptions(points=False, grid=False, fused=False, lidar=False, matches=False)
    image = render_bev(ViewData(frame, ground_truth=cars), view, options)
    assert image.shape == (view.height_px, view.width_px, 3)
    outline = _is_colour(image, GROUND_TRUTH_COLOUR)
    _, regions = cv2.connectedComponents((~outline).astype(np.uint8), connectivity=4)
    edges = np.concatenate([regions[0], regions[-1], regions[:, 0], regions[:, -1]])
    outside = set(np.unique(edges))
    centres = view.to_pixel(cars.location[:, [0, 2]])  # bottom centre = centre in (x, z)
    for (col, row), (_, width, length) in zip(
        np.rint(centres).astype(int), cars.dimensions, strict=True
    ):
        region = regions[row, col]
        assert not outline[row, col] and region not in outside
        area_m2 = (regions == region).sum() * view.metres_per_pixel**2
        assert area_m2 == pytest.approx(width * length, rel=0.3)


def test_bev_view_maps_pixels_and_metres_both_ways():
    view = BevView(x_range_m=(-10.0, 10.0), z_range_m=(0.0, 30.0), metres_per_pixel=0.1)
    xz = np.array([[-10.0, 30.0], [0.0, 15.0], [3.3, 1.2]])
    assert view.to_pixel(xz)[0] == pytest.approx([-0.5, -0.5])
    assert view.to_pixel(xz)[1] == pytest.approx([99.5, 149.5])
    assert view.to_metres(view.to_pixel(xz)) == pytest.approx(xz)


def test_scene3d_draws_points_and_boxes_and_reuses_its_renderer(frame, cars):
    options = SceneOptions(width_px=320, height_px=200)
    nothing = SceneOptions(
        points=False, fused=False, lidar=False, ground_truth=False, width_px=320, height_px=200
    )
    data = ViewData(frame, ground_truth=cars)
    empty = render_scene3d(data, options=nothing)
    renderer = scene3d._renderer(320, 200)
    full = render_scene3d(data, options=options)
    assert scene3d._renderer(320, 200) is renderer
    assert full.shape == (200, 320, 3) and full.dtype == np.uint8
    assert np.any(full != empty, axis=-1).mean() > 0.05


def test_scene3d_chase_view_centres_the_object_in_its_style_colour(frame, clear_car):
    boxes_only = SceneOptions(points=False, fused=False, lidar=False, width_px=320, height_px=200)
    image = render_scene3d(
        ViewData(frame, ground_truth=clear_car), Viewpoint.chase(clear_car.center[0]), boxes_only
    )
    drawn = _is_colour(image, GROUND_TRUTH_COLOUR)
    rows, cols = np.nonzero(drawn)
    assert len(rows) > 200
    assert abs(rows.mean() - 100) < 25 and abs(cols.mean() - 160) < 25


def test_scene3d_views_of_one_scene_match_separate_renders(frame, cars, clear_car):
    options = SceneOptions(width_px=320, height_px=200)
    data = ViewData(frame, ground_truth=cars)
    viewpoints = [Viewpoint(), Viewpoint.chase(clear_car.center[0])]
    together = render_scene3d_views(data, viewpoints, options)
    apart = [render_scene3d(data, v, options) for v in viewpoints]
    assert len(together) == 2 and not np.array_equal(apart[0], apart[1])
    for one, other in zip(together, apart, strict=True):
        assert np.array_equal(one, other)


def test_crops_follow_the_object(frame, cars, clear_car):
    image = render_camera(ViewData(frame, ground_truth=cars), ONLY_GROUND_TRUTH)
    region = camera_region(clear_car, frame.calib.P2, frame.image_shape)
    assert region == pytest.approx(clear_car.box2d[0], abs=10)  # the label's own 2D box
    tile = crop(image, region, size_px=(200, 150), margin=0.0)
    assert tile.shape == (150, 200, 3)
    assert _is_colour(tile, GROUND_TRUTH_COLOUR).mean() > 0.01
    view = BevView()
    area = bev_region(clear_car, view, min_extent_m=8.0)
    assert area[2] - area[0] >= 8.0 / view.metres_per_pixel - 1e-9
    outside = crop(image, np.array([-500.0, -500.0, -400.0, -400.0]), size_px=(40, 40))
    assert outside.shape == (40, 40, 3) and len(np.unique(outside.reshape(-1, 3), axis=0)) == 1


def test_partly_behind_camera_box_is_clipped_not_mirrored(frame):
    # A box straddling the camera plane: its visible half must draw, nothing may wrap around.
    box = Boxes3D.create(["Car"], [[2.0, 1.6, 0.5]], [[1.5, 1.6, 4.0]], [np.pi / 2])
    image = render_camera(ViewData(frame, ground_truth=box), ONLY_GROUND_TRUTH)
    coloured = _is_colour(image, GROUND_TRUTH_COLOUR)
    assert coloured.any()
    assert coloured[:, : frame.image_shape[1] // 2].sum() < 0.05 * coloured.sum()


def test_each_fused_object_is_tagged_above_its_box_in_its_rule_colour(frame, clear_car):
    result = FusionResult(
        FRAME_ID, (FusedObject(0, clear_car, Provenance(Rule.RESCUED, 0.61)),), ()
    )
    options = CameraOptions(masks=False, points=False, lidar=False, ground_truth=False)
    image = render_camera(ViewData(frame, result=result), options)
    plate = _is_colour(image, RULE_COLOURS[Rule.RESCUED])
    rows, cols = np.nonzero(plate)
    x1, y1, x2, _ = camera_region(clear_car, frame.calib.P2, frame.image_shape)
    assert len(rows) > 200  # a plate behind the text "Car rescued 0.61"
    assert y1 - 25 <= rows.min() and rows.max() <= y1 + 2
    assert x1 - 2 <= cols.min() <= x1 + 2


def _fused_cars(cars) -> FusionResult:
    """Every labelled car as a fused object (ids 10, 11, ...), camera detection k for car k."""
    objects = tuple(
        FusedObject(10 + k, cars[k], Provenance(Rule.MATCHED, 0.9, camera_index=k))
        for k in range(len(cars))
    )
    return FusionResult(FRAME_ID, objects, ())


def test_points_in_fused_boxes_are_those_inside_each_box(frame, cars):
    data = ViewData(frame, result=_fused_cars(cars))
    expected = points_in_boxes_rect(data.points_rect, cars.array7)
    assert np.array_equal(data.points_in_fused, expected)
    assert expected.sum(axis=0).min() > 0  # every car holds points
    assert data.row_of(12) == 2 and data.row_of(99) is None and data.row_of(None) is None


def test_selected_object_is_highlighted_in_the_bird_s_eye_view(frame, cars, clear_car):
    result = _fused_cars(cars)
    row = int(np.flatnonzero(np.all(cars.location == clear_car.location, axis=1))[0])
    data, view = ViewData(frame, result=result), BevView()
    options = BevOptions(grid=False, lidar=False, matches=False)
    plain = render_bev(data, view, options)
    selected = render_bev(data, view, replace(options, selected=10 + row))
    changed = np.any(plain != selected, axis=-1)
    # Every point in the selected box turns the selection colour ...
    in_box = data.points_rect[data.points_in_fused[:, row]][:, [0, 2]]
    cols, rows = np.rint(view.to_pixel(in_box)).astype(int).T
    assert _is_colour(selected, SELECTED_COLOUR)[rows, cols].mean() > 0.9
    # ... and nothing changes away from it (the halo hugs the outline).
    far = np.hypot(
        *(
            np.indices(changed.shape)[::-1]
            - view.to_pixel(clear_car.location[:, [0, 2]]).reshape(2, 1, 1)
        )
    )
    reach_px = (np.hypot(*clear_car.dimensions[0, 1:]) / 2) / view.metres_per_pixel + 6
    assert changed.any() and not changed[far > reach_px].any()


def test_a_bird_s_eye_base_drawn_once_serves_every_selection(frame, cars):
    """The grid and points drawn once (:func:`render_bev_base`) and the rest drawn over a copy
    give the very image drawn whole, whatever is selected, dimmed or chosen."""
    data, view = ViewData(frame, result=_fused_cars(cars)), BevView()
    options = BevOptions(dimmed=frozenset({11}))
    base = render_bev_base(data, view, options)
    kept = base.copy()
    for selected, candidate in ((None, None), (10, None), (12, ("lidar", 0)), (11, None)):
        asked = replace(options, selected=selected, candidate=candidate)
        assert np.array_equal(render_bev(data, view, asked, base), render_bev(data, view, asked))
    assert np.array_equal(base, kept)  # drawn on a copy


def test_selected_object_is_highlighted_in_the_camera_view(frame, cars, clear_car):
    row = int(np.flatnonzero(np.all(cars.location == clear_car.location, axis=1))[0])
    data = ViewData(frame, result=_fused_cars(cars))
    options = CameraOptions(masks=False, lidar=False, ground_truth=False, tags=False)
    plain = render_camera(data, options)
    selected = render_camera(data, replace(options, selected=10 + row))
    changed = np.any(plain != selected, axis=-1)
    x1, y1, x2, y2 = camera_region(clear_car, frame.calib.P2, frame.image_shape)
    rows, cols = np.nonzero(changed)
    assert len(rows) > 100
    assert x1 - 5 <= cols.min() and cols.max() <= x2 + 5
    assert y1 - 5 <= rows.min() and rows.max() <= y2 + 5


def test_masks_take_the_colour_of_the_object_made_from_them(frame, cars):
    height, width = frame.image_shape
    masks = np.zeros((2, height, width), bool)
    masks[0, 200:240, 100:160] = True  # became fused object row 1
    masks[1, 200:240, 600:660] = True  # dropped
    detections = Detections2D(
        np.array(["Car", "Car"]), np.array([0.9, 0.8]), np.zeros((2, 4)), masks
    )
    objects = (
        FusedObject(0, cars[0], Provenance(Rule.RESCUED, 0.7)),
        FusedObject(1, cars[1], Provenance(Rule.MATCHED, 0.9, camera_index=0)),
    )
    data = ViewData(frame, detections, FusionResult(FRAME_ID, objects, ()))
    options = CameraOptions(
        points=False,
        fused=False,
        lidar=False,
        ground_truth=False,
        tags=False,
        mask_colours="object",
        mask_opacity=1.0,
    )
    image = render_camera(data, options)
    assert _is_colour(image[210:230, 110:150], cluster_colour(1)).all()
    assert _is_colour(image[210:230, 610:650], UNUSED_MASK_COLOUR).all()


def test_a_scene_renders_from_new_viewpoints_until_the_next_is_built(frame, cars):
    options = SceneOptions(width_px=320, height_px=200, coarse_points=2_000)
    data = ViewData(frame, ground_truth=cars)
    scene = build_scene3d(data, options)
    full, coarse = scene.render(Viewpoint()), scene.render(Viewpoint(), coarse=True)
    background = np.array(full[0, 0])
    drawn_full = np.any(full != background, axis=-1).sum()
    drawn_coarse = np.any(coarse != background, axis=-1).sum()
    assert 0 < drawn_coarse < 0.5 * drawn_full
    assert np.array_equal(scene.render(Viewpoint()), full)
    build_scene3d(data, options)
    with pytest.raises(RuntimeError):
        scene.render(Viewpoint())


def test_viewpoint_projects_a_box_where_the_renderer_draws_it(frame, clear_car):
    boxes_only = SceneOptions(points=False, fused=False, lidar=False, width_px=320, height_px=200)
    viewpoint = Viewpoint(eye_m=(6.0, -8.0, -2.0), target_m=(0.0, 0.0, 20.0))
    image = render_scene3d(ViewData(frame, ground_truth=clear_car), viewpoint, boxes_only)
    rows, cols = np.nonzero(_is_colour(image, GROUND_TRUTH_COLOUR))
    corners = box_corners_rect(clear_car.array7).reshape(-1, 3)
    projected = viewpoint.project(corners, 320, 200)
    assert len(rows) > 100
    drawn = [cols.min(), rows.min(), cols.max(), rows.max()]
    expected = [*projected.min(axis=0), *projected.max(axis=0)]
    assert drawn == pytest.approx(expected, abs=3)  # line width and rasterisation
    assert np.isnan(viewpoint.project(np.array([[6.0, -8.0, -10.0]]), 320, 200)).all()


def test_dimmed_objects_are_grey_and_untagged_and_hand_made_ones_tagged(frame, cars, clear_car):
    row = int(np.flatnonzero(np.all(cars.location == clear_car.location, axis=1))[0])
    result = _fused_cars(cars)
    data = ViewData(frame, result=result)
    options = CameraOptions(masks=False, points=False, lidar=False, ground_truth=False)
    plain = render_camera(data, options)
    dimmed = render_camera(data, replace(options, dimmed=frozenset({10 + row})))
    x1, y1, x2, y2 = camera_region(clear_car, frame.calib.P2, frame.image_shape)
    inside = (slice(int(y1) - 30, int(y2) + 3), slice(int(x1) - 3, int(x2) + 3))
    tag = RULE_COLOURS[Rule.MATCHED]
    untagged = _is_colour(plain, tag).sum() - _is_colour(dimmed, tag).sum()
    assert untagged > 100  # its tag's plate is gone
    assert _is_colour(dimmed[inside], DIMMED_COLOUR).sum() > 20
    bev = render_bev(data, BevView(), BevOptions(dimmed=frozenset({10 + row})))
    assert _is_colour(bev, DIMMED_COLOUR).sum() > 20
    by_hand = replace(result.objects[row], provenance=None)
    objects = result.objects[:row] + (by_hand,) + result.objects[row + 1 :]
    hand_made = render_camera(ViewData(frame, result=replace(result, objects=objects)), options)
    assert _is_colour(hand_made[inside], HAND_MADE_TAG_COLOUR).sum() > 100


def test_selected_object_is_drawn_in_the_selection_colour_in_3d(frame, cars, clear_car):
    row = int(np.flatnonzero(np.all(cars.location == clear_car.location, axis=1))[0])
    data = ViewData(frame, result=_fused_cars(cars))
    options = SceneOptions(
        points=False, lidar=False, ground_truth=False, width_px=320, height_px=200
    )
    chase = Viewpoint.chase(clear_car.center[0])
    plain = render_scene3d(data, chase, options)
    selected = render_scene3d(data, chase, replace(options, selected=10 + row))
    assert _is_colour(plain, SELECTED_COLOUR).sum() == 0
    white = _is_colour(selected, SELECTED_COLOUR)
    rows, cols = np.nonzero(white)
    assert len(rows) > 200 and abs(rows.mean() - 100) < 30 and abs(cols.mean() - 160) < 30
    # drawn instead of its fused box, not under it
    assert (
        _is_colour(selected, class_colour("Car")).sum()
        < _is_colour(plain, class_colour("Car")).sum()
    )


def _hue_deg(colour) -> float:
    """Hue of a BGR colour, degrees."""
    return 2.0 * float(cv2.cvtColor(np.uint8([[colour]]), cv2.COLOR_BGR2HSV)[0, 0, 0])


def _hue_gap_deg(a, b) -> float:
    gap = abs(_hue_deg(a) - _hue_deg(b)) % 360
    return min(gap, 360 - gap)


def test_every_role_has_its_own_hue_and_no_mask_colour_takes_one():
    """Ground truth, each rule's tag: saturated, apart from each other; the mask and cluster
    colours keep away from them all, so that an outline never vanishes on a mask."""
    saturated = {
        role: colour
        for role, colour in ROLE_COLOURS.items()
        if cv2.cvtColor(np.uint8([[colour]]), cv2.COLOR_BGR2HSV)[0, 0, 1] > 100
    }
    assert set(saturated) >= {"ground truth", *(rule.value for rule in Rule)}
    roles = list(saturated.items())
    for k, (role, colour) in enumerate(roles):
        for other, other_colour in roles[k + 1 :]:
            assert _hue_gap_deg(colour, other_colour) >= ROLE_HUE_MARGIN_DEG, (role, other)
        for mask in CLUSTER_PALETTE:
            assert _hue_gap_deg(colour, mask) >= ROLE_HUE_MARGIN_DEG, (role, mask)


def _scale_positions(colours: np.ndarray) -> np.ndarray:
    """(N, 3) BGR colours of the point colour scale → (N,) their places along it (0 … 255)."""
    return np.array([np.flatnonzero((COLOUR_SCALE == c).all(axis=1))[0] for c in colours])


def test_point_colours_follow_the_quantity_chosen_along_the_colour_scale():
    up = np.linspace(-3.0, 2.0, 50)  # rect −y: from below the road to above a truck's roof
    ahead = np.linspace(1.0, 80.0, 50)
    low, high = HEIGHT_RANGE_M
    points = np.stack([np.zeros(50), -up, np.full(50, 10.0)], axis=1)
    height = _scale_positions(point_colours(points, np.zeros(50), "height"))
    assert np.all(np.diff(height) >= 0) and height[up <= low].max() < height[up >= high].min()
    sideways = np.stack([ahead, np.zeros(50), np.full(50, 1.0)], axis=1)  # rect z fixed at 1 m
    distance = _scale_positions(point_colours(sideways, np.zeros(50), "distance"))
    depth = _scale_positions(point_colours(sideways, np.zeros(50), "depth"))
    assert np.all(np.diff(distance) <= 0) and distance[0] > distance[-1]  # near red, far blue
    assert len(set(depth)) == 1  # depth is rect z alone
    reflectance = np.linspace(0.0, 1.0, 50)
    intensity = _scale_positions(point_colours(points[:1].repeat(50, 0), reflectance, "intensity"))
    assert np.all(np.diff(intensity) >= 0) and intensity[0] < intensity[-1]
    with pytest.raises(ValueError, match="mode: expected one of depth"):
        point_colours(points, reflectance, "colourful")


def test_every_view_colours_its_points_by_the_scan_s_reflectance_when_asked(frame):
    """Intensity reads the scan's reflectance column: the camera dots take its colours, and the
    bird's-eye and 3D views change with the mode."""
    dots = dict(masks=False, fused=False, lidar=False, ground_truth=False, tags=False)
    data = ViewData(frame)
    image = render_camera(data, CameraOptions(point_colours="intensity", **dots))
    projected = frame.projected
    near = np.argsort(projected.depth)[:50]  # the nearest are drawn on top of the others
    cols, rows = np.rint(projected.uv[near]).astype(int).T
    inside = (rows < image.shape[0]) & (cols < image.shape[1])
    near, cols, rows = near[inside], cols[inside], rows[inside]
    wanted = point_colours(
        projected.points_rect[near], frame.points_velo[projected.index[near], 3], "intensity"
    )
    assert (image[rows, cols] == wanted).all(axis=1).mean() > 0.9
    assert not np.array_equal(image, render_camera(data, CameraOptions(**dots)))
    for mode in ("height", "intensity"):
        bev = render_bev(data, options=BevOptions(point_colours=mode))
        assert not np.array_equal(bev, render_bev(data))
    small = dict(width_px=160, height_px=100)
    by_height = render_scene3d(data, options=SceneOptions(point_colours="height", **small))
    assert not np.array_equal(by_height, render_scene3d(data, options=SceneOptions(**small)))


def test_layer_switches_hide_the_masks_tags_and_chosen_candidate(frame, cars):
    data = ViewData(frame, lidar=cars)
    chosen = CameraOptions(candidate=("lidar", 0), points=False, masks=False)
    assert not np.array_equal(
        render_camera(data, chosen), render_camera(data, replace(chosen, candidate=None))
    )
    assert np.array_equal(
        render_camera(data, replace(chosen, candidates=False)),
        render_camera(data, replace(chosen, candidate=None)),
    )
    bev = BevOptions(candidate=("lidar", 0))
    assert np.array_equal(
        render_bev(data, options=replace(bev, candidates=False)),
        render_bev(data, options=replace(bev, candidate=None)),
    )
