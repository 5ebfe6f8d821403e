"""Clause generation: from a scenario to the set-multicover problem (seed Sec. III-A).

For trajectory T_i with poses k = 0..K-1 and visible-candidate sets V_k, every start q
(q = 0, the known initial pose, and every q with V_q non-empty) sets P = P_reset and runs
predict + encoder (+ wall) updates for k = q+1, q+2, ...; at the first k with f(P_k) > xi
the clause S = V_{q+1} ∪ ... ∪ V_k is emitted and that start stops. A start that reaches the
end of the trajectory emits nothing. An empty S means that no placement can meet the bound:
it is kept (so every solver reports INFEASIBLE naming the row) and listed with its
trajectory and step in :attr:`CoverageResult.empty_clauses`.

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

:func:`build_coverage` runs the trajectories in chunks of about :data:`CHUNK_STEPS` steps
(:meth:`ClauseJob.run_chunk`, in this process, lpopt's spawned process pool or on a Dask
cluster, :mod:`lpopt.cluster`); each chunk's clauses are merged where they are made and
every chunk result is merged into the distinct clauses so far as it arrives
(:class:`lpopt.reduce.RowMerger`), so memory does not grow with the number of trajectories
beyond the merged matrix, and the matrix is the same whatever the chunks and engine.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import logging
import os
import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import _kernels
from ._io import progress
from .checks import check_memory, release_free_memory
from .cluster import dask_client, process_pool, resolve_scheduler, run_pool, run_tasks
from .config import CameraConfig, NoiseConfig, PlacementConfig, RgbdConfig, RobotConfig
from .errors import InfeasibleBoundError, InputError
from .geometry.trajectories import Trajectory
from .problem import CoverageProblem
from .problem_io import load_problem, save_problem
from .reduce import RowMerger, merge_identical_rows, take_rows
from .scenario import Environment, Scenario, build_environment, xi_along, zone_regions
from .sensors.ekf import (
    diffuse_start_covariance,
    given_start_covariance,
    measurement_update,
    reference_step,
    reset_covariance,
    reset_covariances,
    trajectory_states,
)
from .sensors.linearise import concat_linearised, linearise
from .sensors.visibility import visible_candidates

__all__ = [
    "TrajectoryClauses",
    "CoverageResult",
    "SensorSetup",
    "ClauseJob",
    "ChunkClauses",
    "CHUNK_STEPS",
    "chunk_bounds",
    "clause_memory",
    "trajectory_clauses",
    "trajectory_clauses_reference",
    "chain_clauses",
    "chain_clauses_reference",
    "build_coverage",
    "setup_from_environment",
]

log = logging.getLogger(__name__)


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
        as ``"known"``; the chaining itself is :class:`ClauseJob`'s.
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


@dataclass(frozen=True)
class CoverageResult:
    """The coverage problem of a scenario and how it was made.

    Attributes
    ----------
    problem : lpopt.problem.CoverageProblem
        Distinct clauses (rows) x candidates (columns), need 1, unit costs.
    candidates : (C, 2) float64
        Candidate coordinates [m].
    clause_trajectory, clause_start, clause_stop : (R,) int64
        For every row, the trajectory, start step and violating step of its first occurrence.
        Start and stop 0: the first pose's clause ``V_0`` (``[trajectories] start =
        "marker"``, or ``"given"`` when ``f(P_0) > xi``). With ``start = "chained"`` the
        trajectory is the trip of the start, and both steps count from that trip's step 0
        along the walker's chain, so a clause spanning trips has a stop past its trip's end.
    clause_multiplicity : (R,) int64
        How many emitted clauses the row stands for.
    n_trajectories, n_starts, n_clauses_raw : int
    empty_clauses : tuple of (trajectory, start, stop)
        Clauses with no candidate: the bound cannot be met there by any placement.
    runtime_s : float
    scenario : dict
        ``Scenario.to_dict()`` of the scenario that produced it (with the sensor choice).
    cache_key : str
        The coverage cache key it is stored under ("" outside the cache); checked on load.
    trajectory_weight : (T,) float64
        Weight of every trajectory (:attr:`lpopt.geometry.Trajectory.weight`).
    clause_traj_ptr : (R+1,) int64 and clause_traj_idx : (N,) int64
        CSR incidence of rows and trajectories: the distinct trajectories (sorted) whose
        emitted clauses a row stands for. A trajectory stays within xi exactly when every
        row it emits is satisfied (:meth:`trajectories_within`). With ``start = "chained"``
        a clause is emitted by every trip its window ``q+1 .. k`` touches.
    """

    problem: CoverageProblem
    candidates: np.ndarray
    clause_trajectory: np.ndarray
    clause_start: np.ndarray
    clause_stop: np.ndarray
    clause_multiplicity: np.ndarray
    n_trajectories: int
    n_starts: int
    n_clauses_raw: int
    empty_clauses: tuple
    runtime_s: float
    scenario: dict = field(default_factory=dict)
    cache_key: str = ""
    trajectory_weight: np.ndarray = field(default_factory=lambda: np.zeros(0))
    clause_traj_ptr: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))
    clause_traj_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def __post_init__(self) -> None:
        # the problem carries the multiplicities, so the seed's greedy (``seed-greedy``)
        # counts identical clauses on ``cov.problem`` as well as in the pipeline
        mult = np.asarray(self.clause_multiplicity)
        if (self.problem.multiplicity is None and mult.shape == (self.problem.n_rows,)
                and (mult.size == 0 or mult.min() >= 1)):
            object.__setattr__(self, "problem",
                               dataclasses.replace(self.problem, multiplicity=mult))

    @property
    def n_candidates(self) -> int:
        return int(self.candidates.shape[0])

    @property
    def clause_weight(self) -> np.ndarray:
        """Weight of every row (R,): the sum of the weights of the distinct trajectories it
        comes from (docs/model.md, "Your own inputs")."""
        rows = np.repeat(np.arange(self.n_clauses), np.diff(self.clause_traj_ptr))
        return np.bincount(rows, weights=self.trajectory_weight[self.clause_traj_idx],
                           minlength=self.n_clauses)

    def trajectories_within(self, satisfied: np.ndarray) -> np.ndarray:
        """Which trajectories keep f(P) <= xi given the satisfied rows, (T,) bool.

        ``satisfied`` is a (R,) bool mask; a trajectory is within xi iff every row it emits
        is satisfied (a trajectory that emits none always is).
        """
        satisfied = np.asarray(satisfied, dtype=bool)
        rows = np.repeat(np.arange(self.n_clauses), np.diff(self.clause_traj_ptr))
        bad = np.zeros(self.n_trajectories, bool)
        bad[self.clause_traj_idx[~satisfied[rows]]] = True
        return ~bad

    @property
    def n_clauses(self) -> int:
        return int(self.problem.n_rows)

    def summary(self) -> dict:
        """The JSON keys of ``lpopt coverage --json``."""
        return {
            "n_trajectories": self.n_trajectories,
            "n_candidates": self.n_candidates,
            "n_clauses_raw": self.n_clauses_raw,
            "n_clauses": self.n_clauses,
            "nnz": int(self.problem.nnz),
            "n_empty_clauses": len(self.empty_clauses),
            "runtime_s": round(self.runtime_s, 4),
        }

    def save(self, path) -> None:
        """Write an ``.npz`` that ``lpopt solve`` and :meth:`load` read back (atomic)."""
        extras = {
            "candidates_xy": self.candidates,
            "clause_trajectory": self.clause_trajectory,
            "clause_start": self.clause_start,
            "clause_stop": self.clause_stop,
            "clause_multiplicity": self.clause_multiplicity,
            "empty_clauses": np.asarray(self.empty_clauses, dtype=np.int64).reshape(-1, 3),
            "trajectory_weight": self.trajectory_weight,
            "clause_traj_ptr": self.clause_traj_ptr,
            "clause_traj_idx": self.clause_traj_idx,
        }
        meta = {
            "kind": "lpopt-coverage",
            "scenario": self.scenario,
            "n_trajectories": self.n_trajectories,
            "n_starts": self.n_starts,
            "n_clauses_raw": self.n_clauses_raw,
            "runtime_s": self.runtime_s,
            "cache_key": self.cache_key,
        }
        save_problem(path, self.problem, extras=extras, meta=meta)

    @classmethod
    def load(cls, path) -> "CoverageResult":
        """Read a file written by :meth:`save`; an ``.npz`` of another kind is an error."""
        loaded = load_problem(path)
        meta = loaded.meta or {}
        if meta.get("kind") != "lpopt-coverage":
            raise InputError(f"{path}: not a coverage file written by 'lpopt coverage' "
                             f"(meta kind = {meta.get('kind')!r})")
        ex = loaded.extras
        n_rows, n_cols = loaded.problem.n_rows, loaded.problem.n_cols
        shapes = {"candidates_xy": (n_cols, 2), "clause_trajectory": (n_rows,),
                  "clause_start": (n_rows,), "clause_stop": (n_rows,),
                  "clause_multiplicity": (n_rows,), "empty_clauses": (None, 3),
                  "trajectory_weight": (meta.get("n_trajectories"),),
                  "clause_traj_ptr": (n_rows + 1,), "clause_traj_idx": (None,)}
        for key, shape in shapes.items():
            if key not in ex:
                raise InputError(f"{path}: coverage file lacks the array {key!r}")
            got = ex[key].shape
            if len(got) != len(shape) or any(w is not None and g != w
                                             for g, w in zip(got, shape)):
                want = "(" + ", ".join("k" if w is None else str(w) for w in shape) + ")"
                raise InputError(f"{path}: array {key!r} has shape {got}, expected {want} "
                                 f"for {n_rows} clauses x {n_cols} candidates")
        if not np.all(np.isfinite(ex["candidates_xy"])):
            raise InputError(f"{path}: array 'candidates_xy' holds non-finite coordinates")
        ptr, idx = ex["clause_traj_ptr"], ex["clause_traj_idx"]
        n_traj = ex["trajectory_weight"].shape[0]
        if (ptr[0] != 0 or ptr[-1] != idx.shape[0] or np.any(np.diff(ptr) < 0)
                or (idx.size and (idx.min() < 0 or idx.max() >= n_traj))):
            raise InputError(f"{path}: arrays 'clause_traj_ptr'/'clause_traj_idx' are not a "
                             f"row-trajectory incidence of {n_rows} rows and {n_traj} "
                             f"trajectories")
        for key in ("n_trajectories", "n_starts", "n_clauses_raw", "runtime_s"):
            if not isinstance(meta.get(key), (int, float)) or isinstance(meta.get(key), bool):
                raise InputError(f"{path}: metadata {key!r} is missing or not a number")
        return cls(
            problem=loaded.problem, candidates=ex["candidates_xy"],
            clause_trajectory=ex["clause_trajectory"], clause_start=ex["clause_start"],
            clause_stop=ex["clause_stop"], clause_multiplicity=ex["clause_multiplicity"],
            n_trajectories=int(meta["n_trajectories"]), n_starts=int(meta["n_starts"]),
            n_clauses_raw=int(meta["n_clauses_raw"]),
            empty_clauses=tuple(tuple(int(v) for v in row) for row in ex["empty_clauses"]),
            runtime_s=float(meta["runtime_s"]), scenario=meta.get("scenario", {}),
            cache_key=str(meta.get("cache_key", "")),
            trajectory_weight=ex["trajectory_weight"].astype(np.float64),
            clause_traj_ptr=ptr.astype(np.int64), clause_traj_idx=idx.astype(np.int64),
        )


@dataclass(frozen=True)
class ChunkClauses:
    """The distinct clauses of one chunk of consecutive trajectories.

    Identical clauses of the chunk are merged (:func:`lpopt.reduce.merge_identical_rows`),
    each kept at its first occurrence with its multiplicity, so that a chunk's result is
    small and the raw clauses never leave the worker.

    Attributes
    ----------
    first : int
        Index of the chunk's first trajectory.
    n_trajectories : int
    indptr : (R+1,) int64 and indices : (nnz,) int32
        The distinct clauses as CSR rows, in order of first occurrence.
    trajectory, start, stop : (R,) int64
        Trajectory index, start step and violating step of every row's first occurrence.
    count : (R,) int64
        How many clauses of the chunk every row stands for.
    n_starts, n_raw : int
        Starts simulated and clauses emitted in the chunk.
    empty : tuple of (trajectory, start, stop)
        The chunk's clauses with no candidate, in order.
    traj_ptr : (R+1,) int64 and traj_idx : (N,) int64
        CSR incidence of the rows and the distinct trajectories (global indices) of the
        chunk that emit them (for clause weights and trajectories within xi).
    """

    first: int
    n_trajectories: int
    indptr: np.ndarray
    indices: np.ndarray
    trajectory: np.ndarray
    start: np.ndarray
    stop: np.ndarray
    count: np.ndarray
    n_starts: int
    n_raw: int
    empty: tuple
    traj_ptr: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int64))
    traj_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


@dataclass(frozen=True)
class ClauseJob:
    """What every clause worker needs besides its trajectories, as one picklable object.

    The sensors, walls, candidates, config sections and P_reset (:class:`SensorSetup`) and
    the choice of generator. It travels to a worker once per chunk of trajectories (lpopt's
    process pool) or once per worker (``Client.scatter(..., broadcast=True)`` on Dask); the
    trajectories of a chunk travel with the chunk. Nothing travels through module globals.
    """

    setup: SensorSetup
    reference: bool = False
    #: ``start = "chained"``: the (global) indices of the trajectories that begin a walker's
    #: chain, sorted (:meth:`lpopt.scenario.TrajectoriesConfig.chains`); None: every
    #: trajectory is a chain of its own. A chunk must begin at a chain's first trip.
    chain_starts: tuple | None = None

    def run(self, traj: Trajectory) -> TrajectoryClauses:
        """The clauses of one trajectory (its states are made here, one trajectory at a time)."""
        fn = trajectory_clauses_reference if self.reference else trajectory_clauses
        return fn(trajectory_states(traj), traj.ts_s, self.setup)

    def run_chain(self, trajectories) -> TrajectoryClauses:
        """The clauses of one walker's trips walked in order (:func:`chain_clauses`)."""
        if len(trajectories) == 1:
            return self.run(trajectories[0])
        fn = chain_clauses_reference if self.reference else chain_clauses
        return fn([(trajectory_states(t), t.ts_s) for t in trajectories], self.setup)

    def _chains(self, first: int, n: int) -> list[tuple[int, int]]:
        """Local ranges of the chains of a chunk of ``n`` trajectories from ``first``."""
        if self.chain_starts is None:
            return [(i, i + 1) for i in range(n)]
        cuts = [s - first for s in self.chain_starts if first <= s < first + n]
        if n and (not cuts or cuts[0] != 0):
            raise ValueError(f"chunk from trajectory {first} does not begin a walker's chain "
                             f"(chains begin at {self.chain_starts[:8]}...)")
        return list(zip(cuts, cuts[1:] + [n]))

    def run_chunk(self, first: int, trajectories) -> ChunkClauses:
        """The distinct clauses of ``trajectories``, numbered from trajectory ``first``.

        Every row is attributed to the trip of its start (``trajectory``, ``start`` and
        ``stop`` counted from that trip's step 0, so ``stop`` passes the trip's end when the
        clause spans trips) and, in the row-trajectory incidence, to every trip its window
        ``q+1 .. k`` touches.
        """
        trajectories = list(trajectories)
        parts = []
        for lo, hi in self._chains(first, len(trajectories)):
            parts.append(_attribute(self.run_chain(trajectories[lo:hi]), first + lo))
        n_raw = int(sum(pt[0].n_clauses for pt in parts))
        n_starts = int(sum(pt[0].n_starts for pt in parts))
        empty = []
        for r, tr, st, sp_, _, _ in parts:
            for j in np.flatnonzero(np.diff(r.indptr) == 0):
                empty.append((int(tr[j]), int(st[j]), int(sp_[j])))
        indptr = np.zeros(n_raw + 1, np.int64)
        if n_raw:
            indptr[1:] = np.cumsum(np.concatenate([np.diff(pt[0].indptr) for pt in parts]))
            indices = np.concatenate([pt[0].indices for pt in parts]).astype(np.int32)
            traj = np.concatenate([pt[1] for pt in parts]).astype(np.int64)
            start = np.concatenate([pt[2] for pt in parts]).astype(np.int64)
            stop = np.concatenate([pt[3] for pt in parts]).astype(np.int64)
            base = np.cumsum([0] + [pt[0].n_clauses for pt in parts])
            pair_row = np.concatenate([pt[4] + base[i] for i, pt in enumerate(parts)])
            pair_traj = np.concatenate([pt[5] for pt in parts]).astype(np.int64)
        else:
            indices = np.zeros(0, np.int32)
            traj = start = stop = pair_row = pair_traj = np.zeros(0, np.int64)
        del parts
        keep, inverse = merge_identical_rows(indptr, indices)
        count = np.bincount(inverse, minlength=keep.shape[0]).astype(np.int64)
        sub_ptr, sub_idx = take_rows(indptr, indices, keep)
        t_ptr, t_idx = _row_trajectories(inverse[pair_row], pair_traj, keep.shape[0])
        return ChunkClauses(first, len(trajectories), sub_ptr, sub_idx, traj[keep],
                            start[keep], stop[keep], count, n_starts, n_raw, tuple(empty),
                            t_ptr, t_idx)


