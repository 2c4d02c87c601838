"""The 3D view's camera as the mouse moves it (Qt-free): orbit about a target, pan, zoom; and
as the frame changes, following the ego vehicle or fixed in the world."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fusion_core.render import Viewpoint

MIN_DISTANCE_M = 2.0
MAX_ELEVATION_RAD = np.radians(89.0)


@dataclass(frozen=True, slots=True)
class OrbitCamera:
    """A camera on a sphere about ``target_m`` (rect x, y, z), ``distance_m`` away.

    ``azimuth_rad`` turns it about the vertical (rect −y) axis, 0 behind the target (looking
    along +z); ``elevation_rad`` raises it above the target's horizontal plane.
    """

    target_m: tuple[float, float, float] = (0.0, 0.0, 22.0)
    distance_m: float = 35.0
    azimuth_rad: float = 0.0
    elevation_rad: float = 0.41
    vertical_fov_deg: float = 55.0

    @classmethod
    def from_viewpoint(cls, viewpoint: Viewpoint) -> OrbitCamera:
        """The orbit camera that sees what ``viewpoint`` sees."""
        offset = np.subtract(viewpoint.eye_m, viewpoint.target_m)
        distance = float(np.linalg.norm(offset))
        elevation = float(np.arcsin(np.clip(-offset[1] / distance, -1, 1)))
        azimuth = float(np.arctan2(offset[0], -offset[2]))
        return cls(viewpoint.target_m, distance, azimuth, elevation, viewpoint.vertical_fov_deg)

    def viewpoint(self) -> Viewpoint:
        horizontal = self.distance_m * np.cos(self.elevation_rad)
        offset = (
            horizontal * np.sin(self.azimuth_rad),
            -self.distance_m * np.sin(self.elevation_rad),
            -horizontal * np.cos(self.azimuth_rad),
        )
        eye = tuple(float(t + o) for t, o in zip(self.target_m, offset, strict=True))
        return Viewpoint(eye, tuple(map(float, self.target_m)), self.vertical_fov_deg)

    def orbited(self, azimuth_rad: float, elevation_rad: float) -> OrbitCamera:
        """Turned about the target by these angles (elevation kept within ±89°)."""
        elevation = np.clip(
            self.elevation_rad + elevation_rad, -MAX_ELEVATION_RAD, MAX_ELEVATION_RAD
        )
        return replace(
            self, azimuth_rad=self.azimuth_rad + azimuth_rad, elevation_rad=float(elevation)
        )

    def panned(self, right_fraction: float, up_fraction: float) -> OrbitCamera:
        """The target (and the camera with it) moved in the image plane by these fractions of
        the view's height at the target's distance."""
        view = self.viewpoint()
        forward = np.subtract(view.target_m, view.eye_m) / self.distance_m
        right = np.cross(forward, (0.0, -1.0, 0.0))
        right /= np.linalg.norm(right)
        up = np.cross(right, forward)
        height_m = 2 * self.distance_m * np.tan(np.radians(self.vertical_fov_deg) / 2)
        target = np.add(self.target_m, height_m * (right_fraction * right + up_fraction * up))
        return replace(self, target_m=tuple(float(v) for v in target))

    def zoomed(self, factor: float) -> OrbitCamera:
        """Nearer (factor < 1) or farther (factor > 1) from the target."""
        return replace(self, distance_m=max(MIN_DISTANCE_M, self.distance_m * factor))

    def carried(self, new_from_old: np.ndarray) -> OrbitCamera:
        """The same camera in another frame of reference: its eye and target mapped by the
        (4, 4) rigid transform ``new_from_old`` (its field of view kept; the view's up stays
        that frame's −y)."""
        view = self.viewpoint()
        eye, target = (
            tuple(float(v) for v in new_from_old[:3, :3] @ np.asarray(p) + new_from_old[:3, 3])
            for p in (view.eye_m, view.target_m)
        )
        return OrbitCamera.from_viewpoint(Viewpoint(eye, target, view.vertical_fov_deg))


def camera_for_frame(
    camera: OrbitCamera,
    world_from_rect_old: np.ndarray | None,
    world_from_rect_new: np.ndarray | None,
    follow_ego: bool,
) -> OrbitCamera:
    """The 3D camera once the frame shown changes from old to new (each scan is in its own
    frame's rect frame; ``world_from_rect_*``: (4, 4) that frame's rect → the drive's world,
    through its ego pose). ``follow_ego``: the same pose in the new frame's rect frame, so that
    it moves with the ego vehicle; else carried to where it was in the world, so that the scene
    stays still and the ego vehicle moves through it. Kept as it is without both poses."""
    if follow_ego or world_from_rect_old is None or world_from_rect_new is None:
        return camera
    return camera.carried(np.linalg.solve(world_from_rect_new, world_from_rect_old))
