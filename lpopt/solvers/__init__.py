"""Solvers for :class:`~lpopt.problem.CoverageProblem`: a registry of named methods.

>>> from lpopt.problem import CoverageProblem
>>> from lpopt.solvers import solve
>>> p = CoverageProblem([[1, 1, 0], [0, 1, 1]])
>>> solve(p, "greedy").selected.tolist()
[1]

Every method goes through :func:`solve`, which validates the arguments, settles the trivial
cases (nothing to cover, a row that no placement can cover) the same way for all methods,
turns unexpected solver failures into ``Status.ERROR`` and re-checks every placement
before returning it. Only :class:`~lpopt.errors.InputError` and
:class:`~lpopt.errors.SolverUnavailableError` are raised.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable

import numpy as np

from ..errors import InputError, SolverUnavailableError
from ..problem import CoverageProblem
from .greedy import SEED_GREEDY_OPTIONS, greedy, greedy_order, greedy_prune, seed_greedy
from .highs import HIGHS_OPTIONS, highs
from .ilp import ILP_OPTIONS, ilp
from .lagrangian import LAGRANGIAN_OPTIONS, lagrangian
from .lpround import LPROUND_OPTIONS, lp_round
from .result import Placement, Status, covers_all, make_placement, proven_by_bound

__all__ = ["solve", "Placement", "Status", "METHODS", "Method"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Method:
    """A registered solver: the callable, a one-line description, whether it is exact, and the
    reduced problem it runs on."""

    func: Callable[..., Placement]
    description: str
    exact: bool
    options: MappingProxyType
    #: The problem :func:`lpopt.placement.place_on_coverage` hands the method: ``"none"``,
    #: the merged clause matrix as it is (the exact reductions' row drops would change the
    #: method's answer: the seed's greedy); ``"rows"``, after the row reductions (the
    #: matrix the tables' greedy columns mean); ``"columns"``, after the column pass too
    #: (same optimum, far smaller at scale: the exact methods, and the heuristics that
    #: only need the optimum to be the same).
    reduction: str = "columns"

    def __call__(self, problem, **kwargs) -> Placement:
        return self.func(problem, **kwargs)


def _m(func, description, exact, options=None, reduction="columns"):
    return Method(func, description, exact, MappingProxyType(dict(options or {})), reduction)


#: Registry of solver methods by name (read-only).
METHODS: MappingProxyType = MappingProxyType({
    "greedy": _m(greedy, "greedy multicover on the reduced problem (most unsatisfied rows "
                 "per cost)", False, reduction="rows"),
    "greedy-prune": _m(greedy_prune, "greedy, then reverse delete of redundant picks", False,
                       reduction="rows"),
    "ilp": _m(ilp, "exact ILP modelled in cvxpy, solved by HiGHS", True, ILP_OPTIONS),
    "highs": _m(highs, "exact ILP built directly in highspy, warm-started from greedy or from "
                "the Lagrangian method (its bound reported beside HiGHS's); the MIP's LP by "
                "IPM on large matrices", True, HIGHS_OPTIONS),
    "lp-round": _m(lp_round, "LP relaxation (HiGHS simplex, IPM or PDLP) + "
                   "threshold/randomised rounding + prune", False, LPROUND_OPTIONS),
    "lagrangian": _m(lagrangian, "Lagrangian relaxation from the LP dual + subgradient, CFT "
                     "greedy, fixing, refinement and local search (anytime, certified "
                     "bound)", False,
                     LAGRANGIAN_OPTIONS),
    "seed-greedy": _m(seed_greedy, "the seed's Sec. III-B greedy: on the raw clause matrix, "
                      "identical clauses counted each time (row multiplicities), unreduced",
                      False, SEED_GREEDY_OPTIONS, reduction="none"),
})


def _check_args(problem, method, time_limit, seed):
    if not isinstance(problem, CoverageProblem):
        raise InputError(f"problem: must be a CoverageProblem, got {type(problem).__name__}")
    if method not in METHODS:
        raise InputError(f"method: must be one of {', '.join(METHODS)}; got {method!r}")
    if time_limit is not None:
        if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float, np.number)) \
                or not math.isfinite(time_limit) or time_limit <= 0:
            raise InputError(f"time_limit: must be a positive number of seconds or None, "
                             f"got {time_limit!r}")
    if seed is not None and not isinstance(seed, np.random.Generator):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"seed: must be None, an integer >= 0 or a numpy Generator, "
                             f"got {seed!r}")


def _trivial(problem: CoverageProblem) -> Placement | None:
    bad = problem.uncoverable_rows()
    if bad.size:
        r = int(bad[0])
        more = f" ({bad.size} rows in all cannot be covered)" if bad.size > 1 else ""
        return make_placement(
            problem, None, Status.INFEASIBLE,
            message=f"row {r} cannot be covered: it needs {int(problem.need[r])} columns but "
                    f"only {int(problem.row_sizes[r])} cover it{more}",
            info={"uncoverable_rows": bad[:100].tolist()})
    if not np.any(problem.need > 0):
        return make_placement(problem, np.zeros(0, dtype=np.int64), Status.OPTIMAL,
                              lower_bound=0.0, message="nothing to cover")
    return None


def _greedy_fallback(problem: CoverageProblem, result: Placement) -> Placement:
    """A limit struck before the method had a placement: return greedy's, keep the bound.

    Greedy costs O(nnz log n) and always finds a placement when one exists, so every
    method returns its best feasible placement (at worst this one) when its time is up.
    """
    picks, n_open = greedy_order(problem)
    if n_open:
        return result
    return make_placement(problem, picks, Status.LIMIT_REACHED, lower_bound=result.lower_bound,
                          message=(result.message + "; " if result.message else "")
                          + "returned the greedy placement",
                          info={**result.info, "fallback": "greedy"})


#: Methods that solve LPs or MIPs (HiGHS, with absolute tolerances near 1e-6 to 1e-7):
#: their costs are scaled before the solve (:func:`cost_scale`).
SCALED_METHODS = frozenset({"highs", "ilp", "lp-round", "lagrangian"})
#: Largest cost a method of :data:`SCALED_METHODS` is handed unscaled.
_MAX_UNSCALED = 2.0 ** 24


def cost_scale(problem: CoverageProblem) -> float:
    """The power of 2 the costs are multiplied by before an LP or MIP solve (1: none).

    HiGHS's tolerances (``mip_abs_gap``, primal and dual feasibility) are absolute: below
    about 1e-5 per column every placement is within them of the optimum, and HiGHS proves
    "optimal" placements several times the optimum (issue 29). Costs whose largest is below
    1 or above 2^24 are scaled so that the largest lies in [1, 2). A power of 2 scales every
    cost, sum and bound exactly, so the placement's objective on the scaled costs is its
    objective on the original ones times the scale, and the bound scales back exactly.
    """
    if problem.n_cols == 0:
        return 1.0
    top = float(problem.costs.max())
    if 1.0 <= top <= _MAX_UNSCALED:
        return 1.0
    return math.ldexp(1.0, 1 - math.frexp(top)[1])


def _scaled_back(problem: CoverageProblem, result: Placement, scale: float) -> Placement:
    """A result on the costs times ``scale``, in the original costs."""
    lower = None if result.lower_bound is None else result.lower_bound / scale
    info = {**result.info, "cost_scale": scale}
    if "raw_lower_bound" in info:
        info["raw_lower_bound"] = info["raw_lower_bound"] / scale
    if result.selected is None:
        return dataclasses.replace(result, lower_bound=lower, info=info)
    out = make_placement(problem, result.selected, result.status, lower_bound=lower,
                         message=result.message, info=info)
    return out


def _checked_claim(problem: CoverageProblem, result: Placement, method: str) -> Placement:
    """``result`` with an OPTIMAL claim kept only when it holds on ``problem``'s costs (the
    costs the method saw: the original ones times a power of 2, so the check is the same).

    The objective is recomputed from the costs of the placement; OPTIMAL stays only when
    the bound proves it (:func:`~lpopt.solvers.result.proven_by_bound`) and does not exceed
    it beyond rounding (a bound above the cost of a feasible placement is no bound: it is
    dropped and the placement is FEASIBLE).
    """
    if result.selected is None or result.status is not Status.OPTIMAL:
        return result
    objective = float(problem.costs[np.asarray(result.selected, dtype=np.int64)].sum())
    raw = result.info.get("raw_lower_bound", result.lower_bound)
    lower = result.lower_bound
    why = None
    if lower is None:
        return result
    if raw is not None and raw - objective > 1e-6 * abs(objective):
        why = (f"its bound {raw:.9g} exceeds the cost {objective:.9g} of its own placement; "
               f"bound dropped")
        lower = None
    elif not proven_by_bound(problem, objective, lower):
        why = f"its bound {lower:.9g} does not prove the cost {objective:.9g}"
    if why is None:
        return result
    logger.warning("method %s claimed OPTIMAL, but %s: reported FEASIBLE", method, why)
    return make_placement(problem, result.selected, Status.FEASIBLE, lower_bound=lower,
                          message=f"not proven optimal: {why}",
                          info={**result.info, "optimal_claim_dropped": why})


def solve(problem: CoverageProblem, method: str = "greedy", *, time_limit: float | None = None,
          seed: int | np.random.Generator | None = None,
          options: dict | None = None) -> Placement:
    """Solve a set-multicover problem with a registered method.

    Parameters
    ----------
    problem : CoverageProblem
    method : str
        A key of :data:`METHODS`: ``greedy``, ``seed-greedy``, ``greedy-prune``, ``ilp``, ``highs``,
        ``lp-round``, ``lagrangian``.
    time_limit : float, keyword-only, optional
        Seconds the exact and LP solvers may run (heuristics ignore it). When it strikes,
        the method's best placement is returned with status LIMIT_REACHED and its bound;
        a method that had none yet returns the greedy placement (``info["fallback"]``).
    seed : int, numpy Generator or None, keyword-only
        Makes every method deterministic (HiGHS ``random_seed``, the rounding rng).
    options : dict, keyword-only, optional
        Method-specific options, see ``METHODS[method].options``.

    Returns
    -------
    Placement
        Never a placement that leaves a row short of its need.

    Raises
    ------
    InputError
        Unknown method or option, bad time limit or seed, not a CoverageProblem.
    SolverUnavailableError
        The backend of ``method`` is not installed.
    """
    t0 = time.perf_counter()
    _check_args(problem, method, time_limit, seed)
    entry = METHODS[method]
    result = _trivial(problem)
    if result is None:
        scale = cost_scale(problem) if method in SCALED_METHODS else 1.0
        work = problem if scale == 1.0 else \
            dataclasses.replace(problem, costs=problem.costs * scale)
        try:
            result = entry.func(work, time_limit=time_limit, seed=seed, options=options)
            result = _checked_claim(work, result, method)  # exact on the scaled costs too
            if scale != 1.0:
                result = _scaled_back(problem, result, scale)
        except (InputError, SolverUnavailableError):
            raise
        except Exception as exc:  # noqa: BLE001 - a solver crash is a status, not a raise
            # One line for the user; the traceback only with -vv (debug).
            logger.error("method %s failed: %s: %s", method, type(exc).__name__,
                         " ".join(str(exc).split()))
            logger.debug("method %s failed", method, exc_info=True)
            result = make_placement(problem, None, Status.ERROR,
                                    message=f"{type(exc).__name__}: {exc}")
    if result.status is Status.LIMIT_REACHED and result.selected is None:
        result = _greedy_fallback(problem, result)
    if result.selected is not None:
        mask = np.zeros(problem.n_cols, dtype=bool)
        mask[result.selected] = True
        if not covers_all(problem, mask):
            # Last line of defence: a solver bug must never reach the user as a placement.
            logger.error("method %s returned a placement that leaves a row uncovered", method)
            status = Status.LIMIT_REACHED if result.status is Status.LIMIT_REACHED else Status.ERROR
            result = make_placement(problem, None, status, lower_bound=result.lower_bound,
                                    message="the solver's placement left a row uncovered "
                                            "and was dropped", info=result.info)
    return dataclasses.replace(result, method=method, runtime_s=time.perf_counter() - t0)
