"""Sensor and motion models, sensor visibility, and the EKF linearised on nominal paths.

Modules: :mod:`~lpopt.sensors.models` (unicycle, encoders, floor camera, RGB-D walls, f(P),
reset covariance), :mod:`~lpopt.sensors.visibility` (what each sensor sees, compiled) and
:mod:`~lpopt.sensors.linearise` (per-step EKF matrices and a numpy reference propagation).
"""

from __future__ import annotations

from .linearise import LinearisedTrajectory, linearise, propagate_reference
from .models import (
    camera_jacobian,
    camera_measurement,
    camera_rows,
    encoder_rows,
    encoder_steady_state,
    motion_jacobian,
    motion_step,
    noise_input,
    process_noise,
    reset_covariance,
    uncertainty_m,
    wall_jacobian,
    wall_measurement,
    wall_rows,
)
from .visibility import sda_polygon, visible_candidates, visible_walls

__all__ = [
    "LinearisedTrajectory", "linearise", "propagate_reference",
    "camera_jacobian", "camera_measurement", "camera_rows", "encoder_rows",
    "encoder_steady_state", "motion_jacobian", "motion_step", "noise_input", "process_noise",
    "reset_covariance", "uncertainty_m", "wall_jacobian", "wall_measurement", "wall_rows",
    "sda_polygon", "visible_candidates", "visible_walls",
]