def _attribute(r: TrajectoryClauses, first: int):
    """``(r, trajectory, start, stop, pair_row, pair_traj)`` of a chain's clauses.

    ``trajectory`` is the (global) trip of each clause's start q and ``start``, ``stop`` are
    counted from that trip's step 0; ``(pair_row, pair_traj)`` lists every trip that the
    window ``q+1 .. k`` (``V_0``'s: step 0) touches, per clause.
    """
    S = r.n_clauses
    if r.offsets is None:
        rows = np.arange(S, dtype=np.int64)
        return (r, np.full(S, first, np.int64), r.starts, r.stops, rows,
                np.full(S, first, np.int64))
    trip_q = np.searchsorted(r.offsets, r.starts, side="right") - 1
    lo = np.where(r.stops > r.starts, r.starts + 1, r.starts)
    trip_lo = np.searchsorted(r.offsets, lo, side="right") - 1
    trip_k = np.searchsorted(r.offsets, r.stops, side="right") - 1
    span = trip_k - trip_lo + 1
    pair_row = np.repeat(np.arange(S, dtype=np.int64), span)
    pair_traj = (np.repeat(trip_lo, span) + np.arange(int(span.sum()))
                 - np.repeat(np.cumsum(span) - span, span) + first)
    off = r.offsets[trip_q]
    return r, trip_q + first, r.starts - off, r.stops - off, pair_row, pair_traj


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


