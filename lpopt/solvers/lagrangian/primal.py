"""CFT's greedy on Lagrangian costs: a placement from multipliers, by one lazy heap."""

from __future__ import annotations

import numpy as np

from ..._lazy import njit
from ..greedy import heap_pop, heap_replace_top, heapify
from .state import Arrays

__all__ = ["greedy_on_lagrangian_costs", "_greedy_lagrangian"]


@njit(cache=True, inline="always")
def _score(gamma, mu):
    # CFT's greedy score: Lagrangian cost per newly covered row, or times it when negative.
    return gamma / mu if gamma > 0.0 else gamma * mu


@njit(cache=True)
def _open_scores(col_ptr, col_rows, resid, costs, col_active, u, selected, gamma, mu):
    """Fill ``mu_j`` (open rows of j) and ``gamma_j`` for every active unselected column."""
    for j in range(col_ptr.size - 1):
        if selected[j] or not col_active[j]:
            continue
        g = costs[j]
        m = 0
        for p in range(col_ptr[j], col_ptr[j + 1]):
            i = col_rows[p]
            if resid[i] > 0:
                m += 1
                g -= u[i]
        gamma[j] = g
        mu[j] = m


@njit(cache=True)
def _take(j, row_ptr, row_cols, col_ptr, col_rows, resid, col_active, u, selected, gamma,
          mu):
    """Select column ``j``: lower the needs of its rows and update the scores of the columns
    of every row it closes. Returns how many rows it closed."""
    selected[j] = True
    closed = 0
    for p in range(col_ptr[j], col_ptr[j + 1]):
        i = col_rows[p]
        if resid[i] > 0:
            resid[i] -= 1
            if resid[i] == 0:
                closed += 1
                for q in range(row_ptr[i], row_ptr[i + 1]):
                    c = row_cols[q]
                    if not selected[c] and col_active[c]:
                        mu[c] -= 1
                        gamma[c] += u[i]
    return closed


@njit(cache=True)
def _greedy_lagrangian(row_ptr, row_cols, col_ptr, col_rows, resid_need, costs, col_active,
                       u, selected):
    """CFT greedy on Lagrangian costs; extends the bool mask ``selected`` in place.

    A row is open while it has fewer selected columns than ``resid_need``. For an active
    unselected column j let ``mu_j`` be its open rows and ``gamma_j = c_j - sum_{open i in
    j} u_i``; pick the smallest score ``gamma/mu`` (``gamma > 0``) or ``gamma mu``
    (``gamma <= 0``), ties by lowest index. Closing a row raises gamma by ``u_i >= 0`` and
    lowers mu, so scores only grow and a lazy heap is exact: the least ``(key, j)`` whose
    key is current is the least score. Each column is in the heap once (a stale top gets
    its current key in place), so the picks do not depend on the heap's shape: built in
    O(n_cols), O(nnz log n_cols) in all.

    Returns the picks in order and the number of rows left open (0 unless the active
    columns cannot cover the residual needs).
    """
    n_cols = col_ptr.size - 1
    resid = resid_need.copy()
    gamma = np.zeros(n_cols)
    mu = np.zeros(n_cols, dtype=np.int64)
    n_open = int(np.count_nonzero(resid > 0))
    _open_scores(col_ptr, col_rows, resid, costs, col_active, u, selected, gamma, mu)
    keys = np.empty(n_cols + 1)
    ids = np.empty(n_cols + 1, dtype=np.int64)
    n_heap = 0
    for j in range(n_cols):
        if mu[j] > 0 and not selected[j] and col_active[j]:
            keys[n_heap] = _score(gamma[j], mu[j])
            ids[n_heap] = j
            n_heap += 1
    heapify(keys, ids, n_heap)
    picks = np.empty(n_cols, dtype=np.int64)
    n_picks = 0
    while n_open > 0 and n_heap > 0:
        j = ids[0]
        if selected[j] or mu[j] == 0:
            _, _, n_heap = heap_pop(keys, ids, n_heap)
            continue
        cur = _score(gamma[j], mu[j])
        if cur != keys[0]:
            heap_replace_top(keys, ids, n_heap, cur)
            continue
        _, _, n_heap = heap_pop(keys, ids, n_heap)
        picks[n_picks] = j
        n_picks += 1
        n_open -= _take(j, row_ptr, row_cols, col_ptr, col_rows, resid, col_active, u,
                        selected, gamma, mu)
    return picks[:n_picks], n_open


def greedy_on_lagrangian_costs(arrays: Arrays, resid: np.ndarray, active: np.ndarray,
                               u: np.ndarray, selected: np.ndarray):
    """:func:`_greedy_lagrangian` on ``arrays``: the residual needs ``resid`` by the
    ``active`` columns at multipliers u, extending the bool mask ``selected`` in place.
    Returns (picks in order, rows left open)."""
    return _greedy_lagrangian(arrays.row_ptr, arrays.row_cols, arrays.col_ptr,
                              arrays.col_rows, resid, arrays.costs, active, u, selected)
