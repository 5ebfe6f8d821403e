"""The LP relaxation of a multicover by HiGHS, with its row duals and a certified bound.

:func:`lp_relaxation` is shared by the Lagrangian method (multipliers from the LP dual) and
the exact path (the LP solved by the fastest algorithm before the MIP). Whatever algorithm
and tolerances produced them, the clipped row duals ``u >= 0`` give a valid lower bound
``L(u)`` (:func:`lpopt.solvers.lagrangian.lagrangian_bound`), so a first-order or
interior-point answer without crossover still certifies.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..problem import CoverageProblem

__all__ = ["LP_ALGORITHMS", "LpRelaxation", "lp_relaxation"]

#: ``lp_algorithm`` values and HiGHS's ``solver`` option for each.
LP_ALGORITHMS = {"simplex": "simplex", "ipm": "ipm", "pdlp": "pdlp", "hipo": "hipo"}


@dataclass(frozen=True, eq=False)
class LpRelaxation:
    """One LP solve: HiGHS's status and value, the primal x, the clipped duals, the bound.

    Attributes
    ----------
    status : str
        HiGHS's model status name (``kOptimal``, ``kTimeLimit``, ...).
    value : float or None
        The objective HiGHS reports (only as exact as its tolerances).
    x : ndarray or None
        Column values clipped to [0, 1] (None when HiGHS has no primal values).
    u : ndarray or None
        Row duals clipped to ``>= 0`` (None when HiGHS has no dual values).
    bound : float or None
        ``L(u)``, a certified lower bound on every feasible placement's cost.
    seconds : float
        Wall-clock time of the solve.
    algorithm : str
    """

    status: str
    value: float | None
    x: np.ndarray | None
    u: np.ndarray | None
    bound: float | None
    seconds: float
    algorithm: str

    @property
    def optimal(self) -> bool:
        return self.status == "kOptimal"


def lp_relaxation(problem: CoverageProblem, algorithm: str = "ipm", *,
                  time_limit: float | None = None, crossover: bool = False,
                  threads: int | None = None, tolerance: float | None = None) -> LpRelaxation:
    """Solve ``min c.x, A x >= need, 0 <= x <= 1`` with HiGHS's ``algorithm``.

    ``crossover`` (IPM only) turns HiGHS's crossover to a vertex on; off by default, since
    the bound comes from the duals and crossover can cost more than the IPM itself.
    """
    import highspy

    from .highs import build_highs_model, new_highs
    from .lagrangian import lagrangian_bound

    h = new_highs()
    h.setOptionValue("solver", LP_ALGORITHMS[algorithm])
    if algorithm in ("ipm", "hipo"):
        h.setOptionValue("run_crossover", "on" if crossover else "off")
    if tolerance is not None:
        for name in ("ipm_optimality_tolerance", "pdlp_optimality_tolerance",
                     "primal_feasibility_tolerance", "dual_feasibility_tolerance"):
            h.setOptionValue(name, float(tolerance))
    if time_limit is not None:
        h.setOptionValue("time_limit", max(1e-3, float(time_limit)))
    if threads is not None:
        h.setOptionValue("threads", int(threads))
    h.passModel(build_highs_model(problem, integer=False))
    t0 = time.perf_counter()
    h.run()
    seconds = time.perf_counter() - t0
    status = h.getModelStatus()
    sol = h.getSolution()
    info = h.getInfo()
    x = u = bound = None
    if sol.value_valid and len(sol.col_value) == problem.n_cols:
        x = np.clip(np.nan_to_num(np.asarray(sol.col_value, dtype=np.float64)), 0.0, 1.0)
    if sol.dual_valid and len(sol.row_dual) == problem.n_rows:
        u = np.clip(np.nan_to_num(np.asarray(sol.row_dual, dtype=np.float64), nan=0.0,
                                  posinf=0.0, neginf=0.0), 0.0, None)
        bound = lagrangian_bound(problem, u)
    value = float(info.objective_function_value) \
        if status == highspy.HighsModelStatus.kOptimal else None
    return LpRelaxation(status=status.name, value=value, x=x, u=u, bound=bound,
                        seconds=seconds, algorithm=algorithm)
