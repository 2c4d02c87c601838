"""A constant-velocity Kalman filter over many tracks at once.

State (10,): ``(x, y, z, θ, l, w, h, vx, vy, vz)`` in the tracking frame (metres, radians,
metres per second); a detection measures the first seven. Position moves with velocity, whose
change is white acceleration noise; heading is a random walk at the yaw-rate noise; the size is
rigid. The arrays of all live tracks are filtered together: states (N, 10), covariances
(N, 10, 10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.geometry import wrap_angle
from fusion_core.tracking.config import TrackerConfig

STATE_SIZE = 10
MEASURED = 7
HEADING = 3
#: (x, z): the ground-plane position that gates association
GROUND = np.array([0, 2])
#: the vertical speed a new track may have: roads are close to flat
_INITIAL_VERTICAL_SPEED_SIGMA_MPS = 1.0
#: a rigid box's size still needs a little process noise for the filter to stay well posed
_SIZE_DRIFT_SIGMA_M = 0.01


@dataclass(frozen=True, slots=True)
class NoiseModel:
    """The filter's matrices for one frame step, from a :class:`TrackerConfig`."""

    transition: np.ndarray  # (10, 10)
    process: np.ndarray  # (10, 10)
    measurement: np.ndarray  # (7, 7)
    initial: np.ndarray  # (10, 10) a new track's covariance

    @classmethod
    def of(cls, config: TrackerConfig, steps: int = 1) -> NoiseModel:
        """The model over ``steps`` frame periods."""
        dt = config.frame_period_s * steps
        transition = np.eye(STATE_SIZE)
        transition[:3, MEASURED:] = dt * np.eye(3)
        process = np.zeros((STATE_SIZE, STATE_SIZE))
        q = config.accel_sigma_mps2**2
        for axis in range(3):
            velocity = MEASURED + axis
            process[axis, axis] = q * dt**4 / 4
            process[axis, velocity] = process[velocity, axis] = q * dt**3 / 2
            process[velocity, velocity] = q * dt**2
        process[HEADING, HEADING] = (config.yaw_rate_sigma_radps * dt) ** 2
        process[4:7, 4:7] = _SIZE_DRIFT_SIGMA_M**2 * np.eye(3)
        sigmas = [config.position_sigma_m] * 3 + [config.heading_sigma_rad]
        measurement = np.diag(np.square(sigmas + [config.size_sigma_m] * 3))
        initial = np.zeros((STATE_SIZE, STATE_SIZE))
        initial[:MEASURED, :MEASURED] = measurement
        speeds = [config.initial_speed_sigma_mps, _INITIAL_VERTICAL_SPEED_SIGMA_MPS]
        initial[MEASURED:, MEASURED:] = np.diag(np.square([speeds[0], speeds[1], speeds[0]]))
        return cls(transition, process, measurement, initial)


def predict(
    states: np.ndarray, covariances: np.ndarray, model: NoiseModel
) -> tuple[np.ndarray, np.ndarray]:
    """States (N, 10) and covariances (N, 10, 10) one step of ``model`` later."""
    f = model.transition
    states = states @ f.T
    states[:, HEADING] = wrap_angle(states[:, HEADING])
    return states, f @ covariances @ f.T + model.process


def ground_mahalanobis(
    states: np.ndarray, covariances: np.ndarray, measured: np.ndarray, model: NoiseModel
) -> np.ndarray:
    """(N, M) squared Mahalanobis distances between N tracks' predicted ground positions and M
    measured states (M, 7), under each track's innovation covariance."""
    ground = np.ix_(GROUND, GROUND)
    s = covariances[:, GROUND][:, :, GROUND] + model.measurement[ground]
    offsets = measured[None, :, GROUND] - states[:, None, GROUND]  # (N, M, 2)
    return np.einsum("nmi,nij,nmj->nm", offsets, np.linalg.inv(s), offsets)


def align_heading(
    measured: np.ndarray, predicted_heading: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Measured states (M, 7) with each heading turned by π where it points against the
    predicted one (a box looks the same both ways round) and brought within π of it; and (M,)
    bool, which were turned."""
    measured = measured.copy()
    difference = wrap_angle(measured[:, HEADING] - predicted_heading)
    flipped = np.abs(difference) > np.pi / 2
    difference = wrap_angle(difference + np.where(flipped, np.pi, 0.0))
    measured[:, HEADING] = predicted_heading + difference
    return measured, flipped


def update(
    states: np.ndarray, covariances: np.ndarray, measured: np.ndarray, model: NoiseModel
) -> tuple[np.ndarray, np.ndarray]:
    """States (N, 10) and covariances (N, 10, 10) after measuring (N, 7), one per track, each
    heading already aligned (:func:`align_heading`)."""
    innovation = measured - states[:, :MEASURED]
    p_h = covariances[:, :, :MEASURED]  # P Hᵀ
    s = covariances[:, :MEASURED, :MEASURED] + model.measurement
    gain = p_h @ np.linalg.inv(s)  # (N, 10, 7)
    states = states + np.einsum("nij,nj->ni", gain, innovation)
    states[:, HEADING] = wrap_angle(states[:, HEADING])
    covariances = covariances - gain @ covariances[:, :MEASURED, :]
    return states, covariances
