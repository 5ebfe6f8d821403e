"""Lagrangian-relaxation heuristic for weighted set multicover (CFT 1999, Beasley 1990).

The method of :func:`lagrangian`: subgradient optimisation of the Lagrangian dual of the
multicover ILP gives a certified lower bound, and the multipliers drive primal heuristics
(greedy on Lagrangian costs, column fixing, refinement, local search) that give the
incumbent. Every hot loop is a numba kernel in this module, compiled with ``cache=True``.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import scipy.sparse as sp

from .._lazy import njit
from ..errors import InputError
from ..problem import CoverageProblem
from .greedy import greedy_kernel, heap_pop, heap_push, kernel_arrays, prune_kernel
from .lp import lp_relaxation
from .params import LagrangianParams
from .result import (
    Placement,
    Status,
    covers_all,
    integral_costs,
    make_placement,
    proven_by_bound,
)

__all__ = ["lagrangian", "LAGRANGIAN_OPTIONS", "lagrangian_bound", "warm_up"]

logger = logging.getLogger(__name__)

#: ``{option: help}`` of :func:`lagrangian`, from its declaration
#: (:class:`~lpopt.solvers.params.LagrangianParams`).
LAGRANGIAN_OPTIONS = LagrangianParams.option_help()

#: ``layers='auto'`` builds layers from this many nonzeros on.
_LAYERS_AUTO_NNZ = 200_000

#: ``lp_init='auto'`` solves the LP only up to this many nonzeros.
_LP_AUTO_NNZ = 5_000_000

_PERIOD = 20        # step-factor adaptation period p (CFT)
_SCAN_MAX_COLS = 8000  # the greedy scans instead of using a heap up to this many columns
_WLS_CHUNK = 1000  # weighting-search steps between two budget checks
_WLS_PER_GREEDY = 10  # equal costs: a heuristic greedy counts as this many iterations
_STALL = 300        # a subgradient phase ends when its bound gains < 0.1% over this many steps


# =========================================================================== kernels

@njit(cache=True)
def _lagrangian_value(col_ptr, col_rows, need, costs, col_active, u, rcost):
    """L(u) on the active columns; fills ``rcost`` (shape (n_cols,), +inf when inactive).

    ``L(u) = sum_i need_i u_i + sum_{j active} min(0, c_j - sum_{i in col j} u_i)``.
    """
    total = 0.0
    for i in range(need.size):
        total += need[i] * u[i]
    for j in range(col_ptr.size - 1):
        if not col_active[j]:
            rcost[j] = np.inf
            continue
        r = costs[j]
        for p in range(col_ptr[j], col_ptr[j + 1]):
            r -= u[col_rows[p]]
        rcost[j] = r
        if r < 0.0:
            total += r
    return total


@njit(cache=True)
def _subgradient_steps(col_ptr, col_rows, need, costs, col_active, u, target, stop_at,
                       n_iter, state, hist, best_u, rcost, s):
    """Run up to ``n_iter`` Held-Karp subgradient steps on u (shape (n_rows,)) in place.

    ``state`` (float64, shape (4,)) carries [lambda, best L, steps done, last L] between
    calls; ``hist`` (shape (p,)) holds the last p values of L for the step-factor rule
    (halve lambda when they spread by more than 1 %, times 1.5 below 0.1 %); ``best_u``
    receives the multipliers of the best L. Step ``u_i <- max(0, u_i + lambda (target - L)
    s_i / |s|^2)`` with the projected subgradient ``s_i = need_i - sum_{j: rc_j < 0} a_ij``
    (``s_i = 0`` when ``u_i = 0`` and ``s_i < 0``).

    Returns
    -------
    int
        Steps done; the flag in ``state[3]`` is L of the last step.
    int
        0: ran all steps; 1: zero subgradient (u solves the dual, L is the LP value);
        2: L reached ``stop_at``.
    """
    n_rows = need.size
    p_len = hist.size
    lam = state[0]
    best = state[1]
    k = int(state[2])
    done = 0
    flag = 0
    for _ in range(n_iter):
        lval = _lagrangian_value(col_ptr, col_rows, need, costs, col_active, u, rcost)
        state[3] = lval
        done += 1
        if lval > best:
            best = lval
            best_u[:] = u
        hist[k % p_len] = lval
        k += 1
        if k % p_len == 0:
            hi = hist.max()
            lo = hist.min()
            spread = (hi - lo) / max(abs(hi), 1e-12)
            if spread > 0.01:
                lam *= 0.5
            elif spread < 0.001:
                lam = min(lam * 1.5, 2.0)
        if lval >= stop_at:
            flag = 2
            break
        for i in range(n_rows):
            s[i] = need[i]
        for j in range(col_ptr.size - 1):
            if rcost[j] < 0.0:
                for p in range(col_ptr[j], col_ptr[j + 1]):
                    s[col_rows[p]] -= 1.0
        norm = 0.0
        for i in range(n_rows):
            if s[i] < 0.0 and u[i] <= 0.0:
                s[i] = 0.0
            norm += s[i] * s[i]
        if norm == 0.0:
            flag = 1
            break
        step = lam * max(target - lval, 1e-9 * max(1.0, abs(lval))) / norm
        for i in range(n_rows):
            v = u[i] + step * s[i]
            u[i] = v if v > 0.0 else 0.0
    state[0] = lam
    state[1] = best
    state[2] = k
    return done, flag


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
    lowers mu, so scores only grow and a lazy heap is exact: O(nnz log n_cols).

    Returns the picks in order and the number of rows left open (0 unless the active
    columns cannot cover the residual needs).
    """
    n_cols = col_ptr.size - 1
    resid = resid_need.copy()
    gamma = np.zeros(n_cols)
    mu = np.zeros(n_cols, dtype=np.int64)
    n_open = int(np.count_nonzero(resid > 0))
    _open_scores(col_ptr, col_rows, resid, costs, col_active, u, selected, gamma, mu)
    cap = n_cols + row_cols.size + 1
    keys = np.empty(cap)
    ids = np.empty(cap, dtype=np.int64)
    n_heap = 0
    for j in range(n_cols):
        if mu[j] > 0 and not selected[j] and col_active[j]:
            n_heap = heap_push(keys, ids, n_heap, _score(gamma[j], mu[j]), j)
    picks = np.empty(n_cols, dtype=np.int64)
    n_picks = 0
    while n_open > 0 and n_heap > 0:
        key, j, n_heap = heap_pop(keys, ids, n_heap)
        if selected[j] or mu[j] == 0:
            continue
        cur = _score(gamma[j], mu[j])
        if cur != key:
            n_heap = heap_push(keys, ids, n_heap, cur, j)
            continue
        picks[n_picks] = j
        n_picks += 1
        n_open -= _take(j, row_ptr, row_cols, col_ptr, col_rows, resid, col_active, u,
                        selected, gamma, mu)
    return picks[:n_picks], n_open


@njit(cache=True)
def _greedy_lagrangian_scan(row_ptr, row_cols, col_ptr, col_rows, resid_need, costs,
                            col_active, u, selected):
    """:func:`_greedy_lagrangian` by a linear scan per pick instead of a heap.

    Same picks (least score, ties by lowest index); O(n_cols x picks + nnz), faster than
    the heap on the small cores where most picks close many rows at once.
    """
    n_cols = col_ptr.size - 1
    resid = resid_need.copy()
    gamma = np.zeros(n_cols)
    mu = np.zeros(n_cols, dtype=np.int64)
    n_open = int(np.count_nonzero(resid > 0))
    _open_scores(col_ptr, col_rows, resid, costs, col_active, u, selected, gamma, mu)
    cand = np.empty(n_cols, dtype=np.int64)
    n_c = 0
    for j in range(n_cols):
        if mu[j] > 0 and not selected[j] and col_active[j]:
            cand[n_c] = j
            n_c += 1
    picks = np.empty(n_cols, dtype=np.int64)
    n_picks = 0
    while n_open > 0:
        best = np.inf
        bj = -1
        w = 0
        for t in range(n_c):
            j = cand[t]
            if mu[j] == 0 or selected[j]:
                continue
            cand[w] = j
            w += 1
            sc = _score(gamma[j], mu[j])
            if sc < best:
                best = sc
                bj = j
        n_c = w
        if bj < 0:
            break
        picks[n_picks] = bj
        n_picks += 1
        n_open -= _take(bj, row_ptr, row_cols, col_ptr, col_rows, resid, col_active, u,
                        selected, gamma, mu)
    return picks[:n_picks], n_open


