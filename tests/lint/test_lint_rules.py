"""Each lint rule on a scan the beam model itself fires at a constructed scene (a flat road and
solid boxes, on a real KITTI calibration): a right box draws no finding, a wrong one the rule
that sees its defect."""

from __future__ import annotations

import numpy as np
import pytest
from fusion_scene import CAMERA_HEIGHT_M, kitti_calib

from fusion_core.config import FusionConfig
from fusion_core.fusion.priors import load_class_priors
from fusion_core.geometry import velo_to_rect
from fusion_core.lint import DEFAULT_THRESHOLDS, FrameScene, LintBox, LintRule, Severity
from fusion_core.lint.beams import HDL64E, ray_box_intervals, ray_directions
from fusion_core.lint.camera import class_flag
from fusion_core.lint.checks import LABEL, lint_boxes
from fusion_core.lint.scene import Naming
from fusion_core.lint.support import box_support
from fusion_core.model import Frame

IMAGE_SHAPE = (375, 1242)
#: a car broadside 12 m ahead, 3 m to the right: (x, y, z, h, w, l, rotation_y), bottom centre
CAR = np.array([3.0, CAMERA_HEIGHT_M, 12.0, 1.5, 1.63, 3.88, 0.0])


def simulated_frame(calib, boxes: list[np.ndarray]) -> Frame:
    """A frame whose scan is every HDL-64E shot over the front ±60° meeting the first of the
    solid ``boxes`` (rect) or the road CAMERA_HEIGHT_M below the camera, within 80 m."""
    shots = HDL64E.rays_in((-30.0, 5.0), (-60.0, 60.0))
    to_rect = calib.velo_to_rect[:3, :3]
    directions = ray_directions(shots[:, 0], shots[:, 1]) @ to_rect.T
    origin = velo_to_rect(np.zeros((1, 3)), calib)[0]
    with np.errstate(divide="ignore"):
        road = np.where(
            directions[:, 1] > 0, (CAMERA_HEIGHT_M - origin[1]) / directions[:, 1], np.inf
        )
    first = road
    for box in boxes:
        entry, exit_ = ray_box_intervals(origin, directions, box)
        first = np.where((entry <= exit_) & (entry < first), entry, first)
    hit = first < 80.0
    points_rect = origin + directions[hit] * first[hit, None]
    velo = np.zeros((hit.sum(), 4), np.float32)
    velo[:, :3] = (calib.rect_to_velo[:3, :3] @ points_rect.T).T + calib.rect_to_velo[:3, 3]
    return Frame.from_arrays("000000", calib, np.zeros((*IMAGE_SHAPE, 3), np.uint8), velo)


@pytest.fixture(scope="module")
def calib(kitti_root):
    return kitti_calib(kitti_root)


def _scene(frame: Frame) -> FrameScene:
    config = FusionConfig()
    return FrameScene(frame, None, config.lifting, load_class_priors(config.class_priors))


def _rules(scene: FrameScene, box7: np.ndarray, class_name: str = "Car") -> dict:
    findings = lint_boxes(scene, [LintBox(0, class_name, np.asarray(box7, float))], LABEL)
    return {f.rule: f.severity for f in findings}


@pytest.fixture(scope="module")
def car_scene(calib) -> FrameScene:
    return _scene(simulated_frame(calib, [CAR]))


def test_the_beam_model_expects_what_it_fires(car_scene):
    """On a scan the model fires, the car's box gets a return from every ray that reaches it."""
    support = box_support(car_scene, CAR, DEFAULT_THRESHOLDS.clearance_m, 0.1)
    assert support.expected_rays > 200
    assert support.occluded == 0 and support.beyond == 0
    assert support.inside == pytest.approx(support.expected_rays, rel=0.05)
    assert _rules(car_scene, CAR) == {}


def test_expected_rays_fall_with_the_square_of_range(calib):
    near = CAR.copy()
    far = CAR.copy()
    far[[0, 2]] *= 2
    scene = _scene(simulated_frame(calib, []))
    counts = [box_support(scene, b, 0.25, 0.1).expected_rays for b in (near, far)]
    assert counts[0] / counts[1] == pytest.approx(4.0, rel=0.25)


def test_a_box_on_empty_road_has_no_points(car_scene):
    empty = CAR.copy()
    empty[0] -= 6.0
    assert _rules(car_scene, empty)[LintRule.NO_POINTS] is Severity.ERROR


