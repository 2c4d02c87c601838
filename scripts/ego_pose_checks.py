"""Print how well the ego poses of the shared drives hold (docs/results.md, tests/sequences).

* the ego path over tracking 0001's frames 31–50 against its oxts speed (vf, vl) × 0.1 s;
* the scans of two frames ~11–13 m apart overlaid in the world frame, and in the raw velo
  frames: the median distance of a scan's points (5–30 m away, above the road) to the nearest
  point of the other (tracking 0001 frames 31 and 41, odometry 04 frames 0 and 10);
* a parked car (track 6 of 0001): how far its label box and its LiDAR points' centroid move in
  the world over its frames, and its points' centroid in the velo frame.

    python scripts/ego_pose_checks.py
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from fusion_core.geometry import points_in_boxes_rect, velo_to_rect
from fusion_core.kitti import KittiDataset
from fusion_core.poses import FRAME_PERIOD_S, read_oxts
from fusion_core.samples import sample_root


def path_over_speed(dataset: KittiDataset, first: int, last: int) -> tuple[np.ndarray, np.ndarray]:
    """(steps, expected) (last − first,) metres: the ego path's step from each frame to the
    next, and the oxts speed × 0.1 s (the mean of the two frames' speeds)."""
    steps = np.linalg.norm(np.diff(dataset.ego_poses().positions(), axis=0), axis=1)
    oxts = read_oxts(dataset.layout.oxts_path)
    speed = np.hypot(oxts[:, 8], oxts[:, 9])
    expected = FRAME_PERIOD_S * (speed[1:] + speed[:-1]) / 2
    return steps[first:last], expected[first:last]


def scan_overlay(dataset: KittiDataset, first: int, last: int) -> tuple[float, float]:
    """(in world, in velo): the median distance, metres, of frame ``last``'s points to the
    nearest of frame ``first``'s, with the ego poses and without."""
    poses = dataset.ego_poses()

    def scan(index):
        points = dataset.frame(f"{index:06d}").points_velo
        reach = np.linalg.norm(points[:, :2], axis=1)
        return points[(reach > 5) & (reach < 30) & (points[:, 2] > -1.2)]

    a, b = scan(first), scan(last)
    in_world = cKDTree(poses.to_world(first, a)).query(poses.to_world(last, b))[0]
    in_velo = cKDTree(a[:, :3]).query(b[:, :3])[0]
    return float(np.median(in_world)), float(np.median(in_velo))


def track_drift(dataset: KittiDataset, track: int) -> dict[str, float]:
    """How far a labelled track moves over its frames, metres: ``box`` the largest bird's-eye
    spread of its label box centres in the world, ``points_world`` / ``points_velo`` the spread
    (norm of the per-axis range) of its LiDAR points' centroid in the world / velo frame;
    ``frames`` and the fewest ``points`` a frame."""
    poses = dataset.ego_poses()
    world, velo, boxes, counts = [], [], [], []
    for frame_id in dataset.frame_ids:
        tracks = dataset.track_ids(frame_id)
        if track not in tracks:
            continue
        frame, index = dataset.frame(frame_id), dataset.frame_index(frame_id)
        box = dataset.labels(frame_id).array7[tracks == track]
        inside = points_in_boxes_rect(velo_to_rect(frame.points_velo[:, :3], frame.calib), box)
        points = frame.points_velo[inside[:, 0]]
        counts.append(len(points))
        world.append(poses.to_world(index, points).mean(axis=0))
        velo.append(points[:, :3].mean(axis=0))
        boxes.append(
            (poses.world_from_rect(index, frame.calib.rect_to_velo) @ [*box[0, :3], 1])[:3]
        )
    return {
        "frames": len(world),
        "points": min(counts),
        "box": float(np.ptp(np.array(boxes)[:, :2], axis=0).max()),
        "points_world": float(np.linalg.norm(np.ptp(np.array(world), axis=0))),
        "points_velo": float(np.linalg.norm(np.ptp(np.array(velo), axis=0))),
    }


def main() -> None:
    shared = sample_root()
    tracking = KittiDataset(shared / "kitti_tracking")
    odometry = KittiDataset(shared / "kitti_odometry")
    steps, expected = path_over_speed(tracking, 31, 50)
    print(
        f"tracking 0001 frames 31-50: ego path {steps.sum():.2f} m, oxts speed x 0.1 s "
        f"{expected.sum():.2f} m (ratio {steps.sum() / expected.sum():.3f}); steps within "
        f"{np.abs(steps / expected - 1).max() * 100:.1f} %"
    )
    for name, dataset, first, last in (
        ("tracking 0001", tracking, 31, 41),
        ("odometry 04", odometry, 0, 10),
    ):
        world, velo = scan_overlay(dataset, first, last)
        driven = dataset.ego_poses().distance_m(first, last)
        print(
            f"{name} frames {first} and {last} ({driven:.1f} m apart): median nearest-point "
            f"distance {world:.3f} m in the world, {velo:.3f} m in the velo frames"
        )
    drift = track_drift(tracking, 6)
    print(
        f"tracking 0001 track 6 (parked car, {drift['frames']} frames, >= {drift['points']} "
        f"points a frame): label box spread {drift['box']:.2f} m, points' centroid spread "
        f"{drift['points_world']:.2f} m in the world, {drift['points_velo']:.2f} m in velo"
    )


if __name__ == "__main__":
    main()