def _greedy(core, resid, active, u, selected):
    """The Lagrangian greedy, by scan on small cores and by lazy heap on large ones."""
    rp, rcols, cp_, cr, _, costs = core
    kernel = _greedy_lagrangian_scan if cp_.size - 1 <= _SCAN_MAX_COLS else _greedy_lagrangian
    return kernel(rp, rcols, cp_, cr, resid, costs, active, u, selected)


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
def _local_search(row_ptr, row_cols, col_ptr, col_rows, need, costs, selected, cand,
                  max_passes):
    """Improve the feasible bool mask ``selected`` in place; returns the cost saved.

    Each pass (i) drops redundant columns, most expensive first, then (ii) tries, for every
    unselected column k of ``cand`` in order, to add k and drop the selected columns that
    become redundant (most expensive first, re-checked after each drop); the move is kept
    when the dropped columns cost more than k. This covers 1-for-1 swaps to a cheaper
    column and 2-for-1 (or more) swaps. Passes repeat until one finds nothing or
    ``max_passes``. Feasibility (cover >= need on every row) holds after every kept move.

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
        # (i) redundant columns, most expensive (then lowest index) first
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
        if n_drop:
            cover = _selected_rows(col_ptr, col_rows, selected, n_rows, sel_ptr, sel_idx)
        # (ii) add one column, drop the ones it makes redundant
        for t in range(cand.size):
            k = cand[t]
            if selected[k]:
                continue
            tag += 1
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


@njit(cache=True)
def _wls_flip(row_ptr, col_ptr, col_rows, need, j, add, sel, cover, w, score, slot,
              unc, upos, slist, spos, ints, row_flip, left_at):
    """Add (``add``) or remove column j; update cover, the selected scores and the lists.

    ``slot[row_ptr[i]:row_ptr[i] + cover[i]]`` lists the selected columns of row i, so a
    flip touches only the selected columns of j's rows: O(|j| x max cover). A selected
    column's score is minus the weight of its critical rows (cover <= need); unselected
    scores are not stored (:func:`_wls_gain` computes them when needed). ``row_flip[i]``
    is the flip count of the last flip of a column of row i and ``left_at[j]`` that of
    j's last removal: configuration checking reads them (:func:`_wls_can_add`).
    ``ints = [n_unc, n_sel, step, tabu, flips]``.
    """
    n_unc = ints[0]
    n_sel = ints[1]
    flips = ints[4] + 1
    ints[4] = flips
    if add:
        sel[j] = True
        slist[n_sel] = j
        spos[j] = n_sel
        n_sel += 1
    else:
        sel[j] = False
        t = spos[j]
        last = slist[n_sel - 1]
        slist[t] = last
        spos[last] = t
        n_sel -= 1
        spos[j] = -1
        left_at[j] = flips
    own = 0.0
    for p in range(col_ptr[j], col_ptr[j + 1]):
        i = col_rows[p]
        row_flip[i] = flips
        c = cover[i]
        b = need[i]
        base = row_ptr[i]
        if add:
            if c == b:           # row i over-covered now: the others stop being critical
                for t in range(base, base + c):
                    score[slot[t]] += w[i]
            slot[base + c] = j
            cover[i] = c + 1
            if c + 1 <= b:
                own -= w[i]
            if c + 1 == b:       # row i satisfied
                t = upos[i]
                last = unc[n_unc - 1]
                unc[t] = last
                upos[last] = t
                upos[i] = -1
                n_unc -= 1
        else:
            for t in range(base, base + c):
                if slot[t] == j:
                    slot[t] = slot[base + c - 1]
                    break
            cover[i] = c - 1
            if c == b + 1:       # row i exactly covered now: the others become critical
                for t in range(base, base + c - 1):
                    score[slot[t]] -= w[i]
            elif c == b:         # row i short again
                unc[n_unc] = i
                upos[i] = n_unc
                n_unc += 1
    score[j] = own if add else 0.0
    ints[0] = n_unc
    ints[1] = n_sel


@njit(cache=True, inline="always")
def _wls_gain(col_ptr, col_rows, need, cover, w, k):
    """Score of the unselected column k: the weight of its rows short of their need."""
    g = 0.0
    for p in range(col_ptr[k], col_ptr[k + 1]):
        i = col_rows[p]
        if cover[i] < need[i]:
            g += w[i]
    return g


@njit(cache=True, inline="always")
def _wls_can_add(col_ptr, col_rows, row_flip, left_at, k):
    """Configuration checking: k never left, or a column sharing a row with k has flipped
    since k left (Gao, Weise & Li 2015's canAdd, read from per-row flip counts)."""
    if left_at[k] < 0:
        return True
    for p in range(col_ptr[k], col_ptr[k + 1]):
        if row_flip[col_rows[p]] > left_at[k]:
            return True
    return False


@njit(cache=True)
def _wls_pick_removal(slist, n_sel, score, costs, stamp, tabu):
    best = -np.inf
    bj = -1
    for t in range(n_sel):
        j = slist[t]
        if j == tabu:
            continue
        v = score[j] / costs[j]
        if v > best or (v == best and stamp[j] < stamp[bj]):
            best = v
            bj = j
    return bj


@njit(cache=True)
def _wls_init(row_ptr, row_cols, col_ptr, col_rows, need, costs, start):
    """Weighting-search state for the feasible mask ``start`` (weights 1).

    Returns (sel, cover, w, score, slot, stamp, unc, upos, slist, spos, ints, cost,
    row_flip, left_at) with ``ints = [n_unc, n_sel, step, tabu, flips]`` and ``cost`` a
    1-element array.
    """
    n_rows = row_ptr.size - 1
    n_cols = col_ptr.size - 1
    sel = np.zeros(n_cols, dtype=np.bool_)
    cover = np.zeros(n_rows, dtype=np.int64)
    w = np.ones(n_rows)
    score = np.zeros(n_cols)
    slot = np.empty(max(1, row_cols.size), dtype=np.int64)
    stamp = np.zeros(n_cols, dtype=np.int64)
    unc = np.empty(n_rows, dtype=np.int64)
    upos = np.full(n_rows, -1, dtype=np.int64)
    slist = np.empty(n_cols, dtype=np.int64)
    spos = np.full(n_cols, -1, dtype=np.int64)
    row_flip = np.zeros(n_rows, dtype=np.int64)
    left_at = np.full(n_cols, -1, dtype=np.int64)
    n_unc = 0
    for i in range(n_rows):   # empty placement: every row with a need is short
        if need[i] > 0:
            unc[n_unc] = i
            upos[i] = n_unc
            n_unc += 1
    ints = np.array([n_unc, 0, 0, -1, 0], dtype=np.int64)
    cost = np.zeros(1)
    for j in range(n_cols):
        if start[j]:
            _wls_flip(row_ptr, col_ptr, col_rows, need, j, True, sel, cover, w, score, slot,
                      unc, upos, slist, spos, ints, row_flip, left_at)
            cost[0] += costs[j]
    row_flip[:] = 0
    ints[4] = 0
    return (sel, cover, w, score, slot, stamp, unc, upos, slist, spos, ints, cost, row_flip,
            left_at)


@njit(cache=True)
def _weighting_search(row_ptr, row_cols, col_ptr, col_rows, need, costs, sel, cover, w,
                      score, slot, stamp, unc, upos, slist, spos, ints, cost, row_flip,
                      left_at, target, n_steps, seed, best):
    """Row-weighting local search for a placement cheaper than ``target``; resumable.

    RWLS (Gao, Weise, Li 2015) extended to costs and needs: row weights ``w_i`` (start 1);
    an unselected column scores the weight of its rows still short of their need, a
    selected one minus the weight of the rows it is critical for (cover <= need). While
    the placement is feasible it is recorded when cheaper than the goal (then the goal)
    and the selected column of highest score per cost leaves; columns also leave while the
    cost is not below the goal. Each step then swaps: the best-scoring selected column (not
    the one just added) leaves, and for a random short row its best-scoring column enters
    (only columns a neighbour of which flipped since they left: configuration checking),
    ties to the least recently flipped; the weights of the short rows then grow by 1.
    The state arrays come from :func:`_wls_init` and carry over between calls.

    A step costs O(sum of |k| over the columns k of the chosen short row) for the entering
    column, plus O(|S|) for the leaving one and O(|j| x cover) per flip: unselected scores
    are computed only for the columns of that row, so a weight increase costs O(cover_i).

    Returns the cost of the best placement found, written to ``best`` (``inf`` when none
    was cheaper than ``target``).
    """
    np.random.seed(seed)
    step = ints[2]
    c_now = cost[0]
    best_cost = np.inf
    goal = target
    eps = 1e-9 * max(1.0, abs(target))
    for _ in range(n_steps):
        step += 1
        while ints[0] == 0 and ints[1] > 0:
            if c_now < goal - eps:
                best_cost = c_now
                goal = c_now
                best[:] = sel
            j = _wls_pick_removal(slist, ints[1], score, costs, stamp, -1)
            _wls_flip(row_ptr, col_ptr, col_rows, need, j, False, sel, cover, w, score, slot,
                      unc, upos, slist, spos, ints, row_flip, left_at)
            c_now -= costs[j]
            stamp[j] = step
        if ints[0] == 0:
            break
        while c_now >= goal - eps and ints[1] > 0:
            j = _wls_pick_removal(slist, ints[1], score, costs, stamp, ints[3])
            if j < 0:
                break
            _wls_flip(row_ptr, col_ptr, col_rows, need, j, False, sel, cover, w, score, slot,
                      unc, upos, slist, spos, ints, row_flip, left_at)
            c_now -= costs[j]
            stamp[j] = step
        j = _wls_pick_removal(slist, ints[1], score, costs, stamp, ints[3])
        if j >= 0:
            _wls_flip(row_ptr, col_ptr, col_rows, need, j, False, sel, cover, w, score, slot,
                      unc, upos, slist, spos, ints, row_flip, left_at)
            c_now -= costs[j]
            stamp[j] = step
        r = unc[np.random.randint(0, ints[0])]
        bk = -1
        bv = -np.inf
        fallback = -1
        fv = -np.inf
        for q in range(row_ptr[r], row_ptr[r + 1]):
            k = row_cols[q]
            if sel[k]:
                continue
            v = _wls_gain(col_ptr, col_rows, need, cover, w, k) / costs[k]
            if v > bv or (v == bv and stamp[k] < stamp[bk]):
                if _wls_can_add(col_ptr, col_rows, row_flip, left_at, k):
                    bv = v
                    bk = k
            if fallback < 0 or v > fv or (v == fv and stamp[k] < stamp[fallback]):
                fv = v
                fallback = k
        if bk < 0:
            bk = fallback
        if bk >= 0:
            _wls_flip(row_ptr, col_ptr, col_rows, need, bk, True, sel, cover, w, score, slot,
                      unc, upos, slist, spos, ints, row_flip, left_at)
            c_now += costs[bk]
            stamp[bk] = step
            ints[3] = bk
        for t in range(ints[0]):
            i = unc[t]
            w[i] += 1.0
            base = row_ptr[i]
            for q in range(base, base + cover[i]):
                score[slot[q]] -= 1.0
    if ints[0] == 0 and c_now < goal - eps:
        best_cost = c_now
        best[:] = sel
    ints[2] = step
    cost[0] = c_now
    return best_cost


@njit(cache=True)
def _fixed_cover(col_ptr, col_rows, need, fixed):
    """Residual needs ``max(0, need_i - #fixed columns in row i)``, shape (n_rows,)."""
    resid = need.copy()
    for j in range(col_ptr.size - 1):
        if fixed[j]:
            for p in range(col_ptr[j], col_ptr[j + 1]):
                if resid[col_rows[p]] > 0:
                    resid[col_rows[p]] -= 1
    return resid


# =========================================================================== helpers

def lagrangian_bound(problem: CoverageProblem, u) -> float:
    """The Lagrangian lower bound L(u) of ``problem`` for multipliers ``u >= 0``.

    Parameters
    ----------
    problem : CoverageProblem
    u : array_like of float, shape (n_rows,)
        One multiplier per row, ``>= 0`` (cost units per unit of cover).

    Returns
    -------
    float
        ``sum_i need_i u_i + sum_j min(0, c_j - sum_{i in col j} u_i)``, a lower bound on
        the cost of every feasible placement (see :func:`lagrangian`, Notes).
    """
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (problem.n_rows,) or not np.all(np.isfinite(u)) or np.any(u < 0):
        raise InputError(f"u: must be finite, >= 0 and of shape ({problem.n_rows},), "
                         f"got shape {u.shape}")
    _, _, cp_, cr, need, costs = kernel_arrays(problem)
    rcost = np.empty(problem.n_cols)
    return float(_lagrangian_value(cp_, cr, need, costs, np.ones(problem.n_cols, np.bool_),
                                   u, rcost))


def _parse_options(options, time_limit, unit_costs):
    """The run's settings: ``options`` (a :class:`LagrangianParams`, or a dict of its keys,
    checked there) with the defaults that depend on the run (None) resolved."""
    p = options if isinstance(options, LagrangianParams) else \
        LagrangianParams.from_options(options)
    out = {f.name: getattr(p, f.name) for f in p.option_fields()}
    if time_limit is None:
        for key, default in (("max_iterations", 20000), ("max_stall_restarts", 3)):
            if out[key] is None:
                out[key] = default
    if out["weighting_ratio"] is None:
        out["weighting_ratio"] = (1000.0 if time_limit is not None else 100.0) \
            if unit_costs else 10.0
    if out["lp_init"] is True:
        out["lp_init"] = "auto"
    return out


class _Stop(Exception):
    """Internal: the time or iteration budget is spent, or the incumbent is proven."""


class _Search:
    """State of one run: full and core arrays, incumbent, bound, budgets."""

    def __init__(self, problem: CoverageProblem, opts: dict, time_limit, seed, u0=None,
                 x0=None):
        self.p = problem
        self.u0 = u0                 # starting multipliers instead of the LP dual (layers)
        self.x0 = x0                 # and an LP primal to round with them (the first layer)
        self.o = opts
        self.rng = np.random.default_rng(seed)
        self.t0 = time.perf_counter()
        # keep a little time to build the answer
        self.deadline = (None if time_limit is None
                         else self.t0 + max(0.0, float(time_limit) * 0.98 - 0.02))
        self.full = kernel_arrays(problem)
        self.integral = integral_costs(problem)
        self.m = problem.n_rows
        self.n = problem.n_cols
        self.iterations = 0
        self.greedy_runs = 0
        self.lb = -math.inf          # best valid bound (raw float)
        self.lb_u = None
        self.ub = math.inf
        self.best = None             # sorted global column indices
        self.best_source = ""
        self.t_best = 0.0
        self.stopped_by = ""
        self.n_refinements = 0
        self.n_restarts = 0
        self.n_pricings = 0
        self.core_sizes = []
        self.use_core = (opts["core"] is True or
                         (opts["core"] == "auto" and self.n > 10 * max(1, self.m)))
        self.p_full_rcost = np.empty(self.n)
        self.wls = None              # weighting-search state on the current core
        self.wls_core = None
        self.wls_steps = 0
        # equal costs: the weighting search works on the whole problem (see weighting())
        self.wls_full = bool(self.n and np.all(problem.costs == problem.costs[0]))
        self.core_cols = None
        self.core = None             # the core's arrays, from build_core
        self.lp_s = 0.0
        self.lp_status = ""
        self.lp_bound = None
        self.layer_info = None
        self.target = -math.inf      # stop once the incumbent costs this or less (layers)
        self.layer_s = []            # seconds of each layer's search

    # ---------------------------------------------------------------- budget, proof
    def _stop_value(self):
        """The L at which the incumbent counts as proven (or within the target gap)."""
        if not math.isfinite(self.ub):
            return math.inf
        thr = (self.ub - 1.0 + 2e-6 if self.integral
               else self.ub - 1e-9 * max(1.0, abs(self.ub)))
        g = self.o["mip_rel_gap"]
        if g > 0:
            thr = min(thr, self.ub * (1.0 - g))
        return thr

    def lower_bound(self):
        if not math.isfinite(self.lb):
            return None
        return float(math.ceil(self.lb - 1e-6)) if self.integral else float(self.lb)

    def proven(self):
        lb = self.lower_bound()
        if lb is None or self.best is None:
            return False
        if self.integral:
            if self.ub <= lb + 1e-9:
                return True
        elif self.ub <= lb + 1e-9 * max(1.0, abs(self.ub)):
            return True
        g = self.o["mip_rel_gap"]
        return g > 0 and self.ub > 0 and (self.ub - lb) / self.ub <= g

    def check(self, steps=0, iterations=True):
        """Raise _Stop on a proof, the time limit or (``iterations``) the iteration limit."""
        self.iterations += steps
        if self.proven():
            self.stopped_by = "proof"
            raise _Stop
        if self.ub <= self.target:
            self.stopped_by = "target"
            raise _Stop
        mx = self.o["max_iterations"]
        if iterations and mx is not None and self.iterations >= mx:
            self.stopped_by = "iterations"
            raise _Stop
        if self.deadline is not None and time.perf_counter() >= self.deadline:
            self.stopped_by = "time"
            raise _Stop

    def steps_left(self, want):
        mx = self.o["max_iterations"]
        return want if mx is None else max(0, min(want, mx - self.iterations))

    # ---------------------------------------------------------------- incumbent
    def offer(self, global_cols, source):
        cost = float(self.p.costs[global_cols].sum())
        if cost < self.ub - 1e-9 * max(1.0, abs(cost)):
            self.ub = cost
            self.best = np.sort(np.asarray(global_cols, dtype=np.int64))
            self.best_source = source
            self.t_best = time.perf_counter() - self.t0
            logger.debug("lagrangian: incumbent %.6g from %s at %.3fs (LB %.6g)", cost,
                         source, self.t_best, self.lb)
            return True
        return False

    def offer_bound(self, value, u):
        if value > self.lb:
            self.lb = value
            self.lb_u = u.copy()

    def lp_multipliers(self):
        """Row duals of the LP relaxation (HiGHS), offered as a bound; None when skipped.

        On degenerate, tie-heavy instances (unit costs, nested rows) the subgradient's step
        factor collapses long before ``L(u)`` reaches the LP value; the LP dual starts it
        at the LP value (``L(u_LP)`` is the LP optimum up to HiGHS's tolerances, and a
        valid bound whatever they are).
        """
        mode = self.o["lp_init"]
        if mode is False:
            return None
        if mode == "auto":
            # Wide problems (a core is used: OR-Library's rail sets) are where CFT's
            # subgradient works well and an LP costs most; the LP start is for the rest.
            if self.p.nnz > _LP_AUTO_NNZ or self.use_core:
                return None
            mode = "ipm"
        limit = None
        if self.deadline is not None:
            limit = self.o["lp_share"] * (self.deadline - time.perf_counter())
            if limit <= 0.05:
                return None
        lp = lp_relaxation(self.p, mode, time_limit=limit)
        self.lp_s = lp.seconds
        self.lp_status = lp.status
        if lp.u is None:
            return None
        self.lp_bound = lp.bound
        self.offer_bound(lp.bound, lp.u)
        self.check()
        if lp.x is not None:
            self.lp_roundings(lp.x)
        return lp.u.copy()

    def lp_roundings(self, x):
        """Placements from the LP primal: thresholds and seeded randomised roundings.

        Each rounding is completed by the greedy, pruned (costliest, then least LP value,
        first) and improved by the local search, on the full problem; the answer is kept
        only when cheaper than the incumbent. On the long corridor these are far better
        starts than the Lagrangian greedy at the first multipliers.
        """
        rp, rcols, cp_, cr, need, costs = self.full
        order = np.lexsort((-np.arange(self.n), x, -costs))
        cand = np.argsort(-x, kind="stable")
        masks = [x >= t for t in (1.0 - 1e-6, 0.9, 0.7, 0.5)]
        masks += [self.rng.random(self.n) < x for _ in range(4)]
        for k, mask in enumerate(masks):
            sel = mask.astype(np.bool_)
            _, n_open = greedy_kernel(rp, rcols, cp_, cr, need, costs, sel)
            if n_open:
                continue
            prune_kernel(rp, rcols, cp_, cr, need, sel, order[sel[order]])
            if self.o["local_search"]:
                _local_search(rp, rcols, cp_, cr, need, costs, sel, cand, 3)
            self.offer(np.flatnonzero(sel), "LP rounding")
            self.check()

    # ---------------------------------------------------------------- layers
    def layers_wanted(self):
        mode = self.o["layers"]
        if mode is False or self.m == 0 or int(self.full[4].max(initial=0)) < 2:
            return False
        if mode is True:
            return True
        return self.deadline is not None and self.p.nnz >= _LAYERS_AUTO_NNZ

    def _layer(self, sel, cap, limit, u0, label, target=-math.inf, x0=None):
        """A cover of the rows short of their need by the columns not in ``sel``.

        Row i needs ``min(cap, resid_i)``, ``resid`` its need left after ``sel``
        (:func:`_fixed_cover`); a Lagrangian search of its own (no layers inside) started
        from ``u0`` restricted to the rows. Returns the picked global columns (None when the
        search found none).
        """
        _, _, cp_, cr, need, costs = self.full
        resid = _fixed_cover(cp_, cr, need, sel)
        rows = np.flatnonzero(resid > 0)
        cols = np.flatnonzero(~sel)
        sub = CoverageProblem(self.p.matrix[rows][:, cols],
                              need=np.minimum(resid[rows], cap),
                              costs=costs[cols], name=f"{self.p.name} {label}")
        child = _Search(sub, dict(self.o, layers=False), limit,
                        int(self.rng.integers(0, 2**31 - 1)),
                        u0=None if u0 is None else u0[rows],
                        x0=None if x0 is None else x0[cols])
        if math.isfinite(target):
            child.target = target + 1e-9 * max(1.0, abs(target))
        t0 = time.perf_counter()
        try:
            child.run()
        except _Stop:
            pass
        self.iterations += child.iterations
        self.greedy_runs += child.greedy_runs
        self.layer_s.append(round(time.perf_counter() - t0, 3))
        return None if child.best is None else cols[child.best]

    def layers(self):
        """A multicover placement as a union of set covers; returns multipliers or None.

        **Layers.** Layer k is a set cover of the rows still short of their need by the
        columns not yet taken; after ``max need`` layers every row has its need (a layer
        adds at least one column to each row still short), so the union is a placement. It
        is pruned, improved by the local search and offered. On the 1120 m corridor at
        n = 5 the five layers cost 144 or 145 each, where the search on the multicover
        itself stays near 732 in 120 s: a layer is the n = 1 problem, on which the
        weighting search finds the optimum's 144 in seconds.

        **Multipliers.** Each layer is a Lagrangian search of its own, started from
        ``u_1``, the dual of the LP of the first layer's set cover (HiGHS, by ``lp_init``),
        restricted to its rows, instead of an LP each. ``u_1`` is also returned as the
        multicover search's start, and ``L(u_1)`` offered as its bound: any ``u >= 0``
        gives a bound, and when every row needs ``b``, ``L_b(u_1) >= b L_1(u_1)`` (``x``
        feasible for the multicover makes ``x / b`` feasible for the cover), so ``u_1``
        starts the search at the multicover's LP value whenever that is ``b`` times the
        cover's (the corridor: 713.88 = 5 x 142.78), at the price of the smaller LP.

        **Re-layering.** Then, costliest first, a layer is taken out and the rows it leaves
        short covered again (by the columns not in the other layers, from ``u_1``); the new
        layer is kept when it costs no more. With integer costs its search stops once it
        costs as little as the cheapest layer, or a unit less than the old one when that is
        the cheapest; it may use all the time left. A pass that improves nothing ends it.

        **Time.** ``layers_share`` of what is left: the LP gets at most half of it, then
        each layer an equal part of the rest, one part kept for re-layering; time a layer
        does not use goes to the next.
        """
        t_start = time.perf_counter()
        rp, rcols, cp_, cr, need, costs = self.full
        n_layers = int(need.max())
        end = (None if self.deadline is None
               else t_start + self.o["layers_share"] * (self.deadline - t_start))

        def left():
            return math.inf if end is None else end - time.perf_counter()

        u1 = x1 = None
        mode = self.o["lp_init"]
        if mode == "auto" and (self.p.nnz > _LP_AUTO_NNZ or self.use_core):
            mode = False     # as lp_multipliers: no LP where the CFT start is the better one
        if mode is not False:
            rows = np.flatnonzero(need > 0)
            cover_lp = CoverageProblem(self.p.matrix[rows], need=np.ones(rows.size, np.int64),
                                       costs=costs, name=f"{self.p.name} layer LP")
            lp = lp_relaxation(cover_lp, "ipm" if mode == "auto" else mode,
                               time_limit=None if end is None else 0.5 * left())
            self.lp_s, self.lp_status = lp.seconds, lp.status
            x1 = lp.x
            if lp.u is not None:
                u1 = np.zeros(self.m)
                u1[rows] = lp.u
                self.lp_bound = self._full_value(u1)
                self.offer_bound(self.lp_bound, u1)
        sel = np.zeros(self.n, dtype=np.bool_)
        members = []
        for k in range(n_layers):
            if not np.any(_fixed_cover(cp_, cr, need, sel)):
                break
            limit = None if end is None else left() / (n_layers - k + 1)
            if limit is not None and limit <= 0.05:
                return u1
            picked = self._layer(sel, 1, limit, u1, f"layer {k + 1}",
                                 x0=x1 if k == 0 and u1 is not None else None)
            if picked is None:
                return u1
            sel[picked] = True
            members.append(picked)
        if np.any(_fixed_cover(cp_, cr, need, sel)):
            return u1
        union = float(costs[sel].sum())
        built = [float(costs[c].sum()) for c in members]
        order = np.flatnonzero(sel)
        order = order[np.lexsort((-order, -costs[order]))]
        prune_kernel(rp, rcols, cp_, cr, need, sel, order)
        members = [c[sel[c]] for c in members]
        self.offer(np.flatnonzero(sel), "layers")
        # re-layering, costliest layer first, while a pass improves the union
        n_relayers = 0
        improved = True
        while improved and left() > 0.05:
            improved = False
            for k in np.argsort([-float(costs[c].sum()) for c in members], kind="stable"):
                if left() <= 0.05:
                    break
                old = members[k]
                rest = sel.copy()
                rest[old] = False
                # all the time left: the search stops at its target, and the rest goes on
                limit = None if end is None else left()
                best = min(float(costs[c].sum()) for c in members)
                picked = self._layer(rest, n_layers, limit, u1, f"re-layer {k + 1}",
                                     min(best, float(costs[old].sum()) - 1.0)
                                     if self.integral else -math.inf)
                n_relayers += 1
                if picked is None or costs[picked].sum() > costs[old].sum():
                    continue
                if costs[picked].sum() < costs[old].sum() - 1e-9:
                    improved = True
                rest[picked] = True
                sel = rest
                members[k] = picked
                self.offer(np.flatnonzero(sel), "layers")
            if end is None:
                break
        if self.o["local_search"]:
            cand = np.arange(self.n)
            if u1 is not None:
                rc = np.empty(self.n)
                _lagrangian_value(cp_, cr, need, costs, np.ones(self.n, np.bool_), u1, rc)
                cand = np.argsort(rc, kind="stable")
            _local_search(rp, rcols, cp_, cr, need, costs, sel, cand, 50)
            self.offer(np.flatnonzero(sel), "layers")
        self.layer_info = {"built": built, "union": union, "n_relayers": n_relayers,
                           "layers": [float(costs[c].sum()) for c in members],
                           "cost": float(costs[sel].sum()), "layer_s": self.layer_s,
                           "lp_s": self.lp_s, "lp_bound": self.lp_bound,
                           "seconds": time.perf_counter() - t_start}
        self.check(iterations=False)
        return u1

    # ---------------------------------------------------------------- core
    def build_core(self, u):
        """Core columns (global, sorted) for multipliers u, and the core arrays."""
        lval = None
        if not self.use_core:
            cols = np.arange(self.n, dtype=np.int64)
        else:
            _, _, cp_, cr, need, costs = self.full
            rc = self.p_full_rcost
            lval = _lagrangian_value(cp_, cr, need, costs, np.ones(self.n, np.bool_), u, rc)
            self.n_pricings += 1
            self.offer_bound(lval, u)
            keep = np.zeros(self.n, dtype=bool)
            neg = np.flatnonzero(rc < 0.1)
            if neg.size > 5 * self.m:
                neg = neg[np.argsort(rc[neg], kind="stable")[:5 * self.m]]
            keep[neg] = True
            # per row the need + core_per_row columns of lowest reduced cost
            rp, rcols = self.full[0], self.full[1]
            k = self.o["core_per_row"]
            keep |= _row_best(rp, rcols, rc, need, k, self.n)
            if self.best is not None:
                keep[self.best] = True
            cols = np.flatnonzero(keep).astype(np.int64)
            if getattr(self, "core_cols", None) is not None and \
                    np.array_equal(cols, self.core_cols):
                return lval     # same core: keep its arrays (and the weighting state)
        self.core_cols = cols
        sub = self.p.csc[:, cols] if cols.size < self.n else self.p.csc
        csr = sp.csr_matrix(sub)
        csr.sort_indices()
        csc = sp.csc_matrix(sub)
        csc.sort_indices()
        self.core = (csr.indptr.astype(np.int64), csr.indices.astype(np.int64),
                     csc.indptr.astype(np.int64), csc.indices.astype(np.int64),
                     self.full[4], np.ascontiguousarray(self.p.costs[cols], dtype=np.float64))
        self.core_sizes.append(int(cols.size))
        self.nc = int(cols.size)
        self.rcost = np.empty(self.nc)
        self.s = np.empty(self.m)
        return lval

    def core_mask(self, global_cols):
        """Bool mask over the core of the global columns ``global_cols`` (all in the core)."""
        pos = np.searchsorted(self.core_cols, global_cols)
        if np.any(pos >= self.nc) or np.any(self.core_cols[np.minimum(pos, self.nc - 1)]
                                            != global_cols):
            raise AssertionError("a column of the incumbent is outside the core")
        mask = np.zeros(self.nc, dtype=np.bool_)
        mask[pos] = True
        return mask

    # ---------------------------------------------------------------- subgradient
    def subgradient_phase(self, u, need, col_active, target, stop_at, unfixed, max_steps):
        """Subgradient phase on the core from u (updated in place).

        Returns the best L of the phase (on the core) and its multipliers. With
        ``unfixed`` (no column fixed, ``need`` the problem's) the bound is offered as the
        answer's bound: directly when there is no core, else by pricing the full problem
        every ``price_every`` steps, which also re-cores (the phase then goes on with the
        new core).
        """
        rp, rc_, cp_, cr, _, costs = self.core
        state = np.array([self.o["step_factor"], -np.inf, 0.0, 0.0])
        hist = np.zeros(_PERIOD)
        best_u = u.copy()
        marks = []       # best L after each batch, for the stall rule
        price_every = _PERIOD
        since_price = 0
        steps = 0
        window = _STALL // _PERIOD
        while steps < max_steps:
            n_do = self.steps_left(min(_PERIOD, max_steps - steps))
            if n_do == 0:
                self.check()
            done, flag = _subgradient_steps(cp_, cr, need, costs, col_active, u,
                                            float(target), float(stop_at), n_do, state,
                                            hist, best_u, self.rcost, self.s)
            steps += done
            since_price += done
            if flag == 1:
                self._offer_lagrangian_point()
            if unfixed and not self.use_core:
                self.offer_bound(state[1], best_u)
            elif unfixed and (since_price >= price_every or flag != 0 or steps >= max_steps):
                since_price = 0
                l_core = _lagrangian_value(cp_, cr, need, costs, col_active, u, self.rcost)
                self.offer_bound(self._full_value(best_u), best_u)
                old = self.core_cols
                l_full = self.build_core(u)
                if not np.array_equal(old, self.core_cols):
                    rp, rc_, cp_, cr, _, costs = self.core
                    col_active = np.ones(self.nc, np.bool_)
                    flag = 0 if flag == 2 else flag   # the core bound was not the full one
                close = abs(l_core - l_full) <= 1e-9 * max(1.0, abs(l_full))
                price_every = min(price_every * 2, 16 * _PERIOD) if close else _PERIOD
            self.check(done)
            if flag != 0:
                break
            marks.append(state[1])
            if len(marks) > window and \
                    marks[-1] - marks[-1 - window] < 1e-3 * max(1.0, abs(marks[-1])):
                break
            if state[0] < 1e-6:
                break
        return state[1], best_u

    def _full_value(self, u):
        _, _, cp_, cr, need, costs = self.full
        return float(_lagrangian_value(cp_, cr, need, costs, np.ones(self.n, np.bool_), u,
                                       self.p_full_rcost))

    def _offer_lagrangian_point(self):
        # A zero subgradient: {rc < 0} covers every row its need and costs L(u).
        cols = np.flatnonzero(self.rcost < 0.0)
        mask = np.zeros(self.nc, np.bool_)
        mask[cols] = True
        if covers_all_arrays(self.core, mask):
            self.offer(self.core_cols[cols], "lagrangian point")

    def unfixed_phase(self, u, max_steps):
        """Subgradient phase on the whole problem (no column fixed); returns the best u."""
        need = self.full[4].astype(np.float64)
        active = np.ones(self.nc, np.bool_)
        _, best_u = self.subgradient_phase(u, need, active, self.ub, self._stop_value(),
                                           True, max_steps)
        return best_u

    # ---------------------------------------------------------------- heuristics
    def heuristic_solution(self, u, resid, active, fixed, source, cand=None):
        """Greedy on Lagrangian costs over the residual problem, plus fixed, plus LS."""
        rp, rcols, cp_, cr, need, costs = self.core
        sel = fixed.copy()
        _, n_open = _greedy(self.core, resid, active, u, sel)
        self.greedy_runs += 1
        if n_open:
            return None, math.inf, None
        if cand is None:
            _lagrangian_value(cp_, cr, need, costs, np.ones(self.nc, np.bool_), u, self.rcost)
            cand = np.argsort(self.rcost, kind="stable")
        if self.o["local_search"]:
            _local_search(rp, rcols, cp_, cr, need, costs, sel, cand, 50)
        else:
            prune_kernel(rp, rcols, cp_, cr, need, sel,
                         np.flatnonzero(sel)[np.argsort(-costs[sel], kind="stable")])
        cost = float(costs[sel].sum())
        self.offer(self.core_cols[np.flatnonzero(sel)], source)
        return sel, cost, cand

    def heuristic_phase(self, u, resid_f, active, fixed, target, n_steps):
        """CFT heuristic phase: subgradient steps from u, a greedy after each one."""
        rp, rcols, cp_, cr, need, costs = self.core
        state = np.array([self.o["step_factor"], -np.inf, 0.0, 0.0])
        hist = np.zeros(_PERIOD)
        best_u = u.copy()
        resid = resid_f.astype(np.int64)
        for _ in range(n_steps):
            n_do = self.steps_left(1)
            if n_do == 0:
                self.check()
            done, flag = _subgradient_steps(cp_, cr, resid_f, costs, active, u, float(target),
                                            math.inf, 1, state, hist, best_u, self.rcost, self.s)
            # rcost now holds the residual reduced costs at the u before the step
            cand = np.argsort(np.where(fixed, -np.inf, self.rcost), kind="stable")
            self.heuristic_solution(u, resid, active, fixed, "heuristic phase", cand)
            self.check(done)
            if self.wls_full:
                self.weighting()
            if flag == 1:
                break
        self.weighting()

    def three_phase(self, fixed, u0):
        """CFT's three-phase procedure from the fixed columns ``fixed`` (core mask)."""
        rp, rcols, cp_, cr, need, costs = self.core
        fixed = fixed.copy()
        u = u0.copy()
        first = True
        while True:
            resid = _fixed_cover(cp_, cr, need, fixed)
            fixed_cost = float(costs[fixed].sum())
            if not np.any(resid > 0):
                self.offer(self.core_cols[np.flatnonzero(fixed)], "column fixing")
                return
            active = ~fixed
            resid_f = resid.astype(np.float64)
            u[resid == 0] = 0.0
            target = self.ub - fixed_cost
            if target <= 0:
                return
            unfixed = first and not fixed.any()
            if unfixed:
                u = self.unfixed_phase(u, 10 * self.m + 1000)
                if self.wls_full:
                    self.weighting()
                rp, rcols, cp_, cr, need, costs = self.core
                fixed = np.zeros(self.nc, np.bool_)
                active = np.ones(self.nc, np.bool_)
                l_res = self.lb
                self.u_star = u.copy()
            else:
                stop = target - 1.0 + 2e-6 if self.integral else target - 1e-9
                n_live = int(np.count_nonzero(resid))
                l_res, u = self.subgradient_phase(u, resid_f, active, target, stop, False,
                                                  2 * n_live + 300)
            if fixed_cost + l_res >= self._stop_value():
                return   # nothing better than the incumbent below these fixings
            self.heuristic_phase(u.copy(), resid_f, active, fixed, target,
                                 self.o["heuristic_iterations"])
            # column fixing: the first picks of the greedy at the best multipliers
            sel = fixed.copy()
            picks, n_open = _greedy(self.core, resid, active, u, sel)
            self.greedy_runs += 1
            if n_open or picks.size == 0:
                return
            n_fix = max(1, int(math.ceil(self.o["fix_fraction"] * picks.size)))
            fixed[picks[:n_fix]] = True
            first = False

    def weighting(self):
        """Row-weighting local search, as many steps as its share is due.

        With equal costs it runs on the whole problem and its state (weights, placement,
        timestamps) carries over for the whole run: there it is the main primal heuristic
        (RWLS is the state of the art for unicost set covering). With unequal costs it runs
        on the core, re-started from the incumbent on a new core. Every placement it finds
        is cheaper than the incumbent at the time.
        """
        ratio = self.o["weighting_ratio"]
        work = self.iterations + (_WLS_PER_GREEDY * self.greedy_runs if self.wls_full else 0)
        due = int(ratio * work) - self.wls_steps
        while due > 0:
            arrays = self.full if self.wls_full else self.core
            rp, rcols, cp_, cr, need, costs = arrays
            if self.wls is None or self.wls_core is not arrays:
                start = np.zeros(self.n, np.bool_) if self.wls_full else None
                if start is not None:
                    start[self.best] = True
                else:
                    start = self.core_mask(self.best)
                self.wls = _wls_init(rp, rcols, cp_, cr, need, costs, start)
                self.wls_core = arrays
            n_do = min(due, _WLS_CHUNK)
            out = np.zeros(cp_.size - 1, np.bool_)
            found = _weighting_search(rp, rcols, cp_, cr, need, costs, *self.wls,
                                      float(self.ub), n_do,
                                      int(self.rng.integers(0, 2**31 - 1)), out)
            self.wls_steps += n_do
            due -= n_do
            if math.isfinite(found):
                cols = np.flatnonzero(out)
                self.offer(cols if self.wls_full else self.core_cols[cols], "weighting search")
            # its share is counted in iterations, so it may finish it past max_iterations
            self.check(iterations=False)

    def refinement_fixing(self, u, pi):
        """Fix the best placement's columns of least 'gap contribution' covering pi of rows."""
        rp, rcols, cp_, cr, need, costs = self.core
        sel = self.core_mask(self.best)
        cover = np.zeros(self.m, dtype=np.int64)
        cols = np.flatnonzero(sel)
        for j in cols:
            cover[cr[cp_[j]:cp_[j + 1]]] += 1
        _lagrangian_value(cp_, cr, need, costs, np.ones(self.nc, np.bool_), u, self.rcost)
        delta = np.empty(cols.size)
        for t, j in enumerate(cols):
            rows = cr[cp_[j]:cp_[j + 1]]
            share = (cover[rows] - need[rows]) / np.maximum(cover[rows], 1)
            delta[t] = max(self.rcost[j], 0.0) + float(np.sum(u[rows] * share))
        order = cols[np.lexsort((cols, delta))]
        fixed = np.zeros(self.nc, np.bool_)
        live = need > 0
        goal = pi * max(1, int(live.sum()))
        covered_by = np.zeros(self.m, dtype=np.int64)
        n_cov = 0
        for j in order:
            if n_cov >= goal:
                break
            fixed[j] = True
            rows = cr[cp_[j]:cp_[j + 1]]
            before = covered_by[rows] >= need[rows]
            covered_by[rows] += 1
            after = covered_by[rows] >= need[rows]
            n_cov += int(np.sum(after & ~before & live[rows]))
        return fixed

    # ---------------------------------------------------------------- driver
    def run(self):
        rp, rcols, cp_, cr, need, costs = self.full
        # 1. a greedy placement first, so there is always an answer
        mask = np.zeros(self.n, dtype=np.bool_)
        picks, n_open = greedy_kernel(rp, rcols, cp_, cr, need, costs, mask)
        if n_open:
            return
        order = picks[np.lexsort((-np.arange(picks.size), -costs[picks]))]
        prune_kernel(rp, rcols, cp_, cr, need, mask, order)
        self.offer(np.flatnonzero(mask), "greedy")
        # 2. multipliers u_i = min over row i's columns of c_j / |col j|
        col_size = np.maximum(np.diff(cp_), 1)
        ratio = costs / col_size
        u = np.zeros(self.m)
        live = need > 0
        sizes = np.diff(rp)
        for i in np.flatnonzero(live & (sizes > 0)):
            u[i] = ratio[rcols[rp[i]:rp[i + 1]]].min()
        self.lb_u = u.copy()
        self.offer_bound(self._full_value(u) if not self.use_core else -np.inf, u)
        u_start = self.u0
        if u_start is not None:
            self.offer_bound(self._full_value(u_start), u_start)
        elif self.layers_wanted():
            u_start = self.layers()        # offers L(u_1) as lp_bound
            if u_start is not None and (self.deadline is None or self.o["lp_share"] * (
                    self.deadline - time.perf_counter()) >= self.lp_s):
                # L(u_1) can be well below the multicover's LP (the office at n = 5: 376
                # against 386, every row needing 5): its own LP dual, when there is time
                # for an LP as large as the cover's, may bound (and start) better
                l_cover = self.lp_bound
                u_lp = self.lp_multipliers()   # offers its L(u) as lp_bound
                if u_lp is not None and self.lp_bound is not None and self.lp_bound > l_cover:
                    u_start = u_lp
        if u_start is not None:
            u = np.array(u_start, dtype=np.float64)
        else:
            u_lp = self.lp_multipliers()
            if u_lp is not None:
                u = u_lp
        if self.x0 is not None:
            self.lp_roundings(self.x0)
        self.build_core(u)
        if u_start is not None:
            # no LP primal to round: the greedy on the starting Lagrangian costs instead, so
            # that the weighting search starts from it rather than from the plain greedy
            self.heuristic_solution(u, self.full[4].copy(), np.ones(self.nc, np.bool_),
                                    np.zeros(self.nc, np.bool_), "lagrangian greedy")
        self.check()
        # 3. CFT: three-phase on the whole problem, then refinement and restarts
        self.three_phase(np.zeros(self.nc, np.bool_), u)
        pi = self.o["refine_fraction"]
        u_star = self.u_star
        ub_at_restart = self.ub
        stall = 0
        while True:
            self.check()
            if pi >= 1.0:
                # restart: perturbed best multipliers, a fresh subgradient phase, re-core
                stall = 0 if self.ub < ub_at_restart else stall + 1
                ub_at_restart = self.ub
                mx = self.o["max_stall_restarts"]
                if mx is not None and stall >= mx:
                    self.stopped_by = "stall"
                    raise _Stop
                self.n_restarts += 1
                u0 = self.lb_u * self.rng.uniform(0.7, 1.3, self.m) if self.lb_u is not None \
                    else u_star
                if self.use_core:
                    self.build_core(u0)
                self.three_phase(np.zeros(self.nc, np.bool_), u0)
                u_star = self.u_star
                pi = self.o["refine_fraction"]
                self.weighting()
                continue
            self.n_refinements += 1
            before = self.ub
            fixed = self.refinement_fixing(u_star, pi)
            self.three_phase(fixed, u_star)
            self.weighting()
            if not self.ub < before:
                pi *= 1.1


@njit(cache=True)
def _row_best(row_ptr, row_cols, rcost, need, k, n_cols):
    """Mask of the need_i + k columns of lowest reduced cost in every row."""
    keep = np.zeros(n_cols, dtype=np.bool_)
    for i in range(row_ptr.size - 1):
        a = row_ptr[i]
        b = row_ptr[i + 1]
        want = need[i] + k
        if b - a <= want:
            for q in range(a, b):
                keep[row_cols[q]] = True
            continue
        vals = np.empty(b - a)
        for q in range(a, b):
            vals[q - a] = rcost[row_cols[q]]
        idx = np.argsort(vals, kind="mergesort")
        for t in range(want):
            keep[row_cols[a + idx[t]]] = True
    return keep


def covers_all_arrays(arrays, mask) -> bool:
    """Does the bool ``mask`` over the columns of ``arrays`` cover every row its need?"""
    rp, rcols, cp_, cr, need, _ = arrays
    cover = np.bincount(cr[np.repeat(mask, np.diff(cp_))], minlength=need.size)
    return bool(np.all(cover >= need))


# =========================================================================== method

#: A time-limited run from this many nonzeros on first compiles its kernels (:func:`warm_up`).
_WARM_NNZ = 20_000
_WARMED = False


def warm_up() -> None:
    """Compile the kernels of a time-limited run (or load them from numba's disk cache).

    :func:`lagrangian` calls it, once per process, before a time-limited run on 2e4
    nonzeros or more; a benchmark calls it before its clock starts.

    numba compiles a kernel at its first call in an environment: 33 s for these kernels
    from an empty cache (2 cores). Inside a run that time came out of whichever phase
    called a kernel first: on the 1120 m corridor at n = 5 (120 s), after an edit of this
    module, the first layer lost its search to compilation and the placement was 732
    instead of 720. Two small runs without a time limit, one with equal costs and no core
    (the greedy's heap: over 8000 columns) and one with unequal costs on a core, both
    with layers, and the two greedies on Lagrangian costs called directly, give every
    kernel the argument types of a large run; the large run's phases then share what is
    left (720 after that edit). From a wholly empty cache the 33 s still leave the layers
    too little of 120 s (5.9 s each) and the corridor stays at 732. From numba's cache
    the warm-up takes about 0.7 s, mostly loading the kernels, which the run would do
    anyway.
    """
    global _WARMED
    if _WARMED:
        return
    rng = np.random.default_rng(0)
    for m, n, unit in ((1000, 9000, True), (100, 1200, False)):
        first = np.arange(n) % m
        rows = np.concatenate([first, (first + rng.integers(1, m, n)) % m])
        cols = np.concatenate([np.arange(n), np.arange(n)])
        matrix = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(m, n))
        costs = np.ones(n) if unit else rng.integers(1, 4, n).astype(float)
        need = np.where(np.arange(m) % 2 == 0, 2, 1)
        problem = CoverageProblem(matrix, need=need, costs=costs, name="warm-up")
        lagrangian(problem, seed=0, options={"layers": True, "lp_init": False,
                                             "max_iterations": 60, "max_stall_restarts": 0})
    # these instances are proven before a heuristic phase: the greedy on Lagrangian costs
    # (by scan and by heap) directly
    rp, rcols, cp_, cr, need, costs = kernel_arrays(problem)
    for kernel in (_greedy_lagrangian_scan, _greedy_lagrangian):
        kernel(rp, rcols, cp_, cr, need.copy(), costs, np.ones(problem.n_cols, np.bool_),
               np.zeros(problem.n_rows), np.zeros(problem.n_cols, np.bool_))
    _WARMED = True


