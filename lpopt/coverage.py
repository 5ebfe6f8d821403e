"""Clause generation: from a scenario to the set-multicover problem (seed Sec. III-A).

For trajectory T_i with poses k = 0..K-1 and visible-candidate sets V_k, every start q
(q = 0, the known initial pose, and every q with V_q non-empty) sets P = P_reset and runs
predict + encoder (+ wall) updates for k = q+1, q+2, ...; at the first k with f(P_k) > xi
the clause S = V_{q+1} ∪ ... ∪ V_k is emitted and that start stops. A start that reaches the
end of the trajectory emits nothing. An empty S means that no placement can meet the bound:
it is kept (so every solver reports INFEASIBLE naming the row) and listed with its
trajectory and step in :attr:`CoverageResult.empty_clauses`.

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
    reference_step,
    reset_covariance,
    reset_covariances,
    trajectory_states,
)
from .sensors.linearise import linearise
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
        Start step q and first violating step k of each clause (S = V_{q+1} ∪ ... ∪ V_k).
    n_starts : int
        Number of starts simulated (including those that reached the end).
    """

    indptr: np.ndarray
    indices: np.ndarray
    starts: np.ndarray
    stops: np.ndarray
    n_starts: int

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


def trajectory_clauses(states: np.ndarray, ts_s: float, setup: SensorSetup) -> TrajectoryClauses:
    """Clauses of one trajectory with the compiled batched kernel.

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
    lin, vis, is_start, P0 = _prepare(states, ts_s, setup)
    xi = setup.xi_steps(states)
    _check_reset(P0, xi)
    starts, stops = _kernels.violation_steps(
        np.ascontiguousarray(lin.F, dtype=np.float64), np.ascontiguousarray(lin.Q, dtype=np.float64),
        np.ascontiguousarray(lin.meas_ptr, dtype=np.int64),
        np.ascontiguousarray(lin.meas_h, dtype=np.float64).reshape(-1, 5),
        np.ascontiguousarray(lin.meas_var, dtype=np.float64),
        np.ascontiguousarray(P0), is_start, xi * xi,  # per step; constant without zones
    )
    hit = stops >= 0
    q, k = starts[hit], stops[hit]
    indptr, indices = _kernels.window_unions(
        vis.indptr.astype(np.int64), vis.indices.astype(np.int64), vis.shape[1], q + 1, k
    )
    return TrajectoryClauses(indptr, indices, q, k, int(starts.shape[0]))


def trajectory_clauses_reference(states: np.ndarray, ts_s: float,
                                 setup: SensorSetup) -> TrajectoryClauses:
    """The naive reference of :func:`trajectory_clauses`: one start at a time, numpy only.

    Each start is propagated on its own with the stacked (matrix) Kalman update in Joseph
    form, and the clause is a Python set union of the visible sets. Slow by design.
    """
    lin, vis, is_start, P0 = _prepare(states, ts_s, setup)
    xi = setup.xi_steps(states)
    _check_reset(P0, xi)
    K = states.shape[0]
    rows, q_out, k_out = [], [], []
    n_starts = 0
    vis_sets = [set(vis.indices[vis.indptr[k]:vis.indptr[k + 1]].tolist()) for k in range(K)]
    for q in np.flatnonzero(is_start):
        n_starts += 1
        P = P0[q].copy()
        for k in range(q + 1, K):
            P = reference_step(lin, P, k)
            if np.sqrt(np.max(np.linalg.eigvalsh(P[:2, :2]))) > xi[k]:
                rows.append(sorted(set().union(*vis_sets[q + 1:k + 1])))
                q_out.append(q)
                k_out.append(k)
                break
    indptr = np.zeros(len(rows) + 1, np.int64)
    indptr[1:] = np.cumsum([len(r) for r in rows])
    indices = np.array([j for r in rows for j in r], dtype=np.int32)
    return TrajectoryClauses(indptr, indices, np.array(q_out, np.int64),
                             np.array(k_out, np.int64), n_starts)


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
        row it emits is satisfied (:meth:`trajectories_within`).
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

    def run(self, traj: Trajectory) -> TrajectoryClauses:
        """The clauses of one trajectory (its states are made here, one trajectory at a time)."""
        fn = trajectory_clauses_reference if self.reference else trajectory_clauses
        return fn(trajectory_states(traj), traj.ts_s, self.setup)

    def run_chunk(self, first: int, trajectories) -> ChunkClauses:
        """The distinct clauses of ``trajectories``, numbered from trajectory ``first``."""
        results = [self.run(t) for t in trajectories]
        counts = np.array([r.n_clauses for r in results], np.int64)
        n_raw = int(counts.sum())
        n_starts = int(sum(r.n_starts for r in results))
        empty = []
        for i, r in enumerate(results):
            for j in np.flatnonzero(np.diff(r.indptr) == 0):
                empty.append((first + i, int(r.starts[j]), int(r.stops[j])))
        indptr = np.zeros(n_raw + 1, np.int64)
        if n_raw:
            indptr[1:] = np.cumsum(np.concatenate([np.diff(r.indptr) for r in results]))
            indices = np.concatenate([r.indices for r in results]).astype(np.int32)
            traj = np.repeat(np.arange(first, first + len(results), dtype=np.int64), counts)
            start = np.concatenate([r.starts for r in results]).astype(np.int64)
            stop = np.concatenate([r.stops for r in results]).astype(np.int64)
        else:
            indices = np.zeros(0, np.int32)
            traj = start = stop = np.zeros(0, np.int64)
        del results
        keep, inverse = merge_identical_rows(indptr, indices)
        count = np.bincount(inverse, minlength=keep.shape[0]).astype(np.int64)
        sub_ptr, sub_idx = take_rows(indptr, indices, keep)
        t_ptr, t_idx = _row_trajectories(inverse, traj, keep.shape[0])
        return ChunkClauses(first, len(trajectories), sub_ptr, sub_idx, traj[keep],
                            start[keep], stop[keep], count, n_starts, n_raw, tuple(empty),
                            t_ptr, t_idx)


def setup_from_environment(env: Environment, scenario: Scenario) -> SensorSetup:
    """The :class:`SensorSetup` of a built environment and its scenario."""
    return SensorSetup(
        walls=np.asarray(env.plan.walls, dtype=np.float64),
        candidates=np.asarray(env.candidates, dtype=np.float64),
        robot=scenario.robot, noise=scenario.noise, camera=scenario.camera,
        rgbd=scenario.rgbd, placement=scenario.placement,
        reset_base=reset_covariance(scenario.robot, scenario.noise, scenario.camera, theta=0.0),
        zones=zone_regions(scenario, env.plan),
    )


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
                  chunk_steps: int = CHUNK_STEPS) -> list[tuple[str, float]]:
    """Estimated working set of clause generation, which does not grow with the number of
    trajectories: every worker holds one chunk (at most ``chunk_steps`` steps, or the longest
    trajectory) at :data:`_CLAUSE_BYTES_PER_STEP`, and the parent up to two merged chunk
    results per worker. The merged clause matrix, which grows with the distinct clauses
    only, is checked against the same limit as it grows (:class:`lpopt.reduce.RowMerger`)."""
    longest = max((int(t.n_steps) for t in trajectories), default=0)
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
    if scheduler is None:
        workers = min(workers, max(n_traj, 1), os.cpu_count() or 1)
    parts = clause_memory(trajs, setup, workers, chunk_steps=chunk_steps)
    check_memory(parts, "clause generation")
    release_free_memory()  # what building the environment freed, before workers start
    bounds = chunk_bounds([t.n_steps for t in trajs], workers=workers, chunk_steps=chunk_steps)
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
    job = ClauseJob(setup, reference)

    # row-trajectory pairs, by the merger's arrival ids, and each id's smallest key (to map
    # the ids to the rows of finish(), which orders them by key)
    pair_ids: list = []
    pair_trajs: list = []
    id_key = np.zeros(0, np.int64)

    def on_result(ch: ChunkClauses) -> None:
        nonlocal id_key
        keys = (ch.trajectory << 32) | ch.start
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
        msg = (f"the bound xi = {scenario.placement.xi_m} m cannot be met by any placement: "
               f"{len(empty)} clause(s) with no candidate in view, first on trajectory {i} "
               f"(start step {q}, exceeded at step {k})")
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
    return CoverageResult(
        problem=problem, candidates=setup.candidates,
        clause_trajectory=(key >> 32).astype(np.int64),
        clause_start=(key & 0xFFFFFFFF).astype(np.int64),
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
