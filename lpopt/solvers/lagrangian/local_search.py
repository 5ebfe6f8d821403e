"""Local search on a feasible placement: drop redundant columns, add-one/drop-some swaps.

The tentative move (add k, drop what it makes redundant, keep or undo) stays inside
:func:`_local_search`: as a kernel of its own, even inlined, it made the search 1.5-1.8x
slower on scp41 and scpa1 (same answers).
"""

from __future__ import annotations

import numpy as np

from ..._lazy import njit
from .state import Arrays

__all__ = ["improve", "_local_search"]


@njit(cache=True)
def _selected_rows(col_ptr, col_rows, selected, n_rows, sel_ptr, sel_idx):
    """Fill ``sel_ptr``/``sel_idx`` with the selected columns of every row (CSR); covers."""
    cover = np.zeros(n_rows, dtype=np.int64)
    n_cols = col_ptr.size - 1
    for j in range(n_cols):
        if selected[j]:
            for p in range(col_ptr[j], col_ptr[j + 1]):
                cover[col_rows[p]] += 1
    sel_ptr[0] = 0
    for i in range(n_rows):
        sel_ptr[i + 1] = sel_ptr[i] + cover[i]
    fill = sel_ptr[:-1].copy()
    for j in range(n_cols):
        if selected[j]:
            for p in range(col_ptr[j], col_ptr[j + 1]):
                i = col_rows[p]
                sel_idx[fill[i]] = j
                fill[i] += 1
    return cover


@njit(cache=True)
def _redundant(col_ptr, col_rows, need, cover, j):
    for p in range(col_ptr[j], col_ptr[j + 1]):
        if cover[col_rows[p]] <= need[col_rows[p]]:
            return False
    return True


@njit(cache=True)
def _drop_redundant(col_ptr, col_rows, need, costs, selected, cover, saved):
    """Drop redundant selected columns, most expensive (then lowest index) first; updates
    ``cover``. Returns ``saved`` plus their cost, and how many went."""
    sel = np.flatnonzero(selected)
    order = sel[np.argsort(-costs[sel], kind="mergesort")]
    n_drop = 0
    for t in range(order.size):
        j = order[t]
        if _redundant(col_ptr, col_rows, need, cover, j):
            selected[j] = False
            saved += costs[j]
            n_drop += 1
            for p in range(col_ptr[j], col_ptr[j + 1]):
                cover[col_rows[p]] -= 1
    return saved, n_drop


@njit(cache=True)
def _critical_neighbours(col_ptr, col_rows, need, costs, selected, cover, sel_ptr, sel_idx,
                         k, stamp, tag, buf):
    """The selected columns of k's critical rows (cover == need) into ``buf`` (each once:
    ``stamp[j] = tag``); returns their number and their total cost."""
    n_j = 0
    total = 0.0
    for p in range(col_ptr[k], col_ptr[k + 1]):
        i = col_rows[p]
        if cover[i] != need[i]:
            continue
        for q in range(sel_ptr[i], sel_ptr[i + 1]):
            j = sel_idx[q]
            if selected[j] and stamp[j] != tag:
                stamp[j] = tag
                buf[n_j] = j
                n_j += 1
                total += costs[j]
    return n_j, total


@njit(cache=True)
def _local_search(row_ptr, row_cols, col_ptr, col_rows, need, costs, selected, cand,
                  max_passes):
    """Improve the feasible bool mask ``selected`` in place; returns the cost saved.

    Each pass (i) drops redundant columns, most expensive first, then (ii) tries, for every
    unselected column k of ``cand`` in order, to add k and drop the selected columns that
    become redundant (most expensive first, re-checked after each drop); the move is kept
    when the dropped columns cost more than k. This covers 1-for-1 swaps to a cheaper
    column and 2-for-1 (or more) swaps. Passes repeat until one finds nothing or
    ``max_passes``. Feasibility (cover >= need on every row) holds after every kept
    move.

    A selected column can only become redundant through k if every one of its critical
    rows (cover == need) is a row of k, so the candidates to drop are the selected columns
    of k's critical rows, read from a per-row list of selected columns (rebuilt after each
    kept move): a move costs O(sum over k's critical rows of their need x column size).
    """
    n_rows = row_ptr.size - 1
    n_cols = col_ptr.size - 1
    nnz = col_rows.size
    sel_ptr = np.empty(n_rows + 1, dtype=np.int64)
    sel_idx = np.empty(nnz, dtype=np.int64)
    stamp = np.zeros(n_cols, dtype=np.int64)
    tag = 0
    buf = np.empty(n_cols, dtype=np.int64)
    bcost = np.empty(n_cols)
    dropped = np.empty(n_cols, dtype=np.int64)
    saved = 0.0
    for _ in range(max_passes):
        improved = False
        cover = _selected_rows(col_ptr, col_rows, selected, n_rows, sel_ptr, sel_idx)
        saved, n_drop = _drop_redundant(col_ptr, col_rows, need, costs, selected, cover,
                                        saved)
        if n_drop:
            cover = _selected_rows(col_ptr, col_rows, selected, n_rows, sel_ptr, sel_idx)
        # (ii) add one column, drop the ones it makes redundant
        for t in range(cand.size):
            k = cand[t]
            if selected[k]:
                continue
            tag += 1
            n_j, total = _critical_neighbours(col_ptr, col_rows, need, costs, selected, cover,
                                              sel_ptr, sel_idx, k, stamp, tag, buf)
            tol = 1e-9 * max(1.0, costs[k])
            if total <= costs[k] + tol:
                continue
            for p in range(col_ptr[k], col_ptr[k + 1]):
                cover[col_rows[p]] += 1
            n_r = 0
            total = 0.0
            for a in range(n_j):
                j = buf[a]
                if _redundant(col_ptr, col_rows, need, cover, j):
                    buf[n_r] = j
                    bcost[n_r] = costs[j]
                    total += costs[j]
                    n_r += 1
            if total <= costs[k] + tol:
                for p in range(col_ptr[k], col_ptr[k + 1]):
                    cover[col_rows[p]] -= 1
                continue
            idx = np.argsort(-bcost[:n_r], kind="mergesort")
            n_d = 0
            gain = 0.0
            for a in range(n_r):
                j = buf[idx[a]]
                if _redundant(col_ptr, col_rows, need, cover, j):
                    for p in range(col_ptr[j], col_ptr[j + 1]):
                        cover[col_rows[p]] -= 1
                    selected[j] = False
                    dropped[n_d] = j
                    n_d += 1
                    gain += costs[j]
            if gain > costs[k] + tol:
                selected[k] = True
                saved += gain - costs[k]
                improved = True
                cover = _selected_rows(col_ptr, col_rows, selected, n_rows, sel_ptr, sel_idx)
            else:  # undo
                for a in range(n_d):
                    j = dropped[a]
                    selected[j] = True
                    for p in range(col_ptr[j], col_ptr[j + 1]):
                        cover[col_rows[p]] += 1
                for p in range(col_ptr[k], col_ptr[k + 1]):
                    cover[col_rows[p]] -= 1
        if not improved:
            break
    return saved


def improve(arrays: Arrays, selected: np.ndarray, cand: np.ndarray, max_passes: int) -> float:
    """:func:`_local_search` of the bool mask ``selected`` (in place) over ``arrays``,
    trying the columns of ``cand`` in order; returns the cost saved."""
    return _local_search(arrays.row_ptr, arrays.row_cols, arrays.col_ptr, arrays.col_rows,
                         arrays.need, arrays.costs, selected, cand, max_passes)