def lagrangian(problem: CoverageProblem, *, time_limit=None, seed=None,
               options=None) -> Placement:
    """Lagrangian-relaxation heuristic with a certified bound (CFT 1999, Beasley 1990).

    Parameters
    ----------
    problem : CoverageProblem
        Rows i need ``need_i`` selected columns; column j costs ``c_j > 0``.
    time_limit : float, optional
        Seconds of wall-clock time. The method is anytime: it returns its best placement
        and its best bound when the time is up (status LIMIT_REACHED).
    seed : int, numpy Generator or None
        Seeds ``numpy.random.default_rng`` (the multiplier perturbations of restarts and
        the seeds of the weighting search).
        The same seed and the same iteration limit give the same answer; with only a time
        limit the answer depends on how far the run gets.
    options : dict, optional
        See :data:`LAGRANGIAN_OPTIONS`.

    Returns
    -------
    Placement
        OPTIMAL when the bound proves the placement (integer costs: ``ceil(LB - 1e-6) >=
        objective``); LIMIT_REACHED when the time limit stopped the search; FEASIBLE when
        the iteration limit or ``mip_rel_gap`` did. ``lower_bound`` is the best Lagrangian
        bound (rounded up with integer costs) and ``gap`` the certified relative gap.
        ``info``: ``iterations`` (subgradient steps), ``best_bound`` (raw L), ``time_to_best_s``,
        ``core_size``, ``n_pricings``, ``greedy_runs``, ``refinements``, ``restarts``,
        ``weighting_steps``, ``best_source`` (the heuristic that found the answer),
        ``stopped_by`` (``proof``, ``time``, ``iterations``, ``stall``), ``lp_init_s``,
        ``lp_init_status``, ``lp_init_bound`` (the LP start: seconds, HiGHS status, L(u)).

    Raises
    ------
    InputError
        An unknown option or an option value out of range (the message names both).

    Notes
    -----
    **Relaxation.** Relax the rows ``sum_{j in row i} x_j >= b_i`` with multipliers
    ``u_i >= 0`` and keep ``0 <= x_j <= 1``:
    ``L(u) = sum_i b_i u_i + sum_j min(0, c_j - sum_{i in col j} u_i)``. For any feasible
    ``x`` and any ``u >= 0``, ``c.x >= c.x - u.(A x - b) = u.b + sum_j (c_j - u.A_j) x_j
    >= L(u)``, so every ``L(u)`` is a lower bound; with integer costs so is
    ``ceil(L(u) - 1e-6)`` (the 1e-6 absorbs rounding in the float sums). The reported bound
    is the largest ``L(u)`` evaluated on *all* columns of the problem with no column fixed;
    bounds of the core or of fixed sub-problems steer the search only. ``max_u L(u)`` is
    the LP relaxation's value.

    **Dual.** Subgradient optimisation (Held & Karp 1971) from the LP dual (``lp_init``:
    HiGHS's IPM without crossover by default when no core is used, its clipped row duals;
    ``L(u_LP)`` is offered as a bound, and the LP primal gives threshold and randomised
    roundings completed by the greedy), else from ``u_i = min_{j in row i} c_j / |col j|``. On tie-heavy
    unit-cost instances (the corridor) the step-factor rule below halves lambda to ~1e-3
    within a few hundred steps while L(u) is still 25-30 % below the LP value (bound 7
    against LP 9 on the 70 m corridor after 3000 steps); the LP start removes that: ``u <- max(0, u + lambda (UB - L(u)) s / |s|^2)`` with the
    subgradient ``s_i = b_i - sum_{j: rc_j < 0} a_ij`` projected on ``u >= 0``; lambda
    starts at ``step_factor`` and every 20 steps is halved when the last 20 bounds spread
    by more than 1 %, multiplied by 1.5 when by less than 0.1 % (CFT). A phase ends when
    the bound gains < 0.1 % over 300 steps, the bound proves the incumbent, or the
    subgradient is zero (then ``{j: rc_j < 0}`` is a placement of cost ``L(u)``,
    offered as a candidate).

    **Core.** When ``n_cols > 10 n_rows`` (``core='auto'``) the steps run on a core: the
    columns with ``rc_j < 0.1`` (at most ``5 n_rows``), the ``need_i + core_per_row``
    columns of least reduced cost of every row, and the incumbent. The full problem is
    re-priced every 20-320 steps; the bound comes only from these full pricings.

    **Primal heuristics** (CFT's three phases). A heuristic phase runs
    ``heuristic_iterations`` steps from the best multipliers and a greedy after each: the
    CFT score picks the column of least ``gamma_j / mu_j`` (``gamma_j`` its Lagrangian cost
    over its ``mu_j`` rows still short of their need; ``gamma_j mu_j`` when ``gamma_j <= 0``).
    Each placement then gets a local search: redundant columns out (costliest first) and
    add-one/drop-some swaps (1-for-1 to a cheaper column, 2-for-1, ...) while the dropped
    columns cost more. Column fixing then fixes the first ``fix_fraction`` of the greedy's
    picks at the best multipliers and repeats the phases on the residual multicover (need
    reduced by the fixed columns) until it is covered or its bound shows no improvement.
    Refinement fixes the best placement's columns of least gap contribution
    ``max(rc_j, 0) + sum_{i in j} u_i (cover_i - b_i) / cover_i`` until they cover a share
    ``pi`` of the rows (``pi`` starts at ``refine_fraction``, times 1.1 when a round does not
    improve) and re-runs the three phases; at ``pi >= 1`` the search restarts from the best
    multipliers perturbed by a seeded factor in [0.7, 1.3].

    **Weighting search.** Between the phases a row-weighting local search (RWLS of Gao,
    Weise & Li 2015, with costs and needs) runs from the incumbent, for
    ``weighting_ratio`` steps per subgradient iteration; its row weights carry over between
    its turns. It offers only placements cheaper than the incumbent. Each step swaps two
    columns: the selected column of highest score (least weight it alone keeps covered,
    per cost; not the one just added) leaves, a random row short of its need is drawn and
    its column of highest score (weight of the short rows it covers, per cost) enters,
    among the columns a neighbour of which flipped since they last left (configuration
    checking); ties go to the least recently flipped (timestamps); then the weights of the
    short rows grow by 1. Scores are incremental: a row lists its selected columns, so a
    flip or a weight increase touches only those; an entering column's score is summed over
    its rows when it is a candidate. With equal costs (lpopt's landmarks) it is the main
    primal heuristic: it runs on the whole problem, keeps its state for the whole run and
    gets 1000 steps per subgradient iteration with a time limit (100 without, to bound the
    work of a run without one), which under a time limit is nearly all of the time after
    the first subgradient and heuristic phases (rail516 with unit costs:
    134, the optimum, at 10 s, where the search at 50 steps per iteration on the core
    reached 155). With unequal costs it runs on the core, restarted from the incumbent on
    every new core, at 10 steps per iteration: there the three phases do most of the work.

    **Stopping.** The bound proving the incumbent (or ``mip_rel_gap``), the time limit,
    ``max_iterations``, or ``max_stall_restarts`` restarts in a row with no better
    placement. Every decision depends only on the seed and the iteration counts, never on
    the clock, except where the time limit cuts the run short.

    **Cost.** A subgradient step is O(nnz(core) + n_rows); a greedy O(n_core x picks +
    nnz(core)) (a lazy heap, O(nnz log n), on cores over 8000 columns); a local-search
    pass O(sum over candidates k of their critical rows' covers x column sizes); a
    weighting-search step O(sum of the column sizes of one short row's columns + |S| +
    the covers of the flipped columns' rows). Memory O(nnz).
    A time-limited run on 2e4 nonzeros or more first compiles the kernels on two small
    instances (:func:`warm_up`; 33 s in a fresh environment, cached on disk by numba
    afterwards and then loaded in about 0.7 s), so that no phase loses its share of the
    time to compilation. That time counts against ``time_limit``.

    References
    ----------
    A. Caprara, M. Fischetti, P. Toth, "A heuristic method for the set covering problem",
    Operations Research 47(5):730-743, 1999.
    J. E. Beasley, "A Lagrangian heuristic for set-covering problems", Naval Research
    Logistics 37(1):151-164, 1990.
    M. Held, R. M. Karp, "The traveling-salesman problem and minimum spanning trees:
    part II", Mathematical Programming 1:6-25, 1971.
    C. Gao, T. Weise, J. Li, "An efficient local search heuristic with row weighting for
    the unicost set covering problem", European Journal of Operational Research
    246(3):750-761, 2015.
    """
    costs = problem.costs
    opts = _parse_options(options, time_limit, bool(costs.size and np.all(costs == costs[0])))
    if time_limit is not None and problem.nnz >= _WARM_NNZ and not _WARMED:
        t_call = time.perf_counter()
        warm_up()
        time_limit = max(0.0, float(time_limit) - (time.perf_counter() - t_call))
    search = _Search(problem, opts, time_limit, seed)
    try:
        search.run()
        if search.stopped_by == "":
            search.stopped_by = "done"
    except _Stop:
        pass
    # (with layers the iteration limit can end the run before the core exists)
    if search.stopped_by in ("iterations", "stall", "done") and search.best is not None \
            and search.core is not None:
        try:   # the weighting steps still due for the iterations done
            search.weighting()
        except _Stop:
            pass
    info = {
        "iterations": int(search.iterations),
        "best_bound": None if not math.isfinite(search.lb) else float(search.lb),
        "time_to_best_s": float(search.t_best),
        "core_size": int(search.core_sizes[-1]) if search.core_sizes else problem.n_cols,
        "n_pricings": int(search.n_pricings),
        "greedy_runs": int(search.greedy_runs),
        "refinements": int(search.n_refinements),
        "restarts": int(search.n_restarts),
        "weighting_steps": int(search.wls_steps),
        "best_source": search.best_source,
        "stopped_by": search.stopped_by,
        "lp_init_s": float(search.lp_s),
        "lp_init_status": search.lp_status,
        "lp_init_bound": search.lp_bound,
    }
    if search.layer_info is not None:
        info["layers"] = search.layer_info
    if search.best is None:
        return make_placement(problem, None, Status.ERROR, lower_bound=search.lower_bound(),
                              message="the greedy found no placement", info=info)
    mask = np.zeros(problem.n_cols, dtype=bool)
    mask[search.best] = True
    if not covers_all(problem, mask):
        return make_placement(problem, None, Status.ERROR, lower_bound=search.lower_bound(),
                              message="internal error: the incumbent leaves a row uncovered",
                              info=info)
    lb = search.lower_bound()
    if lb is not None and proven_by_bound(problem, search.ub, lb):
        status, msg = Status.OPTIMAL, "the Lagrangian bound proves the placement optimal"
    elif search.stopped_by == "time":
        status, msg = Status.LIMIT_REACHED, "time limit reached; best placement found so far"
    elif search.stopped_by == "proof":
        status, msg = Status.FEASIBLE, "stopped at the target gap (mip_rel_gap)"
    else:
        status, msg = Status.FEASIBLE, f"stopped by {search.stopped_by}; optimality not proven"
    return make_placement(problem, search.best, status, lower_bound=lb, message=msg, info=info)
