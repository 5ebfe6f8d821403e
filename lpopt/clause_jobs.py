"""Clause generation in chunks of trajectories: the job a worker runs, and where it runs.

:func:`lpopt.coverage.build_coverage` cuts the trajectories into chunks of about
:data:`CHUNK_STEPS` steps (:func:`chunk_bounds`, whole walker chains); a worker runs
:meth:`ClauseJob.run_chunk` on each (in this process, lpopt's spawned process pool
(:func:`run_on_pool`) or on a Dask cluster (:func:`run_on_dask`), :mod:`lpopt.cluster`)
and merges the chunk's identical clauses where they are made (:class:`ChunkClauses`), so
that the raw clauses never leave the worker. :func:`clause_memory` estimates the working
set, which does not grow with the number of trajectories.
"""

from __future__ import annotations

import contextlib
import functools
import signal
import threading
from dataclasses import dataclass, field

import numpy as np

from .clauses import (
    SensorSetup,
    TrajectoryClauses,
    chain_clauses,
    chain_clauses_reference,
    trajectory_clauses,
    trajectory_clauses_reference,
)
from .cluster import dask_client, process_pool, run_pool, run_tasks
from .geometry.paths import Trajectory
from .reduce import merge_identical_rows, take_rows
from .sensors.ekf import trajectory_states

__all__ = ["ChunkClauses", "ClauseJob", "CHUNK_STEPS", "chunk_bounds", "clause_memory",
           "compile_in_parent", "run_chunk", "run_on_pool", "run_on_dask", "row_trajectories",
           "Terminated", "sigterm_as_exit"]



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
        t_ptr, t_idx = row_trajectories(inverse[pair_row], pair_traj, keep.shape[0])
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


def row_trajectories(rows: np.ndarray, trajs: np.ndarray,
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


class Terminated(SystemExit):
    """SIGTERM during clause generation, as a normal exit (code 128 + 15)."""


def _raise_terminated(signum, frame):
    # A second SIGTERM during the clean-up ends the process at once (the workers follow it).
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    raise Terminated(128 + signum)


@contextlib.contextmanager
def sigterm_as_exit():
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


def run_chunk(job: ClauseJob, first: int, trajectories) -> ChunkClauses:
    """One chunk task (a module-level function, so that it pickles by reference)."""
    return job.run_chunk(first, trajectories)


def run_on_pool(job: ClauseJob, tasks: list, workers: int, on_result) -> None:
    """Run the chunk tasks on ``workers`` spawned processes (:func:`lpopt.cluster.process_pool`),
    2 per worker in flight. The kernels are compiled in the parent first
    (:func:`compile_in_parent`)."""
    compile_in_parent(job, tasks)
    with process_pool(workers) as pool:
        run_pool(pool, functools.partial(run_chunk, job), tasks,
                 lambda _i, result: on_result(result), window=2 * workers)


def run_on_dask(job: ClauseJob, tasks: list, scheduler: str, workers: int, on_result) -> None:
    """Run the chunk tasks on a Dask cluster (:mod:`lpopt.cluster`); the job is scattered
    to every worker once, the chunks' trajectories travel with their tasks."""
    compile_in_parent(job, tasks)  # local clusters share this machine's numba cache
    with dask_client(scheduler, workers=workers) as client:
        slots = max(1, sum(client.nthreads().values()))
        job_f = client.scatter(job, broadcast=True, hash=False)
        try:
            run_tasks(client, run_chunk, ((job_f, *t) for t in tasks),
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
