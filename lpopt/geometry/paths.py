"""The trajectory type, the discrete unicycle it follows, and the checks every path passes.

Every :class:`Trajectory` is sampled every ``ts_s`` and is kinematically consistent with the
discrete unicycle of docs/model.md, "State and motion": the clause generator linearises on it::

    x_{k+1}     = x_k + v_k cos(theta_k) ts - v_k sin(theta_k) omega_k ts^2 / 2
    y_{k+1}     = y_k + v_k sin(theta_k) ts + v_k cos(theta_k) omega_k ts^2 / 2
    theta_{k+1} = theta_k + omega_k ts

Generated trajectories satisfy these equations to rounding error (positions are obtained by
integrating them); :func:`kinematic_residual` measures the mismatch of any trajectory and
:func:`check_in_free_space` refuses one that leaves the free space of a plan.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import shapely

from ..errors import InputError
from .floorplan import FloorPlan

__all__ = ["Trajectory", "unicycle_displacement", "kinematic_residual", "first_bad_step",
           "check_in_free_space", "FREE_SPACE_TOL_M", "check_positive", "integrate",
           "placed_on"]


def _ro(a, shape_tail, what, name):
    a = np.array(a, dtype=float)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        raise InputError(f"trajectory {name!r}: {what} must have shape (K{''.join(', ' + str(s) for s in shape_tail)}), "
                         f"got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"trajectory {name!r}: {what} must be finite")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Nominal states of one walker path, sampled every ``ts_s``.

    Attributes
    ----------
    xy : np.ndarray, shape (K, 2)
        Rear-axle midpoint positions [m].
    theta : np.ndarray, shape (K,)
        Headings [rad] (continuous, not wrapped).
    v : np.ndarray, shape (K,)
        Forward speed applied from sample k to k+1 [m/s].
    omega : np.ndarray, shape (K,)
        Turn rate applied from sample k to k+1 [rad/s].
    ts_s : float
        Sampling period [s].
    name : str
    start_room, end_room : int
        Room indices in the plan the trajectory was made for, -1 when unknown/outside.
    weight : float
        Importance of the trajectory (> 0; core paths above optional ones), summed into the
        weight of the clauses it emits for the budget mode (docs/model.md, "Your own
        inputs"). Default 1.
    """

    xy: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    ts_s: float
    name: str = "trajectory"
    start_room: int = -1
    end_room: int = -1
    weight: float = 1.0

    def __post_init__(self) -> None:
        name = self.name
        object.__setattr__(self, "xy", _ro(self.xy, (2,), "xy", name))
        k = len(self.xy)
        for field_name in ("theta", "v", "omega"):
            arr = _ro(getattr(self, field_name), (), field_name, name)
            if len(arr) != k:
                raise InputError(f"trajectory {name!r}: {field_name} must have {k} samples like "
                                 f"xy, got {len(arr)}")
            object.__setattr__(self, field_name, arr)
        if k < 1:
            raise InputError(f"trajectory {name!r} must have at least one sample, got 0")
        ts = self.ts_s
        if isinstance(ts, bool) or not isinstance(ts, (int, float)) or not math.isfinite(ts) \
                or ts <= 0:
            raise InputError(f"trajectory {name!r}: ts_s must be a number > 0, got {ts!r}")
        object.__setattr__(self, "ts_s", float(ts))
        object.__setattr__(self, "start_room", int(self.start_room))
        object.__setattr__(self, "end_room", int(self.end_room))
        w = self.weight
        if isinstance(w, bool) or not isinstance(w, (int, float, np.number)) \
                or not math.isfinite(w) or w <= 0:
            raise InputError(f"trajectory {name!r}: weight must be a finite number > 0, "
                             f"got {w!r}")
        object.__setattr__(self, "weight", float(w))

    @classmethod
    def from_samples(cls, samples, ts_s: float, name: str, *, plan: FloorPlan | None = None,
                     **fields) -> "Trajectory":
        """The trajectory of unicycle samples ``(xy, theta, v, omega)``; with ``plan``, its
        start and end rooms are those of its first and last sample."""
        xy, theta, v, omega = samples
        if plan is not None:
            ends = plan.room_of(xy[[0, -1]])
            fields.update(start_room=int(ends[0]), end_room=int(ends[1]))
        return cls(xy=xy, theta=theta, v=v, omega=omega, ts_s=ts_s, name=name, **fields)

    @property
    def n_steps(self) -> int:
        """Number of samples K."""
        return len(self.xy)

    @property
    def poses(self) -> np.ndarray:
        """``(x, y, theta)`` per sample, shape (K, 3) [m, m, rad]."""
        return np.column_stack([self.xy, self.theta])

    @property
    def length_m(self) -> float:
        """Polyline length [m]."""
        return float(np.linalg.norm(np.diff(self.xy, axis=0), axis=1).sum())


