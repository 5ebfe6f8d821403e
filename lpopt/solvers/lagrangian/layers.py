"""Layers: a multicover placement as a union of set covers, then re-layering.

**Layers.** Layer k is a set cover of the rows still short of their need by the columns
not yet taken; after ``max need`` layers every row has its need (a layer adds at least one
column to each row still short), so the union is a placement. It is pruned, improved by
the local search and offered. On the 1120 m corridor at n = 5 the five layers cost 144 or
145 each, where the search on the multicover itself stays near 732 in 120 s: a layer is
the n = 1 problem, on which the weighting search finds the optimum's 144 in seconds.

**Multipliers.** Each layer is a Lagrangian search of its own, started from ``u_1``, the
dual of the LP of the first layer's set cover (HiGHS, by ``lp_init``), restricted to its
rows, instead of an LP each. ``u_1`` is also returned as the multicover search's start,
and ``L(u_1)`` offered as its bound: any ``u >= 0`` gives a bound, and when every row needs
``b``, ``L_b(u_1) >= b L_1(u_1)`` (``x`` feasible for the multicover makes ``x / b``
feasible for the cover), so ``u_1`` starts the search at the multicover's LP value
whenever that is ``b`` times the cover's (the corridor: 713.88 = 5 x 142.78), at the price
of the smaller LP.

**Re-layering.** Then, costliest first, a layer is taken out and the rows it leaves short
covered again (by the columns not in the other layers, from ``u_1``); the new layer is
kept when it costs no more. With integer costs its search stops once it costs as little
as the cheapest layer, or a unit less than the old one when that is the cheapest; it may
use all the time left. A pass that improves nothing ends it.

**Time.** ``layers_share`` of what is left: the LP gets at most half of it, then each
layer an equal part of the rest, one part kept for re-layering; time a layer does not use
goes to the next.

A layer's search is a whole Lagrangian run: this module gets it as ``solve_sub`` (the
driver's :meth:`~.driver.Search.sub_search`), ``solve_sub(problem, opts, time_limit,
seed, u0, x0, target) -> (columns or None, iterations, greedy runs)``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ...problem import CoverageProblem
from ..greedy import prune_kernel
from ..lp import lp_relaxation
from .dual import value
from .local_search import improve
from .lp_start import lp_mode
from .state import Context

__all__ = ["layers_wanted", "build_layers", "LAYERS_AUTO_NNZ"]

#: ``layers='auto'`` builds layers from this many nonzeros on.
LAYERS_AUTO_NNZ = 200_000


def layers_wanted(ctx: Context) -> bool:
    """``layers``: True, False, or 'auto' (a time limit and ``nnz >= 2e5``); never
    without a row needing 2 or more."""
    mode = ctx.opts["layers"]
    if mode is False or ctx.full.n_rows == 0 or int(ctx.full.need.max(initial=0)) < 2:
        return False
    if mode is True:
        return True
    return ctx.budget.deadline is not None and ctx.problem.nnz >= LAYERS_AUTO_NNZ


class _Clock:
    """The layers' share of the time: seconds left to ``end`` (inf without one)."""

    def __init__(self, end):
        self.end = end

    def left(self) -> float:
        return math.inf if self.end is None else self.end - time.perf_counter()


def build_layers(ctx: Context, use_core: bool, solve_sub):
    """Build, re-layer and offer the layers' placement; returns ``u_1`` (or None).

    See the module's docstring. Records ``ctx.counters.layers`` when the union is a
    placement; checks the budget (not its iterations) at the end.
    """
    t_start = time.perf_counter()
    full = ctx.full
    n_layers = int(full.need.max())
    deadline = ctx.budget.deadline
    clock = _Clock(None if deadline is None
                   else t_start + ctx.opts["layers_share"] * (deadline - t_start))
    u1, x1 = _first_layer_lp(ctx, use_core, clock)
    stack = _stack(ctx, solve_sub, clock, n_layers, u1, x1)
    if stack is None:
        return u1
    sel, members = stack
    union = float(full.costs[sel].sum())
    built = [float(full.costs[c].sum()) for c in members]
    order = np.flatnonzero(sel)
    order = order[np.lexsort((-order, -full.costs[order]))]
    prune_kernel(full.row_ptr, full.row_cols, full.col_ptr, full.col_rows, full.need, sel,
                 order)
    members = [c[sel[c]] for c in members]
    ctx.incumbent.offer(np.flatnonzero(sel), "layers")
    sel, n_relayers = _relayer(ctx, solve_sub, clock, sel, members, n_layers, u1)
    if ctx.opts["local_search"]:
        cand = np.arange(full.n_cols)
        if u1 is not None:
            rc = np.empty(full.n_cols)
            value(full, u1, rc)
            cand = np.argsort(rc, kind="stable")
        improve(full, sel, cand, 50)
        ctx.incumbent.offer(np.flatnonzero(sel), "layers")
    ctx.counters.layers = {
        "built": built, "union": union, "n_relayers": n_relayers,
        "layers": [float(full.costs[c].sum()) for c in members],
        "cost": float(full.costs[sel].sum()), "layer_s": ctx.counters.layer_seconds,
        "lp_s": ctx.counters.lp_seconds, "lp_bound": ctx.counters.lp_bound,
        "seconds": time.perf_counter() - t_start}
    ctx.check(iterations=False)
    return u1


