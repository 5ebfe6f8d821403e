"""Row-weighting local search (RWLS of Gao, Weise & Li 2015, with costs and needs).

The kernels (``_wls_*`` and :func:`_weighting_search`) keep an incremental state, a
:class:`WeightingState`; :class:`WeightingSearch` runs them for a Lagrangian run, as many
steps as its share of the run's work is due.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..._lazy import njit
from .state import Arrays

__all__ = ["WeightingState", "WeightingSearch", "start_state", "_wls_flip", "_wls_gain",
           "_wls_can_add", "_wls_pick_removal", "_wls_init",
           "_weighting_search"]

#: Weighting-search steps between two budget checks.
CHUNK = 1000

#: With equal costs a heuristic greedy counts as this many subgradient iterations of work.
PER_GREEDY = 10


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


class WeightingState(NamedTuple):
    """The state of :func:`_weighting_search`, from :func:`_wls_init`; carried between calls.

    ``ints = [n_unc, n_sel, step, tabu, flips]``; ``cost`` a 1-element array.
    """

    selected: np.ndarray      # bool, (n_cols,)
    cover: np.ndarray         # selected columns per row, (n_rows,)
    weights: np.ndarray       # row weights, (n_rows,)
    score: np.ndarray         # selected columns' scores, (n_cols,)
    slot: np.ndarray          # per row its selected columns, at row_ptr[i]:row_ptr[i]+cover[i]
    stamp: np.ndarray         # step of each column's last flip
    short: np.ndarray         # rows short of their need, [:ints[0]]
    short_pos: np.ndarray     # position of a row in ``short`` (-1: not short)
    sel_list: np.ndarray      # selected columns, [:ints[1]]
    sel_pos: np.ndarray       # position of a column in ``sel_list`` (-1: not selected)
    ints: np.ndarray
    cost: np.ndarray
    row_flip: np.ndarray      # flip count of the last flip of a column of each row
    left_at: np.ndarray       # flip count of each column's last removal (-1: never)


def start_state(arrays: Arrays, start: np.ndarray) -> WeightingState:
    """The weighting-search state of the feasible bool mask ``start`` (weights 1)."""
    return WeightingState(*_wls_init(arrays.row_ptr, arrays.row_cols, arrays.col_ptr,
                                     arrays.col_rows, arrays.need, arrays.costs, start))


class WeightingSearch:
    """The weighting search of a Lagrangian run: ``ratio`` steps per subgradient iteration.

    With equal costs (``on_full``) it runs on the whole problem and its state (weights,
    placement, timestamps) carries over for the whole run: there it is the main primal
    heuristic (RWLS is the state of the art for unicost set covering), and a greedy run
    counts as :data:`PER_GREEDY` iterations. With unequal costs it runs on the core,
    re-started from the incumbent on a new core. Every placement it finds is cheaper than
    the incumbent at the time.
    """

    def __init__(self, ratio: float, on_full: bool):
        self.ratio = ratio
        self.on_full = on_full
        self.steps = 0
        self.state: WeightingState | None = None
        self.arrays: Arrays | None = None     # what ``state`` was built on

    def run_due(self, ctx, core) -> None:
        """Run the steps due for the work of ``ctx`` (a :class:`~.state.Context`) so far,
        on ``ctx.full`` or on the :class:`~.core.Core` ``core``; checks the budget (not its
        iterations: its share is counted in them) every :data:`CHUNK` steps."""
        work = ctx.budget.iterations + (PER_GREEDY * ctx.counters.greedy_runs
                                        if self.on_full else 0)
        due = int(self.ratio * work) - self.steps
        while due > 0:
            arrays = ctx.full if self.on_full else core.arrays
            if self.state is None or self.arrays is not arrays:
                if self.on_full:
                    start = np.zeros(ctx.full.n_cols, np.bool_)
                    start[ctx.incumbent.columns] = True
                else:
                    start = core.mask_of(ctx.incumbent.columns)
                self.state = start_state(arrays, start)
                self.arrays = arrays
            n_do = min(due, CHUNK)
            out = np.zeros(arrays.n_cols, np.bool_)
            found = _weighting_search(arrays.row_ptr, arrays.row_cols, arrays.col_ptr,
                                      arrays.col_rows, arrays.need, arrays.costs, *self.state,
                                      float(ctx.incumbent.cost), n_do, ctx.seed(), out)
            self.steps += n_do
            due -= n_do
            if math.isfinite(found):
                cols = np.flatnonzero(out)
                ctx.incumbent.offer(cols if self.on_full else core.cols[cols],
                                    "weighting search")
            ctx.check(iterations=False)
