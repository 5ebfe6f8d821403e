"""The method :func:`lagrangian`: parse the options, run a :class:`~.driver.Search`, and
answer with its placement, its certified bound and what it did (``info``)."""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from ...problem import CoverageProblem
from ..result import Placement, Status, covers_all, make_placement, proven_by_bound
from .budget import Stop
from .driver import Search
from .options import _parse_options
from .primal import greedy_on_lagrangian_costs
from .state import Arrays

__all__ = ["lagrangian", "warm_up", "_WARM_NNZ"]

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
    and one with unequal costs on a core, both with layers, and the greedy on Lagrangian
    costs called directly, give every kernel the argument types of a large run; the large
    run's phases then share what is left (720 after that edit). From a wholly empty cache the 33 s still leave the layers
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
    # directly
    arrays = Arrays.of(problem)
    greedy_on_lagrangian_costs(arrays, arrays.need.copy(), np.ones(problem.n_cols, np.bool_),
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

    **Cost.** A subgradient step is O(nnz(core) + n_rows); a greedy O(nnz(core) log
    n_core) (a lazy heap); a local-search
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
    search = Search(problem, opts, time_limit, seed)
    budget = search.ctx.budget
    try:
        search.run()
        if budget.stopped_by == "":
            budget.stopped_by = "done"
    except Stop:
        pass
    # (with layers the iteration limit can end the run before the core exists)
    if budget.stopped_by in ("iterations", "stall", "done") \
            and search.ctx.incumbent.columns is not None and search.core.arrays is not None:
        try:   # the weighting steps still due for the iterations done
            search.weighting.run_due(search.ctx, search.core)
        except Stop:
            pass
    return _answer(problem, search)


def _info(problem: CoverageProblem, search: Search) -> dict:
    """The placement's ``info`` (see :func:`lagrangian`, Returns)."""
    ctx = search.ctx
    inc, counters = ctx.incumbent, ctx.counters
    info = {
        "iterations": int(ctx.budget.iterations),
        "best_bound": None if not math.isfinite(inc.bound) else float(inc.bound),
        "time_to_best_s": float(inc.found_at),
        "core_size": int(search.core.sizes[-1]) if search.core.sizes else problem.n_cols,
        "n_pricings": int(search.core.n_pricings),
        "greedy_runs": int(counters.greedy_runs),
        "refinements": int(counters.refinements),
        "restarts": int(counters.restarts),
        "weighting_steps": int(search.weighting.steps),
        "best_source": inc.source,
        "stopped_by": ctx.budget.stopped_by,
        "lp_init_s": float(counters.lp_seconds),
        "lp_init_status": counters.lp_status,
        "lp_init_bound": counters.lp_bound,
    }
    if counters.layers is not None:
        info["layers"] = counters.layers
    return info


def _answer(problem: CoverageProblem, search: Search) -> Placement:
    """The :class:`Placement` of a finished search: its status says what stopped it."""
    inc, stopped_by = search.ctx.incumbent, search.ctx.budget.stopped_by
    info = _info(problem, search)
    lb = inc.lower_bound()
    if inc.columns is None:
        return make_placement(problem, None, Status.ERROR, lower_bound=lb,
                              message="the greedy found no placement", info=info)
    mask = np.zeros(problem.n_cols, dtype=bool)
    mask[inc.columns] = True
    if not covers_all(problem, mask):
        return make_placement(problem, None, Status.ERROR, lower_bound=lb,
                              message="internal error: the incumbent leaves a row uncovered",
                              info=info)
    if lb is not None and proven_by_bound(problem, inc.cost, lb):
        status, msg = Status.OPTIMAL, "the Lagrangian bound proves the placement optimal"
    elif stopped_by == "time":
        status, msg = Status.LIMIT_REACHED, "time limit reached; best placement found so far"
    elif stopped_by == "proof":
        status, msg = Status.FEASIBLE, "stopped at the target gap (mip_rel_gap)"
    else:
        status, msg = Status.FEASIBLE, f"stopped by {stopped_by}; optimality not proven"
    return make_placement(problem, inc.columns, status, lower_bound=lb, message=msg, info=info)