def unicycle_displacement(theta, v, omega, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """One step of the discrete unicycle (module docstring): the position change (dx, dy) [m].

    The one definition of the motion model's position update; the sensor model's
    :func:`lpopt.sensors.models.motion_step` and every generated trajectory use it.
    Vectorised: ``theta`` [rad], ``v`` [m/s], ``omega`` [rad/s] broadcast together.

    >>> [round(float(d), 6) for d in unicycle_displacement(0.0, 1.0, 0.0, 0.1)]
    [0.1, 0.0]
    """
    c, s = np.cos(theta), np.sin(theta)
    vt, half = np.multiply(v, ts), np.multiply(omega, ts) / 2
    return vt * (c - s * half), vt * (s + c * half)


def integrate(x0: np.ndarray, theta: np.ndarray, v: np.ndarray, omega: np.ndarray,
              ts: float) -> np.ndarray:
    """Positions from the discrete unicycle (module docstring), vectorised over steps."""
    dx, dy = unicycle_displacement(theta[:-1], v[:-1], omega[:-1], ts)
    xy = np.empty((len(theta), 2))
    xy[0] = x0
    xy[1:, 0] = x0[0] + np.cumsum(dx)
    xy[1:, 1] = x0[1] + np.cumsum(dy)
    return xy


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _one_step_errors(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Per step, the mismatch of a one-step prediction from each true sample (not an
    open-loop integration) with the next sample: (position [m], heading [rad])."""
    pred = integrate(traj.xy[0], traj.theta, traj.v, traj.omega, traj.ts_s)
    step = pred[1:] - pred[:-1]
    pos = np.linalg.norm(traj.xy[:-1] + step - traj.xy[1:], axis=1)
    head = np.abs(_wrap(traj.theta[:-1] + traj.omega[:-1] * traj.ts_s - traj.theta[1:]))
    return pos, head


def kinematic_residual(traj: Trajectory) -> tuple[float, float]:
    """Largest one-step mismatch with the discrete unicycle: (position [m], heading [rad])."""
    if traj.n_steps < 2:
        return 0.0, 0.0
    pos, head = _one_step_errors(traj)
    return float(pos.max(initial=0.0)), float(head.max(initial=0.0))


def first_bad_step(traj: Trajectory, tol_m: float, tol_rad: float) -> int:
    """The first step whose one-step mismatch with the unicycle exceeds ``tol_m`` [m] or
    ``tol_rad`` [rad] (:func:`kinematic_residual` says whether there is one)."""
    pos, head = _one_step_errors(traj)
    return int(np.flatnonzero((pos > tol_m) | (head > tol_rad))[0])


def check_positive(name: str, value, *, allow_zero: bool = False) -> float:
    """``value`` as a float when it is a finite number > 0 (``allow_zero``: >= 0), else an
    InputError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0 or (value == 0 and not allow_zero):
        raise InputError(f"{name} must be a finite number {'>= 0' if allow_zero else '> 0'}, "
                         f"got {value!r}")
    return float(value)


#: Largest distance a trajectory may stray outside the free space (rounding of CSV files) [m].
FREE_SPACE_TOL_M = 1e-3


def check_in_free_space(plan: FloorPlan, trajs: Sequence[Trajectory], *,
                        tol_m: float = FREE_SPACE_TOL_M, where: str = "") -> None:
    """Refuse trajectories that leave the free space of ``plan``.

    Rule: every sample and every straight segment between consecutive samples must lie in
    the free space grown by ``tol_m`` (shapely ``covers``; the boundary counts as inside).
    Checking segments, not only samples, also catches a path that steps across a wall
    thinner than a sample spacing.

    Parameters
    ----------
    plan : FloorPlan
    trajs : sequence of Trajectory
    tol_m : float
        Tolerance [m], >= 0.
    where : str
        Prefix of the error message (e.g. the CSV file).

    Raises
    ------
    InputError
        One line naming the first offending trajectory (index and name), its step and the
        first point outside the free space [m].
    """

    tol_m = check_positive("tol_m", tol_m, allow_zero=True)
    if not trajs:
        return
    region = plan.free.buffer(tol_m, join_style="mitre") if tol_m > 0 else plan.free
    shapely.prepare(region)
    geoms = [shapely.linestrings(t.xy) if t.n_steps >= 2 else shapely.points(t.xy[0])
             for t in trajs]
    ok = shapely.covers(region, geoms)
    if ok.all():
        return
    i = int(np.flatnonzero(~ok)[0])
    t = trajs[i]
    label = f"{where}{': ' if where else ''}trajectory {i} ({t.name!r})"
    inside = shapely.intersects_xy(region, t.xy[:, 0], t.xy[:, 1])
    k_out = int(np.flatnonzero(~inside)[0]) if not inside.all() else t.n_steps
    if k_out > 1:
        segs = shapely.linestrings(np.stack([t.xy[:k_out - 1], t.xy[1:k_out]], axis=1))
        seg_ok = shapely.covers(region, segs)
        if not seg_ok.all():
            k = int(np.flatnonzero(~seg_ok)[0])
            outside = shapely.difference(segs[k], region)
            pts = shapely.get_coordinates(outside)
            start = t.xy[k]
            p = pts[np.argmin(np.linalg.norm(pts - start, axis=1))] if len(pts) else start
            raise InputError(f"{label} leaves the free space of {plan.name!r} between step {k} "
                             f"and {k + 1} at ({p[0]:.3f}, {p[1]:.3f}) m (it crosses a wall; "
                             f"samples and the segments between them must stay within "
                             f"{tol_m:g} m of the free space)")
    x, y = t.xy[k_out]
    raise InputError(f"{label} step {k_out} at ({x:.3f}, {y:.3f}) m is outside the free space "
                     f"of {plan.name!r} (allowed: {tol_m:g} m outside)")


def placed_on(plan: FloorPlan | None, trajs: Sequence[Trajectory],
              where: str) -> tuple[Trajectory, ...]:
    """``trajs`` checked to stay in the free space of ``plan`` (:func:`check_in_free_space`,
    ``where`` prefixing the message) and with their start and end rooms set; unchanged
    without a plan."""
    if plan is None:
        return tuple(trajs)
    check_in_free_space(plan, trajs, where=where)
    rooms = [plan.room_of(t.xy[[0, -1]]) for t in trajs]
    return tuple(dataclasses.replace(t, start_room=int(r[0]), end_room=int(r[1]))
                 for t, r in zip(trajs, rooms))

