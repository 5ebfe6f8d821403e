"""Clause generation: from a scenario to the set-multicover problem (seed Sec. III-A).

For trajectory T_i with poses k = 0..K-1 and visible-candidate sets V_k, every start q
(q = 0, the known initial pose, and every q with V_q non-empty) sets P = P_reset and runs
predict + encoder (+ wall) updates for k = q+1, q+2, ...; at the first k with f(P_k) > xi
the clause S = V_{q+1} ∪ ... ∪ V_k is emitted and that start stops. A start that reaches the
end of the trajectory emits nothing. An empty S means that no placement can meet the bound:
it is kept (so every solver reports INFEASIBLE naming the row) and listed with its
trajectory and step in :attr:`CoverageResult.empty_clauses`.

The parts, by what they hold:

- :mod:`lpopt.clauses` — the clauses of one trajectory or of one walker's chain (the start
  rules of ``[trajectories] start``): :func:`trajectory_clauses`, the compiled kernel
  (:mod:`lpopt._kernels`), and :func:`trajectory_clauses_reference`, the naive per-start
  loop kept for tests and benchmarks;
- :mod:`lpopt.clause_jobs` — chunks of trajectories as worker jobs
  (:meth:`ClauseJob.run_chunk`), run in this process, lpopt's spawned process pool or on a
  Dask cluster (:mod:`lpopt.cluster`), and their memory (:func:`clause_memory`);
- this module — :func:`build_coverage`, which runs the chunks and merges every chunk result
  into the distinct clauses so far as it arrives (:class:`lpopt.reduce.RowMerger`), so memory
  does not grow with the number of trajectories beyond the merged matrix, and the matrix is
  the same whatever the chunks and engine; and :class:`CoverageResult`, what it returns.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ._io import progress
from .checks import check_memory, release_free_memory
from .clause_jobs import (
    CHUNK_STEPS,
    ChunkClauses,
    ClauseJob,
    Terminated,
    chunk_bounds,
    clause_memory,
    row_trajectories,
    run_chunk,
    run_on_dask,
    run_on_pool,
    sigterm_as_exit,
)
from .clauses import (
    SensorSetup,
    TrajectoryClauses,
    chain_clauses,
    chain_clauses_reference,
    setup_from_environment,
    trajectory_clauses,
    trajectory_clauses_reference,
)
from .cluster import resolve_scheduler
from .errors import InfeasibleBoundError, InputError
from .problem import CoverageProblem
from .problem_io import load_problem, save_problem
from .reduce import RowMerger
from .scenario import Environment, Scenario, build_environment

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


def _order_key(trajectory: np.ndarray, start: np.ndarray, stop: np.ndarray) -> np.ndarray:
    """The merge order key of rows: by trajectory, start step, then the first pose's clause
    ``V_0`` (start = stop = 0) before the start at step 0 (both have start 0)."""
    trajectory, start, stop = (np.asarray(a, np.int64) for a in (trajectory, start, stop))
    return (trajectory << 32) | (start << 1) | (stop > start).astype(np.int64)


def _key_parts(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(trajectory, start step) of :func:`_order_key` keys."""
    key = np.asarray(key, np.int64)
    return (key >> 32).astype(np.int64), ((key & 0xFFFFFFFF) >> 1).astype(np.int64)


