"""Motion and measurement models of the walker (the seed's Section II, typos fixed).

State ``p = [x, y, theta, v, omega]``: position of the rear-axle midpoint [m] in the world
frame, heading [rad], forward speed [m/s] and turn rate [rad/s]. Every function is
vectorised over leading axes where its docstring says so. Angles are radians everywhere in
this module; the configuration holds degrees and is converted here.

The EKF is linearised on the nominal trajectory (docs/model.md, "Covariance-only EKF"), so
only the Jacobians and noise covariances below enter the covariance recursion; the
measurement functions exist to define those Jacobians and to test them against finite
differences.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..config import CameraConfig, NoiseConfig, RgbdConfig, RobotConfig
from ..errors import InputError
from ..geometry.trajectories import unicycle_displacement

__all__ = [
    "motion_step",
    "motion_jacobian",
    "noise_input",
    "process_noise",
    "odometry_noise",
    "encoder_rows",
    "encoder_steady_state",
    "camera_measurement",
    "camera_jacobian",
    "camera_rows",
    "wall_measurement",
    "wall_jacobian",
    "wall_rows",
    "uncertainty_m",
]


def _states(states, name: str = "states") -> np.ndarray:
    arr = np.asarray(states, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != 5:
        raise InputError(f"{name} must have shape (..., 5) [x, y, theta, v, omega], "
                         f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got non-finite values")
    return arr


def _ts(ts_s) -> float:
    try:
        ts = float(ts_s)
    except (TypeError, ValueError):
        raise InputError(f"ts_s must be a positive number of seconds, got {ts_s!r}") from None
    if not (math.isfinite(ts) and ts > 0.0):
        raise InputError(f"ts_s must be a positive number of seconds, got {ts_s!r}")
    return ts


# --------------------------------------------------------------------------- prediction


def motion_step(states, ts_s) -> np.ndarray:
    """Noise-free unicycle step (the seed's eq. 1 with the sign of the y term fixed).

    ``x' = x + v cos(theta) ts - v sin(theta) omega ts^2/2``,
    ``y' = y + v sin(theta) ts + v cos(theta) omega ts^2/2``,
    ``theta' = theta + omega ts``, ``v' = v``, ``omega' = omega``.

    Parameters
    ----------
    states : array_like, shape (..., 5)
        States ``[x_m, y_m, theta_rad, v_mps, omega_radps]``.
    ts_s : float
        Sampling period [s].

    Returns
    -------
    numpy.ndarray, shape (..., 5)
        The predicted states.
    """
    p = _states(states)
    ts = _ts(ts_s)
    x, y, th, v, om = np.moveaxis(p, -1, 0)
    dx, dy = unicycle_displacement(th, v, om, ts)
    out = np.empty_like(p)
    out[..., 0] = x + dx
    out[..., 1] = y + dy
    out[..., 2] = th + om * ts
    out[..., 3] = v
    out[..., 4] = om
    return out


def motion_jacobian(states, ts_s) -> np.ndarray:
    """Jacobian ``F = d motion_step / d p`` evaluated at each state.

    Parameters
    ----------
    states : array_like, shape (..., 5)
    ts_s : float
        Sampling period [s].

    Returns
    -------
    numpy.ndarray, shape (..., 5, 5)
    """
    p = _states(states)
    ts = _ts(ts_s)
    th, v, om = p[..., 2], p[..., 3], p[..., 4]
    c, s = np.cos(th), np.sin(th)
    F = np.zeros(p.shape[:-1] + (5, 5))
    F[..., range(5), range(5)] = 1.0
    F[..., 0, 2] = -v * s * ts - v * c * om * ts**2 / 2
    F[..., 0, 3] = c * ts - s * om * ts**2 / 2
    F[..., 0, 4] = -v * s * ts**2 / 2
    F[..., 1, 2] = v * c * ts - v * s * om * ts**2 / 2
    F[..., 1, 3] = s * ts + c * om * ts**2 / 2
    F[..., 1, 4] = v * c * ts**2 / 2
    F[..., 2, 4] = ts
    return F


def noise_input(states, ts_s) -> np.ndarray:
    """Noise input matrix ``g(p)`` of the seed: accelerations ``[a, alpha]`` into the state.

    Parameters
    ----------
    states : array_like, shape (..., 5)
    ts_s : float
        Sampling period [s].

    Returns
    -------
    numpy.ndarray, shape (..., 5, 2)
    """
    p = _states(states)
    ts = _ts(ts_s)
    th = p[..., 2]
    G = np.zeros(p.shape[:-1] + (5, 2))
    G[..., 0, 0] = ts**2 / 2 * np.cos(th)
    G[..., 1, 0] = ts**2 / 2 * np.sin(th)
    G[..., 2, 1] = ts**2 / 2
    G[..., 3, 0] = ts
    G[..., 4, 1] = ts
    return G


def process_noise(states, ts_s, noise: NoiseConfig) -> np.ndarray:
    """Process noise covariance ``Q = G E G^T`` with ``E = diag(sigma_a^2, sigma_alpha^2)``.

    Parameters
    ----------
    states : array_like, shape (..., 5)
    ts_s : float
        Sampling period [s].
    noise : NoiseConfig
        ``sigma_a`` [m/s^2] and ``sigma_alpha`` [rad/s^2].

    Returns
    -------
    numpy.ndarray, shape (..., 5, 5)
    """
    G = noise_input(states, ts_s)
    e = np.array([noise.sigma_a**2, noise.sigma_alpha**2])
    return np.einsum("...ia,a,...ja->...ij", G, e, G)


def odometry_noise(states, ts_s, noise: NoiseConfig) -> np.ndarray:
    """Extra pose noise of the ``proportional`` odometry model (zero for ``seed``).

    Thrun's odometry motion model (Probabilistic Robotics, Sec. 5.4): each step of the
    nominal motion is a rotation ``r1``, a translation ``d`` and a rotation ``r2`` (here
    ``r1 = r2 = omega ts / 2``, ``d = v ts``), disturbed by independent noise of variances

    ``var r1 = a1 r1^2 + a2 d^2``, ``var d = a3 d^2 + a4 (r1^2 + r2^2)``,
    ``var r2 = a1 r2^2 + a2 d^2``,

    mapped into ``[x, y, theta]`` by the Jacobian of ``x' = x + d cos(theta + r1)``,
    ``y' = y + d sin(theta + r1)``, ``theta' = theta + r1 + r2``. The encoders do not see this
    noise (it stands for slip and unmodelled wheel geometry), so along-track error grows
    with the distance walked where walls fix only the lateral position: after ``D`` metres
    straight its std is ``sqrt(a3 D v ts)``.

    Parameters
    ----------
    states : array_like, shape (..., 5)
        The states the steps start from.
    ts_s : float
    noise : NoiseConfig

    Returns
    -------
    numpy.ndarray, shape (..., 5, 5)
        Non-zero only in the ``[x, y, theta]`` block.
    """
    p = _states(states)
    ts = _ts(ts_s)
    out = np.zeros(p.shape[:-1] + (5, 5))
    if noise.odometry == "seed":
        return out
    th, v, om = p[..., 2], p[..., 3], p[..., 4]
    r = om * ts / 2
    d = np.abs(v) * ts
    a1, a2, a3, a4 = (noise.odometry_alpha1, noise.odometry_alpha2, noise.odometry_alpha3,
                      noise.odometry_alpha4)
    m = np.stack([a1 * r**2 + a2 * d**2, a3 * d**2 + a4 * 2 * r**2, a1 * r**2 + a2 * d**2],
                 axis=-1)
    c, s = np.cos(th + r), np.sin(th + r)
    V = np.zeros(p.shape[:-1] + (3, 3))
    V[..., 0, 0], V[..., 0, 1] = -d * s, c
    V[..., 1, 0], V[..., 1, 1] = d * c, s
    V[..., 2, 0], V[..., 2, 2] = 1.0, 1.0
    out[..., :3, :3] = np.einsum("...ia,...a,...ja->...ij", V, m, V)
    return out


# --------------------------------------------------------------------------- encoders


def encoder_rows(robot: RobotConfig, noise: NoiseConfig) -> tuple[np.ndarray, np.ndarray]:
    """Encoder measurement rows (the seed's ``H_e``) and their noise variances.

    The encoders measure the wheel angle increments over one period,
    ``delta_r = (2 v + b omega) ts / d_r`` and ``delta_l = (2 v - b omega) ts / d_l``.

    Returns
    -------
    H_e : numpy.ndarray, shape (2, 5)
    var : numpy.ndarray, shape (2,)
        ``[sigma_r^2, sigma_l^2]`` [rad^2].
    """
    ts, b = robot.ts_s, robot.interaxle_m
    dr, dl = robot.wheel_diameter_right_m, robot.wheel_diameter_left_m
    H = np.zeros((2, 5))
    H[0, 3], H[0, 4] = 2 * ts / dr, b * ts / dr
    H[1, 3], H[1, 4] = 2 * ts / dl, -b * ts / dl
    var = np.array([noise.encoder_sigma_right_rad**2, noise.encoder_sigma_left_rad**2])
    return H, var


def encoder_steady_state(robot: RobotConfig, noise: NoiseConfig) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state covariance of ``[v, omega]`` under predict + encoder update.

    The ``[v, omega]`` block evolves on its own (``F`` is the identity on it and only the
    encoders observe it), so its steady state is the solution of a 2x2 discrete algebraic
    Riccati equation with ``Q_vw = ts^2 E`` and the encoder rows.

    Returns
    -------
    prior : numpy.ndarray, shape (2, 2)
        Steady-state covariance after the prediction, before the encoder update.
    posterior : numpy.ndarray, shape (2, 2)
        Steady-state covariance after the encoder update.
    """
    H, var = encoder_rows(robot, noise)
    Hv = H[:, 3:]
    q = robot.ts_s**2 * np.diag([noise.sigma_a**2, noise.sigma_alpha**2])
    prior = scipy.linalg.solve_discrete_are(np.eye(2), Hv.T, q, np.diag(var))
    prior = (prior + prior.T) / 2
    S = Hv @ prior @ Hv.T + np.diag(var)
    post = prior - prior @ Hv.T @ np.linalg.solve(S, Hv @ prior)
    return prior, (post + post.T) / 2


# --------------------------------------------------------------------------- floor camera


def _rot_world_to_body(th):
    """The seed's ``R(theta) = [[cos, sin], [-sin, cos]]`` (world -> body), shape (..., 2, 2)."""
    c, s = np.cos(th), np.sin(th)
    return np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)


def _landmarks(landmark) -> np.ndarray:
    arr = np.asarray(landmark, dtype=np.float64)
    if arr.ndim < 1 or arr.shape[-1] != 3 or not np.all(np.isfinite(arr)):
        raise InputError(f"landmark must be finite with shape (..., 3) [x_m, y_m, theta_rad], "
                         f"got shape {arr.shape}")
    return arr


def camera_measurement(state, landmark, camera: CameraConfig) -> np.ndarray:
    """Relative pose of a floor landmark in the camera frame (the seed's eq. 3).

    ``z = [R(theta) (q - p_xy) - [x_c, 0], theta - theta_q]`` with the camera at
    ``x_c = camera.mount_x_m`` ahead of the reference point on the robot axis and not
    rotated (``y_c = theta_c = 0``); ``R(theta)`` rotates world vectors into the body frame.

    Parameters
    ----------
    state : array_like, shape (..., 5)
    landmark : array_like, shape (..., 3)
        ``[x_m, y_m, theta_rad]`` of the landmark in the world frame.
    camera : CameraConfig

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``[x_m, y_m, theta_rad]`` measured (the heading is not wrapped).
    """
    p = _states(state, "state")
    q = _landmarks(landmark)
    R = _rot_world_to_body(p[..., 2])
    d = q[..., :2] - p[..., :2]
    xy = np.einsum("...ij,...j->...i", R, d)
    xy[..., 0] -= camera.mount_x_m
    return np.concatenate([xy, (p[..., 2] - q[..., 2])[..., None]], -1)


def camera_jacobian(state, landmark, camera: CameraConfig) -> np.ndarray:
    """Jacobian of :func:`camera_measurement` with respect to the state.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 5)
        Columns ``v`` and ``omega`` are zero.
    """
    p = _states(state, "state")
    q = _landmarks(landmark)
    th = p[..., 2]
    c, s = np.cos(th), np.sin(th)
    dx, dy = q[..., 0] - p[..., 0], q[..., 1] - p[..., 1]
    H = np.zeros(np.broadcast_shapes(p.shape[:-1], q.shape[:-1]) + (3, 5))
    H[..., 0, 0], H[..., 0, 1] = -c, -s
    H[..., 1, 0], H[..., 1, 1] = s, -c
    # d R(theta)/d theta = [[-s, c], [-c, -s]]
    H[..., 0, 2] = -s * dx + c * dy
    H[..., 1, 2] = -c * dx - s * dy
    H[..., 2, 2] = 1.0
    return H


def camera_variances(camera: CameraConfig) -> np.ndarray:
    return np.array([camera.sigma_x_m**2, camera.sigma_y_m**2,
                     math.radians(camera.sigma_theta_deg) ** 2])


def camera_rows(state, landmark, camera: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """Camera measurement rows and noise variances for one detection.

    Returns
    -------
    H : numpy.ndarray, shape (..., 3, 5)
    var : numpy.ndarray, shape (3,)
        ``[sigma_x^2 (m^2), sigma_y^2 (m^2), sigma_theta^2 (rad^2)]``.
    """
    return camera_jacobian(state, landmark, camera), camera_variances(camera)


# --------------------------------------------------------------------------- RGB-D walls


def _walls(wall, name: str = "wall") -> np.ndarray:
    arr = np.asarray(wall, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (2, 2) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite with shape (..., 2, 2) (two endpoints in "
                         f"metres), got shape {arr.shape}")
    length = np.hypot(*(arr[..., 1, :] - arr[..., 0, :]).T)
    if np.any(length <= 0):
        raise InputError(f"{name} must have two distinct endpoints, got a zero-length wall")
    return arr


def _wall_geometry(p, w, mount_x):
    """Sensor position, unit wall normal n0 and signed distance n0 . (s - a)."""
    th = p[..., 2]
    c, s = np.cos(th), np.sin(th)
    sx, sy = p[..., 0] + mount_x * c, p[..., 1] + mount_x * s
    t = w[..., 1, :] - w[..., 0, :]
    t = t / np.linalg.norm(t, axis=-1, keepdims=True)
    n0x, n0y = -t[..., 1], t[..., 0]
    d = n0x * (sx - w[..., 0, 0]) + n0y * (sy - w[..., 0, 1])
    # sign(0) = +1 so that a sensor on the line still has a defined normal
    sgn = np.where(d < 0, -1.0, 1.0)
    return c, s, n0x, n0y, d, sgn


def wall_measurement(state, wall, rgbd: RgbdConfig) -> np.ndarray:
    """Distance and angle of a wall's line seen by the RGB-D sensor.

    ``rho`` is the perpendicular distance [m] from the sensor (``rgbd.mount_x_m`` ahead of the
    reference point on the robot axis, looking forward) to the wall's infinite line.
    ``alpha`` [rad] is the direction of the line's normal that points from the sensor to the
    line, relative to the sensor axis, wrapped to ``(-pi, pi]``; the wall's own direction is
    ``alpha - pi/2`` (the wall taken so that the sensor lies on its right).

    Why the normal rather than the direction modulo pi: a wall is an undirected line, and its
    direction modulo pi jumps by pi when the wall faces the sensor squarely, the most common
    view at a corridor end. Every wall the sensor can see has a visible point within the
    half-aperture ``beta < 90 deg`` of the axis and at a positive distance along the normal,
    so ``|alpha| < 90 deg + beta < 180 deg``: the normal angle never meets the wrap for a
    visible wall and is continuous (and ``d alpha / d theta = -1``) on the whole visible set.

    Parameters
    ----------
    state : array_like, shape (..., 5)
    wall : array_like, shape (..., 2, 2)
        Endpoints ``[[xa, ya], [xb, yb]]`` [m], world frame.
    rgbd : RgbdConfig

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        ``[rho_m, alpha_rad]``.
    """
    p = _states(state, "state")
    w = _walls(wall)
    c, s, n0x, n0y, d, sgn = _wall_geometry(p, w, rgbd.mount_x_m)
    nx, ny = -sgn * n0x, -sgn * n0y
    alpha = np.arctan2(ny, nx) - p[..., 2]
    alpha = np.pi - np.mod(np.pi - alpha, 2 * np.pi)  # wrap to (-pi, pi]
    return np.stack([np.abs(d), alpha], -1)


def wall_jacobian(state, wall, rgbd: RgbdConfig) -> np.ndarray:
    """Analytic Jacobian of :func:`wall_measurement` with respect to the state.

    ``d rho / d(x, y) = sgn n0``, ``d rho / d theta = sgn n0 . x_r (-sin, cos)``,
    ``d alpha / d theta = -1``, with ``n0`` the unit normal of the wall and ``sgn`` the side of
    the line the sensor is on.

    Returns
    -------
    numpy.ndarray, shape (..., 2, 5)
    """
    p = _states(state, "state")
    w = _walls(wall)
    mx = rgbd.mount_x_m
    c, s, n0x, n0y, d, sgn = _wall_geometry(p, w, mx)
    H = np.zeros(np.broadcast_shapes(p.shape[:-1], w.shape[:-2]) + (2, 5))
    H[..., 0, 0] = sgn * n0x
    H[..., 0, 1] = sgn * n0y
    H[..., 0, 2] = sgn * mx * (-n0x * s + n0y * c)
    H[..., 1, 2] = -1.0
    return H


def _wall_var(rgbd: RgbdConfig) -> np.ndarray:
    return np.array([rgbd.sigma_rho_m**2, math.radians(rgbd.sigma_angle_deg) ** 2])


def wall_rows(state, wall, rgbd: RgbdConfig) -> tuple[np.ndarray, np.ndarray]:
    """Wall measurement rows and noise variances.

    Returns
    -------
    H : numpy.ndarray, shape (..., 2, 5)
    var : numpy.ndarray, shape (2,)
        ``[sigma_rho^2 (m^2), sigma_alpha^2 (rad^2)]``.
    """
    return wall_jacobian(state, wall, rgbd), _wall_var(rgbd)


# --------------------------------------------------------------------------- metric


def uncertainty_m(P) -> np.ndarray:
    """The seed's eq. 5: ``f(P) = sqrt(largest eigenvalue of the x-y block of P)``.

    Closed form for the symmetric 2x2 block, vectorised.

    Parameters
    ----------
    P : array_like, shape (..., 5, 5) (or (..., n, n) with n >= 2)
        Covariances; only ``P[..., :2, :2]`` is read.

    Returns
    -------
    numpy.ndarray, shape (...)
        ``f(P)`` [m].
    """
    P = np.asarray(P, dtype=np.float64)
    if P.ndim < 2 or P.shape[-1] < 2 or P.shape[-2] < 2:
        raise InputError(f"P must have shape (..., 5, 5), got shape {P.shape}")
    a, c = P[..., 0, 0], P[..., 1, 1]
    b = (P[..., 0, 1] + P[..., 1, 0]) / 2
    lam = (a + c) / 2 + np.hypot((a - c) / 2, b)
    return np.sqrt(np.maximum(lam, 0.0))
