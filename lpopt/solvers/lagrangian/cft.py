"""CFT's three phases (Caprara, Fischetti & Toth 1999) on the core: subgradient, heuristic
(a greedy on Lagrangian costs after every step) and column fixing; and refinement's
choice of columns to fix."""

from __future__ import annotations

import math

import numpy as np

from ..greedy import prune_kernel
from .core import Core
from .dual import PERIOD, StepRule, _lagrangian_value, value
from .local_search import improve
from .primal import greedy_on_lagrangian_costs
from .state import Context
from .weighting import WeightingSearch

__all__ = ["ThreePhase", "STALL"]

#: A subgradient phase ends when its bound gains < 0.1 % over this many steps.
STALL = 300


class ThreePhase:
    """The phases of one run, on ``core`` (re-cored as the full problem is re-priced), with
    the weighting search's turns between them."""

    def __init__(self, ctx: Context, core: Core, weighting: WeightingSearch):
        self.ctx = ctx
        self.core = core
        self.weighting = weighting

    # ---------------------------------------------------------------- subgradient
    def subgradient_phase(self, u, need, col_active, target, stop_at, unfixed, max_steps):
        """Subgradient phase on the core from u (updated in place).

        Returns the best L of the phase (on the core) and its multipliers. With
        ``unfixed`` (no column fixed, ``need`` the problem's) the bound is offered as the
        answer's bound: directly when there is no core, else by pricing the full problem
        every ``price_every`` steps, which also re-cores (the phase then goes on with the
        new core). The phase ends after ``max_steps``, on a zero subgradient (its
        placement offered), at ``stop_at``, on a stall (< 0.1 % over :data:`STALL` steps)
        or when the step factor falls below 1e-6.
        """
        ctx, core = self.ctx, self.core
        rule = StepRule(ctx.opts["step_factor"], u)
        marks = []       # best L after each batch, for the stall rule
        price_every = PERIOD
        since_price = 0
        steps = 0
        window = STALL // PERIOD
        while steps < max_steps:
            n_do = ctx.budget.steps_left(min(PERIOD, max_steps - steps))
            if n_do == 0:
                ctx.check()
            done, flag = rule.steps(core.arrays, need, col_active, u, target, stop_at, n_do,
                                    core.rcost, core.subgradient)
            steps += done
            since_price += done
            if flag == 1:
                self._offer_lagrangian_point()
            if unfixed and not core.enabled:
                ctx.incumbent.offer_bound(rule.best, rule.best_u)
            elif unfixed and (since_price >= price_every or flag != 0 or steps >= max_steps):
                since_price = 0
                col_active, flag, close = self._reprice(u, rule.best_u, need, col_active, flag)
                price_every = min(price_every * 2, 16 * PERIOD) if close else PERIOD
            ctx.check(done)
            if flag != 0:
                break
            marks.append(rule.best)
            if len(marks) > window and \
                    marks[-1] - marks[-1 - window] < 1e-3 * max(1.0, abs(marks[-1])):
                break
            if rule.step_factor < 1e-6:
                break
        return rule.best, rule.best_u

    def _reprice(self, u, best_u, need, col_active, flag):
        """Price the whole problem (offering L(best_u)) and re-core at u.

        Returns the active columns (all of a new core), the flag (a stop at the core's
        bound no longer holds on a new core) and whether the core's L(u) was the full
        problem's.
        """
        ctx, core = self.ctx, self.core
        arrays = core.arrays
        l_core = _core_value(arrays, need, col_active, u, core.rcost)
        ctx.incumbent.offer_bound(value(ctx.full, best_u), best_u)
        old = core.cols
        l_full = core.build(u, ctx.incumbent)
        if not np.array_equal(old, core.cols):
            col_active = np.ones(core.size, np.bool_)
            flag = 0 if flag == 2 else flag   # the core bound was not the full one
        close = abs(l_core - l_full) <= 1e-9 * max(1.0, abs(l_full))
        return col_active, flag, close

    def _offer_lagrangian_point(self):
        # A zero subgradient: {rc < 0} covers every row its need and costs L(u).
        core = self.core
        cols = np.flatnonzero(core.rcost < 0.0)
        mask = np.zeros(core.size, np.bool_)
        mask[cols] = True
        if core.arrays.covers(mask):
            self.ctx.incumbent.offer(core.cols[cols], "lagrangian point")

    def unfixed_phase(self, u, max_steps):
        """Subgradient phase on the whole problem (no column fixed); returns the best u."""
        ctx = self.ctx
        need = ctx.full.need.astype(np.float64)
        active = np.ones(self.core.size, np.bool_)
        _, best_u = self.subgradient_phase(u, need, active, ctx.incumbent.cost,
                                           ctx.incumbent.proof_threshold(), True, max_steps)
        return best_u

    # ---------------------------------------------------------------- heuristics
    def heuristic_solution(self, u, resid, active, fixed, source, cand=None):
        """Greedy on Lagrangian costs over the residual problem, plus ``fixed``, then the
        local search (candidates ``cand``, default by reduced cost at u) or a prune; the
        placement is offered. Returns its mask over the core, or None."""
        ctx, core = self.ctx, self.core
        arrays = core.arrays
        sel = fixed.copy()
        _, n_open = greedy_on_lagrangian_costs(arrays, resid, active, u, sel)
        ctx.counters.greedy_runs += 1
        if n_open:
            return None
        if cand is None:
            value(arrays, u, core.rcost)
            cand = np.argsort(core.rcost, kind="stable")
        if ctx.opts["local_search"]:
            improve(arrays, sel, cand, 50)
        else:
            prune_kernel(arrays.row_ptr, arrays.row_cols, arrays.col_ptr, arrays.col_rows,
                         arrays.need, sel,
                         np.flatnonzero(sel)[np.argsort(-arrays.costs[sel], kind="stable")])
        ctx.incumbent.offer(core.cols[np.flatnonzero(sel)], source)
        return sel

    def heuristic_phase(self, u, resid_f, active, fixed, target, n_steps):
        """CFT heuristic phase: subgradient steps from u, a greedy after each one."""
        ctx, core = self.ctx, self.core
        rule = StepRule(ctx.opts["step_factor"], u)
        resid = resid_f.astype(np.int64)
        for _ in range(n_steps):
            n_do = ctx.budget.steps_left(1)
            if n_do == 0:
                ctx.check()
            done, flag = rule.steps(core.arrays, resid_f, active, u, target, math.inf, 1,
                                    core.rcost, core.subgradient)
            # rcost now holds the residual reduced costs at the u before the step
            cand = np.argsort(np.where(fixed, -np.inf, core.rcost), kind="stable")
            self.heuristic_solution(u, resid, active, fixed, "heuristic phase", cand)
            ctx.check(done)
            if self.weighting.on_full:
                self.weighting.run_due(ctx, core)
            if flag == 1:
                break
        self.weighting.run_due(ctx, core)

    # ---------------------------------------------------------------- three phases
    def run(self, fixed, u0):
        """CFT's three-phase procedure from the fixed columns ``fixed`` (core mask).

        Returns the best multipliers of its phase on the whole problem when it ran one
        (no column fixed), else None.
        """
        ctx, core = self.ctx, self.core
        fixed = fixed.copy()
        u = u0.copy()
        u_star = None
        first = True
        while True:
            resid = core.arrays.residual_need(fixed)
            fixed_cost = float(core.arrays.costs[fixed].sum())
            if not np.any(resid > 0):
                ctx.incumbent.offer(core.cols[np.flatnonzero(fixed)], "column fixing")
                return u_star
            active = ~fixed
            resid_f = resid.astype(np.float64)
            u[resid == 0] = 0.0
            target = ctx.incumbent.cost - fixed_cost
            if target <= 0:
                return u_star
            if first and not fixed.any():
                u = self.unfixed_phase(u, 10 * ctx.full.n_rows + 1000)
                if self.weighting.on_full:
                    self.weighting.run_due(ctx, core)
                fixed = np.zeros(core.size, np.bool_)
                active = np.ones(core.size, np.bool_)
                l_res = ctx.incumbent.bound
                u_star = u.copy()
            else:
                stop = target - 1.0 + 2e-6 if ctx.incumbent.integral else target - 1e-9
                n_live = int(np.count_nonzero(resid))
                l_res, u = self.subgradient_phase(u, resid_f, active, target, stop, False,
                                                  2 * n_live + 300)
            if fixed_cost + l_res >= ctx.incumbent.proof_threshold():
                return u_star   # nothing better than the incumbent below these fixings
            self.heuristic_phase(u.copy(), resid_f, active, fixed, target,
                                 ctx.opts["heuristic_iterations"])
            if not self._fix_columns(resid, active, u, fixed):
                return u_star
            first = False

    def _fix_columns(self, resid, active, u, fixed) -> bool:
        """Column fixing: fix (in ``fixed``) the first ``fix_fraction`` of the greedy's picks
        at the best multipliers; False when the greedy picks nothing or fails."""
        ctx = self.ctx
        sel = fixed.copy()
        picks, n_open = greedy_on_lagrangian_costs(self.core.arrays, resid, active, u, sel)
        ctx.counters.greedy_runs += 1
        if n_open or picks.size == 0:
            return False
        n_fix = max(1, int(math.ceil(ctx.opts["fix_fraction"] * picks.size)))
        fixed[picks[:n_fix]] = True
        return True

    # ---------------------------------------------------------------- refinement
    def refinement_fixing(self, u, pi):
        """Fix the best placement's columns of least 'gap contribution' covering pi of rows.

        The gap contribution of a selected column j is ``max(rc_j, 0) + sum_{i in j} u_i
        (cover_i - need_i) / cover_i``; columns are fixed, least first (ties by index), until
        they cover a share ``pi`` of the rows that need cover. Returns the core mask.
        """
        core = self.core
        arrays = core.arrays
        need = arrays.need
        sel = core.mask_of(self.ctx.incumbent.columns)
        cover = arrays.coverage(sel)
        cols = np.flatnonzero(sel)
        value(arrays, u, core.rcost)
        delta = np.empty(cols.size)
        for t, j in enumerate(cols):
            rows = arrays.rows_of(j)
            share = (cover[rows] - need[rows]) / np.maximum(cover[rows], 1)
            delta[t] = max(core.rcost[j], 0.0) + float(np.sum(u[rows] * share))
        order = cols[np.lexsort((cols, delta))]
        fixed = np.zeros(core.size, np.bool_)
        live = need > 0
        goal = pi * max(1, int(live.sum()))
        covered_by = np.zeros(arrays.n_rows, dtype=np.int64)
        n_cov = 0
        for j in order:
            if n_cov >= goal:
                break
            fixed[j] = True
            rows = arrays.rows_of(j)
            before = covered_by[rows] >= need[rows]
            covered_by[rows] += 1
            after = covered_by[rows] >= need[rows]
            n_cov += int(np.sum(after & ~before & live[rows]))
        return fixed


def _core_value(arrays, need, col_active, u, rcost):
    """L(u) of the core with the needs ``need`` over the active columns (fills rcost)."""
    return _lagrangian_value(arrays.col_ptr, arrays.col_rows, need, arrays.costs, col_active,
                             u, rcost)
