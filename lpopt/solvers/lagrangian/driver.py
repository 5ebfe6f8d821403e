"""The phase driver of one Lagrangian run: a first placement, the starting multipliers,
CFT's three phases, then refinement and restarts until the budget says stop."""

from __future__ import annotations

import math
import time

import numpy as np

from ...problem import CoverageProblem
from ..greedy import greedy_kernel, prune_kernel
from .budget import Stop
from .cft import ThreePhase
from .core import Core
from .dual import initial_multipliers, value
from .layers import build_layers, layers_wanted
from .lp_start import lp_multipliers, lp_roundings
from .state import Context
from .weighting import WeightingSearch

__all__ = ["Search"]


class Search:
    """One run of the Lagrangian method on ``problem``; :meth:`run` until :class:`Stop`.

    Parameters
    ----------
    problem : CoverageProblem
    opts : dict
        Parsed options (:func:`~.options._parse_options`).
    time_limit, seed
        As :func:`~lpopt.solvers.lagrangian.lagrangian`'s.
    start_u : ndarray, optional
        Starting multipliers instead of the LP dual (a layer's search).
    start_x : ndarray, optional
        An LP primal to round with them (the first layer's search).
    """

    def __init__(self, problem: CoverageProblem, opts: dict, time_limit, seed, start_u=None,
                 start_x=None):
        self.ctx = Context.start(problem, opts, time_limit, seed)
        self.start_u = start_u
        self.start_x = start_x
        n, m = problem.n_cols, problem.n_rows
        self.core = Core(problem, self.ctx.full,
                         opts["core"] is True or (opts["core"] == "auto" and n > 10 * max(1, m)),
                         opts["core_per_row"])
        # equal costs: the weighting search works on the whole problem
        self.weighting = WeightingSearch(opts["weighting_ratio"],
                                         bool(n and np.all(problem.costs == problem.costs[0])))
        self.phases = ThreePhase(self.ctx, self.core, self.weighting)

    @staticmethod
    def sub_search(problem, opts, time_limit, seed, start_u, start_x, target):
        """A search of its own on ``problem`` that stops at the cost ``target`` (a layer):
        (its best columns or None, its iterations, its greedy runs)."""
        child = Search(problem, opts, time_limit, seed, start_u=start_u, start_x=start_x)
        if math.isfinite(target):
            child.ctx.budget.target = target + 1e-9 * max(1.0, abs(target))
        try:
            child.run()
        except Stop:
            pass
        return (child.ctx.incumbent.columns, child.ctx.budget.iterations,
                child.ctx.counters.greedy_runs)

    def run(self) -> None:
        """Search until :class:`Stop` (or return early when no placement exists)."""
        ctx = self.ctx
        if not self._greedy_start():
            return
        u = initial_multipliers(ctx.full)
        ctx.incumbent.bound_u = u.copy()
        ctx.incumbent.offer_bound(value(ctx.full, u) if not self.core.enabled else -np.inf, u)
        u, given = self._starting_multipliers(u)
        if self.start_x is not None:
            lp_roundings(ctx, self.start_x)
        self.core.build(u, ctx.incumbent)
        if given:
            # no LP primal to round: the greedy on the starting Lagrangian costs instead, so
            # that the weighting search starts from it rather than from the plain greedy
            self.phases.heuristic_solution(u, ctx.full.need.copy(),
                                           np.ones(self.core.size, np.bool_),
                                           np.zeros(self.core.size, np.bool_),
                                           "lagrangian greedy")
        ctx.check()
        u_star = self.phases.run(np.zeros(self.core.size, np.bool_), u)
        self._refine_and_restart(u_star)

    def _greedy_start(self) -> bool:
        """The pruned greedy placement, so that there is always an answer; False when the
        problem has none."""
        full = self.ctx.full
        mask = np.zeros(full.n_cols, dtype=np.bool_)
        picks, n_open = greedy_kernel(full.row_ptr, full.row_cols, full.col_ptr,
                                      full.col_rows, full.need, full.costs, mask)
        if n_open:
            return False
        order = picks[np.lexsort((-np.arange(picks.size), -full.costs[picks]))]
        prune_kernel(full.row_ptr, full.row_cols, full.col_ptr, full.col_rows, full.need,
                     mask, order)
        self.ctx.incumbent.offer(np.flatnonzero(mask), "greedy")
        return True

    def _starting_multipliers(self, u):
        """The multipliers to start from: ``start_u``, the layers' ``u_1`` (or the LP dual
        when it bounds better), or the LP dual; else u. Returns (u, whether it came from
        ``start_u`` or the layers)."""
        ctx = self.ctx
        u_start = self.start_u
        if u_start is not None:
            ctx.incumbent.offer_bound(value(ctx.full, u_start), u_start)
        elif layers_wanted(ctx):
            u_start = build_layers(ctx, self.core.enabled, self.sub_search)  # L(u_1): lp_bound
            deadline = ctx.budget.deadline
            if u_start is not None and (deadline is None or ctx.opts["lp_share"] * (
                    deadline - time.perf_counter()) >= ctx.counters.lp_seconds):
                # L(u_1) can be well below the multicover's LP (the office at n = 5: 376
                # against 386, every row needing 5): its own LP dual, when there is time
                # for an LP as large as the cover's, may bound (and start) better
                l_cover = ctx.counters.lp_bound
                u_lp = lp_multipliers(ctx, self.core.enabled)   # its L(u): lp_bound
                if u_lp is not None and ctx.counters.lp_bound is not None \
                        and ctx.counters.lp_bound > l_cover:
                    u_start = u_lp
        if u_start is not None:
            return np.array(u_start, dtype=np.float64), True
        u_lp = lp_multipliers(ctx, self.core.enabled)
        return (u if u_lp is None else u_lp), False

    def _refine_and_restart(self, u_star) -> None:
        """Refinement rounds (fix the best placement's cheapest share ``pi`` of the rows,
        re-run the phases; ``pi`` times 1.1 after a round without gain); at ``pi >= 1`` a
        restart from the best multipliers perturbed in [0.7, 1.3]. Stops after
        ``max_stall_restarts`` restarts in a row without a better placement."""
        ctx = self.ctx
        pi = ctx.opts["refine_fraction"]
        cost_at_restart = ctx.incumbent.cost
        stall = 0
        while True:
            ctx.check()
            if pi >= 1.0:
                stall = 0 if ctx.incumbent.cost < cost_at_restart else stall + 1
                cost_at_restart = ctx.incumbent.cost
                mx = ctx.opts["max_stall_restarts"]
                if mx is not None and stall >= mx:
                    ctx.budget.stop("stall")
                u_star = self._restart(u_star)
                pi = ctx.opts["refine_fraction"]
                self.weighting.run_due(ctx, self.core)
                continue
            ctx.counters.refinements += 1
            before = ctx.incumbent.cost
            fixed = self.phases.refinement_fixing(u_star, pi)
            self.phases.run(fixed, u_star)
            self.weighting.run_due(ctx, self.core)
            if not ctx.incumbent.cost < before:
                pi *= 1.1

    def _restart(self, u_star):
        """Perturbed best multipliers, a fresh three-phase run, re-cored; the new u_star."""
        ctx = self.ctx
        ctx.counters.restarts += 1
        bound_u = ctx.incumbent.bound_u
        u0 = bound_u * ctx.rng.uniform(0.7, 1.3, ctx.full.n_rows) if bound_u is not None \
            else u_star
        if self.core.enabled:
            self.core.build(u0, ctx.incumbent)
        new = self.phases.run(np.zeros(self.core.size, np.bool_), u0)
        return u_star if new is None else new