class _Merge:
    """The chunk results of one run merged as they arrive (:meth:`add`), and the
    :class:`CoverageResult` they make (:meth:`result`).

    Besides the merged rows (:class:`lpopt.reduce.RowMerger`, checked against the memory
    limit as it grows) it keeps the row-trajectory pairs by the merger's arrival ids and
    each id's smallest key, to map the ids to the rows of ``finish()``, which orders them
    by key.
    """

    def __init__(self, n_cand: int, parts: list, n_traj: int, bar):
        self.n_cand, self.parts, self.n_traj, self.bar = n_cand, parts, n_traj, bar
        self.merger = RowMerger(n_cand, budget=self._budget)
        self.pair_ids: list = []
        self.pair_trajs: list = []
        self.id_key = np.zeros(0, np.int64)
        self.n_starts = self.n_raw = 0
        self.empty: list = []

    def _budget(self, nbytes: float) -> None:
        check_memory(self.parts + [(f"the merged clause matrix ({self.merger.n_rows} distinct "
                                    f"clauses so far, [trajectories] count = {self.n_traj})",
                                    nbytes)], "clause generation")

    def add(self, ch: ChunkClauses) -> None:
        keys = _order_key(ch.trajectory, ch.start, ch.stop)
        ids = self.merger.add(ch.indptr, ch.indices, keys, ch.count, ch.stop)
        if self.merger.n_rows > self.id_key.size:
            self.id_key = np.concatenate([self.id_key, np.full(
                self.merger.n_rows - self.id_key.size, np.iinfo(np.int64).max, np.int64)])
        np.minimum.at(self.id_key, ids, keys)
        self.pair_ids.append(np.repeat(ids, np.diff(ch.traj_ptr)))
        self.pair_trajs.append(ch.traj_idx)
        self.n_starts += ch.n_starts
        self.n_raw += ch.n_raw
        self.empty.extend(ch.empty)
        self.bar.update(ch.n_trajectories)

    def result(self, scenario: Scenario, setup: SensorSetup, trajs: tuple,
               t0: float) -> "CoverageResult":
        indptr, indices, key, multiplicity, stop = self.merger.finish()
        matrix = sp.csr_matrix((np.ones(indices.shape[0], bool), indices, indptr),
                               shape=(indptr.shape[0] - 1, self.n_cand))
        problem = CoverageProblem(matrix, name=getattr(scenario, "name", ""))
        scen = scenario.to_dict() if hasattr(scenario, "to_dict") else {}
        final = np.searchsorted(key, self.id_key)  # arrival id -> row (keys are distinct)
        traj_ptr, traj_idx = row_trajectories(
            final[np.concatenate(self.pair_ids)] if self.pair_ids else np.zeros(0, np.int64),
            np.concatenate(self.pair_trajs) if self.pair_trajs else np.zeros(0, np.int64),
            key.shape[0])
        clause_traj, clause_start = _key_parts(key)
        return CoverageResult(
            problem=problem, candidates=setup.candidates,
            clause_trajectory=clause_traj,
            clause_start=clause_start,
            clause_stop=stop.astype(np.int64),
            clause_multiplicity=multiplicity,
            n_trajectories=self.n_traj, n_starts=int(self.n_starts),
            n_clauses_raw=int(self.n_raw), empty_clauses=tuple(self.empty),
            runtime_s=time.perf_counter() - t0, scenario=scen,
            trajectory_weight=np.array([t.weight for t in trajs], dtype=np.float64),
            clause_traj_ptr=traj_ptr, clause_traj_idx=traj_idx,
        )


def _run(job: ClauseJob, tasks: list, scheduler: str | None, workers: int, on_result) -> None:
    """Run the chunk tasks here (one worker), on lpopt's process pool or on Dask; a SIGTERM
    stops the workers and ends the run as ``SystemExit(143)``."""
    try:
        with sigterm_as_exit():
            if scheduler is not None:
                run_on_dask(job, tasks, scheduler, workers, on_result)
            elif workers == 1:
                for task in tasks:
                    on_result(run_chunk(job, *task))
            else:
                run_on_pool(job, tasks, workers, on_result)
    except Terminated:
        log.error("terminated (SIGTERM) during clause generation: workers stopped, "
                  "nothing written")
        raise


def _report_empty(empty: list, scenario: Scenario, strict: bool) -> None:
    """Warn about (``strict``: raise on) the clauses with no candidate, naming the first."""
    if not empty:
        return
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
    bar = progress(total=n_traj, desc="clauses", unit="traj", enabled=show_progress)
    merged = _Merge(int(setup.candidates.shape[0]), parts, n_traj, bar)
    job = ClauseJob(setup, reference,
                    tuple(lo for lo, _ in chains) if chained else None)
    try:
        _run(job, tasks, scheduler, workers, merged.add)
    finally:
        bar.close()
    merged.empty.sort()
    _report_empty(merged.empty, scenario, strict)
    return merged.result(scenario, setup, trajs, t0)
