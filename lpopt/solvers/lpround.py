"""LP relaxation by HiGHS, rounded (threshold and seeded randomised) and pruned."""

from __future__ import annotations

import logging
import time

import numpy as np

from .. import _lazy
from ..problem import CoverageProblem
from .greedy import greedy_order, prune
from .highs import build_highs_model, new_highs
from .lagrangian import lagrangian_bound
from .params import LpRoundParams
from .result import (
    Placement,
    Status,
    covers_all,
    make_placement,
    proven_by_bound,
)

#: imported on first use (about 0.1 s): greedy and the Lagrangian method do not need it
highspy = _lazy.module("highspy")
__all__ = ["lp_round", "LP_ALGORITHMS", "threshold_for"]

logger = logging.getLogger(__name__)

#: ``lp_algorithm`` values and HiGHS's ``solver`` option for each.
LP_ALGORITHMS = {"simplex": "simplex", "ipm": "ipm", "pdlp": "pdlp"}

_TOL = 1e-9


def threshold_for(problem: CoverageProblem) -> float:
    """Need-aware rounding threshold ``1 / max_i (|S_i| - b_i + 1)`` over rows with b_i >= 1.

    Notes
    -----
    If every column with ``x_j >= t`` is taken, a row with need ``b`` and ``s`` columns
    that got only ``k <= b - 1`` of them would have ``b <= sum x <= k + (s - k) t`` with the
    small ones strictly below ``t``, impossible when ``(s - b + 1) t <= 1``. For ``b = 1``
    this is the classic ``1/f`` rule (f = largest row), an f-approximation.
    """
    live = problem.need > 0
    if not live.any():
        return 1.0
    return 1.0 / float(np.max(problem.row_sizes[live] - problem.need[live] + 1))


def lp_round(problem: CoverageProblem, params: LpRoundParams | None = None) -> Placement:
    """Round the LP relaxation in several ways, repair, prune, keep the cheapest.

    Candidates: (1) threshold rounding at :func:`threshold_for` (feasible by construction);
    (2) the columns at 1 in the LP completed by greedy; (3) ``rounds`` randomised
    roundings (take column j with probability x_j, or s x_j with s ~ U(0.2, 1) every other
    round; seeded) completed by greedy. Each is
    pruned by reverse delete (most expensive, then lowest LP value, first). The LP value is
    the reported lower bound; the answer is OPTIMAL when it meets that bound. ``params``
    (:class:`~lpopt.solvers.params.LpRoundParams`): ``rounds``, ``lp_algorithm``, the time
    limit of the LP and the seed of the roundings.
    """
    p = LpRoundParams() if params is None else params
    rounds, algorithm, time_limit = p.rounds, p.lp_algorithm, p.time_limit
    rng = np.random.default_rng(p.seed)
    t0 = time.perf_counter()

    h = new_highs()
    h.setOptionValue("solver", LP_ALGORITHMS[algorithm])
    if time_limit is not None:
        h.setOptionValue("time_limit", float(time_limit))
    h.passModel(build_highs_model(problem, integer=False))
    h.run()
    status = h.getModelStatus()
    if status == highspy.HighsModelStatus.kInfeasible:
        return make_placement(problem, None, Status.INFEASIBLE,
                              message="the LP relaxation is infeasible: some row cannot be "
                                      "covered")
    if status != highspy.HighsModelStatus.kOptimal:
        return make_placement(problem, None, Status.LIMIT_REACHED
                              if status == highspy.HighsModelStatus.kTimeLimit else Status.ERROR,
                              message=f"LP relaxation not solved (HiGHS {status.name})")
    lp_value = float(h.getInfo().objective_function_value)
    sol = h.getSolution()
    x = np.clip(np.asarray(sol.col_value, dtype=np.float64), 0.0, 1.0)
    reported_lp_value = lp_value
    if algorithm != "simplex":
        # A first-order (or any non-vertex) LP value is only as good as its tolerances; the
        # Lagrangian value L(u) of the clipped row duals is a valid bound for every u >= 0
        # (u = 0, bound 0, when HiGHS gives no duals).
        u = np.zeros(problem.n_rows)
        if sol.dual_valid and len(sol.row_dual) == problem.n_rows:
            u = np.clip(np.nan_to_num(np.asarray(sol.row_dual, dtype=np.float64), nan=0.0,
                                      posinf=0.0, neginf=0.0), 0.0, None)
        lp_value = lagrangian_bound(problem, u)
    costs = problem.costs
    # Prune the most expensive first; among equals the least LP-supported, then the latest.
    prune_order = np.lexsort((-np.arange(problem.n_cols), x, -costs))

    def finish(mask: np.ndarray) -> np.ndarray | None:
        picks, n_open = greedy_order(problem, mask)
        if n_open:
            return None
        mask = mask.copy()
        mask[picks] = True
        chosen = np.flatnonzero(mask)
        return prune(problem, chosen, prune_order[mask[prune_order]])

    best: np.ndarray | None = None
    best_cost = np.inf
    best_source = ""
    n_done = 0

    def offer(sel, source):
        nonlocal best, best_cost, best_source
        if sel is None:
            return
        cost = float(costs[sel].sum())
        if cost < best_cost - 1e-12:
            best, best_cost, best_source = sel, cost, source

    threshold = threshold_for(problem)
    offer(finish(x >= threshold - _TOL), "threshold")
    offer(finish(x >= 1.0 - 1e-6), "integral+greedy")
    for _ in range(int(rounds)):
        if proven_by_bound(problem, best_cost, lp_value):
            break
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            break
        # Every other round scales x down: on very fractional LPs (unit costs) sparser
        # roundings leave more to the cost-aware greedy repair and prune better.
        scale = 1.0 if n_done % 2 == 0 else rng.uniform(0.2, 1.0)
        offer(finish(rng.random(problem.n_cols) < scale * x), "random")
        n_done += 1
    info = {"lp_value": lp_value, "lp_reported_value": reported_lp_value,
            "lp_algorithm": algorithm, "threshold": threshold, "rounds_done": n_done,
            "best_source": best_source}
    if best is None or not covers_all(problem, np.isin(np.arange(problem.n_cols), best)):
        return make_placement(problem, None, Status.ERROR, lower_bound=lp_value,
                              message="rounding produced no feasible placement", info=info)
    status_out = (Status.OPTIMAL if proven_by_bound(problem, best_cost, lp_value)
                  else Status.FEASIBLE)
    return make_placement(problem, best, status_out, lower_bound=lp_value, info=info)
