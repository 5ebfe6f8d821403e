"""The clauses of one trajectory, or of one walker's trips walked in order (seed Sec. III-A).

For trajectory T_i with poses k = 0..K-1 and visible-candidate sets V_k, every start q
(q = 0, the known initial pose, and every q with V_q non-empty) sets P = P_reset and runs
predict + encoder (+ wall) updates for k = q+1, q+2, ...; at the first k with f(P_k) > xi
the clause S = V_{q+1} ∪ ... ∪ V_k is emitted and that start stops. A start that reaches the
end of the trajectory emits nothing. An empty S means that no placement can meet the bound.

That is ``[trajectories] start = "known"``. The other start assumptions (docs/model.md,
"Where a path starts") change only the first pose and the chaining: ``marker`` (the pose is
unknown until a sighting: the clause ``V_0``, start and stop step 0, then the usual starts),
``given`` (``P_0`` from ``start_sigma_m`` and ``start_sigma_theta_deg``; the clause ``V_0``
when ``f(P_0) > xi``) and ``chained`` (one walker's trips concatenated into one chain,
:func:`chain_clauses`, P carried across the junctions).

Two implementations of the same semantics live here:

- :func:`trajectory_clauses` — the compiled kernel (:mod:`lpopt._kernels`): all active starts
  of a trajectory propagated together, sequential scalar Kalman updates;
- :func:`trajectory_clauses_reference` — the naive per-start loop in numpy with the stacked
  Joseph-form update and Python set unions, kept for tests and benchmarks.

:mod:`lpopt.coverage` runs them over every trajectory of a scenario.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import _kernels
from .config import CameraConfig, NoiseConfig, PlacementConfig, RgbdConfig, RobotConfig
from .errors import InputError
from .scenario import Environment, Scenario, xi_along, zone_regions
from .sensors.ekf import (
    given_start_covariance,
    measurement_update,
    reference_step,
    reset_covariance,
    reset_covariances,
)
from .sensors.linearise import concat_linearised, linearise
from .sensors.visibility import visible_candidates

__all__ = ["SensorSetup", "TrajectoryClauses", "trajectory_clauses", "chain_clauses",
           "trajectory_clauses_reference", "chain_clauses_reference",
           "setup_from_environment"]



@dataclass(frozen=True)
class SensorSetup:
    """Everything the per-trajectory work needs besides the trajectory itself.

    Attributes
    ----------
    walls : (W, 2, 2) float64
        Wall segments [m].
    candidates : (C, 2) float64
        Candidate landmark locations [m].
    robot, noise, camera, rgbd, placement
        The scenario's config sections (:mod:`lpopt.config`).
    reset_base : (5, 5) float64, optional
        P_reset at heading 0, computed once here so that worker processes do not each
        solve for it again.
    zones : tuple of (shapely geometry, float)
        The ``[[zones]]`` bounds (:func:`lpopt.scenario.zone_regions`); empty: the bound is
        ``placement.xi_m`` everywhere.
    start : str
        ``[trajectories] start``: ``"known"`` (P_reset at step 0), ``"marker"``, ``"given"``
        or ``"chained"`` (docs/model.md, "Where a path starts"). A chain's first trip starts
        as ``"known"``; the chaining itself is :class:`lpopt.clause_jobs.ClauseJob`'s.
    start_cov : (5, 5) float64, optional
        ``start = "given"``: P_0 (:func:`lpopt.sensors.ekf.given_start_covariance`).
    """

    walls: np.ndarray
    candidates: np.ndarray
    robot: RobotConfig
    noise: NoiseConfig
    camera: CameraConfig
    rgbd: RgbdConfig
    placement: PlacementConfig
    reset_base: np.ndarray | None = None
    zones: tuple = ()
    start: str = "known"
    start_cov: np.ndarray | None = None

    @property
    def use_walls(self) -> bool:
        return bool(self.rgbd.enabled)

    def xi_steps(self, states: np.ndarray) -> np.ndarray:
        """The bound xi at every step of ``states`` (K, 5) [m], shape (K,)."""
        return xi_along(self.zones, self.placement.xi_m, states[:, :2])


@dataclass(frozen=True)
class TrajectoryClauses:
    """Clauses emitted along one trajectory.

    Attributes
    ----------
    indptr : (S+1,) int64 and indices : (nnz,) int32
        CSR rows of the clauses (sorted candidate indices per row).
    starts, stops : (S,) int64
        Start step q and first violating step k of each clause (S = V_{q+1} ∪ ... ∪ V_k);
        ``q = k = 0`` is the clause ``V_0`` of a first pose that must see a marker
        (``start = "marker"``, or ``"given"`` with ``f(P_0) > xi``). Along a chain
        (:func:`chain_clauses`) the steps are the chain's (``offsets``).
    n_starts : int
        Number of starts simulated (including those that reached the end).
    offsets : (T+1,) int64, optional
        A chain of T trips: trip j is the chain's steps ``offsets[j] .. offsets[j+1]-1``;
        None for one trajectory.
    """

    indptr: np.ndarray
    indices: np.ndarray
    starts: np.ndarray
    stops: np.ndarray
    n_starts: int
    offsets: np.ndarray | None = None

    @property
    def n_clauses(self) -> int:
        return int(self.starts.shape[0])

    def as_sets(self) -> list[tuple[int, int, frozenset]]:
        """(start, stop, clause) triples, for comparisons in tests."""
        return [
            (int(q), int(k), frozenset(self.indices[self.indptr[i]:self.indptr[i + 1]].tolist()))
            for i, (q, k) in enumerate(zip(self.starts, self.stops))
        ]


def _prepare(states: np.ndarray, ts_s: float, setup: SensorSetup):
    lin = linearise(states, ts_s, setup.robot, setup.noise,
                    walls=setup.walls if setup.use_walls else None,
                    rgbd=setup.rgbd if setup.use_walls else None)
    vis = visible_candidates(states[:, :3], setup.candidates, setup.walls, setup.camera)
    vis = sp.csr_matrix(vis, dtype=bool)
    vis.sort_indices()
    is_start = np.diff(vis.indptr) > 0
    is_start[0] = True
    P0 = reset_covariances(states[:, 2], setup.robot, setup.noise, setup.camera,
                           base=setup.reset_base)
    return lin, vis, is_start, P0


def _check_reset(P0: np.ndarray, xi: np.ndarray) -> None:
    f0 = float(np.sqrt(np.max(np.linalg.eigvalsh(P0[0, :2, :2]))))
    xi_min = float(np.min(xi)) if np.size(xi) else np.inf
    if not f0 <= xi_min:
        raise InputError(
            f"[placement] xi_m (and every [[zones]] xi_m on a trajectory) must be at least the "
            f"uncertainty right after a detection, f(P_reset) = {f0:.4g} m; got "
            f"xi_m = {xi_min:.4g} m"
        )


def _first_pose_clause(setup: SensorSetup, P0_0: np.ndarray, xi0: float):
    """The first pose's rule (docs/model.md, "Where a path starts").

    Returns ``(P, v0)``: ``P`` the covariance of the start at step 0 (None: step 0 is a
    start only when a candidate is in view, from P_reset), and ``v0`` whether the clause
    ``V_0`` (start and stop step 0) is emitted: ``marker`` always, ``given`` when
    ``f(P_0) > xi``; ``known`` (and a chain's first trip) P_reset, no ``V_0``.
    """
    if setup.start == "marker":
        return None, True
    if setup.start == "given":
        P = np.asarray(setup.start_cov, dtype=np.float64)
        if np.sqrt(np.max(np.linalg.eigvalsh(P[:2, :2]))) > xi0:
            return None, True
        return P, False
    return P0_0, False


def _concat(parts, setup: SensorSetup):
    """Linearisation, visible sets, starts, P_reset and bound of a chain of trips.

    ``parts`` is a sequence of ``(states, ts_s)``. One part: exactly :func:`_prepare`'s
    arrays. Several: the trips' arrays one after another, which is the junction rule
    (docs/model.md, "Where a path starts"): ``F[0] = I`` and ``Q[0] = 0`` of every trip
    (:func:`lpopt.sensors.linearise.linearise`), so P crosses a junction unchanged and is
    updated with the first pose's measurements of the next trip; a junction step is a start
    when a candidate is in view there.
    """
    prepared = [_prepare(states, ts_s, setup) for states, ts_s in parts]
    xis = [setup.xi_steps(states) for states, _ in parts]
    offsets = np.zeros(len(parts) + 1, np.int64)
    offsets[1:] = np.cumsum([states.shape[0] for states, _ in parts])
    if len(parts) == 1:
        lin, vis, is_start, P0 = prepared[0]
        return lin, vis, is_start, P0, xis[0], offsets
    lin = concat_linearised([p[0] for p in prepared])
    vis = sp.vstack([p[1] for p in prepared], format="csr")
    vis.sort_indices()
    is_start = np.diff(vis.indptr) > 0
    is_start[0] = True  # the walker's first trip starts at a known pose
    P0 = np.concatenate([p[3] for p in prepared])
    return lin, vis, is_start, P0, np.concatenate(xis), offsets


def _chain_clauses(parts, setup: SensorSetup) -> TrajectoryClauses:
    lin, vis, is_start, P0, xi, offsets = _concat(parts, setup)
    _check_reset(P0, xi)
    P_first, v0 = _first_pose_clause(setup, P0[0], float(xi[0]))
    if P_first is None:
        is_start[0] = vis.indptr[1] > vis.indptr[0]
    elif P_first is not P0[0]:
        P0 = P0.copy()
        P0[0] = P_first
    starts, stops = _kernels.violation_steps(
        np.ascontiguousarray(lin.F, dtype=np.float64), np.ascontiguousarray(lin.Q, dtype=np.float64),
        np.ascontiguousarray(lin.meas_ptr, dtype=np.int64),
        np.ascontiguousarray(lin.meas_h, dtype=np.float64).reshape(-1, 5),
        np.ascontiguousarray(lin.meas_var, dtype=np.float64),
        np.ascontiguousarray(P0), is_start, xi * xi,  # per step; constant without zones
    )
    hit = stops >= 0
    q, k = starts[hit], stops[hit]
    lo = q + 1
    n_starts = int(starts.shape[0])
    if v0:  # the clause V_0: start and stop step 0, before every other (its key is smallest)
        q, k, lo = (np.concatenate([[0], a]).astype(np.int64) for a in (q, k, lo))
        n_starts += 1
    indptr, indices = _kernels.window_unions(
        vis.indptr.astype(np.int64), vis.indices.astype(np.int64), vis.shape[1], lo, k
    )
    return TrajectoryClauses(indptr, indices, q, k, n_starts,
                             None if len(parts) == 1 else offsets)


def trajectory_clauses(states: np.ndarray, ts_s: float, setup: SensorSetup) -> TrajectoryClauses:
    """Clauses of one trajectory with the compiled batched kernel.

    The first pose follows ``setup.start`` (``"chained"`` on one trajectory: ``"known"``,
    the first trip of a walker).

    Parameters
    ----------
    states : (K, 5) float64
        Nominal states [x, y, theta, v, omega] (m, m, rad, m/s, rad/s).
    ts_s : float
        Sampling period [s].
    setup : SensorSetup

    Returns
    -------
    TrajectoryClauses
    """
    return _chain_clauses([(states, ts_s)], setup)


def chain_clauses(parts, setup: SensorSetup) -> TrajectoryClauses:
    """Clauses of one walker's trips walked one after another (``start = "chained"``).

    The trips are one chain (docs/model.md, "Where a path starts"): the first starts at a
    known pose, P is carried across every junction (no prediction across the jump, the next
    trip's first-pose measurements applied), every sighting step is a start, and a start
    that has not exceeded xi by the end of a trip continues into the next, so a clause may
    span trips (its window's visible sets, whichever trips they belong to).

    Parameters
    ----------
    parts : sequence of ((K_j, 5) float64, float)
        Nominal states and sampling period [s] of every trip, in walking order.
    setup : SensorSetup

    Returns
    -------
    TrajectoryClauses
        Steps along the chain; ``offsets`` maps them to the trips.
    """
    parts = list(parts)
    if not parts:
        raise InputError("chain_clauses: a chain needs at least one trip, got none")
    return _chain_clauses(parts, setup)


def chain_clauses_reference(parts, setup: SensorSetup) -> TrajectoryClauses:
    """The naive reference of :func:`chain_clauses` and of the start rules.

    One start at a time over the trips in order, numpy only: every trip linearised on its
    own, P carried across a junction by the stacked update of the next trip's first-pose
    rows alone (no prediction), the clause a Python set union. Slow by design.
    """
    parts = list(parts)
    if not parts:
        raise InputError("chain_clauses_reference: a chain needs at least one trip, got none")
    prepared = [_prepare(states, ts_s, setup) for states, ts_s in parts]
    xis = [setup.xi_steps(states) for states, _ in parts]
    for p, xi in zip(prepared, xis):
        _check_reset(p[3], xi)
    # every position (trip, step) of the chain, in walking order
    pos = [(j, k) for j, (states, _) in enumerate(parts) for k in range(states.shape[0])]
    vis_sets = [set(p[1].indices[p[1].indptr[k]:p[1].indptr[k + 1]].tolist())
                for p in prepared for k in range(p[1].shape[0])]
    n = len(pos)
    rows, q_out, k_out = [], [], []
    n_starts = 0
    P_first, v0 = _first_pose_clause(setup, prepared[0][3][0], float(xis[0][0]))
    if v0:
        n_starts += 1
        rows.append(sorted(vis_sets[0]))
        q_out.append(0)
        k_out.append(0)
    for s in range(n):
        if s == 0:
            if P_first is None and not vis_sets[0]:
                continue
            P = (prepared[0][3][0] if P_first is None else P_first).copy()
        elif vis_sets[s]:
            j, k = pos[s]
            P = prepared[j][3][k].copy()
        else:
            continue
        n_starts += 1
        for t in range(s + 1, n):
            j, k = pos[t]
            lin = prepared[j][0]
            if k == 0:  # junction: the next trip's first-pose rows only
                a, b = lin.meas_ptr[0], lin.meas_ptr[1]
                P = measurement_update(P, lin.meas_h[a:b], lin.meas_var[a:b])
            else:
                P = reference_step(lin, P, k)
            if np.sqrt(np.max(np.linalg.eigvalsh(P[:2, :2]))) > xis[j][k]:
                rows.append(sorted(set().union(*vis_sets[s + 1:t + 1])))
                q_out.append(s)
                k_out.append(t)
                break
    indptr = np.zeros(len(rows) + 1, np.int64)
    indptr[1:] = np.cumsum([len(r) for r in rows])
    indices = np.array([j for r in rows for j in r], dtype=np.int32)
    offsets = np.zeros(len(parts) + 1, np.int64)
    offsets[1:] = np.cumsum([states.shape[0] for states, _ in parts])
    return TrajectoryClauses(indptr, indices, np.array(q_out, np.int64),
                             np.array(k_out, np.int64), n_starts,
                             None if len(parts) == 1 else offsets)


def trajectory_clauses_reference(states: np.ndarray, ts_s: float,
                                 setup: SensorSetup) -> TrajectoryClauses:
    """The naive reference of :func:`trajectory_clauses`: one start at a time, numpy only.

    Each start is propagated on its own with the stacked (matrix) Kalman update in Joseph
    form, and the clause is a Python set union of the visible sets. Slow by design. The
    first pose follows ``setup.start`` (:func:`chain_clauses_reference` of one trip).
    """
    return chain_clauses_reference([(states, ts_s)], setup)


def setup_from_environment(env: Environment, scenario: Scenario) -> SensorSetup:
    """The :class:`SensorSetup` of a built environment and its scenario."""
    return SensorSetup(
        walls=np.asarray(env.plan.walls, dtype=np.float64),
        candidates=np.asarray(env.candidates, dtype=np.float64),
        robot=scenario.robot, noise=scenario.noise, camera=scenario.camera,
        rgbd=scenario.rgbd, placement=scenario.placement,
        reset_base=reset_covariance(scenario.robot, scenario.noise, scenario.camera, theta=0.0),
        zones=zone_regions(scenario, env.plan),
        start=scenario.trajectories.start,
        start_cov=(given_start_covariance(scenario.trajectories.start_sigma_m,
                                          scenario.trajectories.start_sigma_theta_deg,
                                          scenario.robot, scenario.noise)
                   if scenario.trajectories.start == "given" else None),
    )
