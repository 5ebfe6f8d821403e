"""The EKF around the clause model: the reset covariance, its rotation to any heading, the
nominal states of a trajectory and the plain-numpy reference propagation.

The compiled propagation is in :mod:`lpopt._kernels`; this module is what it is checked
against, and what the verifier and the clause generator share.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..config import CameraConfig, NoiseConfig, RobotConfig
from ..errors import InputError
from .linearise import LinearisedTrajectory
from .models import camera_variances, encoder_steady_state

__all__ = ["reset_covariance", "reset_covariances", "rotation_blocks", "trajectory_states",
           "reference_step", "propagate_reference", "given_start_covariance",
           "diffuse_start_covariance", "measurement_update", "diffuse_posterior",
           "DIFFUSE_SIGMA_M", "DIFFUSE_SIGMA_THETA_RAD"]

#: Standard deviation of the position [m] and of the heading [rad] that stand for "not
#: localised" (``[trajectories] start = "marker"`` before the first sighting) where a
#: covariance must be a finite matrix: the verifier reports f(P) = 1000 m at such a pose.
DIFFUSE_SIGMA_M = 1.0e3
DIFFUSE_SIGMA_THETA_RAD = math.pi


def trajectory_states(traj) -> np.ndarray:
    """(K, 5) nominal states [x, y, theta, v, omega] of a :class:`Trajectory`."""
    return np.column_stack([traj.xy, traj.theta, traj.v, traj.omega]).astype(np.float64)


def _sda_hull_points(camera: CameraConfig, n_arc: int = 24) -> np.ndarray:
    """Points whose convex hull contains the camera SDA, body frame, shape (n, 2).

    The annular sector's hull is bounded by the near chord and the far arc; the far arc is
    replaced by a circumscribed polyline (vertices on tangents), so the hull of these points
    strictly contains the SDA.
    """
    beta = math.radians(camera.half_angle_deg)
    r, R, mx = camera.near_m, camera.far_m, camera.mount_x_m
    pts = [(mx + r * math.cos(-beta), r * math.sin(-beta)),
           (mx + r * math.cos(beta), r * math.sin(beta))]
    step = 2 * beta / n_arc
    for j in range(n_arc + 1):
        phi = -beta + j * step
        pts.append((mx + R * math.cos(phi), R * math.sin(phi)))
        if j < n_arc:
            rr = R / math.cos(step / 2)
            pts.append((mx + rr * math.cos(phi + step / 2), rr * math.sin(phi + step / 2)))
    return np.array(pts)


@functools.lru_cache(maxsize=64)
def _reset_shape(camera: CameraConfig, horizon_m: float) -> np.ndarray:
    """3x3 body-frame matrix K >= u u^T for every u = [b_y, -b_x, 1], b in the SDA."""
    import cvxpy as cp  # heavy import, needed once per camera configuration

    b = _sda_hull_points(camera)
    U = np.column_stack([b[:, 1], -b[:, 0], np.ones(len(b))])
    K = cp.Variable((3, 3), PSD=True)
    cons = [cp.bmat([[K, u[:, None]], [u[None, :], np.ones((1, 1))]]) >> 0 for u in U]
    D = horizon_m
    # integral over d in [0, D] of the trace of the x-y block after a straight run of d metres
    # driven only by the reset heading error: tr(K_xy) + 2 d K_y,theta + d^2 K_theta,theta
    obj = D * (K[0, 0] + K[1, 1]) + D**2 * K[1, 2] + D**3 / 3 * K[2, 2]
    prob = cp.Problem(cp.Minimize(obj), cons)
    for solver in ("CLARABEL", "SCS"):
        try:
            prob.solve(solver=solver)
        except (cp.error.SolverError, ValueError):
            continue
        if K.value is not None:
            break
    if K.value is None:  # pragma: no cover - both conic solvers missing
        Kv = U.T @ U  # sum of outer products of the hull vertices dominates the hull
    else:
        Kv = (K.value + K.value.T) / 2
    # Solvers meet the constraints to ~1e-8; lift K until every vertex is exactly inside.
    worst = 0.0
    for u in U:
        worst = min(worst, np.linalg.eigvalsh(Kv - np.outer(u, u))[0])
    Kv = Kv + (1e-9 - worst) * np.eye(3)
    return Kv


def reset_covariance(robot: RobotConfig, noise: NoiseConfig, camera: CameraConfig, *,
                     theta: float = 0.0, horizon_m: float = 20.0) -> np.ndarray:
    """Covariance ``P_reset`` right after a landmark detection (the seed's ``g(N^c)``).

    Recipe (docs/model.md, "Reset covariance", which also gives the safety argument):

    1. ``[v, omega]``: the steady state of predict + encoder update
       (:func:`encoder_steady_state`, posterior), uncorrelated with the pose.
    2. Pose ``[x, y, theta]``: the posterior of one camera update from a diffuse pose prior.
       With the landmark at body-frame position ``b`` (relative to the reference point) this
       posterior is, in the body frame, exactly
       ``C(b) = blkdiag(N_xy, 0) + sigma_theta^2 u u^T`` with ``u = [b_y, -b_x, 1]``
       (the lever arm: heading noise moves the inferred position across the landmark ray).
       ``C(b)`` depends on where in the SDA the landmark lies, so the pose block is
       ``blkdiag(N_xy, 0) + sigma_theta^2 K`` with ``K >= u u^T`` in PSD order for every
       ``b`` in the SDA (the ellipsoid ``u^T K^-1 u <= 1`` contains the SDA's hull lifted to
       ``u_3 = 1``; the far arc is circumscribed by a polyline so this is exact, and ``K`` is
       lifted after the solve until every hull vertex satisfies it to 1e-9). Among all such
       ``K``, the one minimising the integral over a straight run of ``d`` in
       ``[0, horizon_m]`` of the trace of ``K``'s effect on the x-y covariance,
       ``tr K_xy + 2 d K_{y,theta} + d^2 K_{theta,theta}``, is found by a 3x3 SDP (cvxpy,
       Clarabel; solved once per camera configuration and cached).
    3. The body-frame pose block is rotated to heading ``theta``.

    Guarantee: for every landmark position in the SDA and every prior whose ``[v, omega]``
    marginal is at most the encoder steady-state prior (in PSD order), the real posterior
    of the encoder + camera update is ``<= P_reset`` in PSD order, hence also in ``f``. By
    monotonicity of the Riccati recursion every later covariance is then bounded by the
    one propagated from ``P_reset``.

    Parameters
    ----------
    robot, noise, camera : RobotConfig, NoiseConfig, CameraConfig
    theta : float, keyword-only
        Heading of the robot at the detection [rad].
    horizon_m : float, keyword-only
        Length of the straight run over which the reset's heading effect is weighed [m].
        Best near the distance dead reckoning takes to reach ``xi``: with the defaults
        (``xi = 0.3 m``, no RGB-D) the bound is reached after 17.2 m from this reset,
        against 17.5 m from the worst real detection (a landmark at the SDA's near corner)
        and 18.9 m from the best (far end of the axis); ``horizon_m = 10`` gives 16.3 m.

    Returns
    -------
    numpy.ndarray, shape (5, 5)
    """
    if not (math.isfinite(theta)):
        raise InputError(f"theta must be a finite angle in radians, got {theta!r}")
    if not (math.isfinite(horizon_m) and horizon_m > 0):
        raise InputError(f"horizon_m must be a positive length in metres, got {horizon_m!r}")
    K = _reset_shape(camera, float(horizon_m))
    var = camera_variances(camera)
    pose_b = var[2] * K
    pose_b[0, 0] += var[0]
    pose_b[1, 1] += var[1]
    c, s = math.cos(theta), math.sin(theta)
    T = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # body -> world
    P = np.zeros((5, 5))
    P[:3, :3] = T @ pose_b @ T.T
    P[3:, 3:] = encoder_steady_state(robot, noise)[1]
    return (P + P.T) / 2


def rotation_blocks(theta: np.ndarray) -> np.ndarray:
    """(K, 5, 5) transforms that rotate the x-y block of a state covariance by theta."""
    K = theta.shape[0]
    T = np.zeros((K, 5, 5))
    c, s = np.cos(theta), np.sin(theta)
    T[:, 0, 0] = c
    T[:, 0, 1] = -s
    T[:, 1, 0] = s
    T[:, 1, 1] = c
    T[:, 2, 2] = T[:, 3, 3] = T[:, 4, 4] = 1.0
    return T


@functools.lru_cache(maxsize=32)
def _reset_base(robot, noise, camera) -> np.ndarray:
    """P_reset at heading 0 for these (frozen, hashable) config sections, solved once: the
    verifier asks for it once per trajectory, and each solve is a discrete Riccati equation
    (about 40 ms)."""
    base = reset_covariance(robot, noise, camera, theta=0.0)
    base.setflags(write=False)
    return base


def reset_covariances(theta: np.ndarray, robot, noise, camera, *, base=None) -> np.ndarray:
    """P_reset at every heading in ``theta`` (K,), shape (K, 5, 5).

    The reset covariance of :func:`reset_covariance` is computed once
    at heading 0 (or taken from ``base``) and rotated: the camera measures in the robot
    frame, so a detection at heading theta gives the heading-0 posterior with its x-y
    block rotated by theta.
    """
    if base is None:
        base = _reset_base(robot, noise, camera)
    T = rotation_blocks(np.asarray(theta, dtype=float))
    return T @ base @ T.transpose(0, 2, 1)


def reference_step(lin: LinearisedTrajectory, P: np.ndarray, k: int) -> np.ndarray:
    """One plain-numpy EKF step to step ``k``: predict, then the stacked update in Joseph form.

    ``P = F[k] P F[k]^T + Q[k]``; with the rows ``H`` of step ``k`` (variances ``R``),
    ``P = (I - G H) P (I - G H)^T + G R G^T`` with the gain ``G = P H^T S^-1``. The
    reference of the compiled kernels (which apply the same rows one scalar at a time).
    """
    P = lin.F[k] @ P @ lin.F[k].T + lin.Q[k]
    a, b = lin.meas_ptr[k], lin.meas_ptr[k + 1]
    if b > a:
        H = lin.meas_h[a:b]
        R = np.diag(lin.meas_var[a:b])
        S = H @ P @ H.T + R
        G = np.linalg.solve(S, H @ P).T  # Kalman gain P H^T S^-1 (S symmetric)
        A = np.eye(5) - G @ H
        P = A @ P @ A.T + G @ R @ G.T
    return P


def propagate_reference(lin: LinearisedTrajectory, P0, start: int,
                        stop: int | None = None) -> np.ndarray:
    """Covariance sequence from ``P0`` at step ``start`` (plain numpy reference).

    ``P[start] = P0`` (no update at ``start``); for ``k = start+1 .. stop-1``: predict
    ``P = F[k] P F[k]^T + Q[k]``, then one stacked Kalman update with all rows of step ``k``
    in Joseph form ``P = (I - K H) P (I - K H)^T + K R K^T``. This is the semantics of
    docs/model.md, "Clause generation", for one start.

    Parameters
    ----------
    lin : LinearisedTrajectory
    P0 : array_like, shape (5, 5)
    start : int
        First step, ``0 <= start < K``.
    stop : int, optional
        One past the last step (default ``K``), ``start < stop <= K``.

    Returns
    -------
    numpy.ndarray, shape (stop - start, 5, 5)
        ``P`` at steps ``start .. stop-1``.
    """
    K = lin.n_steps
    P = np.asarray(P0, dtype=np.float64)
    if P.shape != (5, 5) or not np.all(np.isfinite(P)):
        raise InputError(f"P0 must be a finite (5, 5) matrix, got shape {P.shape}")
    stop = K if stop is None else stop
    if not (0 <= start < K):
        raise InputError(f"start must be in [0, {K}), got {start!r}")
    if not (start < stop <= K):
        raise InputError(f"stop must be in ({start}, {K}], got {stop!r}")
    out = np.empty((stop - start, 5, 5))
    out[0] = P
    for k in range(start + 1, stop):
        P = reference_step(lin, P, k)
        P = (P + P.T) / 2
        out[k - start] = P
    return out


def _start_diag(sigma_m: float, sigma_theta_rad: float, robot: RobotConfig,
                noise: NoiseConfig) -> np.ndarray:
    P = np.zeros((5, 5))
    P[0, 0] = P[1, 1] = float(sigma_m) ** 2
    P[2, 2] = float(sigma_theta_rad) ** 2
    P[3:, 3:] = encoder_steady_state(robot, noise)[1]
    return P


def given_start_covariance(sigma_m: float, sigma_theta_deg: float, robot: RobotConfig,
                           noise: NoiseConfig) -> np.ndarray:
    """P_0 of ``[trajectories] start = "given"``: the start pose known to a standard deviation.

    ``P_0 = diag(sigma_m^2, sigma_m^2, radians(sigma_theta_deg)^2)`` on ``[x, y, theta]``
    and the ``[v, omega]`` block of ``P_reset`` (the encoder steady state,
    :func:`lpopt.sensors.models.encoder_steady_state`, posterior), uncorrelated with the
    pose. The x-y block is isotropic, so it is the same at every heading.

    Parameters
    ----------
    sigma_m : float
        Standard deviation of the start position in x and in y [m], > 0.
    sigma_theta_deg : float
        Standard deviation of the start heading [deg], > 0.
    robot, noise : RobotConfig, NoiseConfig

    Returns
    -------
    numpy.ndarray, shape (5, 5)
    """
    for name, value in (("start_sigma_m", sigma_m), ("start_sigma_theta_deg", sigma_theta_deg)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not (math.isfinite(value) and value > 0):
            raise InputError(f"[trajectories] {name} must be a positive number, got {value!r}")
    return _start_diag(sigma_m, math.radians(sigma_theta_deg), robot, noise)


def diffuse_start_covariance(robot: RobotConfig, noise: NoiseConfig) -> np.ndarray:
    """A finite stand-in for an unknown pose (:data:`DIFFUSE_SIGMA_M`,
    :data:`DIFFUSE_SIGMA_THETA_RAD`), with the ``[v, omega]`` block of ``P_reset``; (5, 5)."""
    return _start_diag(DIFFUSE_SIGMA_M, DIFFUSE_SIGMA_THETA_RAD, robot, noise)


def measurement_update(P: np.ndarray, H: np.ndarray, var: np.ndarray) -> np.ndarray:
    """One stacked Kalman update in Joseph form, no prediction; (5, 5).

    Parameters
    ----------
    P : (5, 5) float
        Prior covariance.
    H : (M, 5) float
        Measurement rows (M = 0: ``P`` is returned unchanged).
    var : (M,) float
        Their noise variances (in the rows' units squared).
    """
    P = np.asarray(P, dtype=np.float64)
    H = np.asarray(H, dtype=np.float64).reshape(-1, 5)
    if H.shape[0] == 0:
        return P.copy()
    R = np.diag(np.asarray(var, dtype=np.float64))
    S = H @ P @ H.T + R
    G = np.linalg.solve(S, H @ P).T
    A = np.eye(5) - G @ H
    P = A @ P @ A.T + G @ R @ G.T
    return (P + P.T) / 2


def diffuse_posterior(vw: np.ndarray, H: np.ndarray, var: np.ndarray) -> np.ndarray | None:
    """Posterior of measurement rows from a diffuse pose prior, in information form; (5, 5).

    The prior has no information on ``[x, y, theta]`` and covariance ``vw`` (2, 2) on
    ``[v, omega]``, uncorrelated; the posterior is ``(Y_prior + H^T R^-1 H)^-1``. This is
    what ``P_reset`` bounds for one sighting (:func:`reset_covariance`, step 2).

    Parameters
    ----------
    vw : (2, 2) float
        Prior covariance of ``[v, omega]``.
    H : (M, 5) float and var : (M,) float
        Measurement rows and their noise variances.

    Returns
    -------
    numpy.ndarray of shape (5, 5), or None when the rows do not fix the pose (the
    information matrix is singular, e.g. no rows).
    """
    H = np.asarray(H, dtype=np.float64).reshape(-1, 5)
    Y = np.zeros((5, 5))
    Y[3:, 3:] = np.linalg.inv(np.asarray(vw, dtype=np.float64))
    Y += H.T @ (H / np.asarray(var, dtype=np.float64)[:, None])
    if H.shape[0] == 0 or np.linalg.matrix_rank(Y[:3, :3] - Y[:3, 3:] @ np.linalg.solve(
            Y[3:, 3:], Y[3:, :3])) < 3:
        return None
    P = np.linalg.inv(Y)
    return (P + P.T) / 2
