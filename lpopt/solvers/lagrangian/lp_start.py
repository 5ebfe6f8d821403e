"""Starts from the LP relaxation: its row duals as multipliers, its primal rounded."""

from __future__ import annotations

import time

import numpy as np

from ..greedy import greedy_kernel, prune_kernel
from ..lp import lp_relaxation
from .local_search import improve
from .state import Context

__all__ = ["lp_mode", "lp_multipliers", "lp_roundings", "LP_AUTO_NNZ"]

#: ``lp_init='auto'`` solves the LP only up to this many nonzeros.
LP_AUTO_NNZ = 5_000_000


def lp_mode(ctx: Context, use_core: bool):
    """The LP algorithm ``lp_init`` asks for, or False. 'auto' is the IPM, except on wide
    problems (a core is used: OR-Library's rail sets), where CFT's subgradient works well
    and an LP costs most, and above :data:`LP_AUTO_NNZ` nonzeros."""
    mode = ctx.opts["lp_init"]
    if mode == "auto":
        return False if ctx.problem.nnz > LP_AUTO_NNZ or use_core else "ipm"
    return mode


def lp_multipliers(ctx: Context, use_core: bool):
    """Row duals of the LP relaxation (HiGHS), offered as a bound; None when skipped.

    On degenerate, tie-heavy instances (unit costs, nested rows) the subgradient's step
    factor collapses long before ``L(u)`` reaches the LP value; the LP dual starts it at
    the LP value (``L(u_LP)`` is the LP optimum up to HiGHS's tolerances, and a valid
    bound whatever they are). The LP primal is rounded (:func:`lp_roundings`). With a time
    limit the LP gets at most ``lp_share`` of what is left.
    """
    mode = lp_mode(ctx, use_core)
    if mode is False:
        return None
    limit = None
    if ctx.budget.deadline is not None:
        limit = ctx.opts["lp_share"] * (ctx.budget.deadline - time.perf_counter())
        if limit <= 0.05:
            return None
    lp = lp_relaxation(ctx.problem, mode, time_limit=limit)
    ctx.counters.lp_seconds = lp.seconds
    ctx.counters.lp_status = lp.status
    if lp.u is None:
        return None
    ctx.counters.lp_bound = lp.bound
    ctx.incumbent.offer_bound(lp.bound, lp.u)
    ctx.check()
    if lp.x is not None:
        lp_roundings(ctx, lp.x)
    return lp.u.copy()


def lp_roundings(ctx: Context, x: np.ndarray) -> None:
    """Placements from the LP primal x: thresholds and seeded randomised roundings.

    Each rounding is completed by the greedy, pruned (costliest, then least LP value,
    first) and improved by the local search, on the full problem; the answer is kept only
    when cheaper than the incumbent. On the long corridor these are far better starts than
    the Lagrangian greedy at the first multipliers.
    """
    full = ctx.full
    n = full.n_cols
    order = np.lexsort((-np.arange(n), x, -full.costs))
    cand = np.argsort(-x, kind="stable")
    masks = [x >= t for t in (1.0 - 1e-6, 0.9, 0.7, 0.5)]
    masks += [ctx.rng.random(n) < x for _ in range(4)]
    for mask in masks:
        sel = mask.astype(np.bool_)
        _, n_open = greedy_kernel(full.row_ptr, full.row_cols, full.col_ptr, full.col_rows,
                                  full.need, full.costs, sel)
        if n_open:
            continue
        prune_kernel(full.row_ptr, full.row_cols, full.col_ptr, full.col_rows, full.need, sel,
                     order[sel[order]])
        if ctx.opts["local_search"]:
            improve(full, sel, cand, 3)
        ctx.incumbent.offer(np.flatnonzero(sel), "LP rounding")
        ctx.check()
