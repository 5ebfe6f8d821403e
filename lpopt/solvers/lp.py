"""The LP relaxation of a multicover by HiGHS, with its row duals and a certified bound.

:func:`lp_relaxation` is shared by the Lagrangian method (multipliers from the LP dual) and
the exact path (the LP solved by the fastest algorithm before the MIP). Whatever algorithm
and tolerances produced them, the clipped row duals ``u >= 0`` give a valid lower bound
``L(u)`` (:func:`lpopt.solvers.lagrangian.lagrangian_bound`), so a first-order or
interior-point answer without crossover still certifies.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .. import _lazy
from ..problem import CoverageProblem

__all__ = ["LP_ALGORITHMS", "LpRelaxation", "lp_relaxation", "dual_bound", "build_highs_model",
           "new_highs", "quiet_stdout"]

logger = logging.getLogger("lpopt.solvers.highs")

#: imported on first use (about 0.1 s): greedy and the Lagrangian method without an LP
#: start do not need it
highspy = _lazy.module("highspy")

#: ``lp_algorithm`` values and HiGHS's ``solver`` option for each.
LP_ALGORITHMS = {"simplex": "simplex", "ipm": "ipm", "pdlp": "pdlp", "hipo": "hipo"}


@contextlib.contextmanager
def quiet_stdout(*, discard: bool = False):
    """Send C-level stdout to stderr (or, with ``discard``, nowhere) for the duration.

    HiGHS prints a banner on fd 1 and the CLI promises exactly one JSON object on stdout,
    so nothing from the C library may reach it.
    """
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # stdout replaced (pytest capture, etc.)
        yield
        return
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    try:
        target = None if discard else sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        target = None
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY) if target is None else None
    try:
        os.dup2(target if target is not None else devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        if devnull is not None:
            os.close(devnull)


_BANNER_DONE = False


def new_highs():
    """A silent ``highspy.Highs`` whose log lines go to :mod:`logging` at debug level."""
    global _BANNER_DONE
    if not _BANNER_DONE:
        with quiet_stdout(discard=True):
            h = highspy.Highs()
        _BANNER_DONE = True
    else:
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    if logger.isEnabledFor(logging.DEBUG):
        h.setOptionValue("output_flag", True)
        h.setOptionValue("log_to_console", False)
        with contextlib.suppress(Exception):
            h.cbLogging.subscribe(_log_highs_line)
    return h


def _log_highs_line(event) -> None:
    """HiGHS logging callback: one debug line; never raises into the solver.

    highspy >= 1.8 puts the text in ``event.message``; older releases had
    ``event.data_out.log_msg``. An exception here would end the solve with an error.
    """
    try:
        text = getattr(event, "message", None)
        if text is None:
            text = getattr(getattr(event, "data_out", None), "log_msg", "")
        logger.debug("HiGHS: %s", str(text).rstrip())
    except Exception:  # noqa: BLE001 - logging must never break a solve
        pass


def build_highs_model(problem: CoverageProblem, *, integer: bool = True):
    """The model min c.a s.t. A a >= need, 0 <= a <= 1 (a integer) as a ``highspy.HighsLp``.

    The constraint matrix is passed column-wise (CSC arrays), which is HiGHS's native
    layout, so no per-entry Python work happens.
    """

    csc = problem.csc
    lp = highspy.HighsLp()
    lp.num_col_ = problem.n_cols
    lp.num_row_ = problem.n_rows
    lp.col_cost_ = np.asarray(problem.costs, dtype=np.float64)
    lp.col_lower_ = np.zeros(problem.n_cols)
    lp.col_upper_ = np.ones(problem.n_cols)
    lp.row_lower_ = np.asarray(problem.need, dtype=np.float64)
    lp.row_upper_ = np.full(problem.n_rows, highspy.kHighsInf)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.num_col_ = problem.n_cols
    lp.a_matrix_.num_row_ = problem.n_rows
    lp.a_matrix_.start_ = csc.indptr.astype(np.int32)
    lp.a_matrix_.index_ = csc.indices.astype(np.int32)
    lp.a_matrix_.value_ = np.ones(csc.nnz)
    if integer:
        lp.integrality_ = [highspy.HighsVarType.kInteger] * problem.n_cols
    return lp


def dual_bound(problem: CoverageProblem, u: np.ndarray) -> float:
    """``L(u) = need.u + sum_j min(0, c_j - sum_{i in j} u_i)`` for ``u >= 0`` (valid bound).

    The same value as :func:`lpopt.solvers.lagrangian.lagrangian_bound`, by sparse algebra
    (no compiled kernel), so this module needs nothing from the Lagrangian method.
    """
    u = np.asarray(u, dtype=np.float64)
    col_u = problem.csc.T.astype(np.float64) @ u
    rc = np.asarray(problem.costs, dtype=np.float64) - col_u
    return float(problem.need.astype(np.float64) @ u + np.minimum(rc, 0.0).sum())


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
    iterations : dict
        HiGHS's iteration counts: ``simplex``, ``ipm``, ``pdlp``, ``crossover``.
    """

    status: str
    value: float | None
    x: np.ndarray | None
    u: np.ndarray | None
    bound: float | None
    seconds: float
    algorithm: str
    iterations: dict = field(default_factory=dict)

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
        bound = dual_bound(problem, u)
    value = float(info.objective_function_value) \
        if status == highspy.HighsModelStatus.kOptimal else None
    iterations = {"simplex": int(info.simplex_iteration_count),
                  "ipm": int(info.ipm_iteration_count),
                  "pdlp": int(info.pdlp_iteration_count),
                  "crossover": int(info.crossover_iteration_count)}
    return LpRelaxation(status=status.name, value=value, x=x, u=u, bound=bound,
                        seconds=seconds, algorithm=algorithm, iterations=iterations)
