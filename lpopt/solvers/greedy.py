"""Greedy multicover: the seed's own (Section III-B, on the raw clause matrix), greedy on
the problem as given, and greedy with reverse-delete pruning.

The compiled kernels (lazy max-heap greedies and a reverse delete) live here with the
methods that call them.
"""

from __future__ import annotations

import numpy as np

from .. import _lazy
from .._lazy import njit
from ..problem import CoverageProblem
from .params import GreedyParams, GreedyPruneParams, SeedGreedyParams
from .result import Placement, Status, make_placement

__all__ = ["greedy", "greedy_prune", "seed_greedy", "seed_greedy_order",
           "seed_greedy_kernel", "greedy_order", "prune", "greedy_kernel", "prune_kernel",
           "kernel_arrays", "heap_push", "heap_pop", "heapify", "heap_replace_top"]

#: Problems with at most this many nonzeros run the greedy and prune kernels interpreted
#: when numba is not loaded yet (``lpopt._lazy.run_small``): scp41 (nnz 3,970) takes about
#: 0.1 s that way, importing numba and loading the compiled kernels 1-2 s.
SMALL_NNZ = 20_000


@njit(cache=True, inline="always")
def _less(k1, j1, k2, j2):
    return k1 < k2 or (k1 == k2 and j1 < j2)


@njit(cache=True)
def heap_push(keys, ids, n, key, j):
    """Push ``(key, j)`` on the binary min-heap ``keys[:n], ids[:n]``; returns the new size.

    Ties on ``key`` go to the lower id, so greedy picks break ties by the lowest index. The
    Lagrangian method's greedy uses the same heap.
    """
    i = n
    keys[i] = key
    ids[i] = j
    while i > 0:
        parent = (i - 1) // 2
        if _less(keys[i], ids[i], keys[parent], ids[parent]):
            keys[i], keys[parent] = keys[parent], keys[i]
            ids[i], ids[parent] = ids[parent], ids[i]
            i = parent
        else:
            break
    return n + 1


@njit(cache=True)
def heap_sift_down(keys, ids, n, i):
    """Move entry ``i`` of the heap ``keys[:n], ids[:n]`` down to its place."""
    while True:
        left = 2 * i + 1
        if left >= n:
            break
        child = left
        right = left + 1
        if right < n and _less(keys[right], ids[right], keys[left], ids[left]):
            child = right
        if _less(keys[child], ids[child], keys[i], ids[i]):
            keys[i], keys[child] = keys[child], keys[i]
            ids[i], ids[child] = ids[child], ids[i]
            i = child
        else:
            break


@njit(cache=True)
def heap_pop(keys, ids, n):
    """Remove the least ``(key, id)``; returns it and the new size."""
    key = keys[0]
    j = ids[0]
    n -= 1
    keys[0] = keys[n]
    ids[0] = ids[n]
    heap_sift_down(keys, ids, n, 0)
    return key, j, n