def _first_layer_lp(ctx: Context, use_core: bool, clock: _Clock):
    """The LP of the first layer's set cover (every row that needs cover, need 1): its
    dual extended by 0 (``u_1``, its L offered as a bound) and primal, or (None, None)."""
    mode = lp_mode(ctx, use_core)
    if mode is False:
        return None, None
    full = ctx.full
    rows = np.flatnonzero(full.need > 0)
    cover_lp = CoverageProblem(ctx.problem.matrix[rows], need=np.ones(rows.size, np.int64),
                               costs=full.costs, name=f"{ctx.problem.name} layer LP")
    lp = lp_relaxation(cover_lp, mode,
                       time_limit=None if clock.end is None else 0.5 * clock.left())
    ctx.counters.lp_seconds, ctx.counters.lp_status = lp.seconds, lp.status
    u1 = None
    if lp.u is not None:
        u1 = np.zeros(full.n_rows)
        u1[rows] = lp.u
        ctx.counters.lp_bound = value(full, u1)
        ctx.incumbent.offer_bound(ctx.counters.lp_bound, u1)
    return u1, lp.x


def _stack(ctx: Context, solve_sub, clock: _Clock, n_layers: int, u1, x1):
    """Layer upon layer until every row has its need: (union mask, each layer's global
    columns), or None when time or a layer's search runs out first."""
    full = ctx.full
    sel = np.zeros(full.n_cols, dtype=np.bool_)
    members = []
    for k in range(n_layers):
        if not np.any(full.residual_need(sel)):
            break
        limit = None if clock.end is None else clock.left() / (n_layers - k + 1)
        if limit is not None and limit <= 0.05:
            return None
        picked = _layer(ctx, solve_sub, sel, 1, limit, u1, f"layer {k + 1}",
                        x0=x1 if k == 0 and u1 is not None else None)
        if picked is None:
            return None
        sel[picked] = True
        members.append(picked)
    if np.any(full.residual_need(sel)):
        return None
    return sel, members


def _relayer(ctx: Context, solve_sub, clock: _Clock, sel, members, n_layers: int, u1):
    """Re-layering passes, costliest layer first, while a pass improves the union (one
    pass without a time limit). Updates ``members`` in place; returns (union mask, number
    of layers searched again)."""
    costs = ctx.full.costs
    n_relayers = 0
    improved = True
    while improved and clock.left() > 0.05:
        improved = False
        for k in np.argsort([-float(costs[c].sum()) for c in members], kind="stable"):
            if clock.left() <= 0.05:
                break
            old = members[k]
            rest = sel.copy()
            rest[old] = False
            # all the time left: the search stops at its target, and the rest goes on
            limit = None if clock.end is None else clock.left()
            best = min(float(costs[c].sum()) for c in members)
            picked = _layer(ctx, solve_sub, rest, n_layers, limit, u1, f"re-layer {k + 1}",
                            min(best, float(costs[old].sum()) - 1.0)
                            if ctx.incumbent.integral else -math.inf)
            n_relayers += 1
            if picked is None or costs[picked].sum() > costs[old].sum():
                continue
            if costs[picked].sum() < costs[old].sum() - 1e-9:
                improved = True
            rest[picked] = True
            sel = rest
            members[k] = picked
            ctx.incumbent.offer(np.flatnonzero(sel), "layers")
        if clock.end is None:
            break
    return sel, n_relayers


def _layer(ctx: Context, solve_sub, sel, cap, limit, u0, label, target=-math.inf, x0=None):
    """A cover of the rows short of their need by the columns not in ``sel``.

    Row i needs ``min(cap, resid_i)``, ``resid`` its need left after ``sel``; a Lagrangian
    search of its own (no layers inside) started from ``u0`` restricted to the rows, that
    stops at the cost ``target``. Its iterations and greedy runs count for this run.
    Returns the picked global columns (None when the search found none).
    """
    full, problem = ctx.full, ctx.problem
    resid = full.residual_need(sel)
    rows = np.flatnonzero(resid > 0)
    cols = np.flatnonzero(~sel)
    sub = CoverageProblem(problem.matrix[rows][:, cols],
                          need=np.minimum(resid[rows], cap),
                          costs=full.costs[cols], name=f"{problem.name} {label}")
    t0 = time.perf_counter()
    best, iterations, greedy_runs = solve_sub(
        sub, dict(ctx.opts, layers=False), limit, ctx.seed(),
        None if u0 is None else u0[rows], None if x0 is None else x0[cols], target)
    ctx.budget.iterations += iterations
    ctx.counters.greedy_runs += greedy_runs
    ctx.counters.layer_seconds.append(round(time.perf_counter() - t0, 3))
    return None if best is None else cols[best]
