"""Boxes between each frame's rect frame and the tracking frame, where ego motion is removed.

The tracking frame is the rect frame of the first tracked frame, fixed to the world: its x
right, y down, z forward at that instant, so the bird's-eye plane is still (x, z) and a heading
``θ`` still puts the length axis along ``(cos θ, −sin θ)``. A box's state is
``(x, y, z, θ, l, w, h)``: the bottom centre in the tracking frame, its heading about the
tracking frame's y, its size (metres, radians).
"""

from __future__ import annotations

import numpy as np

from fusion_core.geometry import wrap_angle


def tracking_from_rect(world_from_rect: np.ndarray) -> np.ndarray:
    """(T, 4, 4) each frame's rect → tracking frame, from (T, 4, 4) rect → any world frame."""
    poses = np.asarray(world_from_rect, np.float64)
    return np.linalg.inv(poses[0]) @ poses


def to_tracking(array7: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """(N, 7) rect boxes ``(x, y, z, h, w, l, rotation_y)`` → (N, 7) states
    ``(x, y, z, θ, l, w, h)`` in the tracking frame; ``pose`` (4, 4) rect → tracking."""
    boxes = np.asarray(array7, np.float64).reshape(-1, 7)
    rotation, translation = pose[:3, :3], pose[:3, 3]
    centre = boxes[:, :3] @ rotation.T + translation
    heading = boxes[:, 6]
    axis = np.stack([np.cos(heading), np.zeros_like(heading), -np.sin(heading)], axis=1)
    axis = axis @ rotation.T
    theta = np.arctan2(-axis[:, 2], axis[:, 0])
    return np.column_stack([centre, theta, boxes[:, 5], boxes[:, 4], boxes[:, 3]])


def to_rect(states: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """The inverse of :func:`to_tracking`: (N, ≥7) states → (N, 7) rect boxes of the frame whose
    rect → tracking transform is ``pose``."""
    states = np.asarray(states, np.float64).reshape(-1, states.shape[-1])
    rotation, translation = pose[:3, :3], pose[:3, 3]
    centre = (states[:, :3] - translation) @ rotation
    theta = states[:, 3]
    axis = np.stack([np.cos(theta), np.zeros_like(theta), -np.sin(theta)], axis=1) @ rotation
    heading = wrap_angle(np.arctan2(-axis[:, 2], axis[:, 0]))
    return np.column_stack([centre, states[:, 6], states[:, 5], states[:, 4], heading])
