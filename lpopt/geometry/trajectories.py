"""Nominal walker trajectories: straight corridor paths, room-to-room paths, CSV files.

Every :class:`Trajectory` is sampled every ``ts_s`` and is kinematically consistent with the
discrete unicycle of docs/model.md, "State and motion": the clause generator linearises on it::

    x_{k+1}     = x_k + v_k cos(theta_k) ts - v_k sin(theta_k) omega_k ts^2 / 2
    y_{k+1}     = y_k + v_k sin(theta_k) ts + v_k cos(theta_k) omega_k ts^2 / 2
    theta_{k+1} = theta_k + omega_k ts

Generated trajectories satisfy these equations to rounding error (positions are obtained by
integrating them); :func:`kinematic_residual` measures the mismatch of any trajectory.

CSV columns (one row per sample, rows of a trajectory consecutive, steps 0..K-1)::

    trajectory, step, x_m, y_m, theta_rad, v_mps, omega_radps

``trajectory`` is the trajectory name; ``omega_radps`` of row k is the turn rate applied from
sample k to k+1 (the last row's value is unused).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import logging
import math
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import shapely
from scipy import sparse
from scipy.ndimage import gaussian_filter1d
from scipy.sparse import csgraph

from .._io import atomic_open
from ..checks import check_memory
from .._lazy import njit
from ..errors import InputError
from .floorplan import FloorPlan
from .portals import PortalPlanner

__all__ = ["Trajectory", "unicycle_displacement", "kinematic_residual", "straight_trajectories", "room_trajectories",
           "route_trajectories", "check_sampling", "SAMPLING_MODES",
           "room_reachability", "check_in_free_space", "LaneGraph", "lane_trajectories",
           "save_trajectories_csv", "load_trajectories_csv", "CSV_COLUMNS",
           "waypoint_trajectories", "WAYPOINT_COLUMNS"]

log = logging.getLogger(__name__)

CSV_COLUMNS = ("trajectory", "step", "x_m", "y_m", "theta_rad", "v_mps", "omega_radps")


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


def _integrate(x0: np.ndarray, theta: np.ndarray, v: np.ndarray, omega: np.ndarray,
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


def kinematic_residual(traj: Trajectory) -> tuple[float, float]:
    """Largest one-step mismatch with the discrete unicycle: (position [m], heading [rad])."""
    if traj.n_steps < 2:
        return 0.0, 0.0
    pred = _integrate(traj.xy[0], traj.theta, traj.v, traj.omega, traj.ts_s)
    # one-step prediction from each true sample, not an open-loop integration
    step = pred[1:] - pred[:-1]
    pos = np.linalg.norm(traj.xy[:-1] + step - traj.xy[1:], axis=1)
    head = np.abs(_wrap(traj.theta[:-1] + traj.omega[:-1] * traj.ts_s - traj.theta[1:]))
    return float(pos.max(initial=0.0)), float(head.max(initial=0.0))


def _check_pos(name: str, value, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0 or (value == 0 and not allow_zero):
        raise InputError(f"{name} must be a finite number {'>= 0' if allow_zero else '> 0'}, "
                         f"got {value!r}")
    return float(value)


#: Values of ``sampling`` (``[trajectories] sampling``): the generator's own design, or
#: independent draws from its marginal distribution.
SAMPLING_MODES = ("default", "iid")


def check_sampling(sampling) -> str:
    """``sampling`` checked: ``"default"`` or ``"iid"``.

    ``"default"`` is each generator's own design (evenly spread offsets, a shared pool of
    start cells, every lane route once before any repeats). ``"iid"`` makes every path an
    independent draw from the generator's marginal distribution, so that N paths are N
    independent, identically distributed samples (what a binomial confidence bound on the
    fraction of covered paths assumes); docs/model.md, "Sampling".

    Raises
    ------
    InputError
        Any other value, naming it.
    """
    if sampling not in SAMPLING_MODES:
        raise InputError(f"sampling must be one of {list(SAMPLING_MODES)}, got {sampling!r}")
    return str(sampling)


def _repeat_warning(n_paths: int, n_routes: int, what: str) -> None:
    """Warn that ``n_paths`` trajectories repeat ``n_routes`` distinct routes exactly."""
    if n_routes and n_paths > n_routes:
        log.warning("%s: %d paths from %d routes (each walked %.3g times on average); "
                    "identical paths give identical clauses", what, n_paths, n_routes,
                    n_paths / n_routes)


def straight_trajectories(plan_or_dims, *, count: int = 100, speed_mps: float = 0.6,
                          ts_s: float = 0.1, margin_m: float = 0.3, seed=0,
                          sampling: str = "default") -> tuple[Trajectory, ...]:
    """The paper's straight corridor paths: ``count / 2`` lateral offsets, both directions.

    Parameters
    ----------
    plan_or_dims : FloorPlan or (length_m, width_m)
        The corridor; for a plan its bounding box is used (x along the corridor).
    count : int
        Number of trajectories: an even integer >= 2 (``sampling = "iid"``: any integer
        >= 1).
    speed_mps, ts_s : float
        Nominal speed [m/s] and sampling period [s].
    margin_m : float
        Lateral offsets run evenly from ``margin_m`` to ``width - margin_m`` (both included);
        paths start and end ``margin_m`` from the end walls [m].
    seed : int, np.random.Generator or None
        Seed of the ``"iid"`` draws (unused by ``"default"``, which is deterministic).
    sampling : {"default", "iid"}
        ``"default"``: the even, deterministic design above. ``"iid"``: every path an
        independent draw, eastbound or westbound with probability 1/2 each and its lateral
        offset uniform on ``[margin_m, width - margin_m]`` [m] (:func:`check_sampling`).

    Returns
    -------
    tuple of Trajectory
        Default: first the eastbound paths (theta = 0) by increasing offset, then the
        westbound ones (theta = pi), named ``straight-e-00``...; iid: in draw order, named
        ``straight-0000-e``... Each has ``floor((length - 2 margin) / (speed ts)) + 1``
        samples.
    """
    sampling = check_sampling(sampling)
    if sampling == "iid":
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise InputError(f"straight trajectories: count must be an integer >= 1 with "
                             f"sampling = 'iid', got {count!r}")
    elif isinstance(count, bool) or not isinstance(count, int) or count < 2 or count % 2:
        raise InputError(f"straight trajectories: count must be an even integer >= 2, got {count!r}")
    speed_mps = _check_pos("speed_mps", speed_mps)
    ts_s = _check_pos("ts_s", ts_s)
    margin_m = _check_pos("margin_m", margin_m, allow_zero=True)
    plan = None
    if isinstance(plan_or_dims, FloorPlan):
        plan = plan_or_dims
        x0, y0, x1, y1 = plan.bounds
    else:
        try:
            length_m, width_m = (float(v) for v in plan_or_dims)
        except (TypeError, ValueError):
            raise InputError(f"plan_or_dims must be a FloorPlan or (length_m, width_m), "
                             f"got {plan_or_dims!r}") from None
        x0, y0, x1, y1 = 0.0, 0.0, _check_pos("length_m", length_m), _check_pos("width_m", width_m)
    if x1 - x0 <= 2 * margin_m or y1 - y0 < 2 * margin_m:
        raise InputError(f"straight trajectories: margin_m={margin_m} leaves no room in a "
                         f"{x1 - x0:g} m x {y1 - y0:g} m corridor")
    step = speed_mps * ts_s
    k = int(math.floor((x1 - x0 - 2 * margin_m) / step + 1e-9)) + 1
    along = np.arange(k) * step
    if sampling == "iid":
        rng = np.random.default_rng(seed)
        east = rng.random(count) < 0.5
        offsets = rng.uniform(y0 + margin_m, y1 - margin_m, count)
        out = []
        for j, (e, y) in enumerate(zip(east.tolist(), offsets.tolist())):
            xs = x0 + margin_m + along if e else x1 - margin_m - along
            xy = np.column_stack([xs, np.full(k, y)])
            rooms = plan.room_of(xy[[0, -1]]) if plan is not None else (-1, -1)
            out.append(Trajectory(xy=xy, theta=np.full(k, 0.0 if e else math.pi),
                                  v=np.full(k, speed_mps), omega=np.zeros(k), ts_s=ts_s,
                                  name=f"straight-{j:04d}-{'e' if e else 'w'}",
                                  start_room=int(rooms[0]), end_room=int(rooms[1])))
        return tuple(out)
    n_off = count // 2
    offsets = np.linspace(y0 + margin_m, y1 - margin_m, n_off) if n_off > 1 \
        else np.array([(y0 + y1) / 2])
    out = []
    for direction, theta, xs in (("e", 0.0, x0 + margin_m + along),
                                 ("w", math.pi, x1 - margin_m - along)):
        for j, y in enumerate(offsets):
            xy = np.column_stack([xs, np.full(k, y)])
            rooms = plan.room_of(xy[[0, -1]]) if plan is not None else (-1, -1)
            out.append(Trajectory(xy=xy, theta=np.full(k, theta), v=np.full(k, speed_mps),
                                  omega=np.zeros(k), ts_s=ts_s, name=f"straight-{direction}-{j:02d}",
                                  start_room=int(rooms[0]), end_room=int(rooms[1])))
    return tuple(out)


# -- room-to-room trajectories ----------------------------------------------------------------


@njit(cache=True, inline="always")
def _lower_bound(xy, land, v, tx, ty, h_scale, land_t):
    # max of the straight-line bound and the landmark (triangle inequality) bounds
    h = h_scale * np.hypot(xy[v, 0] - tx, xy[v, 1] - ty)
    for m in range(land.shape[1]):
        d = land[v, m] - land_t[m]
        if d < 0.0:
            d = -d
        if d > h:
            h = d
    return h


@njit(cache=True)
def _astar(indptr, indices, weights, xy, h_scale, land, source, target, g, pred):
    """Nodes of a shortest path source -> target (A*), or an empty array when there is none.

    The heuristic is the larger of ``h_scale * |xy[v] - xy[target]|`` (consistent when every
    edge weighs at least ``h_scale`` times its length) and ``|land[v, m] - land[target, m]|``
    for every landmark m (``land[:, m]``: distances from landmark m; the triangle inequality
    of an undirected graph, Goldberg and Harrelson's ALT). Both are consistent, so the first
    time the target is popped its distance is final. A node whose distance still improves after it was expanded (possible only through
    rounding) is expanded again. ``g`` (inf) and ``pred`` (-1) are scratch arrays of one per
    node, returned to those values before returning; returns (path nodes, nodes expanded).
    """
    tx, ty = xy[target, 0], xy[target, 1]
    land_t = land[target].copy()
    cap = 4096
    keys = np.empty(cap)  # binary min-heap on (key, node), ties to the lower node
    heap = np.empty(cap, np.int64)
    touched = np.empty(cap, np.int64)
    g[source] = 0.0
    touched[0] = source
    n_touched = 1
    keys[0] = _lower_bound(xy, land, source, tx, ty, h_scale, land_t)
    heap[0] = source
    size = 1
    found = False
    expanded = 0
    while size > 0:
        f, u = keys[0], heap[0]
        size -= 1
        keys[0], heap[0] = keys[size], heap[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            r = c + 1
            if r < size and (keys[r] < keys[c] or (keys[r] == keys[c] and heap[r] < heap[c])):
                c = r
            if keys[c] < keys[i] or (keys[c] == keys[i] and heap[c] < heap[i]):
                keys[i], keys[c] = keys[c], keys[i]
                heap[i], heap[c] = heap[c], heap[i]
                i = c
            else:
                break
        gu = g[u]
        if f > gu + _lower_bound(xy, land, u, tx, ty, h_scale, land_t):
            continue  # stale entry: u was pushed again with a smaller distance
        if u == target:
            found = True
            break
        expanded += 1
        for p in range(indptr[u], indptr[u + 1]):
            v = indices[p]
            gv = gu + weights[p]
            if gv < g[v]:
                if g[v] == np.inf:
                    if n_touched == touched.shape[0]:
                        t2 = np.empty(2 * n_touched, np.int64)
                        t2[:n_touched] = touched
                        touched = t2
                    touched[n_touched] = v
                    n_touched += 1
                g[v] = gv
                pred[v] = u
                if size == keys.shape[0]:
                    k2 = np.empty(2 * size)
                    h2 = np.empty(2 * size, np.int64)
                    k2[:size] = keys
                    h2[:size] = heap
                    keys, heap = k2, h2
                key = gv + _lower_bound(xy, land, v, tx, ty, h_scale, land_t)
                i = size
                keys[i] = key
                heap[i] = v
                size += 1
                while i > 0:
                    q = (i - 1) // 2
                    if keys[i] < keys[q] or (keys[i] == keys[q] and heap[i] < heap[q]):
                        keys[i], keys[q] = keys[q], keys[i]
                        heap[i], heap[q] = heap[q], heap[i]
                        i = q
                    else:
                        break
    n = 0
    if found:
        node = target
        n = 1
        while node != source:
            node = pred[node]
            n += 1
    path = np.empty(n, np.int64)
    if found:
        node = target
        for i in range(n - 1, -1, -1):
            path[i] = node
            if i:
                node = pred[node]
    for i in range(n_touched):
        g[touched[i]] = np.inf
        pred[touched[i]] = -1
    return path, expanded



#: Landmarks of the A* heuristic on large planning graphs (one Dijkstra each, N floats each;
#: on the 30k-candidate office 16 expand about half as many nodes per path as 4).
_N_LANDMARKS = 16
#: Planning graphs up to this many nodes keep one shortest-path tree per start cell (the
#: trajectories of the built-in scenarios, unchanged); larger ones run A* per path. About where
#: the two cost the same for 1,000 paths (32.6k nodes, the 2,000 m^2 office: 445 trees vs 16
#: landmark trees and 1,000 A* runs, measured in experiments/bench_planning.py).
_TREE_MAX_NODES = 50_000
#: Larger graphs plan through portals between rooms (:mod:`lpopt.geometry.portals`) unless its
#: region distances would exceed this many per node (then A* with landmarks).
_PORTAL_MAX_STORED = 64


class _PlanningGrid:
    """Planning graph over the plan: grid cells whose centre keeps the clearance, 8-neighbours.

    Nodes are the cells of a ``resolution_m`` grid whose centre lies in the eroded free space
    with a little slack (exact clearance >= ``clearance_m + slack * resolution_m``: smoothing
    may cut corners; samples are re-checked exactly afterwards). Where the eroded free space
    is thinner than two cells (doors barely wider than twice the clearance), the coarse cells
    that touch it are replaced by ``refine x refine`` sub-cells with the same rule at their
    size, so such passages are not lost to the alignment of the grid. Two nodes are joined
    when their cells touch (sides or corners); an edge weighs its length times the mean cost
    of its two ends.
    """

    def __init__(self, plan: FloorPlan, resolution_m: float, clearance_m: float,
                 center_weight: float, preferred_clearance_m: float, refine: int = 4,
                 slack: float = 0.25):

        x0, y0, x1, y1 = plan.bounds
        nx = int(math.ceil((x1 - x0) / resolution_m))
        ny = int(math.ceil((y1 - y0) / resolution_m))
        xs = x0 + (np.arange(nx) + 0.5) * resolution_m
        ys = y0 + (np.arange(ny) + 0.5) * resolution_m
        gx, gy = np.meshgrid(xs, ys)
        centers = np.column_stack([gx.ravel(), gy.ravel()])
        free = plan.contains(centers)
        clr = np.zeros(len(centers))
        clr[free] = plan.clearance(centers[free])
        coarse_ok = free & (clr >= clearance_m + slack * resolution_m)
        # cells that may hold eroded free space without their centre being in it
        half_diag = resolution_m / math.sqrt(2)
        maybe = ~coarse_ok & np.where(free, clr >= clearance_m - half_diag,
                                      clr <= half_diag - clearance_m)
        refined = np.zeros(len(centers), dtype=bool)
        fine_xy, fine_clr, fine_cell = np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=int)
        k = int(refine)
        if k > 1 and maybe.any():
            cand = self._refine_cells(plan, centers, coarse_ok, maybe, (ny, nx), resolution_m,
                                      clearance_m)
            if len(cand):
                h = resolution_m / 2
                sub = (np.arange(k) + 0.5) / k * resolution_m - h
                sx, sy = np.meshgrid(sub, sub)
                off = np.column_stack([sx.ravel(), sy.ravel()])
                pts = (centers[cand][:, None, :] + off[None, :, :]).reshape(-1, 2)
                cell = np.repeat(cand, k * k)
                ffree = plan.contains(pts)
                fclr = np.zeros(len(pts))
                fclr[ffree] = plan.clearance(pts[ffree])
                ok = ffree & (fclr >= clearance_m + slack * resolution_m / k)
                fine_xy, fine_clr, fine_cell = pts[ok], fclr[ok], cell[ok]
                m = np.tile(np.arange(k * k), len(cand))[ok]  # sub-cell (row, col)
                sub_ij = np.column_stack([m // k, m % k])
                refined[cand] = True
        coarse_idx = np.flatnonzero(coarse_ok)
        n_coarse = len(coarse_idx)
        # clearance of every cell centre (-1: outside): a Lipschitz bound certifies most samples
        self._origin = np.array([x0, y0])
        self._res, self._shape = resolution_m, (ny, nx)
        self._cell_clr = np.where(free, clr, -1.0)
        self.xy = np.concatenate([centers[coarse_idx], fine_xy])
        self.clearance = np.concatenate([clr[coarse_idx], fine_clr])
        self.n_fine = len(fine_xy)
        n = len(self.xy)
        self.room = plan.room_of(self.xy) if n else np.zeros(0, dtype=int)
        cost = 1.0 + center_weight * np.clip(
            (preferred_clearance_m - self.clearance) / preferred_clearance_m, 0.0, 1.0)
        # coarse nodes touch their 8 coarse neighbours; a sub-cell node touches the 8 sub-cells
        # around it on the (ny k, nx k) lattice, each of which is a sub-cell node, part of a
        # coarse node's k x k block, or nothing (coarse nodes are never refined)
        block = np.full(len(centers), -1)
        block[coarse_idx] = np.arange(n_coarse)
        grid_nodes = block.reshape(ny, nx)
        keys = []
        for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
            j0, j1 = max(0, -dj), nx - max(0, dj)
            a = grid_nodes[0:ny - di, j0:j1].ravel()
            b = grid_nodes[di:ny, j0 + dj:j1 + dj].ravel()
            ok = (a >= 0) & (b >= 0)
            keys.append(a[ok].astype(np.int64) * n + b[ok])
        if self.n_fine:
            ci, cj = np.divmod(fine_cell, nx)
            fr, fc = ci * k + sub_ij[:, 0], cj * k + sub_ij[:, 1]
            lx = nx * k
            fkey = fr.astype(np.int64) * lx + fc
            order = np.argsort(fkey)
            fkey_sorted = fkey[order]
            fid = n_coarse + np.arange(self.n_fine)
            for di, dj in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
                r, c = fr + di, fc + dj
                ok = (r >= 0) & (r < ny * k) & (c >= 0) & (c < lx)
                r, c, src = r[ok], c[ok], fid[ok]
                nkey = r.astype(np.int64) * lx + c
                pos = np.minimum(np.searchsorted(fkey_sorted, nkey), self.n_fine - 1)
                hit = fkey_sorted[pos] == nkey
                other = np.where(hit, n_coarse + order[pos], grid_nodes[r // k, c // k])
                sel = other >= 0
                lo, hi = np.minimum(src[sel], other[sel]), np.maximum(src[sel], other[sel])
                keys.append(lo.astype(np.int64) * n + hi)
        # coarse keys are distinct (a < b, one per cell and direction); only the sub-cell
        # keys repeat, and the two sets are disjoint (a sub-cell key has a node >= n_coarse)
        coarse_keys, fine_keys = keys[:4], keys[4:]
        key = np.sort(np.concatenate(coarse_keys + ([np.unique(np.concatenate(fine_keys))]
                                                    if fine_keys else [])))
        rows, cols = key // max(n, 1), key % max(n, 1)
        length = np.linalg.norm(self.xy[rows] - self.xy[cols], axis=1)
        wts = length * 0.5 * (cost[rows] + cost[cols])
        upper = sparse.csr_matrix((wts, (rows.astype(int), cols.astype(int))), shape=(n, n))
        self.graph = (upper + upper.T).tocsr()  # both directions: directed Dijkstra is faster
        # A*: every edge weighs at least h_scale times its length (the cost is >= 1 per metre)
        self.h_scale = float(np.min(wts / length)) if len(key) else 1.0
        self._scratch = None
        self.n_expanded = 0
        self.n_components, self.component = csgraph.connected_components(self.graph,
                                                                          directed=False)
        self._pred: dict[int, np.ndarray] = {}
        self.n_trees = 0  # shortest-path trees computed (all calls)
        self._portals: PortalPlanner | bool | None = None
        log.debug("planning grid: %d cells of %.3g m, %d sub-cells of %.3g m in %d refined "
                  "cells, %d edges, %d components", n_coarse, resolution_m, self.n_fine,
                  resolution_m / k, int(refined.sum()), len(key), self.n_components)

    @staticmethod
    def _refine_cells(plan: FloorPlan, centers: np.ndarray, coarse_ok: np.ndarray,
                      maybe: np.ndarray, shape: tuple, resolution_m: float,
                      clearance_m: float) -> np.ndarray:
        """Coarse cells to split: they touch a thin part of the eroded free space that joins
        two coarse components (or none), i.e. a passage the coarse grid may have lost.

        Thin parts are what a morphological opening with a ``resolution_m`` disc removes from
        the eroded free space (shapely buffers, arcs of 4 segments per quarter circle; the
        sub-cells are checked exactly afterwards). Thin parts that touch a single component
        (slivers along walls, corners) are left alone: they add no connection.
        """

        eroded = plan.free.buffer(-clearance_m, quad_segs=4) if clearance_m > 0 else plan.free
        thick = eroded.buffer(-resolution_m, quad_segs=4).buffer(resolution_m, quad_segs=4)
        thin = eroded.difference(thick)
        if thin.is_empty:
            return np.zeros(0, dtype=int)
        parts = np.array([g for g in getattr(thin, "geoms", [thin]) if g.area > 0], dtype=object)
        if not len(parts):
            return np.zeros(0, dtype=int)
        cand = np.flatnonzero(maybe)
        h = resolution_m / 2
        c = centers[cand]
        boxes = shapely.box(c[:, 0] - h, c[:, 1] - h, c[:, 0] + h, c[:, 1] + h)
        cell_i, part_j = shapely.STRtree(parts).query(boxes, predicate="intersects")
        if not len(cell_i):
            return np.zeros(0, dtype=int)
        # components of the coarse grid alone (8-neighbours)
        ny, nx = shape
        node = np.full(ny * nx, -1)
        idx = np.flatnonzero(coarse_ok)
        node[idx] = np.arange(len(idx))
        grid_nodes = node.reshape(ny, nx)
        rows, cols = [], []
        for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
            j0, j1 = max(0, -dj), nx - max(0, dj)
            a = grid_nodes[0:ny - di, j0:j1].ravel()
            b = grid_nodes[di:ny, j0 + dj:j1 + dj].ravel()
            sel = (a >= 0) & (b >= 0)
            rows.append(a[sel])
            cols.append(b[sel])

        g = sparse.csr_matrix((np.ones(sum(len(r) for r in rows)),
                               (np.concatenate(rows), np.concatenate(cols))),
                              shape=(len(idx), len(idx)))
        _, comp = csgraph.connected_components(g, directed=False)
        comp_grid = np.full((ny + 2, nx + 2), -1)
        comp_grid[1:-1, 1:-1] = np.where(grid_nodes >= 0, comp[np.maximum(grid_nodes, 0)], -1)
        ci, cj = np.divmod(cand[cell_i], nx)
        neigh = np.stack([comp_grid[ci + 1 + di, cj + 1 + dj] for di in (-1, 0, 1)
                          for dj in (-1, 0, 1)], axis=1)  # (pairs, 9)
        pj = np.repeat(part_j, 9)
        nc = neigh.ravel()
        sel = nc >= 0
        pairs = np.unique(np.column_stack([pj[sel], nc[sel]]), axis=0)
        n_comp = np.bincount(pairs[:, 0], minlength=len(parts)) if len(pairs) \
            else np.zeros(len(parts), dtype=int)
        useful = n_comp != 1
        return np.unique(cand[cell_i[useful[part_j]]])

    def violations(self, plan: FloorPlan, xy: np.ndarray, clearance_m: float,
                   prior: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Points closer than ``clearance_m`` to a wall or outside the free space.

        Clearance is 1-Lipschitz, so a point within distance d of a free cell centre with
        clearance c has clearance >= c - d, and a point that moved by d since a previous check
        keeps that check's bound minus d (``prior``); only points that these bounds cannot
        certify go to the exact (slower) :meth:`FloorPlan.clearance`.

        Parameters
        ----------
        plan : FloorPlan
        xy : np.ndarray, shape (K, 2)
        clearance_m : float
        prior : (xy, lower) from an earlier call, optional

        Returns
        -------
        bad : np.ndarray of int
            Indices of the points that lack the clearance.
        lower : np.ndarray, shape (K,)
            A lower bound of every point's clearance (exact where it was computed; -inf when
            outside) [m], to pass back as ``prior``.
        """
        ij = np.floor((xy - self._origin) / self._res).astype(int)
        ny, nx = self._shape
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
        bound = np.full(len(xy), -np.inf)
        flat = ij[inside, 1] * nx + ij[inside, 0]
        centre = self._origin + (ij[inside] + 0.5) * self._res
        bound[inside] = self._cell_clr[flat] - np.linalg.norm(xy[inside] - centre, axis=1)
        if prior is not None:
            pxy, plow = prior
            m = min(len(pxy), len(xy))
            bound[:m] = np.maximum(bound[:m], plow[:m] - np.linalg.norm(xy[:m] - pxy[:m], axis=1))
        unsure = np.flatnonzero(~((bound >= clearance_m) & (bound > 0)))
        if len(unsure):
            rest = xy[unsure]
            exact = np.where(plan.contains(rest), plan.clearance(rest), -np.inf)
            bound[unsure] = exact
            return unsure[exact < clearance_m], bound
        return unsure, bound

    def clear_of_walls(self, plan: FloorPlan, xy: np.ndarray, clearance_m: float) -> bool:
        """Whether every point is in free space at least ``clearance_m`` from the boundary."""
        return not len(self.violations(plan, xy, clearance_m)[0])

    def _landmarks(self, n_landmarks: int) -> np.ndarray:
        """(N, L) distances from L landmark nodes spread by farthest-point selection, in
        every component of at least a tenth of the nodes (elsewhere 0: the heuristic is then
        the straight-line bound alone; slivers cut off by the clearance are many and small)."""
        n = len(self.xy)
        land = np.zeros((n, n_landmarks))
        sizes = np.bincount(self.component, minlength=self.n_components)
        for comp in np.flatnonzero(sizes >= max(2, n // 10)):
            nodes = np.flatnonzero(self.component == comp)
            # first landmark: the node farthest from the component's lowest-index node
            d = csgraph.dijkstra(self.graph, directed=True, indices=int(nodes[0]))
            nearest = np.full(n, np.inf)
            for m in range(n_landmarks):
                score = np.where(np.isfinite(d), d, -1.0) if m == 0 else nearest
                far = int(nodes[np.argmax(score[nodes])])
                d = csgraph.dijkstra(self.graph, directed=True, indices=far)
                land[nodes, m] = d[nodes]
                nearest = np.minimum(nearest, np.where(np.isfinite(d), d, np.inf))
        return land

    def path_astar(self, source: int, target: int) -> np.ndarray | None:
        """Cell centres of a shortest path (A* with landmarks); None when not reachable."""
        if self._scratch is None:
            n = len(self.xy)
            g = self.graph
            self._scratch = (g.indptr.astype(np.int64), g.indices.astype(np.int64), g.data,
                             self.xy, self.h_scale, self._landmarks(_N_LANDMARKS),
                             np.full(n, np.inf), np.full(n, -1, np.int64))
        *arrays, g, pred = self._scratch
        nodes, expanded = _astar(*arrays, int(source), int(target), g, pred)
        self.n_expanded += int(expanded)
        return self.xy[nodes] if len(nodes) else None

    def path(self, source: int, target: int,
             max_trees: int | None = None) -> np.ndarray | None:
        """Cell centres of a shortest path from node ``source`` to ``target``; None if none.

        Graphs of at most :data:`_TREE_MAX_NODES` nodes: one Dijkstra per source, its
        predecessor array kept for every later path from that source (room trajectories
        start from a small pool of cells); with ``max_trees``, at most that many arrays are
        kept, the least recently used dropped first (paths from fresh start cells would
        otherwise keep one array of 4 B a node per path). Larger graphs: the shortest path among those that
        cross between rooms only at portals (:class:`lpopt.geometry.portals.PortalPlanner`:
        about one per metre of a room's boundary, so one per door), whose work grows with the
        doors, not with paths times the building; A* with the landmark heuristic
        (:meth:`path_astar`) where the rooms are too few for that to pay.
        """
        if len(self.xy) > _TREE_MAX_NODES:
            if self._portals is None:
                planner = PortalPlanner(self.graph, self.xy, self.room)
                # a region with many portals and many nodes (a vast hall, a plan without
                # rooms) would store portals x nodes distances: A* then
                self._portals = planner if planner.n_stored <= _PORTAL_MAX_STORED * \
                    len(self.xy) else False
                log.info("large planning graph (%d nodes): %s (%d regions, %d portals, "
                         "%d distances stored)", len(self.xy),
                         "portal planner" if self._portals else "A* (too many portals)",
                         planner.n_regions, planner.n_portals, planner.n_stored)
            if self._portals is False:
                return self.path_astar(source, target)
            nodes = self._portals.path(source, target)
            return None if nodes is None else self.xy[nodes]
        pred = self._pred.get(source)
        if pred is None:
            _, pred = csgraph.dijkstra(self.graph, directed=True, indices=source,
                                       return_predecessors=True)
            pred = pred.astype(np.int32)  # 4 bytes a node; a list of ints took 36
            self.n_trees += 1
            if max_trees is not None:
                while len(self._pred) >= max(int(max_trees), 1):
                    self._pred.pop(next(iter(self._pred)))  # least recently used
            self._pred[source] = pred
        elif max_trees is not None:
            self._pred[source] = self._pred.pop(source)  # now the most recently used
        if target != source and pred[target] < 0:
            return None
        nodes, node = [target], target
        while node != source:
            node = int(pred[node])
            nodes.append(node)
        return self.xy[nodes[::-1]]


_GRIDS: "weakref.WeakKeyDictionary[FloorPlan, dict]" = weakref.WeakKeyDictionary()


def _planning_grid(plan: FloorPlan, resolution_m: float, clearance_m: float,
                   center_weight: float, preferred_clearance_m: float) -> _PlanningGrid:
    """The planning grid of ``plan`` for these parameters, cached per plan (two at most)."""
    key = (float(resolution_m), float(clearance_m), float(center_weight),
           float(preferred_clearance_m))
    per_plan = _GRIDS.setdefault(plan, {})
    if key not in per_plan:
        if len(per_plan) >= 2:
            per_plan.pop(next(iter(per_plan)))
        per_plan[key] = _PlanningGrid(plan, resolution_m, clearance_m, center_weight,
                                      preferred_clearance_m)
    return per_plan[key]


def _reachable(plan: FloorPlan, grid: _PlanningGrid, clearance_m: float):
    """Rooms the walker can walk between: (cells per room, main component, rooms, unreachable).

    The main component is the connected part of the planning graph that reaches the most
    rooms; a room is unreachable when none of its cells is in it (no cell of the room keeps
    the clearance, or its cells are cut off).
    """
    cells_of = {r: np.flatnonzero(grid.room == r) for r in range(plan.n_rooms)}
    usable = [r for r, c in cells_of.items() if len(c)]
    if len(usable) < 2:
        raise InputError(f"floor plan {plan.name!r}: only {len(usable)} room(s) have space for "
                         f"the walker with clearance_m={clearance_m}; need at least two")
    comp_rooms: dict[int, set] = {}
    for r in usable:
        for comp in np.unique(grid.component[cells_of[r]]):
            comp_rooms.setdefault(int(comp), set()).add(r)
    main = max(sorted(comp_rooms), key=lambda c: len(comp_rooms[c]))
    if len(comp_rooms[main]) < 2:
        raise InputError(f"floor plan {plan.name!r}: no two rooms are connected by a passage "
                         f"with clearance_m={clearance_m}")
    reach = sorted(comp_rooms[main])
    return cells_of, main, reach, sorted(set(range(plan.n_rooms)) - set(reach))


def room_reachability(plan: FloorPlan, *, clearance_m: float = 0.3,
                      grid_resolution_m: float = 0.2, center_weight: float = 2.0,
                      preferred_clearance_m: float = 1.0) -> dict:
    """Which rooms :func:`room_trajectories` can walk between with these parameters.

    Parameters
    ----------
    plan : FloorPlan
    clearance_m, grid_resolution_m, center_weight, preferred_clearance_m : float
        As for :func:`room_trajectories` (same values: the planning grid is shared) [m].

    Returns
    -------
    dict
        ``reachable`` and ``unreachable``: lists of room names. A room is unreachable when no
        point of it keeps ``clearance_m`` from the walls or no passage with that clearance
        joins it to the part of the building that reaches the most rooms.

    Raises
    ------
    InputError
        Fewer than two rooms with space for the walker, or no two rooms connected.
    """
    clearance_m = _check_pos("clearance_m", clearance_m, allow_zero=True)
    grid_resolution_m = _check_pos("grid_resolution_m", grid_resolution_m)
    if plan.n_rooms < 2:
        raise InputError(f"floor plan {plan.name!r} has {plan.n_rooms} room(s); room-to-room "
                         f"trajectories need at least two rooms")
    grid = _planning_grid(plan, grid_resolution_m, clearance_m, center_weight,
                          preferred_clearance_m)
    _, _, reach, unreachable = _reachable(plan, grid, clearance_m)
    return {"reachable": [plan.rooms[r].name for r in reach],
            "unreachable": [plan.rooms[r].name for r in unreachable]}


def _resample(poly: np.ndarray, ds: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(math.ceil(s[-1] / ds)), 1) + 1
    q = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(q, s, poly[:, 0]), np.interp(q, s, poly[:, 1])])


def _follow(curve: np.ndarray, speed: float, ts: float):
    """Unicycle samples along a dense smooth curve: headings from the curve, positions integrated."""
    seg = np.diff(curve, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    keep = seg_len > 1e-9
    seg, seg_len = seg[keep], seg_len[keep]
    if len(seg) == 0:
        return None
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    s_edges = np.concatenate([[0.0], np.cumsum(seg_len)])
    s_mid = 0.5 * (s_edges[1:] + s_edges[:-1])
    step = speed * ts
    k = int(math.floor(s_edges[-1] / step + 1e-9)) + 1
    theta = np.interp(np.arange(k) * step, s_mid, heading)
    omega = np.zeros(k)
    omega[:-1] = np.diff(theta) / ts
    v = np.full(k, speed)
    xy = _integrate(curve[0].astype(float), theta, v, omega, ts)
    return xy, theta, v, omega


def _repair(plan: FloorPlan, grid: _PlanningGrid, curve: np.ndarray, result, *,
            clearance_m: float, speed: float, ts: float, ds: float, width_m: float,
            bound: float, max_rounds: int = 2, margin_m: float = 0.05, gain: float = 1.0):
    """Push a smoothed curve off the walls where its samples lack clearance.

    Smoothing cuts the corners of the grid path, most of all through doors barely wider than
    twice the clearance. Each round checks the followed samples exactly; samples too close to
    a wall move the curve away from their nearest wall point by the missing clearance plus
    ``margin_m``, spread along the curve as a Gaussian bump of width ``width_m``; a curve that
    breaks the turn-rate bound is smoothed once more (width ``width_m / 2``). The curve is
    followed again after each change.

    Returns
    -------
    (result, why)
        ``(samples, "ok")`` or ``(samples, "repaired")`` when the trajectory keeps the
        clearance and the turn-rate bound, ``(None, "clearance" | "turn_rate")`` otherwise.
    """

    prior = None
    for round_ in range(max_rounds + 1):
        xy = result[0]
        bad, lower = grid.violations(plan, xy, clearance_m, prior)
        prior = (xy, lower)
        turn_ok = np.abs(result[3]).max() <= bound
        if not len(bad) and turn_ok:
            return result, "ok" if round_ == 0 else "repaired"
        if round_ == max_rounds:
            return None, "clearance" if len(bad) else "turn_rate"
        if len(bad):
            pts = shapely.points(xy[bad])
            near = shapely.get_coordinates(shapely.shortest_line(pts, plan.free.boundary))[1::2]
            away = xy[bad] - near
            dist = np.linalg.norm(away, axis=1)
            inside = plan.contains(xy[bad])
            unit = np.zeros_like(away)
            ok = dist > 1e-9
            unit[ok] = away[ok] / dist[ok, None]
            unit[~inside] *= -1.0
            push = gain * (clearance_m + margin_m - np.where(inside, dist, -dist))[:, None] * unit
            seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
            s_curve = np.concatenate([[0.0], np.cumsum(seg)])
            s_bad = bad * speed * ts  # samples sit speed * ts apart along the curve
            w = np.exp(-0.5 * ((s_curve[:, None] - s_bad[None, :]) / width_m) ** 2)
            curve = curve + (w @ push) / np.maximum(w.sum(axis=1), 1.0)[:, None]
        else:
            curve = np.column_stack([gaussian_filter1d(curve[:, i], width_m / 2 / ds,
                                                       mode="nearest") for i in range(2)])
        result = _follow(curve, speed, ts)
        if result is None:
            return None, "clearance"
    return None, "clearance"


#: Shortest-path trees kept per planning grid while ``sampling = "iid"`` room paths or
#: route paths are made: each path starts from a fresh uniformly drawn cell, so trees are
#: rarely reused; least recently used ones are dropped beyond this many (4 B a node each:
#: 64 trees of a 50k-node grid are 13 MB).
_IID_MAX_TREES = 64
#: Draws of start cell, end cell and speed tried per room pair by :func:`route_trajectories`
#: before the pair is reported as skipped.
_ROUTE_TRIES = 10
#: Rejected draws above this fraction of all draws are a warning (room paths).
_REJECT_WARN_FRACTION = 0.1


def _check_speed_jitter(speed_jitter) -> float:
    if isinstance(speed_jitter, bool) or not isinstance(speed_jitter, (int, float)) \
            or not math.isfinite(speed_jitter) or not 0 <= speed_jitter <= 0.5:
        raise InputError(f"speed_jitter must be a number in [0, 0.5], got {speed_jitter!r}")
    return float(speed_jitter)


class _RoomWalker:
    """Shared set-up of room-to-room paths: planning grid, usable rooms and their cells.

    ``cells_of[r]`` are the planning-grid nodes of room ``r`` in the main component (the
    part of the graph that reaches the most rooms), ``usable`` the rooms with such cells.
    :meth:`walk` makes one path between two given cells.
    """

    def __init__(self, plan: FloorPlan, *, speed_mps: float, ts_s: float, clearance_m: float,
                 max_turn_rate_radps: float, grid_resolution_m: float, smoothing_m: float,
                 center_weight: float, preferred_clearance_m: float):
        self.plan = plan
        self.speed_mps, self.ts_s, self.clearance_m = speed_mps, ts_s, clearance_m
        self.grid_resolution_m, self.smoothing_m = grid_resolution_m, smoothing_m
        self.bound = max_turn_rate_radps * (1 - 1e-9)
        self.grid = _planning_grid(plan, grid_resolution_m, clearance_m, center_weight,
                                   preferred_clearance_m)
        cells_of, self.main, self.usable, self.unreachable = _reachable(plan, self.grid,
                                                                        clearance_m)
        if self.unreachable:
            log.warning("floor plan %s: %d room(s) unreachable with clearance %.2f m are "
                        "skipped: %s", plan.name, len(self.unreachable), clearance_m,
                        ", ".join(plan.rooms[r].name for r in self.unreachable))
        self.cells_of = {r: c[self.grid.component[c] == self.main]
                         for r, c in cells_of.items() if r in self.usable}
        self.repaired = 0
        self._trees0 = self.grid.n_trees
        self._expanded0 = self.grid.n_expanded

    def walk(self, a: int, b: int, src: int, dst: int, speed: float,
             max_trees: int | None = None):
        """Unicycle samples from cell ``src`` of room ``a`` to cell ``dst`` of room ``b``.

        Returns
        -------
        (samples, why)
            ``samples`` = (xy, theta, v, omega), or None with ``why`` one of
            ``"unreachable"``, ``"clearance"``, ``"turn_rate"``, ``"rooms"`` (the smoothed
            path does not start in ``a`` or end in ``b``).
        """
        grid, ts_s = self.grid, self.ts_s
        if grid.component[src] != grid.component[dst]:
            return None, "unreachable"
        cells = grid.path(src, dst, max_trees=max_trees)
        if cells is None or len(cells) < 2:
            return None, "unreachable"
        dense_ds = min(0.05, speed * ts_s / 2)
        dense = _resample(cells, dense_ds)
        result = None
        sigma_m = self.smoothing_m
        for _ in range(3):
            # a kernel below a thousandth of a sample smooths nothing (and 1e-300 divided
            # by zero inside scipy)
            curve = dense if sigma_m < 1e-3 * dense_ds else np.column_stack(
                [gaussian_filter1d(dense[:, i], sigma_m / dense_ds, mode="nearest")
                 for i in range(2)])
            result = _follow(curve, speed, ts_s)
            if result is not None and np.abs(result[3]).max() <= self.bound:
                break
            sigma_m = max(2 * sigma_m, self.grid_resolution_m)
        if result is None:
            return None, "unreachable"
        if np.abs(result[3]).max() > self.bound:
            return None, "turn_rate"
        result, why = _repair(self.plan, grid, curve, result, clearance_m=self.clearance_m,
                              speed=speed, ts=ts_s, ds=dense_ds,
                              width_m=2 * max(sigma_m, self.grid_resolution_m),
                              bound=self.bound)
        if result is None:
            return None, why
        self.repaired += why == "repaired"
        ends = self.plan.room_of(result[0][[0, -1]])
        if ends[0] != a or ends[1] != b:
            return None, "rooms"
        return result, why

    def done(self, what: str, n_made: int, draws: int, rejected: dict) -> None:
        """Log the statistics of a run and drop the cached shortest-path trees."""
        grid = self.grid
        log.info("%s on %s: %d made (%d pushed off a wall), %d draws, rejections %s, %d "
                 "shortest-path trees, %d A* node expansions", what, self.plan.name, n_made,
                 self.repaired, draws, rejected, grid.n_trees - self._trees0,
                 grid.n_expanded - self._expanded0)
        grid._pred.clear()  # the cached grid keeps its graph, not the predecessor lists

    def warn_unvisited(self, trajs: Sequence[Trajectory], what: str) -> None:
        """Warn when some usable room is neither the start nor the end of any path."""
        seen = {t.start_room for t in trajs} | {t.end_room for t in trajs}
        missed = [r for r in self.usable if r not in seen]
        if trajs and missed:
            names = [self.plan.rooms[r].name for r in missed]
            log.warning("%s on %s: %d of %d reachable rooms are never visited (no path starts "
                        "or ends there): %s", what, self.plan.name, len(missed),
                        len(self.usable), ", ".join(names[:5]) + (" ..." if len(names) > 5
                                                                  else ""))


#: Reasons a room path is rejected, as the warnings word them.
_WHY = {"unreachable": "unreachable", "clearance": "clearance", "turn_rate": "turn rate",
        "rooms": "ending outside the rooms"}


def _reasons(counts: dict) -> str:
    return ", ".join(f"{n} {_WHY.get(k, k)}" for k, n in counts.items() if n)


def _warn_rejections(what: str, plan: FloorPlan, draws: int, rejected: dict) -> None:
    """Warn when more than :data:`_REJECT_WARN_FRACTION` of the draws were rejected."""
    n_rej = sum(rejected.values())
    if draws and n_rej > _REJECT_WARN_FRACTION * draws:
        log.warning("%s on %s: %d of %d draws rejected (%.0f%%: %s); the paths made are "
                    "biased towards the pairs that are easy to walk", what, plan.name, n_rej,
                    draws, 100 * n_rej / draws, _reasons(rejected))


def _jittered_speed(rng: np.random.Generator, speed_mps: float, speed_jitter: float) -> float:
    """``speed_mps * (1 + u)``, u uniform on [-speed_jitter, speed_jitter]; no draw at 0."""
    if speed_jitter == 0:
        return speed_mps
    return float(speed_mps * (1.0 + rng.uniform(-speed_jitter, speed_jitter)))


def room_trajectories(plan: FloorPlan, *, count: int = 1000, seed=0, speed_mps: float = 0.6,
                      ts_s: float = 0.1, clearance_m: float = 0.3,
                      max_turn_rate_radps: float = 1.0, grid_resolution_m: float = 0.2,
                      smoothing_m: float = 0.4, starts_per_room: int = 8,
                      center_weight: float = 2.0, preferred_clearance_m: float = 1.0,
                      max_attempts_factor: int = 20, sampling: str = "default",
                      speed_jitter: float = 0.0) -> tuple[Trajectory, ...]:
    """Random room-to-room walks: shortest paths with clearance, smoothed, unicycle-sampled.

    Parameters
    ----------
    plan : FloorPlan
        Needs at least two rooms that the walker can reach with ``clearance_m``.
    count : int
        Number of trajectories (>= 0).
    seed : int, np.random.Generator or None
        Drives the room pairs and the start/end points; same seed, same trajectories.
    speed_mps, ts_s : float
        Nominal speed [m/s] and sampling period [s]; samples are ``speed * ts`` apart.
    clearance_m : float
        Every sample is at least this far from every wall [m].
    max_turn_rate_radps : float
        Bound on |omega| [rad/s]; the smallest turning radius is ``speed / bound``.
    grid_resolution_m : float
        Cell size of the planning grid [m].
    smoothing_m : float
        Gaussian smoothing length of the grid path [m]; doubled (up to two times) when the
        turn-rate bound is not met.
    starts_per_room : int
        Default sampling: start points are drawn from a fixed, seeded pool of this many
        cells per room, so on small planning graphs one Dijkstra per pool cell serves every
        trajectory from it; end points are any cell of the end room. Unused with
        ``sampling = "iid"``.
    center_weight, preferred_clearance_m : float
        Cell cost ``1 + center_weight * max(0, 1 - clearance / preferred_clearance_m)`` per
        metre: paths keep away from walls where there is room.
    max_attempts_factor : int
        Give up (InputError) after ``count * max_attempts_factor`` rejected draws.
    sampling : {"default", "iid"}
        ``"iid"``: every draw picks its ordered room pair uniformly among the reachable
        rooms, its start cell uniformly among the start room's cells and its end cell
        uniformly among the end room's (no shared pool: the pool's marginal), so the
        trajectories are independent and identically distributed; shortest-path trees are
        kept for at most :data:`_IID_MAX_TREES` start cells (least recently used dropped).
    speed_jitter : float
        Each trajectory's speed is ``speed_mps * (1 + u)``, u uniform on
        ``[-speed_jitter, speed_jitter]`` (in [0, 0.5]; 0: no draw, every path at
        ``speed_mps``).

    Returns
    -------
    tuple of Trajectory
        Names ``rooms-0000``...; ``start_room`` != ``end_room``.

    Raises
    ------
    InputError
        Fewer than two usable rooms, rooms unreachable from each other, bad parameters.

    Notes
    -----
    Algorithm: (1) the planning graph (:class:`_PlanningGrid`): cells of a
    ``grid_resolution_m`` grid whose centre has exact clearance (:meth:`FloorPlan.clearance`)
    of at least ``clearance_m + grid_resolution_m / 4``; where the eroded free space (clearance
    >= ``clearance_m``) is thinner than two cells and joins parts of the grid that would
    otherwise stay apart (doors barely wider than twice the clearance), the cells around it are
    split into 4 x 4 sub-cells (clearance at least ``clearance_m + grid_resolution_m / 16``),
    so every door at least ``2 clearance_m + 0.4 grid_resolution_m`` wide (0.58 m for 0.25 m
    and 0.2 m) is walkable whatever its alignment to the grid; nodes whose cells touch are
    joined, weighted by length times cost; (2) for each trajectory a seeded draw picks two
    distinct reachable rooms, a pool start cell (iid: any cell of the start room) and an
    end cell; (3) the shortest
    path: on graphs of at most ``_TREE_MAX_NODES`` nodes from a Dijkstra tree
    (``scipy.sparse.csgraph``) of the start cell, cached per start, on larger ones by A* with
    a landmark heuristic (docs/model.md, "Room-to-room planning at scale"); (4) the cell path is
    resampled densely, smoothed with a Gaussian filter and followed by the unicycle (heading
    from the curve, positions integrated); (5) samples that smoothing pushed closer than
    ``clearance_m`` to a wall move the curve away from that wall with a smooth bump
    (:func:`_repair`, a few rounds); (6) the result is kept only if every sample is in free
    space with ``clearance_m`` (exact check), |omega| <= bound, and it starts in the start room
    and ends in the end room; otherwise the draw is rejected and redrawn. Rooms the graph
    cannot reach are skipped with a warning; :func:`room_reachability` lists them. Also
    warned: more than 10 % of the draws rejected, and reachable rooms in which no path
    starts or ends.
    """

    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise InputError(f"room trajectories: count must be an integer >= 0, got {count!r}")
    sampling = check_sampling(sampling)
    speed_jitter = _check_speed_jitter(speed_jitter)
    speed_mps = _check_pos("speed_mps", speed_mps)
    ts_s = _check_pos("ts_s", ts_s)
    clearance_m = _check_pos("clearance_m", clearance_m, allow_zero=True)
    max_turn_rate_radps = _check_pos("max_turn_rate_radps", max_turn_rate_radps)
    grid_resolution_m = _check_pos("grid_resolution_m", grid_resolution_m)
    smoothing_m = _check_pos("smoothing_m", smoothing_m, allow_zero=True)
    if isinstance(starts_per_room, bool) or not isinstance(starts_per_room, int) \
            or starts_per_room < 1:
        raise InputError(f"starts_per_room must be an integer >= 1, got {starts_per_room!r}")
    if plan.n_rooms < 2:
        raise InputError(f"floor plan {plan.name!r} has {plan.n_rooms} room(s); room-to-room "
                         f"trajectories need at least two rooms")
    rng = np.random.default_rng(seed)
    if count == 0:
        return ()
    walker = _RoomWalker(plan, speed_mps=speed_mps, ts_s=ts_s, clearance_m=clearance_m,
                         max_turn_rate_radps=max_turn_rate_radps,
                         grid_resolution_m=grid_resolution_m, smoothing_m=smoothing_m,
                         center_weight=center_weight,
                         preferred_clearance_m=preferred_clearance_m)
    usable, cells_of = walker.usable, walker.cells_of
    iid = sampling == "iid"
    # default: a seeded pool of start cells per room, shared by every path of the call;
    # iid: any cell of the start room (the pool's marginal), trees bounded
    pools = cells_of if iid else {
        r: rng.choice(cells_of[r], size=min(starts_per_room, len(cells_of[r])), replace=False)
        for r in usable}
    max_trees = _IID_MAX_TREES if iid else None
    usable_arr = np.array(usable)
    out: list[Trajectory] = []
    rejected = {"unreachable": 0, "clearance": 0, "turn_rate": 0, "rooms": 0}
    attempts = 0
    while len(out) < count:
        attempts += 1
        if attempts > max(count * max_attempts_factor, 100):
            raise InputError(f"floor plan {plan.name!r}: gave up after {attempts - 1} draws for "
                             f"{count} room trajectories ({len(out)} made; rejections: "
                             f"{rejected}); rooms may be unreachable with "
                             f"clearance_m={clearance_m}")
        a, b = (int(v) for v in rng.choice(usable_arr, size=2, replace=False))
        src = int(rng.choice(pools[a]))
        dst = int(rng.choice(cells_of[b]))
        speed = _jittered_speed(rng, speed_mps, speed_jitter)
        result, why = walker.walk(a, b, src, dst, speed, max_trees=max_trees)
        if result is None:
            rejected[why] += 1
            continue
        xy, theta, v, omega = result
        out.append(Trajectory(xy=xy, theta=theta, v=v, omega=omega, ts_s=ts_s,
                              name=f"rooms-{len(out):04d}", start_room=a, end_room=b))
    walker.done("room trajectories", len(out), attempts, rejected)
    _warn_rejections("room trajectories", plan, attempts, rejected)
    walker.warn_unvisited(out, "room trajectories")
    return tuple(out)


def route_trajectories(plan: FloorPlan, *, copies: int = 1, seed=0, speed_mps: float = 0.6,
                       ts_s: float = 0.1, clearance_m: float = 0.3,
                       max_turn_rate_radps: float = 1.0, grid_resolution_m: float = 0.2,
                       smoothing_m: float = 0.4, center_weight: float = 2.0,
                       preferred_clearance_m: float = 1.0, speed_jitter: float = 0.0,
                       sampling: str = "default",
                       max_tries: int = _ROUTE_TRIES) -> tuple[Trajectory, ...]:
    """Every route of the room graph: ``copies`` walks for each ordered pair of rooms.

    Parameters
    ----------
    plan : FloorPlan
        Needs at least two rooms that the walker can reach with ``clearance_m``.
    copies : int
        Trajectories per ordered pair of distinct reachable rooms (>= 1); the number of
        trajectories is ``n_pairs * copies`` with ``n_pairs = n (n - 1)`` for ``n``
        reachable rooms.
    seed : int, np.random.Generator or None
        Drives the start and end cells and the speeds; same seed, same trajectories.
    speed_mps, ts_s : float
        Nominal speed [m/s] and sampling period [s].
    clearance_m, max_turn_rate_radps, grid_resolution_m, smoothing_m : float
        As for :func:`room_trajectories` [m, rad/s].
    center_weight, preferred_clearance_m : float
        As for :func:`room_trajectories`.
    speed_jitter : float
        Each trajectory's speed is ``speed_mps * (1 + u)``, u uniform on
        ``[-speed_jitter, speed_jitter]`` (in [0, 0.5]); the turn-rate bound holds at that
        speed.
    sampling : {"default", "iid"}
        ``"default"``: pair by pair in room order, each pair ``copies`` times. ``"iid"``:
        the same number of trajectories, each an independent draw of its ordered pair
        (uniform), cells and speed: the marginal of the default design, i.e. the
        distribution of :func:`room_trajectories` with ``sampling = "iid"``.
    max_tries : int
        Draws of start cell, end cell and speed tried per trajectory before its pair is
        reported as skipped (default design; >= 1).

    Returns
    -------
    tuple of Trajectory
        Names ``routes-0000 <start room>-><end room>``...; ``start_room`` and ``end_room``
        are the pair's rooms.

    Raises
    ------
    InputError
        Fewer than two usable rooms, rooms unreachable from each other, bad parameters, or
        not a single pair that could be walked.

    Notes
    -----
    Each trajectory is made as a room-to-room path (:func:`room_trajectories`, steps (3) to
    (6)) from a start cell drawn uniformly among the start room's planning-grid cells to an
    end cell drawn uniformly in the end room: the random cells are the lateral variation
    (where in the room, hence where across a corridor, the walk begins and ends; the shortest
    path between them is deterministic). A draw the checks reject (clearance, turn rate,
    ends outside the rooms) is redrawn up to ``max_tries`` times; pairs still without a
    path are skipped and reported in one warning with their count, as are reachable rooms
    that no path starts or ends in.
    """

    if isinstance(copies, bool) or not isinstance(copies, int) or copies < 1:
        raise InputError(f"route trajectories: copies must be an integer >= 1, got {copies!r}")
    if isinstance(max_tries, bool) or not isinstance(max_tries, int) or max_tries < 1:
        raise InputError(f"route trajectories: max_tries must be an integer >= 1, got "
                         f"{max_tries!r}")
    sampling = check_sampling(sampling)
    speed_jitter = _check_speed_jitter(speed_jitter)
    speed_mps = _check_pos("speed_mps", speed_mps)
    ts_s = _check_pos("ts_s", ts_s)
    clearance_m = _check_pos("clearance_m", clearance_m, allow_zero=True)
    max_turn_rate_radps = _check_pos("max_turn_rate_radps", max_turn_rate_radps)
    grid_resolution_m = _check_pos("grid_resolution_m", grid_resolution_m)
    smoothing_m = _check_pos("smoothing_m", smoothing_m, allow_zero=True)
    if plan.n_rooms < 2:
        raise InputError(f"floor plan {plan.name!r} has {plan.n_rooms} room(s); route "
                         f"trajectories need at least two rooms")
    if sampling == "iid":
        n = len(room_reachability(plan, clearance_m=clearance_m,
                                  grid_resolution_m=grid_resolution_m,
                                  center_weight=center_weight,
                                  preferred_clearance_m=preferred_clearance_m)["reachable"])
        trajs = room_trajectories(plan, count=n * (n - 1) * copies, seed=seed,
                                  speed_mps=speed_mps, ts_s=ts_s, clearance_m=clearance_m,
                                  max_turn_rate_radps=max_turn_rate_radps,
                                  grid_resolution_m=grid_resolution_m, smoothing_m=smoothing_m,
                                  center_weight=center_weight,
                                  preferred_clearance_m=preferred_clearance_m,
                                  sampling="iid", speed_jitter=speed_jitter)
        return tuple(dataclasses.replace(
            t, name=f"routes-{k:04d} {plan.rooms[t.start_room].name}->"
                    f"{plan.rooms[t.end_room].name}") for k, t in enumerate(trajs))
    rng = np.random.default_rng(seed)
    walker = _RoomWalker(plan, speed_mps=speed_mps, ts_s=ts_s, clearance_m=clearance_m,
                         max_turn_rate_radps=max_turn_rate_radps,
                         grid_resolution_m=grid_resolution_m, smoothing_m=smoothing_m,
                         center_weight=center_weight,
                         preferred_clearance_m=preferred_clearance_m)
    usable, cells_of = walker.usable, walker.cells_of
    out: list[Trajectory] = []
    rejected = {"unreachable": 0, "clearance": 0, "turn_rate": 0, "rooms": 0}
    skipped: list[tuple[int, int, str]] = []
    draws = 0
    for a in usable:
        name_a = plan.rooms[a].name
        for b in usable:
            if a == b:
                continue
            for _ in range(copies):
                why = "unreachable"
                for _ in range(max_tries):
                    draws += 1
                    src = int(rng.choice(cells_of[a]))
                    dst = int(rng.choice(cells_of[b]))
                    speed = _jittered_speed(rng, speed_mps, speed_jitter)
                    result, why = walker.walk(a, b, src, dst, speed, max_trees=_IID_MAX_TREES)
                    if result is not None:
                        break
                    rejected[why] += 1
                else:
                    skipped.append((a, b, why))
                    continue
                xy, theta, v, omega = result
                out.append(Trajectory(xy=xy, theta=theta, v=v, omega=omega, ts_s=ts_s,
                                      name=f"routes-{len(out):04d} {name_a}->"
                                           f"{plan.rooms[b].name}", start_room=a, end_room=b))
    n_pairs = len(usable) * (len(usable) - 1)
    walker.done(f"route trajectories ({n_pairs} room pairs x {copies})", len(out), draws,
                rejected)
    _warn_rejections("route trajectories", plan, draws, rejected)
    if skipped:
        kinds = {}
        for *_, why in skipped:
            kinds[why] = kinds.get(why, 0) + 1
        pairs = sorted({(a, b) for a, b, _ in skipped})
        log.warning("route trajectories on %s: %d of %d paths skipped (%d of %d room pairs) "
                    "after %d draws each (%s): %s", plan.name, len(skipped), n_pairs * copies,
                    len(pairs), n_pairs, max_tries, _reasons(kinds),
                    "; ".join(f"{plan.rooms[a].name}->{plan.rooms[b].name}"
                              for a, b in pairs[:5]) + (" ..." if len(pairs) > 5 else ""))
    if not out:
        raise InputError(f"floor plan {plan.name!r}: none of the {n_pairs} room pairs could "
                         f"be walked with clearance_m={clearance_m} and the turn-rate bound "
                         f"(rejections: {rejected})")
    walker.warn_unvisited(out, "route trajectories")
    return tuple(out)


# -- lane trajectories ------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LaneGraph:
    """A robot navigation graph: lane vertices, lanes between them, named waypoints.

    Attributes
    ----------
    xy : np.ndarray, shape (N, 2)
        Lane vertices [m].
    edges : np.ndarray of int, shape (E, 2)
        Lanes as vertex index pairs ``(from, to)``.
    bidirectional : np.ndarray of bool, shape (E,)
        Whether a lane may also be driven ``to -> from``.
    waypoints : tuple of (str, int)
        Named vertices ``(name, vertex index)``, in file order.
    source : str
        Where the graph comes from, for messages (e.g. ``RMF building file '...' level 'L1'``).
    """

    xy: np.ndarray
    edges: np.ndarray
    bidirectional: np.ndarray
    waypoints: tuple = ()
    source: str = "lane graph"
    _graph: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        xy = np.asarray(self.xy, dtype=float).reshape(-1, 2)
        edges = np.asarray(self.edges, dtype=int).reshape(-1, 2)
        bidir = np.asarray(self.bidirectional, dtype=bool).reshape(-1)
        if len(bidir) != len(edges):
            raise InputError(f"{self.source}: bidirectional must have one flag per lane "
                             f"({len(edges)}), got {len(bidir)}")
        if len(edges) and (edges.min() < 0 or edges.max() >= len(xy)):
            raise InputError(f"{self.source}: a lane names a vertex out of range "
                             f"(0..{len(xy) - 1})")
        for a in (xy, edges, bidir):
            a.setflags(write=False)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "bidirectional", bidir)
        object.__setattr__(self, "waypoints", tuple((str(n), int(i)) for n, i in self.waypoints))

    @property
    def n_lanes(self) -> int:
        return int(len(self.edges))

    @property
    def length_m(self) -> float:
        """Total lane length [m] (each lane once)."""
        return float(np.linalg.norm(self.xy[self.edges[:, 1]] - self.xy[self.edges[:, 0]],
                                    axis=1).sum()) if len(self.edges) else 0.0

    def matrix(self) -> sparse.csr_matrix:
        """Directed adjacency, weights = lane lengths [m] (parallel lanes: the shortest)."""
        if "m" not in self._graph:
            best: dict = {}
            for (a, b), both in zip(self.edges.tolist(), self.bidirectional.tolist()):
                w = max(float(np.linalg.norm(self.xy[b] - self.xy[a])), 1e-9)
                for key in ((a, b), (b, a)) if both else ((a, b),):
                    if key[0] != key[1]:
                        best[key] = min(best.get(key, math.inf), w)
            n = len(self.xy)
            if best:
                (rows, cols), wts = zip(*best.keys()), list(best.values())
            else:
                rows, cols, wts = (), (), ()
            self._graph["m"] = sparse.csr_matrix((wts, (rows, cols)), shape=(n, n))
        return self._graph["m"]

    def routes_from(self, source: int) -> np.ndarray:
        """Predecessors of the shortest lane paths from vertex ``source`` (-9999: none)."""
        _, pred = csgraph.dijkstra(self.matrix(), directed=True, indices=int(source),
                                   return_predecessors=True)
        return pred

    def route(self, source: int, target: int, pred: np.ndarray | None = None):
        """Vertex indices of the shortest lane path ``source -> target``, or None."""
        pred = self.routes_from(source) if pred is None else pred
        if target != source and pred[target] < 0:
            return None
        nodes, node = [int(target)], int(target)
        while node != source:
            node = int(pred[node])
            nodes.append(node)
        return nodes[::-1]


def _fillet(poly: np.ndarray, radius: float, ds: float) -> np.ndarray | None:
    """A polyline with every corner replaced by a circular arc of ``radius`` (dense points).

    None when two arcs would overlap on a segment (or a corner is a U-turn): the polyline
    has no such smoothing with that radius.
    """
    keep = np.concatenate([[True], np.linalg.norm(np.diff(poly, axis=0), axis=1) > 1e-9])
    p = poly[keep]
    if len(p) < 2:
        return None
    d = np.diff(p, axis=0)
    length = np.linalg.norm(d, axis=1)
    u = d / length[:, None]
    turn = np.arctan2(u[:-1, 0] * u[1:, 1] - u[:-1, 1] * u[1:, 0], (u[:-1] * u[1:]).sum(axis=1))
    if np.any(np.abs(turn) > math.pi - 1e-6):
        return None
    tang = radius * np.tan(np.abs(turn) / 2)  # tangent length at interior vertex i + 1
    need = np.zeros(len(length))
    need[:-1] += tang
    need[1:] += tang
    if np.any(need > length * (1 + 1e-9)):
        return None
    out = [p[:1]]
    for i in range(len(p) - 2):
        c, t, phi = p[i + 1], tang[i], turn[i]
        if abs(phi) < 1e-9:
            continue
        a = c - t * u[i]
        nrm = np.sign(phi) * np.array([-u[i, 1], u[i, 0]])
        centre = a + radius * nrm
        start = math.atan2(a[1] - centre[1], a[0] - centre[0])
        m = max(int(math.ceil(abs(phi) * radius / ds)), 2)
        ang = start + np.linspace(0.0, phi, m + 1)
        out.append(_resample(np.vstack([out[-1][-1:], a[None]]), ds)[1:])
        out.append(np.column_stack([centre[0] + radius * np.cos(ang),
                                    centre[1] + radius * np.sin(ang)])[1:])
    out.append(_resample(np.vstack([out[-1][-1:], p[-1:]]), ds)[1:])
    return np.concatenate(out)


def _lane_samples(poly: np.ndarray, *, speed: float, ts: float, bound: float, ds: float):
    """Unicycle samples along a lane polyline obeying the turn-rate bound, or None.

    Corners become arcs of radius ``1.1 speed / bound`` (:func:`_fillet`); where two corners
    are too close for that, the polyline is smoothed with a Gaussian of growing width
    instead (as room paths are) until the bound holds.
    """
    radius = 1.1 * speed / bound
    curve = _fillet(poly, radius, ds)
    if curve is not None:
        res = _follow(curve, speed, ts)
        if res is not None and np.abs(res[3]).max(initial=0.0) <= bound:
            return res, "arcs"
    dense = _resample(poly, ds)
    for sigma in (radius, 2 * radius, 4 * radius):
        curve = np.column_stack([gaussian_filter1d(dense[:, i], sigma / ds, mode="nearest")
                                 for i in range(2)])
        res = _follow(curve, speed, ts)
        if res is not None and np.abs(res[3]).max(initial=0.0) <= bound:
            return res, "smoothed"
    return None, "turn_rate"


def lane_trajectories(plan: FloorPlan, lanes: LaneGraph | None, *, count: int = 100, seed=0,
                      speed_mps: float = 0.6, ts_s: float = 0.1, clearance_m: float = 0.3,
                      max_turn_rate_radps: float = 1.0,
                      sampling: str = "default") -> tuple[Trajectory, ...]:
    """Waypoint-to-waypoint walks along the shortest lane paths of a navigation graph.

    Parameters
    ----------
    plan : FloorPlan
        The level the lanes belong to (same frame).
    lanes : LaneGraph
        Needs at least one lane and two named waypoints joined by lanes.
    count : int
        Number of trajectories (>= 0).
    seed : int, np.random.Generator or None
        Order of the waypoint pairs; same seed, same trajectories.
    speed_mps, ts_s : float
        Nominal speed [m/s] and sampling period [s].
    clearance_m : float
        Every sample is at least this far from every wall and the free-space boundary [m].
    max_turn_rate_radps : float
        Bound on |omega| [rad/s].
    sampling : {"default", "iid"}
        ``"default"``: every usable route once (seeded order) before any repeats, so
        ``count`` = the number of usable routes walks each route exactly once.
        ``"iid"``: every trajectory an independent, uniformly drawn usable route (with
        replacement).

    Returns
    -------
    tuple of Trajectory
        Names ``lanes-0000 <from>-><to>``...

    Raises
    ------
    InputError
        No lanes or fewer than two waypoints (naming the graph's source: the file and
        level), no pair of waypoints with a usable route, bad parameters.

    Notes
    -----
    (1) Every ordered pair of distinct waypoints joined by lanes (one-way lanes respected)
    gets its shortest lane path (Dijkstra, ``scipy.sparse.csgraph``, lengths in metres).
    (2) The path's corners become circular arcs of radius ``1.1 speed / max_turn_rate``
    (the tightest the motion model allows, with 10 % margin) where the lane segments are
    long enough, else the path is smoothed with a Gaussian of that width (doubled up to
    twice); the unicycle follows the curve (heading from the curve, positions
    integrated), so it starts on the first waypoint heading along the first lane. (3) A
    route is usable when every sample has ``clearance_m`` (exact
    :meth:`FloorPlan.clearance`, inside the free space) and |omega| <= the bound; the
    others are skipped with a warning naming them (lanes into lifts cross the lift wall).
    (4) The trajectories run through the usable routes in seeded random order, every route
    once before any repeats (lane paths are deterministic, so ``count`` above the number of
    routes repeats routes, which is a warning naming both numbers).
    """

    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise InputError(f"lane trajectories: count must be an integer >= 0, got {count!r}")
    speed_mps = _check_pos("speed_mps", speed_mps)
    ts_s = _check_pos("ts_s", ts_s)
    clearance_m = _check_pos("clearance_m", clearance_m, allow_zero=True)
    max_turn_rate_radps = _check_pos("max_turn_rate_radps", max_turn_rate_radps)
    sampling = check_sampling(sampling)
    if lanes is None:
        raise InputError(f"floor plan {plan.name!r} has no lane graph; [trajectories] kind = "
                         f"'lanes' needs [floorplan] kind = 'rmf_building'")
    if lanes.n_lanes == 0:
        raise InputError(f"{lanes.source} has no lanes; [trajectories] kind = 'lanes' needs "
                         f"the level's lane graph")
    if len(lanes.waypoints) < 2:
        raise InputError(f"{lanes.source} has {len(lanes.waypoints)} named lane vertex "
                         f"(waypoint); [trajectories] kind = 'lanes' needs at least two")
    rng = np.random.default_rng(seed)
    if count == 0:
        return ()
    bound = max_turn_rate_radps * (1 - 1e-9)
    ds = min(0.02, speed_mps * ts_s / 4)
    routes, skipped = [], []
    for a_name, a in lanes.waypoints:
        pred = lanes.routes_from(a)
        for b_name, b in lanes.waypoints:
            if a == b:
                continue
            nodes = lanes.route(a, b, pred)
            if nodes is None:
                skipped.append((a_name, b_name, "no lane path"))
                continue
            res, how = _lane_samples(lanes.xy[nodes], speed=speed_mps, ts=ts_s, bound=bound,
                                     ds=ds)
            if res is None:
                skipped.append((a_name, b_name, "turn rate"))
                continue
            xy = res[0]
            inside = plan.contains(xy)
            clr = np.where(inside, plan.clearance(xy), -np.inf)
            if clr.min() < clearance_m:
                k = int(np.argmin(clr))
                skipped.append((a_name, b_name, f"clearance {max(clr[k], 0.0):.2f} m at "
                                f"({xy[k, 0]:.2f}, {xy[k, 1]:.2f})"))
                continue
            routes.append((a_name, b_name, res, how))
    no_path = sum(1 for s in skipped if s[2] == "no lane path")
    blocked = [s for s in skipped if s[2] != "no lane path"]
    if blocked:
        n_turn = sum(1 for s in blocked if s[2] == "turn rate")
        log.warning("%s: %d of %d waypoint routes are skipped (%d over the turn-rate bound "
                    "%.3g deg/s at %.3g m/s, %d lacking clearance %.3g m; %d pairs not joined "
                    "by lanes): %s", lanes.source, len(blocked), len(routes) + len(blocked),
                    n_turn, math.degrees(max_turn_rate_radps), speed_mps,
                    len(blocked) - n_turn, clearance_m, no_path,
                    "; ".join(f"{a}->{b}: {why}" for a, b, why in blocked[:5])
                    + (" ..." if len(blocked) > 5 else ""))
    if not routes:
        raise InputError(f"{lanes.source}: no usable lane route between its "
                         f"{len(lanes.waypoints)} waypoints ({no_path} pairs not joined by "
                         f"lanes; {len(blocked)} lacking clearance_m={clearance_m} or the "
                         f"turn-rate bound, e.g. {blocked[0] if blocked else '-'})")
    if sampling == "iid":
        order = rng.integers(0, len(routes), size=count)
    else:
        order = np.concatenate([rng.permutation(len(routes))
                                for _ in range(-(-count // len(routes)))])[:count]
    _repeat_warning(count, len(routes), f"lane trajectories on {plan.name}")
    out = []
    for k, r in enumerate(order):
        a_name, b_name, (xy, theta, v, omega), _ = routes[int(r)]
        ends = plan.room_of(xy[[0, -1]])
        out.append(Trajectory(xy=xy, theta=theta, v=v, omega=omega, ts_s=ts_s,
                              name=f"lanes-{k:04d} {a_name}->{b_name}",
                              start_room=int(ends[0]), end_room=int(ends[1])))
    log.info("lane trajectories on %s: %d made from %d routes (%d with arcs), %d pairs not "
             "joined, %d skipped", plan.name, len(out), len(routes),
             sum(r[3] == "arcs" for r in routes), no_path, len(blocked))
    return tuple(out)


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

    tol_m = _check_pos("tol_m", tol_m, allow_zero=True)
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


# -- CSV ----------------------------------------------------------------------------------


def save_trajectories_csv(path: str | Path, trajs: Sequence[Trajectory]) -> None:
    """Write trajectories to CSV (columns in the module docstring; atomic write).

    Floats are written with ``repr`` so that a load gives back the same numbers.
    """

    with atomic_open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for t in trajs:
            for k in range(t.n_steps):
                w.writerow([t.name, k, repr(float(t.xy[k, 0])), repr(float(t.xy[k, 1])),
                            repr(float(t.theta[k])), repr(float(t.v[k])),
                            repr(float(t.omega[k]))])


def _open_csv(path, where: str):
    """``path``'s text, for ``csv.reader`` (:func:`_csv_reader`); a missing or unreadable
    file, or one that is not UTF-8 text, is one InputError naming ``where``."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{where} does not exist") from None
    except OSError as exc:
        raise InputError(f"{where} cannot be read: {exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{where} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                         f"{exc.start}); expected a CSV file") from None
    return io.StringIO(text, newline="")


def _csv_reader(fh, where: str):
    """``csv.reader`` rows of ``fh``; a row the csv module cannot split (a NUL byte, an
    unclosed quote at the end) is one InputError naming ``where`` and the line."""
    reader = csv.reader(fh)
    try:
        yield from reader
    except csv.Error as exc:
        raise InputError(f"{where} line {reader.line_num}: not a CSV row ({exc})") from None


#: Largest absolute coordinate [m] and time [s] of a CSV row: 10^7 m is beyond any
#: building's map frame; 10^9 s is 31 years of logging. Beyond them path lengths and step
#: counts overflow (a waypoint time of 1e308 gave an OverflowError).
_MAX_COORD_M = 1e7
_MAX_TIME_S = 1e9
#: Bytes per trajectory step while paths are built and held (as
#: :data:`lpopt.scenario._TRAJ_BYTES_PER_STEP`).
_BYTES_PER_STEP = 64


def load_trajectories_csv(path: str | Path, *, ts_s: float, plan: FloorPlan | None = None,
                          tol_m: float = 0.01, tol_rad: float = 1e-3,
                          default_weight: float = 1.0) -> tuple[Trajectory, ...]:
    """Read trajectories from CSV and validate them.

    Parameters
    ----------
    path : str or Path
    ts_s : float
        Sampling period of the file [s].
    plan : FloorPlan, optional
        When given, every trajectory must stay in its free space (:func:`check_in_free_space`:
        samples and the segments between them, 1 mm tolerance); start and end rooms are set.
    tol_m, tol_rad : float
        Largest allowed one-step mismatch with the discrete unicycle (module docstring), in
        position [m] and heading [rad]: samples must be ``v ts`` apart along their heading.
    default_weight : float
        Weight of a trajectory without a value in the optional ``weight`` column (> 0).

    Returns
    -------
    tuple of Trajectory
        In the order of first appearance.

    Raises
    ------
    InputError
        Missing file or column, non-numeric or non-finite value, steps not 0..K-1 in order,
        kinematically inconsistent spacing, sample outside the free space; the message names
        the file, the trajectory and the step.
    """
    path = Path(path)
    ts_s = _check_pos("ts_s", ts_s)
    where = f"trajectory CSV {str(path)!r}"
    fh = _open_csv(path, where)
    groups: dict[str, list] = {}
    with fh:
        reader = _csv_reader(fh, where)
        header = next(reader, None)
        if header is None:
            raise InputError(f"{where} is empty; expected header {','.join(CSV_COLUMNS)}")
        header = [h.strip() for h in header]
        missing = [c for c in CSV_COLUMNS if c not in header]
        if missing:
            raise InputError(f"{where} is missing column {missing[0]!r}; expected columns "
                             f"{','.join(CSV_COLUMNS)}, got {','.join(header)}")
        col = {c: header.index(c) for c in CSV_COLUMNS}
        w_col = header.index("weight") if "weight" in header else None
        weights: dict[str, float] = {}
        for line_no, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) < len(header):
                raise InputError(f"{where} line {line_no}: expected {len(header)} fields, got "
                                 f"{len(row)}")
            name = row[col["trajectory"]].strip()
            try:
                step = int(row[col["step"]])
                vals = [float(row[col[c]]) for c in CSV_COLUMNS[2:]]
            except ValueError:
                raise InputError(f"{where} line {line_no}: step must be an integer and "
                                 f"x_m..omega_radps numbers, got {row}") from None
            if not all(math.isfinite(v) for v in vals):
                raise InputError(f"{where} line {line_no}: values must be finite, got {row}")
            if max(abs(vals[0]), abs(vals[1])) > _MAX_COORD_M:
                raise InputError(f"{where} line {line_no}: x_m, y_m must be within "
                                 f"{_MAX_COORD_M:g} m of the origin, got {row}")
            if w_col is not None:
                weights[name] = _row_weight(row[w_col], weights.get(name), where, line_no,
                                            name)
            g = groups.setdefault(name, [])
            if step != len(g):
                raise InputError(f"{where} line {line_no}: trajectory {name!r} step must be "
                                 f"{len(g)} (steps run 0..K-1 in order), got {step}")
            g.append(vals)
    if not groups:
        raise InputError(f"{where} has a header but no rows; expected one row per sample "
                         f"({','.join(CSV_COLUMNS)})")
    out = []
    for name, rows in groups.items():
        a = np.asarray(rows, dtype=float)
        t = Trajectory(xy=a[:, 0:2], theta=a[:, 2], v=a[:, 3], omega=a[:, 4], ts_s=ts_s,
                       name=name, weight=weights.get(name, default_weight))
        pos_err, head_err = kinematic_residual(t)
        if pos_err > tol_m or head_err > tol_rad:
            k = _first_bad_step(t, tol_m, tol_rad)
            raise InputError(f"{where}: trajectory {name!r} step {k} is inconsistent with the "
                             f"unicycle model at ts_s={ts_s} (mismatch {pos_err:.4g} m, "
                             f"{head_err:.4g} rad; allowed {tol_m} m, {tol_rad} rad): samples "
                             f"must be v*ts apart along their heading")
        out.append(t)
    if plan is not None:
        check_in_free_space(plan, out, where=where)
        rooms = [plan.room_of(t.xy[[0, -1]]) for t in out]
        out = [dataclasses.replace(t, start_room=int(r[0]), end_room=int(r[1]))
               for t, r in zip(out, rooms)]
    return tuple(out)


def _first_bad_step(t: Trajectory, tol_m: float, tol_rad: float) -> int:
    pred = _integrate(t.xy[0], t.theta, t.v, t.omega, t.ts_s)
    step = pred[1:] - pred[:-1]
    pos = np.linalg.norm(t.xy[:-1] + step - t.xy[1:], axis=1)
    head = np.abs(_wrap(t.theta[:-1] + t.omega[:-1] * t.ts_s - t.theta[1:]))
    return int(np.flatnonzero((pos > tol_m) | (head > tol_rad))[0])


def _row_weight(text: str, previous: float | None, where: str, line_no: int,
                name: str) -> float:
    """The ``weight`` field of one CSV row: a number > 0, the same on every row of a path."""
    try:
        w = float(text)
    except ValueError:
        raise InputError(f"{where} line {line_no}: weight must be a number > 0, got "
                         f"{text!r}") from None
    if not math.isfinite(w) or w <= 0:
        raise InputError(f"{where} line {line_no}: weight must be a finite number > 0, got "
                         f"{text!r}")
    if previous is not None and w != previous:
        raise InputError(f"{where} line {line_no}: trajectory {name!r} has weight {w:g} here "
                         f"but {previous:g} on an earlier row; give one weight per trajectory")
    return w


#: Columns of a waypoint / odometry CSV; ``t_s`` and ``weight`` are optional.
WAYPOINT_COLUMNS = ("trajectory", "x_m", "y_m")


def _jitter_polyline(poly: np.ndarray, offset_m: float) -> np.ndarray:
    """The polyline moved sideways by ``offset_m`` (left of the direction of travel > 0).

    Each vertex moves along the bisector of its two segment normals, scaled so that both
    segments stay exactly ``offset_m`` from the originals (a mitred parallel curve); the
    direction of travel is kept.
    """
    if offset_m == 0.0 or len(poly) < 2:
        return poly.copy()
    d = np.diff(poly, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    nrm = np.column_stack([-u[:, 1], u[:, 0]])
    vert = np.empty_like(poly)
    vert[0], vert[-1] = nrm[0], nrm[-1]
    if len(poly) > 2:
        b = nrm[:-1] + nrm[1:]
        cos_half = np.maximum(np.linalg.norm(b, axis=1) / 2, 0.2)  # mitre limit 5x
        b_len = np.linalg.norm(b, axis=1)
        b_unit = np.where(b_len[:, None] > 1e-12, b / np.maximum(b_len, 1e-12)[:, None],
                          nrm[:-1])
        vert[1:-1] = b_unit / cos_half[:, None]
    return poly + offset_m * vert


def waypoint_trajectories(path: str | Path, *, speed_mps: float, ts_s: float,
                          max_turn_rate_radps: float, jitter_m: float = 0.0, copies: int = 1,
                          seed=0, default_weight: float = 1.0,
                          plan: FloorPlan | None = None, sampling: str = "default",
                          count: int | None = None) -> tuple[Trajectory, ...]:
    """Trajectories the unicycle can follow, from waypoints or logged odometry in a CSV.

    Parameters
    ----------
    path : str or Path
        CSV with columns ``trajectory, x_m, y_m`` and optionally ``t_s`` (a timestamp per
        row, strictly increasing within a trajectory: logged odometry) and ``weight``
        (> 0, one value per trajectory). Rows of a trajectory are consecutive; with ``t_s``
        they may come in any order and are sorted by it.
    speed_mps, ts_s : float
        Walking speed [m/s] (with ``t_s``: the log's mean speed, path length over duration,
        instead) and sampling period [s] of the result.
    max_turn_rate_radps : float
        Bound on |omega| [rad/s].
    jitter_m : float
        Standard deviation of a seeded sideways offset of each copy [m], drawn once per
        copy and clipped to 2 standard deviations, so copies of one path through a corridor
        are spread across it instead of lying on one line. 0: no offset.
    copies : int
        Trajectories made from each path of the file (>= 1), named ``<name>#<copy>`` when
        more than one.
    seed : int, Generator or None
        Seed of the offsets.
    default_weight : float
        Weight of a trajectory without a ``weight`` value.
    plan : FloorPlan, optional
        When given, every trajectory must stay in its free space
        (:func:`check_in_free_space`); start and end rooms are set.
    sampling : {"default", "iid"}
        ``"default"``: ``copies`` trajectories of every path, in file order. ``"iid"``:
        ``count`` trajectories, each a uniformly drawn path of the file (with replacement)
        with its own sideways offset draw, named ``<name>#<k>`` (k the trajectory's index);
        without ``jitter_m`` the draws repeat the file's paths exactly.
    count : int, optional
        ``sampling = "iid"``: number of draws (>= 1; default: paths in the file x
        ``copies``). Unused by ``"default"``.

    Returns
    -------
    tuple of Trajectory
        Sampled every ``ts_s``, consistent with the discrete unicycle to rounding error.
        More trajectories than distinct paths without ``jitter_m`` are a warning (exact
        repeats).

    Raises
    ------
    InputError
        Missing file or column, bad number, fewer than two distinct points, timestamps not
        increasing, a path that cannot be followed within the turn-rate bound, a path that
        leaves the free space (naming the trajectory and the point).

    Notes
    -----
    The same construction as lane paths (:func:`lane_trajectories`): the polyline's corners
    become circular arcs of radius ``1.1 v / max_turn_rate`` where the segments are long
    enough (a right-angle corner needs 1.1 v / max_turn_rate of straight line on both
    sides), else the polyline is smoothed with a Gaussian of that width (up to four times
    wider) until the bound holds; the unicycle then follows the curve (heading from the
    curve, positions integrated at ``ts_s``), so every step satisfies the motion model.
    The result starts on the first point heading along the first segment and ends within
    about one step of the last point.
    """
    path = Path(path)
    speed_mps = _check_pos("speed_mps", speed_mps)
    ts_s = _check_pos("ts_s", ts_s)
    max_turn_rate_radps = _check_pos("max_turn_rate_radps", max_turn_rate_radps)
    jitter_m = _check_pos("jitter_m", jitter_m, allow_zero=True)
    if isinstance(copies, bool) or not isinstance(copies, int) or copies < 1:
        raise InputError(f"copies must be an integer >= 1, got {copies!r}")
    sampling = check_sampling(sampling)
    if count is not None and (isinstance(count, bool) or not isinstance(count, int)
                              or count < 1):
        raise InputError(f"waypoint trajectories: count must be an integer >= 1, got "
                         f"{count!r}")
    where = f"waypoint CSV {str(path)!r}"
    fh = _open_csv(path, where)
    groups: dict[str, list] = {}
    lines: dict[str, list] = {}
    weights: dict[str, float] = {}
    with fh:
        reader = _csv_reader(fh, where)
        header = next(reader, None)
        if header is None:
            raise InputError(f"{where} is empty; expected header "
                             f"{','.join(WAYPOINT_COLUMNS)}[,t_s][,weight]")
        header = [h.strip() for h in header]
        missing = [c for c in WAYPOINT_COLUMNS if c not in header]
        if missing:
            raise InputError(f"{where} is missing column {missing[0]!r}; expected columns "
                             f"{','.join(WAYPOINT_COLUMNS)}[,t_s][,weight], got "
                             f"{','.join(header)}")
        col = {c: header.index(c) for c in (*WAYPOINT_COLUMNS, "t_s", "weight") if c in header}
        has_t = "t_s" in col
        seen_done: set = set()
        last = None
        for line_no, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) < len(header):
                raise InputError(f"{where} line {line_no}: expected {len(header)} fields, got "
                                 f"{len(row)}")
            name = row[col["trajectory"]].strip()
            try:
                vals = [float(row[col["x_m"]]), float(row[col["y_m"]])]
                if has_t:
                    vals.append(float(row[col["t_s"]]))
            except ValueError:
                raise InputError(f"{where} line {line_no}: x_m, y_m"
                                 f"{', t_s' if has_t else ''} must be numbers, got "
                                 f"{row}") from None
            if not all(math.isfinite(v) for v in vals):
                raise InputError(f"{where} line {line_no}: values must be finite, got {row}")
            if max(abs(vals[0]), abs(vals[1])) > _MAX_COORD_M:
                raise InputError(f"{where} line {line_no}: x_m, y_m must be within "
                                 f"{_MAX_COORD_M:g} m of the origin, got {row}")
            if has_t and abs(vals[2]) > _MAX_TIME_S:
                raise InputError(f"{where} line {line_no}: t_s must be within "
                                 f"{_MAX_TIME_S:g} s of 0, got {row[col['t_s']]!r}")
            if name != last:
                if name in seen_done:
                    raise InputError(f"{where} line {line_no}: rows of trajectory {name!r} "
                                     f"must be consecutive")
                if last is not None:
                    seen_done.add(last)
                last = name
            if "weight" in col:
                weights[name] = _row_weight(row[col["weight"]], weights.get(name), where,
                                            line_no, name)
            groups.setdefault(name, []).append(vals)
            lines.setdefault(name, []).append(line_no)
    if not groups:
        raise InputError(f"{where} has no rows")
    rng = np.random.default_rng(seed)
    bound = max_turn_rate_radps * (1 - 1e-9)
    out = []
    prepared = []  # (name, polyline, speed, weight) per path of the file

    def follow(poly, speed, ds, label, weight):
        off = 0.0
        if jitter_m > 0:
            off = float(np.clip(rng.normal(0.0, jitter_m), -2 * jitter_m, 2 * jitter_m))
        res, _ = _lane_samples(_jitter_polyline(poly, off), speed=speed, ts=ts_s,
                               bound=bound, ds=ds)
        if res is None:
            raise InputError(f"{where}: trajectory {label!r} cannot be followed with "
                             f"|omega| <= {math.degrees(max_turn_rate_radps):g} deg/s at "
                             f"{speed:.3g} m/s (its corners are too close together); "
                             f"raise [trajectories] max_turn_rate_deg_s or add room "
                             f"between the corners")
        xy, theta, v, omega = res
        out.append(Trajectory(xy=xy, theta=theta, v=v, omega=omega, ts_s=ts_s, name=label,
                              weight=weight))

    for name, rows in groups.items():
        a = np.asarray(rows, dtype=float)
        speed = speed_mps
        if has_t:
            order = np.argsort(a[:, 2], kind="stable")
            a = a[order]
            dt = np.diff(a[:, 2])
            if np.any(dt <= 0):
                k = int(np.flatnonzero(dt <= 0)[0])
                raise InputError(f"{where} line {lines[name][order[k + 1]]}: trajectory "
                                 f"{name!r} repeats the timestamp t_s = {a[k + 1, 2]:g}; "
                                 f"timestamps must increase")
        poly = a[:, :2]
        keep = np.concatenate([[True], np.linalg.norm(np.diff(poly, axis=0), axis=1) > 1e-9])
        poly = poly[keep]
        if len(poly) < 2:
            raise InputError(f"{where}: trajectory {name!r} needs at least two distinct "
                             f"points, got {len(poly)}")
        length = float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum())
        if has_t:
            speed = length / float(a[-1, 2] - a[0, 2])
            if not 0.01 <= speed <= 5.0:
                raise InputError(f"{where}: trajectory {name!r} has a mean speed of "
                                 f"{speed:.3g} m/s from its timestamps; expected 0.01-5 m/s "
                                 f"(a walker that moves)")
        if length < speed * ts_s:
            raise InputError(f"{where}: trajectory {name!r} is {length:.3g} m long, shorter "
                             f"than one step ({speed * ts_s:.3g} m at ts_s = {ts_s:g})")
        weight = weights.get(name, default_weight)
        ds = min(0.02, speed * ts_s / 4)
        prepared.append((name, poly, speed, weight, ds))
    # the steps every trajectory will hold, before any is made (copies or count x the
    # file's paths)
    steps = [float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum()) / (speed * ts_s) + 1
             for _, poly, speed, _, _ in prepared]
    n_traj = len(prepared) * copies if sampling == "default" or count is None else count
    total = (copies * sum(steps) if sampling == "default" or count is None
             else count * max(steps))
    check_memory([(f"{total:.3g} trajectory steps ({n_traj} trajectories: "
                   + (f"{len(prepared)} paths of {where} x copies = {copies}"
                      if sampling == "default" or count is None
                      else f"count = {count} draws of the {len(prepared)} paths of {where}")
                   + f", ts_s = {ts_s:g})", total * _BYTES_PER_STEP)],
                 "the waypoint trajectories")
    if sampling == "default":
        for name, poly, speed, weight, ds in prepared:
            for c in range(copies):
                follow(poly, speed, ds, name if copies == 1 else f"{name}#{c}", weight)
    if sampling == "iid":
        for k in range(len(prepared) * copies if count is None else count):
            name, poly, speed, weight, ds = prepared[int(rng.integers(len(prepared)))]
            follow(poly, speed, ds, f"{name}#{k}", weight)
    if jitter_m == 0:
        _repeat_warning(len(out), len(prepared), where)
    if plan is not None:
        check_in_free_space(plan, out, where=where)
        rooms = [plan.room_of(t.xy[[0, -1]]) for t in out]
        out = [dataclasses.replace(t, start_room=int(r[0]), end_room=int(r[1]))
               for t, r in zip(out, rooms)]
    return tuple(out)
