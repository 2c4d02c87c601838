"""The KITTI calibration of one frame: the four camera matrices and the velo → rect transform.

It lies below :mod:`fusion_core.geometry`, which projects with it, and :mod:`fusion_core.model`,
whose ``Frame`` holds one; frames of reference are described in docs/architecture.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True, eq=False)
class Calibration:
    """The KITTI calibration of one frame (all float64).

    ``P0``..``P3``: (3, 4) projection matrices of the four cameras, rect → image.
    ``R0_rect``: (3, 3) rectifying rotation of the reference camera.
    ``Tr_velo_to_cam``: (3, 4) velo → reference camera. ``Tr_imu_to_velo``: (3, 4) IMU → velo,
    None where the calib has none (the odometry benchmark's).
    """

    P0: np.ndarray
    P1: np.ndarray
    P2: np.ndarray
    P3: np.ndarray
    R0_rect: np.ndarray
    Tr_velo_to_cam: np.ndarray
    Tr_imu_to_velo: np.ndarray | None = None

    @property
    def velo_to_rect(self) -> np.ndarray:
        """(4, 4) homogeneous transform velo → rect: ``R0_rect @ Tr_velo_to_cam``."""
        r0 = np.eye(4)
        r0[:3, :3] = self.R0_rect
        tr = np.eye(4)
        tr[:3, :4] = self.Tr_velo_to_cam
        return r0 @ tr

    @property
    def rect_to_velo(self) -> np.ndarray:
        """(4, 4) homogeneous transform rect → velo, the inverse of :attr:`velo_to_rect`."""
        return np.linalg.inv(self.velo_to_rect)