@njit(cache=True)
def heapify(keys, ids, n):
    """Make ``keys[:n], ids[:n]`` (in any order) a heap in O(n) (Floyd)."""
    for i in range(n // 2 - 1, -1, -1):
        heap_sift_down(keys, ids, n, i)


@njit(cache=True)
def heap_replace_top(keys, ids, n, key):
    """Give the least entry the key ``key`` (not smaller) and move it to its place: a pop
    and a push of the same id in one sift."""
    keys[0] = key
    heap_sift_down(keys, ids, n, 0)


@njit(cache=True)
def seed_greedy_kernel(row_ptr, row_cols, col_ptr, col_rows, need, weights, costs, rank,
                       selected):
    """Greedy multicover scoring each column by the *weight* of its still-short rows.

    Row ``i`` adds ``weights[i]`` (its multiplicity: the raw rows it stands for) to the
    score of each of its columns while it has fewer than ``need[i]`` picked columns. The
    column with the largest score per unit cost is picked, ties to the smallest
    ``rank[j]`` (``rank`` a permutation of the columns: ``arange`` is lowest index first).
    A lazy priority queue: scores only decrease, so a popped entry whose score is current
    is the true maximum; stale entries are pushed back with their current score. Each row
    is satisfied once and then lowers its columns' scores once: O(nnz log n_cols) in all.
    With unit weights and ``rank = arange`` this is :func:`greedy_kernel`. Extends
    ``selected`` in place; returns the picks in order and the number of rows still short.
    """
    n_rows = row_ptr.size - 1
    n_cols = col_ptr.size - 1
    resid = need.copy()
    for j in range(n_cols):
        if selected[j]:
            for p in range(col_ptr[j], col_ptr[j + 1]):
                resid[col_rows[p]] -= 1
    score = np.zeros(n_cols, dtype=np.int64)
    n_open = 0
    for i in range(n_rows):
        if resid[i] > 0:
            n_open += 1
            for p in range(row_ptr[i], row_ptr[i + 1]):
                score[row_cols[p]] += weights[i]
    col_of_rank = np.empty(n_cols, dtype=np.int64)
    for j in range(n_cols):
        col_of_rank[rank[j]] = j
    cap = n_cols + row_cols.size + 1
    keys = np.empty(cap, dtype=np.float64)
    ids = np.empty(cap, dtype=np.int64)
    n_heap = 0
    for j in range(n_cols):
        if not selected[j] and score[j] > 0:
            n_heap = heap_push(keys, ids, n_heap, -score[j] / costs[j], rank[j])
    picks = np.empty(n_cols, dtype=np.int64)
    n_picks = 0
    while n_open > 0 and n_heap > 0:
        key, r, n_heap = heap_pop(keys, ids, n_heap)
        j = col_of_rank[r]
        if selected[j] or score[j] == 0:
            continue
        current = -score[j] / costs[j]
        if current != key:
            n_heap = heap_push(keys, ids, n_heap, current, r)
            continue
        selected[j] = True
        picks[n_picks] = j
        n_picks += 1
        for p in range(col_ptr[j], col_ptr[j + 1]):
            i = col_rows[p]
            if resid[i] > 0:
                resid[i] -= 1
                if resid[i] == 0:
                    n_open -= 1
                    for q in range(row_ptr[i], row_ptr[i + 1]):
                        score[row_cols[q]] -= weights[i]
    return picks[:n_picks], n_open


@njit(cache=True)
def greedy_kernel(row_ptr, row_cols, col_ptr, col_rows, need, costs, selected):
    """Lazy-priority-queue greedy multicover; extends the bool mask ``selected`` in place.

    Picks the column with the most still-unsatisfied rows per unit cost, ties by lowest
    index: :func:`seed_greedy_kernel` with unit row weights and ``rank = arange``, so the
    two rules can never drift apart. Returns the picked columns in pick order (int64
    array) and the number of rows still unsatisfied (0 unless some row cannot be covered).
    """
    weights = np.ones(row_ptr.size - 1, dtype=np.int64)
    rank = np.arange(col_ptr.size - 1)
    return seed_greedy_kernel(row_ptr, row_cols, col_ptr, col_rows, need, weights, costs,
                              rank, selected)


@njit(cache=True)
def prune_kernel(row_ptr, row_cols, col_ptr, col_rows, need, selected, order):
    """Reverse delete: drop each column of ``order`` whose rows all stay covered.

    ``selected`` (bool mask, shape (n_cols,)) is updated in place; returns the number of
    columns dropped.
    """
    n_rows = row_ptr.size - 1
    cover = np.zeros(n_rows, dtype=np.int64)
    for i in range(n_rows):
        for p in range(row_ptr[i], row_ptr[i + 1]):
            if selected[row_cols[p]]:
                cover[i] += 1
    dropped = 0
    for t in range(order.size):
        j = order[t]
        if not selected[j]:
            continue
        redundant = True
        for p in range(col_ptr[j], col_ptr[j + 1]):
            i = col_rows[p]
            if cover[i] <= need[i]:
                redundant = False
                break
        if redundant:
            selected[j] = False
            dropped += 1
            for p in range(col_ptr[j], col_ptr[j + 1]):
                cover[col_rows[p]] -= 1
    return dropped


def kernel_arrays(problem: CoverageProblem):
    """(row_ptr, row_cols, col_ptr, col_rows, need, costs) as contiguous int64/float64.

    Writable copies, like the arrays the solvers derive from them: numba types a read-only
    array apart from a writable one, so the problem's read-only ``need`` and ``costs``
    would make a kernel compile twice over (once per mix of the two).
    """
    csc = problem.csc
    return (problem.matrix.indptr.astype(np.int64), problem.matrix.indices.astype(np.int64),
            csc.indptr.astype(np.int64), csc.indices.astype(np.int64),
            np.array(problem.need, dtype=np.int64), np.array(problem.costs, dtype=np.float64))



def greedy_order(problem: CoverageProblem, initial: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Columns picked by the greedy rule, in pick order.

    Parameters
    ----------
    problem : CoverageProblem
    initial : ndarray of bool, shape (n_cols,), optional
        Columns already placed (the greedy then repairs this partial placement).

    Returns
    -------
    picks : ndarray of int, shape (k,)
        Newly picked columns in the order chosen.
    n_open : int
        Rows still short of their need (non-zero only if some row cannot be covered).
    """
    rp, rc, cp_, cr, need, costs = kernel_arrays(problem)
    mask = (np.zeros(problem.n_cols, dtype=np.bool_) if initial is None
            else np.array(initial, dtype=np.bool_))
    picks, n_open = _lazy.run_small(greedy_kernel, rp, rc, cp_, cr, need, costs, mask,
                                    small=problem.nnz <= SMALL_NNZ)
    return np.asarray(picks, dtype=np.int64), int(n_open)


def prune(problem: CoverageProblem, selected: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Reverse delete: drop the columns of ``order`` (in that order) that are redundant.

    Parameters
    ----------
    selected : ndarray of int, shape (k,)
        A feasible placement.
    order : ndarray of int
        The columns to try removing, first tried first.

    Returns
    -------
    ndarray of int
        The sorted pruned placement; it is still feasible and no column in ``order`` left
        in it can be removed on its own.
    """
    rp, rc, cp_, cr, need, _ = kernel_arrays(problem)
    mask = np.zeros(problem.n_cols, dtype=np.bool_)
    mask[np.asarray(selected, dtype=np.int64)] = True
    _lazy.run_small(prune_kernel, rp, rc, cp_, cr, need, mask,
                    np.asarray(order, dtype=np.int64), small=problem.nnz <= SMALL_NNZ)
    return np.flatnonzero(mask)


def seed_greedy_order(problem: CoverageProblem, *, ties: str = "lowest",
                      seed=None) -> tuple[np.ndarray, int]:
    """Columns picked by the seed's greedy on ``problem`` (rows weighted by multiplicity).

    Parameters
    ----------
    problem : CoverageProblem
        Its :attr:`~lpopt.problem.CoverageProblem.row_multiplicity` weights each row.
    ties : {"lowest", "random"}
        Equal scores go to the lowest column index, or to the first column of a random
        permutation drawn with ``seed``.
    seed : int, numpy Generator or None

    Returns
    -------
    picks : ndarray of int, shape (k,)
        Columns in pick order.
    n_open : int
        Rows still short of their need (non-zero only if some row cannot be covered).
    """
    rp, rc, cp_, cr, need, costs = kernel_arrays(problem)
    weights = np.asarray(problem.row_multiplicity, dtype=np.int64)
    if ties == "lowest":
        rank = np.arange(problem.n_cols, dtype=np.int64)
    else:
        rank = np.random.default_rng(seed).permutation(problem.n_cols).astype(np.int64)
    mask = np.zeros(problem.n_cols, dtype=np.bool_)
    picks, n_open = _lazy.run_small(seed_greedy_kernel, rp, rc, cp_, cr, need, weights, costs,
                                    rank, mask, small=problem.nnz <= SMALL_NNZ)
    return np.asarray(picks, dtype=np.int64), int(n_open)


def seed_greedy(problem: CoverageProblem, params: SeedGreedyParams | None = None) -> Placement:
    """The seed's greedy (Section III-B): greedy on the raw coverage matrix.

    The seed scores a column by its number of ones among the rows still to cover, in the
    matrix of every clause of every start and trajectory, identical clauses counted each
    time, and re-sorts after every pick. A merged row standing for ``m`` identical raw rows
    (``problem.multiplicity``) therefore weighs ``m``; a row counts while it is short of its
    need. Run on the merged but otherwise unreduced matrix (the exact reductions would
    change every score). Same O(nnz log n_cols) as :func:`greedy`.

    ``params`` (:class:`~lpopt.solvers.params.SeedGreedyParams`): ``ties``; its ``seed``
    draws the random tie order.
    """
    p = SeedGreedyParams() if params is None else params
    ties = p.ties
    picks, n_open = seed_greedy_order(problem, ties=ties, seed=p.seed)
    if n_open:
        return make_placement(problem, None, Status.ERROR,
                              message=f"greedy left {n_open} rows uncovered")
    return make_placement(problem, picks, Status.FEASIBLE,
                          info={"pick_order": picks.tolist(), "ties": ties})


def greedy(problem: CoverageProblem, params: GreedyParams | None = None) -> Placement:
    """Greedy set multicover, re-sorted after every pick (seed Section III-B).

    Each step places the column covering the most rows still short of their need (per
    unit cost when costs differ), ties broken by the lowest index, until every row is
    covered. ``params`` has no options; its time limit and seed are accepted for a uniform
    interface and unused: the method is deterministic and runs in O(nnz log n_cols).

    Notes
    -----
    Approximation ratio H(max column size) for weighted set cover (Chvatal 1979), also for
    multicover with binary columns (Dobson 1982).
    """
    picks, n_open = greedy_order(problem)
    if n_open:
        return make_placement(problem, None, Status.ERROR,
                              message=f"greedy left {n_open} rows uncovered")
    return make_placement(problem, picks, Status.FEASIBLE,
                          info={"pick_order": picks.tolist()})


def greedy_prune(problem: CoverageProblem,
                 params: GreedyPruneParams | None = None) -> Placement:
    """Greedy, then reverse delete of redundant picks, most expensive (then latest) first
    (``params`` has no options)."""
    picks, n_open = greedy_order(problem)
    if n_open:
        return make_placement(problem, None, Status.ERROR,
                              message=f"greedy left {n_open} rows uncovered")
    position = np.arange(picks.size)
    order = picks[np.lexsort((-position, -problem.costs[picks]))]
    kept = prune(problem, picks, order)
    return make_placement(problem, kept, Status.FEASIBLE,
                          info={"n_greedy": int(picks.size), "n_pruned": int(picks.size - kept.size)})
