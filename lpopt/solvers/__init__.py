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
from .result import Placement, Status, covers_all, make_placement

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
        try:
            result = entry.func(problem, time_limit=time_limit, seed=seed, options=options)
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
