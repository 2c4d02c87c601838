"""The tracker's settings, each argued from the sensors rather than searched on a sequence.

KITTI's HDL-64E spins at 10 Hz and every frame is one sweep, so the frame period is 0.1 s; the
tracker states its limits in seconds and metres and turns them into frames with
``frame_period_s``. The defaults:

- ``accel_sigma_mps2`` 3 m/s²: the white-noise acceleration of the constant-velocity model, a
  car's firm braking or pulling away in town (about 0.3 g); a pedestrian stays well inside it.
- ``position_sigma_m`` 0.3 m, ``heading_sigma_rad`` 0.15, ``size_sigma_m`` 0.15 m: a detector's
  scatter about the true box; a box that still has 3D IoU 0.7 with a 4 × 1.6 m car may be
  0.3 m off along its length, and detectors fit yaw to within ~10°.
- ``yaw_rate_sigma_radps`` 0.5 rad/s: how fast a heading may turn, a car taking a junction
  (90° in about 3 s).
- ``initial_speed_sigma_mps`` 10 m/s: a new track's speed is unknown; 10 m/s (36 km/h) spans
  town traffic in the world frame, where parked cars stand still.
- ``gate_chi2`` 9.21: the 99 % quantile of χ² with 2 degrees of freedom; a detection further
  than this Mahalanobis distance from a track's predicted ground position is not its object.
- ``confirm_hits`` 3: a track is kept when it was seen in 3 sweeps (0.3 s); a false detection
  seldom recurs at the same place of the world in three sweeps, a real object does.
- ``min_track_probability`` 0 (off): for boxes whose scores are calibrated probabilities (a
  run's ranked candidates, with their fused probability), a track is kept only when its boxes
  are on average more likely right than wrong: 0.5 there (``CALIBRATED_TRACK_PROBABILITY``).
  Raw detector scores (PointRCNN's logits) are no probabilities, so by default every confirmed
  track is kept.
- ``max_coast_s`` 0.5: a track lives through 0.5 s without a detection (a short occlusion,
  missed sweeps); under ``accel_sigma_mps2`` its predicted position drifts by about
  ½ a t² ≈ 0.4 m in that time, within the gate.
"""

from __future__ import annotations

from dataclasses import dataclass

from fusion_core.settings import COUNT, NON_NEGATIVE, POSITIVE, UNIT_INTERVAL, setting

#: ``min_track_probability`` for boxes scored by calibrated probabilities: a track is kept when
#: its boxes are on average more likely right than wrong
CALIBRATED_TRACK_PROBABILITY = 0.5


@dataclass(frozen=True, slots=True)
class TrackerConfig:
    """The constant-velocity tracker's noise model, gate and life cycle (units in the names)."""

    frame_period_s: float = setting(0.1, POSITIVE)
    accel_sigma_mps2: float = setting(3.0, POSITIVE)
    yaw_rate_sigma_radps: float = setting(0.5, POSITIVE)
    position_sigma_m: float = setting(0.3, POSITIVE)
    heading_sigma_rad: float = setting(0.15, POSITIVE)
    size_sigma_m: float = setting(0.15, POSITIVE)
    initial_speed_sigma_mps: float = setting(10.0, POSITIVE)
    gate_chi2: float = setting(9.21, POSITIVE)
    confirm_hits: int = setting(3, COUNT)
    min_track_probability: float = setting(0.0, UNIT_INTERVAL)
    max_coast_s: float = setting(0.5, NON_NEGATIVE)

    @property
    def max_coast_frames(self) -> int:
        """The most consecutive frames a track may miss before it ends."""
        return int(round(self.max_coast_s / self.frame_period_s))
