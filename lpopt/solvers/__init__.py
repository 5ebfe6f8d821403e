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
from typing import Any, Callable, Mapping

import numpy as np

from ..errors import InputError, SolverUnavailableError
from ..problem import CoverageProblem
from .certified import certified
from .greedy import greedy, greedy_order, greedy_prune, seed_greedy
from .highs import highs
from .ilp import ilp
from .lagrangian import lagrangian
from .lpround import lp_round
from .params import (
    CertifiedParams,
    GreedyParams,
    GreedyPruneParams,
    HighsParams,
    IlpParams,
    LagrangianParams,
    Limits,
    LpRoundParams,
    SeedGreedyParams,
    knob,
)
from .result import Placement, Status, covers_all, make_placement, proven_by_bound

__all__ = ["solve", "configure", "method_of", "Placement", "Status", "METHODS", "Method", "Limits",
           "GreedyParams", "GreedyPruneParams", "SeedGreedyParams", "IlpParams", "HighsParams",
           "LpRoundParams", "LagrangianParams", "CertifiedParams"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Method:
    """A registered solver: the callable, a one-line description, whether it is exact, its
    parameters' class and the reduced problem it runs on.

    ``func(problem, params=...)`` gets the checked parameters (an instance of ``params``). A
    method registered the older way, with ``{option: help}`` for ``params``, keeps its
    ``func(problem, *, time_limit, seed, options)`` and an options dict of those keys.
    """

    func: Callable[[CoverageProblem, Limits], Placement]
    description: str
    exact: bool
    params: type[Limits] | Mapping
    #: The problem :func:`lpopt.placement.place_on_coverage` hands the method: ``"none"``,
    #: the merged clause matrix as it is (the exact reductions' row drops would change the
    #: method's answer: the seed's greedy); ``"rows"``, after the row reductions (the
    #: matrix the tables' greedy columns mean); ``"columns"``, after the column pass too
    #: (same optimum, far smaller at scale: the exact methods, and the heuristics that
    #: only need the optimum to be the same).
    reduction: str = "columns"

    def __post_init__(self) -> None:
        if isinstance(self.params, type) and issubclass(self.params, Limits):
            return
        func, keys = self.func, dict(self.params)
        name = getattr(func, "__name__", "method")
        fields = [(k, Any, knob(None, str(doc), kind="any", none=True)) for k, doc in keys.items()]
        cls = dataclasses.make_dataclass(f"{name}_params", fields, bases=(Limits,), frozen=True,
                                         kw_only=True, namespace={"METHOD": name})

        def call(problem, params):
            return func(problem, time_limit=params.time_limit, seed=params.seed,
                        options=params.options() or None)
        object.__setattr__(self, "params", cls)
        object.__setattr__(self, "func", call)

    @property
    def options(self) -> MappingProxyType:
        """``{option: help}``, from the declaration of :attr:`params`."""
        return MappingProxyType(self.params.option_help())

    def __call__(self, problem, params: Limits | None = None) -> Placement:
        return self.func(problem, params=self.params() if params is None else params)


def _lagrangian(problem: CoverageProblem, params: LagrangianParams) -> Placement:
    return lagrangian(problem, time_limit=params.time_limit, seed=params.seed, options=params)


#: Registry of solver methods by name (read-only).
METHODS: MappingProxyType = MappingProxyType({
    "greedy": Method(greedy, "greedy multicover on the reduced problem (most unsatisfied rows "
                     "per cost)", False, GreedyParams, reduction="rows"),
    "greedy-prune": Method(greedy_prune, "greedy, then reverse delete of redundant picks",
                           False, GreedyPruneParams, reduction="rows"),
    "ilp": Method(ilp, "exact ILP modelled in cvxpy, solved by HiGHS", True, IlpParams),
    "highs": Method(highs, "exact ILP built directly in highspy, warm-started from greedy; the "
                    "MIP's LP by IPM on large matrices", True, HighsParams),
    "lp-round": Method(lp_round, "LP relaxation (HiGHS simplex, IPM or PDLP) + "
                       "threshold/randomised rounding + prune", False, LpRoundParams),
    "lagrangian": Method(_lagrangian, "Lagrangian relaxation from the LP dual + subgradient, "
                         "CFT greedy, fixing, refinement and local search (anytime, certified "
                         "bound)", False, LagrangianParams),
    "seed-greedy": Method(seed_greedy, "the seed's Sec. III-B greedy: on the raw clause "
                          "matrix, identical clauses counted each time (row multiplicities), "
                          "unreduced", False, SeedGreedyParams, reduction="none"),
    "certified": Method(certified, "the certified pipeline, stages lagrangian (placement and "
                        "bound), probe (block-sum proof), highs (the MIP to certify_gap, from "
                        "the best placement) and prove (the MIP to mip_rel_gap in the time "
                        "left); info['stages'] reports each", True, CertifiedParams),
})


def configure(method: str | Limits = "greedy", *, time_limit=None, seed=None, options=None,
              **knobs) -> Limits:
    """The parameters of a solve, checked: ``method`` a name of :data:`METHODS` (its
    parameters from ``options`` and ``knobs``) or a configured parameters object (``options``,
    ``knobs`` and a ``time_limit`` or ``seed`` that is not None replace its values).

    >>> configure("highs", time_limit=10, mip_rel_gap=0.01)
    HighsParams(time_limit=10.0, mip_rel_gap=0.01, max_iterations=None, seed=None, \
write_model=None, warm_start=True, warm_columns=None, lp_algorithm='auto', watchdog='auto')
    """
    if isinstance(method, Limits):
        if method.METHOD not in METHODS:
            raise InputError(f"method: {type(method).__name__} configures no registered "
                             f"method")
        changes = {**(options or {}), **knobs}
        changes.update({k: v for k, v in (("time_limit", time_limit), ("seed", seed))
                        if v is not None})
        return method.replace(**changes) if changes else method
    if not isinstance(method, str) or method not in METHODS:
        raise InputError(f"method: must be one of {', '.join(METHODS)}; got {method!r}")
    return METHODS[method].params.from_options(options, time_limit=time_limit, seed=seed,
                                               **knobs)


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
SCALED_METHODS = frozenset({"highs", "ilp", "lp-round", "lagrangian", "certified"})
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
    if "stages" in info:  # a composition's stages: their objectives and bounds too
        info["stages"] = [{**st, **{k: st[k] / scale for k in ("objective", "bound")
                                    if st.get(k) is not None}} for st in info["stages"]]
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


def method_of(method: str | Limits, params: Limits) -> str:
    """The name of the method a solve of ``params`` (``configure(method, ...)``) runs:
    ``method`` itself, unless it was a configured object or a name whose options redirect
    to another method (``highs`` with the older certified-pipeline options)."""
    if isinstance(method, str) and type(params) is METHODS[method].params:
        return method
    return params.METHOD


def solve(problem: CoverageProblem, method: str | Limits = "greedy", *,
          time_limit: float | None = None, seed: int | np.random.Generator | None = None,
          options: dict | None = None, **knobs) -> Placement:
    """Solve a set-multicover problem with a registered method.

    >>> p = CoverageProblem([[1, 1, 0], [0, 1, 1]])
    >>> solve(p, HighsParams(time_limit=10)).selected.tolist()
    [1]
    >>> solve(p, "lagrangian", max_iterations=50).status.value
    'OPTIMAL'

    Parameters
    ----------
    problem : CoverageProblem
    method : str or Limits
        A key of :data:`METHODS` (``greedy``, ``seed-greedy``, ``greedy-prune``, ``ilp``,
        ``highs``, ``lp-round``, ``lagrangian``, ``certified``), or that method's configured
        parameters (:class:`HighsParams`, ...; :func:`configure`).
    time_limit : float, keyword-only, optional
        Seconds the exact and LP solvers may run (heuristics ignore it). When it strikes,
        the method's best placement is returned with status LIMIT_REACHED and its bound;
        a method that had none yet returns the greedy placement (``info["fallback"]``).
    seed : int, numpy Generator or None, keyword-only
        Makes every method deterministic (HiGHS ``random_seed``, the rounding rng).
    options : dict, keyword-only, optional
        Method-specific options, see ``METHODS[method].options``; or give them as keywords
        (``knobs``: ``solve(p, "highs", mip_rel_gap=0.01)``).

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
    if not isinstance(problem, CoverageProblem):
        raise InputError(f"problem: must be a CoverageProblem, got {type(problem).__name__}")
    params = configure(method, time_limit=time_limit, seed=seed, options=options, **knobs)
    method = method_of(method, params)
    entry = METHODS[method]
    result = _trivial(problem)
    if result is None:
        scale = cost_scale(problem) if method in SCALED_METHODS else 1.0
        work = problem if scale == 1.0 else \
            dataclasses.replace(problem, costs=problem.costs * scale)
        try:
            result = entry.func(work, params=params)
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
