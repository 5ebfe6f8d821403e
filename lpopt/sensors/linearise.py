"""The EKF linearised on a nominal trajectory, and a plain numpy covariance reference.

:func:`linearise` turns a nominal state sequence into per-step matrices: the transition
``F[k]`` (state ``k-1`` -> ``k``), the process noise ``Q[k]`` and every scalar measurement
row available at step ``k`` (encoders every step; two rows per wall the RGB-D camera
measures). Measurement noise is diagonal, so applying the rows of a step one after the
other as scalar Kalman updates is exactly the stacked matrix update; the clause generator's
compiled kernel relies on that, and :func:`propagate_reference` is the stacked reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import NoiseConfig, RgbdConfig, RobotConfig
from ..errors import InputError
from .models import (
    encoder_rows,
    motion_jacobian,
    odometry_noise,
    process_noise,
    wall_rows,
)
from .visibility import visible_walls

__all__ = ["LinearisedTrajectory", "linearise", "concat_linearised"]


@dataclass(frozen=True)
class LinearisedTrajectory:
    """Per-step matrices of the EKF along one nominal trajectory of ``K`` steps.

    Attributes
    ----------
    F : numpy.ndarray, shape (K, 5, 5)
        ``F[k]`` maps the state at step ``k-1`` to step ``k``; ``F[0]`` is the identity.
    Q : numpy.ndarray, shape (K, 5, 5)
        Process noise added by the step into ``k`` (with ``noise.odometry = "proportional"``
        also the odometry model's pose noise); ``Q[0]`` is zero.
    meas_ptr : numpy.ndarray, shape (K + 1,), int64
        Rows ``meas_ptr[k]:meas_ptr[k+1]`` are the measurements available at step ``k``.
    meas_h : numpy.ndarray, shape (M, 5), float64
        Scalar measurement rows (Jacobians): two encoder rows at every step, then
        ``[rho, alpha]`` rows of every wall measured at that step.
    meas_var : numpy.ndarray, shape (M,), float64
        Noise variance of each row (rad^2 for encoders and wall angles, m^2 for ``rho``).
    meas_wall : numpy.ndarray, shape (M,), int64, optional
        Wall index a row comes from, ``-1`` for encoder rows (``None`` if not recorded).
    """

    F: np.ndarray
    Q: np.ndarray
    meas_ptr: np.ndarray
    meas_h: np.ndarray
    meas_var: np.ndarray
    meas_wall: np.ndarray | None = field(default=None)

    @property
    def n_steps(self) -> int:
        """Number of steps ``K``."""
        return int(self.F.shape[0])


def linearise(states, ts_s, robot: RobotConfig, noise: NoiseConfig, *, walls=None,
              rgbd: RgbdConfig | None = None) -> LinearisedTrajectory:
    """Linearise the EKF on a nominal trajectory.

    Parameters
    ----------
    states : array_like, shape (K, 5)
        Nominal states ``[x_m, y_m, theta_rad, v_mps, omega_radps]`` at steps ``0..K-1``.
    ts_s : float
        Sampling period [s] (normally ``robot.ts_s``).
    robot, noise : RobotConfig, NoiseConfig
    walls : array_like, shape (W, 2, 2), optional, keyword-only
        Wall segments [m]; wall measurements need both ``walls`` and an enabled ``rgbd``.
    rgbd : RgbdConfig, optional, keyword-only

    Returns
    -------
    LinearisedTrajectory
    """
    p = np.asarray(states, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 5:
        raise InputError(f"states must have shape (K, 5), got shape {p.shape}")
    K = p.shape[0]
    F = np.zeros((K, 5, 5))
    Q = np.zeros((K, 5, 5))
    if not np.all(np.isfinite(p)):
        raise InputError("states must be finite, got non-finite values")
    motion_jacobian(p[:1], ts_s)  # validates ts_s even when K < 2
    if K:
        F[0] = np.eye(5)
        F[1:] = motion_jacobian(p[:-1], ts_s)
        Q[1:] = process_noise(p[:-1], ts_s, noise)
        if noise.odometry != "seed":  # pose noise of the step (Thrun's odometry model)
            Q[1:] += odometry_noise(p[:-1], ts_s, noise)
    He, var_e = encoder_rows(robot, noise)

    use_walls = walls is not None and rgbd is not None and rgbd.enabled and K > 0
    if use_walls:
        wptr, widx, _ = visible_walls(p[:, :3], walls, rgbd)
        W = np.asarray(walls, dtype=np.float64)
    else:
        wptr, widx = np.zeros(K + 1, np.int64), np.zeros(0, np.int64)
    n_wall = np.diff(wptr)
    rows_per_step = 2 + 2 * n_wall
    meas_ptr = np.zeros(K + 1, np.int64)
    np.cumsum(rows_per_step, out=meas_ptr[1:])
    M = int(meas_ptr[-1])
    meas_h = np.zeros((M, 5))
    meas_var = np.zeros(M)
    meas_wall = np.full(M, -1, np.int64)
    start = meas_ptr[:-1]
    for r in range(2):
        meas_h[start + r] = He[r]
        meas_var[start + r] = var_e[r]
    if len(widx):
        step = np.repeat(np.arange(K), n_wall)
        Hw, var_w = wall_rows(p[step], W[widx], rgbd)
        # position of each wall within its step, so its rows go after the encoder rows
        rank = np.arange(len(widx)) - wptr[step]
        first = start[step] + 2 + 2 * rank
        for r in range(2):
            meas_h[first + r] = Hw[:, r]
            meas_var[first + r] = var_w[r]
            meas_wall[first + r] = widx
    return LinearisedTrajectory(F=F, Q=Q, meas_ptr=meas_ptr, meas_h=meas_h,
                                meas_var=meas_var, meas_wall=meas_wall)


def concat_linearised(parts) -> LinearisedTrajectory:
    """Trips linearised one by one, walked one after another: one chain.

    The matrices are put end to end. Since ``F[0] = I`` and ``Q[0] = 0`` of every trip, the
    step into a trip's first pose carries the covariance across the junction unchanged (no
    prediction across the jump) and applies that pose's measurement rows
    (docs/model.md, "Where a path starts").

    Parameters
    ----------
    parts : sequence of LinearisedTrajectory
        At least one; one is returned as it is.

    Returns
    -------
    LinearisedTrajectory
        ``sum K_j`` steps; trip j's step k is step ``K_0 + ... + K_{j-1} + k``.
    """
    parts = list(parts)
    if not parts:
        raise InputError("concat_linearised: needs at least one linearised trip, got none")
    if len(parts) == 1:
        return parts[0]
    n_meas = np.cumsum([0] + [int(p.meas_ptr[-1]) for p in parts])
    walls = None
    if all(p.meas_wall is not None for p in parts):
        walls = np.concatenate([p.meas_wall for p in parts])
    return LinearisedTrajectory(
        F=np.concatenate([p.F for p in parts]), Q=np.concatenate([p.Q for p in parts]),
        meas_ptr=np.concatenate([np.zeros(1, np.int64)] + [
            np.asarray(p.meas_ptr[1:], np.int64) + n_meas[j] for j, p in enumerate(parts)]),
        meas_h=np.concatenate([np.asarray(p.meas_h, np.float64).reshape(-1, 5) for p in parts]),
        meas_var=np.concatenate([np.asarray(p.meas_var, np.float64) for p in parts]),
        meas_wall=walls)
