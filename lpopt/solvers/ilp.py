"""Exact set multicover modelled in cvxpy and solved by HiGHS."""

from __future__ import annotations

import logging
import math
import warnings

import numpy as np

from ..errors import SolverUnavailableError
from ..problem import CoverageProblem
from .highs import new_highs, quiet_stdout
from .params import IlpParams
from .result import (
    Placement,
    Status,
    covers_all,
    integral_costs,
    make_placement,
    proven_by_bound,
    seed_to_int,
)

__all__ = ["ilp"]

logger = logging.getLogger(__name__)

def ilp(problem: CoverageProblem, params: IlpParams | None = None) -> Placement:
    """min c.a s.t. A a >= need, a Boolean: a cvxpy model solved by HiGHS.

    HiGHS runs with ``mip_rel_gap = 0`` (and an absolute gap just below 1 when all costs
    are integers), so OPTIMAL is a proof. The lower bound is HiGHS's ``mip_dual_bound``
    read from ``solver_stats.extra_stats``. cvxpy can report values after a time limit
    even without an incumbent; every returned placement is checked against every row and
    dropped if it fails. ``params`` (:class:`~lpopt.solvers.params.IlpParams`):
    ``mip_rel_gap``, ``verbose``, the time limit and HiGHS's seed.
    """
    try:
        import cvxpy as cp  # about 1 s to import: only when this method runs
    except ImportError as exc:  # pragma: no cover - cvxpy is a hard dependency
        raise SolverUnavailableError("cvxpy is not installed: pip install cvxpy") from exc
    if "HIGHS" not in cp.installed_solvers():
        raise SolverUnavailableError("cvxpy cannot find HiGHS: pip install highspy")
    p = IlpParams() if params is None else params
    mip_rel_gap, time_limit = p.mip_rel_gap, p.time_limit
    new_highs()  # HiGHS prints its banner on stdout once per process: swallow it here

    a = cp.Variable(problem.n_cols, boolean=True)
    A = problem.matrix.astype(np.float64)
    model = cp.Problem(cp.Minimize(np.asarray(problem.costs) @ a),
                       [A @ a >= np.asarray(problem.need, dtype=np.float64)])
    solver_opts = {
        "mip_rel_gap": mip_rel_gap,
        "mip_abs_gap": 1.0 - 1e-6 if integral_costs(problem) else 1e-9,
        "output_flag": p.verbose,
    }
    if time_limit is not None:
        solver_opts["time_limit"] = float(time_limit)
    s = seed_to_int(p.seed)
    if s is not None:
        solver_opts["random_seed"] = s
    with quiet_stdout(), warnings.catch_warnings():
        # cvxpy warns "may be inaccurate" on a time limit; the status already says so.
        warnings.simplefilter("ignore", UserWarning)
        try:
            model.solve(solver=cp.HIGHS, verbose=p.verbose,
                        **solver_opts)
        except cp.error.SolverError as exc:
            return make_placement(problem, None, Status.ERROR,
                                  message=f"cvxpy/HiGHS failed: {exc}")

    stats = model.solver_stats
    extra = getattr(stats, "extra_stats", None)
    info: dict = {"cvxpy_status": model.status}
    lower = None
    bound = getattr(extra, "mip_dual_bound", None)
    if bound is not None and math.isfinite(float(bound)):
        lower = math.ceil(float(bound) - 1e-6) if integral_costs(problem) else float(bound)
    if extra is not None:
        info["mip_node_count"] = int(getattr(extra, "mip_node_count", -1))

    if model.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return make_placement(problem, None, Status.INFEASIBLE,
                              message="HiGHS proved that no placement covers every row",
                              info=info)
    selected = None
    if a.value is not None:
        mask = np.asarray(a.value).ravel() > 0.5
        if covers_all(problem, mask):
            selected = np.flatnonzero(mask)
        else:
            logger.info("cvxpy returned values that leave a row uncovered; dropped")
    if model.status == cp.OPTIMAL and selected is not None:
        objective = float(problem.costs[selected].sum())
        if lower is not None and proven_by_bound(problem, objective, lower):
            return make_placement(problem, selected, Status.OPTIMAL, lower_bound=lower,
                                  info=info)
        msg = ("HiGHS stopped at its gap tolerance" if mip_rel_gap > 0
               else "HiGHS reported optimal but its bound does not prove it")
        return make_placement(problem, selected, Status.FEASIBLE, lower_bound=lower,
                              message=msg, info=info)
    if model.status in (cp.USER_LIMIT, cp.OPTIMAL_INACCURATE):
        msg = ("time limit reached; best placement found so far" if selected is not None
               else "time limit reached before any feasible placement")
        return make_placement(problem, selected, Status.LIMIT_REACHED, lower_bound=lower,
                              message=msg, info=info)
    return make_placement(problem, None, Status.ERROR,
                          message=f"cvxpy ended with status {model.status}", info=info)