def test_an_occluded_object_is_not_short_of_points(calib):
    """A wall in front of the car takes its rays: that is no defect of the car's box."""
    wall = np.array([3.0, CAMERA_HEIGHT_M, 9.0, 2.5, 0.3, 6.0, 0.0])
    scene = _scene(simulated_frame(calib, [CAR, wall]))
    support = box_support(scene, CAR, 0.25, 0.1)
    assert support.visible_rays < DEFAULT_THRESHOLDS.min_visible_rays
    assert LintRule.FEW_POINTS not in _rules(scene, CAR)


def test_a_box_mostly_off_its_object_is_short_of_points(car_scene):
    """Moved along the car by 3.5 m, the box holds a tenth of it and sees through the rest."""
    moved = CAR.copy()
    moved[0] += 3.5
    support = box_support(car_scene, moved, 0.25, 0.1)
    assert support.beyond > support.inside
    assert LintRule.FEW_POINTS in _rules(car_scene, moved)


def test_a_box_lifted_or_sunk_is_off_the_ground(car_scene):
    for offset, severity in ((-1.0, Severity.ERROR), (0.6, Severity.WARNING)):
        box = CAR.copy()
        box[1] += offset  # rect y points down
        assert _rules(car_scene, box)[LintRule.OFF_GROUND] is severity


def test_a_box_rotated_across_its_object_has_the_wrong_heading(car_scene):
    rotated = CAR.copy()
    rotated[6] = np.pi / 2
    assert _rules(car_scene, rotated)[LintRule.HEADING] is Severity.ERROR
    turned = CAR.copy()
    turned[6] = np.radians(10.0)
    assert LintRule.HEADING not in _rules(car_scene, turned)


def test_sizes_far_outside_the_prior(car_scene):
    assert _rules(car_scene, CAR, "Pedestrian")[LintRule.SIZE_PRIOR] is Severity.ERROR
    assert LintRule.SIZE_PRIOR not in _rules(car_scene, CAR, "Van")


def test_class_disagreement_of_two_namings(car_scene):
    def flag(first, second):
        box = LintBox(0, second.class_name, CAR, namings=(first, second))
        return class_flag(car_scene, box, DEFAULT_THRESHOLDS)

    assert flag(Naming("camera", "Car", 0.8), Naming("label", "Van", 1.0)) is None
    sure = flag(Naming("camera", "Pedestrian", 0.8), Naming("LiDAR", "Cyclist", 0.7))
    assert sure.severity is Severity.ERROR and dict(sure.values)["LiDAR_class"] == "Cyclist"
    unsure = flag(Naming("camera", "Pedestrian", 0.3), Naming("LiDAR", "Cyclist", 0.7))
    assert unsure.severity is Severity.WARNING


def test_the_scenes_neighbourhoods_and_angular_windows_hold_exactly_the_points_in_them(calib):
    """The bins lint reads a box's neighbourhood and its angular window from give the points
    a scan of every point gives, in a window across ±180° (behind the sensor) too."""
    rng = np.random.default_rng(7)
    velo = np.zeros((20000, 4), np.float32)
    velo[:, :3] = rng.uniform([-60.0, -60.0, -3.0], [60.0, 60.0, 2.0], (20000, 3))
    scene = _scene(Frame.from_arrays("000000", calib, np.zeros((*IMAGE_SHAPE, 3)), velo))
    x, z = scene.points_rect[:, 0], scene.points_rect[:, 2]
    for centre_x, centre_z, half in ((0.0, 12.0, 3.5), (-41.2, -7.0, 0.4), (59.0, 59.0, 5.0)):
        inside = (x >= centre_x - half) & (x < centre_x + half + 1e-9)
        expected = np.flatnonzero(inside & (np.abs(z - centre_z) <= half))
        expected = expected[np.argsort(x[expected], kind="stable")]  # by x, as lint reads them
        assert np.array_equal(scene.near(centre_x, centre_z, half), expected)
    azimuth = scene.angles_deg[1]
    for centre, half in ((0.0, 4.0), (179.0, 3.5), (-178.5, 6.0), (90.25, 0.3)):
        relative = (azimuth - centre + 180.0) % 360.0 - 180.0
        expected = np.flatnonzero(np.abs(relative) <= half)
        assert np.array_equal(np.sort(scene.in_azimuths(centre, half)), expected)
        assert len(expected) > 0