def _order_key(trajectory: np.ndarray, start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """The merge order key of rows: by trajectory, start step, then the first pose's clause
    ``V_0`` (start = stop = 0) before the start at step 0 (both have start 0)."""
    trajectory, start, stop = (np.asarray(a, np.int64) for a in (trajectory, start, stop))
    return (trajectory << 32) | (start << 1) | (stop > start).astype(np.int64)


def _key_parts(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(trajectory, start step) of :func:`_order_key` keys."""
    key = np.asarray(key, np.int64)
    return (key >> 32).astype(np.int64), ((key & 0xFFFFFFFF) >> 1).astype(np.int64)


class _Terminated(SystemExit):
    """SIGTERM during clause generation, as a normal exit (code 128 + 15)."""


def _raise_terminated(signum, frame):
    # A second SIGTERM during the clean-up ends the process at once (the workers follow it).
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    raise _Terminated(128 + signum)


@contextlib.contextmanager
def _sigterm_as_exit():
    """SIGTERM raises :class:`SystemExit` in the main thread while the block runs.

    So ``timeout`` and batch schedulers stop a run through the normal exit path: the worker
    pool is shut down and nothing is written. Outside the main thread (where Python cannot
    set handlers) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def compile_in_parent(job: ClauseJob, tasks: list) -> None:
    """Compile (or load from numba's cache) every kernel a worker runs, once, before the
    workers start: they then load it from the on-disk cache instead of each compiling it
    again at the same time (about 14 CPU-s a worker on a cold cache). Runs the job's own
    generator on the first three poses of its first trajectory, so the kernels are compiled
    for exactly the argument types the workers pass."""
    if job.reference or not tasks or not len(tasks[0][1]):
        return
    traj = tasks[0][1][0]
    trajectory_clauses(trajectory_states(traj)[:3], traj.ts_s, job.setup)


def _run_chunk(job: ClauseJob, first: int, trajectories) -> ChunkClauses:
    """One chunk task (a module-level function, so that it pickles by reference)."""
    return job.run_chunk(first, trajectories)


def _run_pool(job: ClauseJob, tasks: list, workers: int, on_result) -> None:
    """Run the chunk tasks on ``workers`` spawned processes (:func:`lpopt.cluster.process_pool`),
    2 per worker in flight. The kernels are compiled in the parent first
    (:func:`compile_in_parent`)."""
    compile_in_parent(job, tasks)
    with process_pool(workers) as pool:
        run_pool(pool, functools.partial(_run_chunk, job), tasks,
                 lambda _i, result: on_result(result), window=2 * workers)


def _run_dask(job: ClauseJob, tasks: list, scheduler: str, workers: int, on_result) -> None:
    """Run the chunk tasks on a Dask cluster (:mod:`lpopt.cluster`); the job is scattered
    to every worker once, the chunks' trajectories travel with their tasks."""
    compile_in_parent(job, tasks)  # local clusters share this machine's numba cache
    with dask_client(scheduler, workers=workers) as client:
        slots = max(1, sum(client.nthreads().values()))
        job_f = client.scatter(job, broadcast=True, hash=False)
        try:
            run_tasks(client, _run_chunk, ((job_f, *t) for t in tasks),
                      lambda i, res: on_result(res), window=2 * slots)
        finally:
            with contextlib.suppress(Exception):
                client.cancel([job_f], force=True)


#: Steps of trajectories per chunk task. A chunk's raw clauses live only in its worker and
#: are merged there before they travel, so this bounds every worker's working set.
CHUNK_STEPS = 40_000
#: Bytes per step of a chunk in its worker: states, F, Q and P_reset (5 x 5 each),
#: measurement rows, the visible sets, the kernel's batch of active starts, the chunk's raw
#: clauses (about 40 candidates per clause per start on the generated offices) and their
#: merge. Measured with experiments/bench_memory.py on the 7,826-candidate office: a worker
#: grows by about 46 MB over its 190 MB of imports for a 40,000-step chunk (1.2 kB a step).
_CLAUSE_BYTES_PER_STEP = 2048


def chunk_bounds(n_steps, *, workers: int = 1, chunk_steps: int = CHUNK_STEPS) -> list:
    """Consecutive trajectory ranges ``(lo, hi)`` of at most ``chunk_steps`` steps each
    (a longer trajectory is a chunk of its own), and at least 4 chunks per worker when
    there are enough trajectories. The clauses do not depend on the chunks."""
    n_steps = np.asarray(n_steps, dtype=np.int64)
    total = int(n_steps.sum())
    target = max(1, min(int(chunk_steps), -(-total // max(1, 4 * workers))))
    bounds, lo, acc = [], 0, 0
    for i, k in enumerate(n_steps.tolist()):
        if i > lo and acc + k > target:
            bounds.append((lo, i))
            lo, acc = i, 0
        acc += k
    if lo < n_steps.size:
        bounds.append((lo, int(n_steps.size)))
    return bounds


def clause_memory(trajectories, setup: SensorSetup, workers: int, *,
                  chunk_steps: int = CHUNK_STEPS, chains=None) -> list[tuple[str, float]]:
    """Estimated working set of clause generation, which does not grow with the number of
    trajectories: every worker holds one chunk (at most ``chunk_steps`` steps, or the longest
    trajectory, or with ``chains`` (ranges of trajectories walked as one chain, never split)
    the longest chain) at :data:`_CLAUSE_BYTES_PER_STEP`, and the parent up to two merged
    chunk results per worker. The merged clause matrix, which grows with the distinct
    clauses only, is checked against the same limit as it grows
    (:class:`lpopt.reduce.RowMerger`)."""
    steps = [int(t.n_steps) for t in trajectories]
    if chains is not None:
        steps = [sum(steps[lo:hi]) for lo, hi in chains]
    longest = max(steps, default=0)
    per_chunk = max(min(int(chunk_steps), sum(int(t.n_steps) for t in trajectories)), longest)
    return [(f"{workers} worker(s) x one chunk of {per_chunk} trajectory steps (--workers, "
             f"chunks of {chunk_steps} steps, [robot] ts_s = {setup.robot.ts_s:g})",
             workers * per_chunk * _CLAUSE_BYTES_PER_STEP),
            (f"{2 * workers} merged chunk results in the parent",
             2 * workers * per_chunk * _CLAUSE_BYTES_PER_STEP / 8)]


def build_coverage(scenario: Scenario, *, env: Environment | None = None, workers: int = 1,
                   scheduler: str | None = None, reference: bool = False,
                   strict: bool = False, show_progress: bool = True,
                   chunk_steps: int = CHUNK_STEPS) -> CoverageResult:
    """Generate, merge and package every clause of a scenario, in bounded memory.

    Trajectories are cut into chunks of about ``chunk_steps`` steps; each chunk's clauses
    are generated and merged (identical rows kept once, with their multiplicity) in a
    worker, and every chunk result is merged into the distinct clauses so far as it
    arrives (:class:`lpopt.reduce.RowMerger`). No process ever holds all raw clauses: the
    peak is the merged matrix plus a few chunks. The result is the same, array for array,
    as merging all raw clauses at once, whatever the chunks, workers or engine.

    Parameters
    ----------
    scenario : lpopt.scenario.Scenario
        Its ``rgbd.enabled`` decides whether wall measurements are used.
    env : Environment, optional
        A prebuilt environment of ``scenario`` (built when omitted).
    workers : int
        Processes for the chunk tasks (lpopt's process pool, or the size of a Dask
        ``LocalCluster`` with ``scheduler="local"``); the result does not depend on it. The
        pool's worker processes end when the calling process ends, however it ends (SIGKILL
        included); a SIGTERM during the run (in the main thread) stops them and raises
        ``SystemExit(143)``.
    scheduler : str, optional
        Run the chunk tasks on Dask: ``"local"``, a scheduler address or a scheduler file
        (:func:`lpopt.cluster.resolve_scheduler`; default: ``$LPOPT_DASK_SCHEDULER``, else
        lpopt's process pool). An interrupted run cancels its tasks.
    reference : bool
        Use the naive reference generator (slow; for tests and benchmarks).
    strict : bool
        Raise :class:`~lpopt.errors.InfeasibleBoundError` on an empty clause instead of
        keeping it.
    show_progress : bool
        Show a progress bar on a terminal.
    chunk_steps : int
        Trajectory steps per chunk task (:data:`CHUNK_STEPS`).

    Returns
    -------
    CoverageResult
    """
    if not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    if not isinstance(chunk_steps, int) or chunk_steps < 1:
        raise InputError(f"chunk_steps must be a positive integer, got {chunk_steps!r}")
    scheduler = resolve_scheduler(scheduler)
    t0 = time.perf_counter()
    if env is None:
        env = build_environment(scenario)
    setup = setup_from_environment(env, scenario)
    trajs = tuple(env.trajectories)
    n_traj = len(trajs)
    chained = scenario.trajectories.start == "chained"
    chains = scenario.trajectories.chains(n_traj)
    if scheduler is None:
        workers = min(workers, max(len(chains), 1), os.cpu_count() or 1)
    parts = clause_memory(trajs, setup, workers, chunk_steps=chunk_steps,
                          chains=chains if chained else None)
    check_memory(parts, "clause generation")
    release_free_memory()  # what building the environment freed, before workers start
    # chunks of whole chains (a walker's trips are never split); one trajectory per chain
    # unless start = "chained"
    chain_steps = [sum(int(t.n_steps) for t in trajs[lo:hi]) for lo, hi in chains]
    bounds = [(chains[a][0], chains[b - 1][1])
              for a, b in chunk_bounds(chain_steps, workers=workers, chunk_steps=chunk_steps)]
    tasks = [(lo, trajs[lo:hi]) for lo, hi in bounds]
    n_cand = int(setup.candidates.shape[0])

    def budget(nbytes: float) -> None:
        check_memory(parts + [(f"the merged clause matrix ({merger.n_rows} distinct clauses "
                               f"so far, [trajectories] count = {n_traj})", nbytes)],
                     "clause generation")

    merger = RowMerger(n_cand, budget=budget)
    totals = {"n_starts": 0, "n_raw": 0}
    empty: list = []
    bar = progress(total=n_traj, desc="clauses", unit="traj", enabled=show_progress)
    job = ClauseJob(setup, reference,
                    tuple(lo for lo, _ in chains) if chained else None)

    # row-trajectory pairs, by the merger's arrival ids, and each id's smallest key (to map
    # the ids to the rows of finish(), which orders them by key)
    pair_ids: list = []
    pair_trajs: list = []
    id_key = np.zeros(0, np.int64)

    def on_result(ch: ChunkClauses) -> None:
        nonlocal id_key
        keys = _order_key(ch.trajectory, ch.start, ch.stop)
        ids = merger.add(ch.indptr, ch.indices, keys, ch.count, ch.stop)
        if merger.n_rows > id_key.size:
            id_key = np.concatenate([id_key, np.full(merger.n_rows - id_key.size,
                                                     np.iinfo(np.int64).max, np.int64)])
        np.minimum.at(id_key, ids, keys)
        pair_ids.append(np.repeat(ids, np.diff(ch.traj_ptr)))
        pair_trajs.append(ch.traj_idx)
        totals["n_starts"] += ch.n_starts
        totals["n_raw"] += ch.n_raw
        empty.extend(ch.empty)
        bar.update(ch.n_trajectories)

    try:
        with _sigterm_as_exit():
            if scheduler is not None:
                _run_dask(job, tasks, scheduler, workers, on_result)
            elif workers == 1:
                for task in tasks:
                    on_result(_run_chunk(job, *task))
            else:
                _run_pool(job, tasks, workers, on_result)
    except _Terminated:
        log.error("terminated (SIGTERM) during clause generation: workers stopped, "
                  "nothing written")
        raise
    finally:
        bar.close()

    empty.sort()
    if empty:
        i, q, k = empty[0]
        where = (f"(its first pose sees no candidate and [trajectories] start = "
                 f"{scenario.trajectories.start!r} needs a marker there)" if q == k == 0
                 else f"(start step {q}, exceeded at step {k})")
        msg = (f"the bound xi = {scenario.placement.xi_m} m cannot be met by any placement: "
               f"{len(empty)} clause(s) with no candidate in view, first on trajectory {i} "
               f"{where}")
        if strict:
            raise InfeasibleBoundError(msg)
        log.warning(msg)

    indptr, indices, key, multiplicity, stop = merger.finish()
    matrix = sp.csr_matrix((np.ones(indices.shape[0], bool), indices, indptr),
                           shape=(indptr.shape[0] - 1, n_cand))
    problem = CoverageProblem(matrix, name=getattr(scenario, "name", ""))
    scen = scenario.to_dict() if hasattr(scenario, "to_dict") else {}
    final = np.searchsorted(key, id_key)  # arrival id -> row (keys are distinct)
    traj_ptr, traj_idx = _row_trajectories(
        final[np.concatenate(pair_ids)] if pair_ids else np.zeros(0, np.int64),
        np.concatenate(pair_trajs) if pair_trajs else np.zeros(0, np.int64), key.shape[0])
    clause_traj, clause_start = _key_parts(key)
    return CoverageResult(
        problem=problem, candidates=setup.candidates,
        clause_trajectory=clause_traj,
        clause_start=clause_start,
        clause_stop=stop.astype(np.int64),
        clause_multiplicity=multiplicity,
        n_trajectories=n_traj, n_starts=int(totals["n_starts"]),
        n_clauses_raw=int(totals["n_raw"]), empty_clauses=tuple(empty),
        runtime_s=time.perf_counter() - t0, scenario=scen,
        trajectory_weight=np.array([t.weight for t in trajs], dtype=np.float64),
        clause_traj_ptr=traj_ptr, clause_traj_idx=traj_idx,
    )


def _row_trajectories(rows: np.ndarray, trajs: np.ndarray,
                      n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR incidence (ptr, idx) of rows and the distinct trajectories of (row, trajectory)
    pairs (trajectories sorted within a row)."""
    if rows.size:
        pairs = np.unique(np.stack([np.asarray(rows, np.int64),
                                    np.asarray(trajs, np.int64)]), axis=1)
        rows, trajs = pairs[0], pairs[1]
    else:
        rows = trajs = np.zeros(0, np.int64)
    ptr = np.zeros(n_rows + 1, np.int64)
    ptr[1:] = np.cumsum(np.bincount(rows, minlength=n_rows))
    return ptr, trajs.astype(np.int64)
