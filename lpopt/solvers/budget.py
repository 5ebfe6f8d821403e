"""Budget mode: at most K columns that satisfy the most row weight (maximum coverage).

Where :func:`lpopt.solvers.solve` finds the fewest columns that satisfy every row, this
module answers "where do my K markers do most good": choose at most ``budget`` columns
maximising the total weight ``w . y`` of the satisfied rows, a row ``i`` being satisfied when
at least ``need_i`` of its columns are chosen (the same rows and needs as the cover problem;
Chama's and spopt's maximum-coverage model with multicover needs).

Two methods, with the statuses of the cover solvers (:class:`~lpopt.solvers.Status`):

- ``highs``: the exact MIP ``max w.y  s.t.  A_i a >= need_i y_i,  sum a <= K,  a, y
  binary`` in highspy, warm-started from greedy; OPTIMAL with its bound, LIMIT_REACHED with
  the best placement and the smaller of HiGHS's upper bound and greedy's (below) when the
  time limit strikes;
- ``greedy``: K rounds of the column with the largest gain ``sum w_i / need_i`` over its
  still-unsatisfied rows (ties: lowest index). With every need 1 this is the classic
  (1 - 1/e)-approximation of maximum coverage (Nemhauser, Wolsey and Fisher 1978), so
  ``min(total, value / (1 - 1/e))`` is a certified upper bound; with larger needs the bound is
  the total weight. OPTIMAL when it satisfies every satisfiable row, FEASIBLE otherwise.

The gap of a maximisation is ``(upper_bound - value) / upper_bound``.

>>> from lpopt.problem import CoverageProblem
>>> p = CoverageProblem([[1, 0, 0], [0, 1, 0], [0, 1, 1]])
>>> r = max_coverage(p, [1.0, 1.0, 1.0], 1, method="highs")
>>> r.selected.tolist(), r.value, r.status.value
([1], 2.0, 'OPTIMAL')
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import _lazy
from ..errors import InputError
from ..problem import CoverageProblem
from .highs import new_highs, set_mip_limits
from .result import Status

highspy = _lazy.module("highspy")  # imported on first use, as in lpopt.solvers.highs

__all__ = ["BudgetPlacement", "max_coverage", "satisfied_rows", "BUDGET_METHODS"]

#: Methods of :func:`max_coverage`.
BUDGET_METHODS = ("highs", "greedy")

_E_RATIO = 1.0 - 1.0 / math.e


@dataclass(frozen=True, eq=False)
class BudgetPlacement:
    """What :func:`max_coverage` returns.

    Attributes
    ----------
    selected : ndarray of int, shape (k,), k <= budget
        Sorted chosen columns (never None: choosing nothing is always feasible).
    value : float
        Weight of the rows ``selected`` satisfies.
    total_weight : float
        Weight of every row (the value if every row were satisfied).
    upper_bound : float
        A proven upper bound on the best value with ``budget`` columns.
    gap : float
        ``(upper_bound - value) / upper_bound`` (0 when the bound is 0).
    status : Status
        OPTIMAL (value = bound), FEASIBLE (greedy without proof), LIMIT_REACHED (HiGHS's
        time limit; best placement found and its bound).
    budget : int
    method : str
    runtime_s : float
    message : str
    info : dict
    """

    selected: np.ndarray
    value: float
    total_weight: float
    upper_bound: float
    gap: float
    status: Status
    budget: int
    method: str = ""
    runtime_s: float = 0.0
    message: str = ""
    info: dict = field(default_factory=dict)

    @property
    def n_selected(self) -> int:
        return int(self.selected.size)

    def to_dict(self) -> dict:
        return {"method": self.method, "status": self.status.value, "budget": self.budget,
                "objective": self.value, "total_weight": self.total_weight,
                "upper_bound": self.upper_bound, "gap": self.gap,
                "n_selected": self.n_selected, "selected": [int(i) for i in self.selected],
                "runtime_s": self.runtime_s, "message": self.message}


def satisfied_rows(problem: CoverageProblem, selected) -> np.ndarray:
    """Rows covered at least ``need`` times by ``selected`` (R,) bool (plain counting)."""
    chosen = np.zeros(problem.n_cols, dtype=np.int64)
    chosen[np.asarray(selected, dtype=np.int64)] = 1
    indptr = problem.matrix.indptr
    row_of = np.repeat(np.arange(problem.n_rows), np.diff(indptr))
    cover = np.bincount(row_of, weights=chosen[problem.matrix.indices],
                        minlength=problem.n_rows)
    return cover >= problem.need


def _gap(value: float, bound: float) -> float:
    return 0.0 if bound <= 0 else max(0.0, (bound - value) / bound)


def _check(problem, weights, budget, method) -> np.ndarray:
    if not isinstance(problem, CoverageProblem):
        raise InputError(f"problem: must be a CoverageProblem, got {type(problem).__name__}")
    if method not in BUDGET_METHODS:
        raise InputError(f"--method: the budget mode supports {', '.join(BUDGET_METHODS)}; "
                         f"got {method!r}")
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 0:
        raise InputError(f"--budget: must be an integer >= 0, got {budget!r}")
    w = np.asarray(weights, dtype=float).reshape(-1)
    if w.shape != (problem.n_rows,):
        raise InputError(f"weights: must have shape ({problem.n_rows},), got {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise InputError("weights: must be finite and >= 0")
    return w


def _satisfiable(problem: CoverageProblem, weights: np.ndarray) -> np.ndarray:
    """Rows that count: positive weight, need >= 1 and no more than their columns."""
    return (weights > 0) & (problem.need >= 1) & (problem.need <= problem.row_sizes)


def _greedy(problem: CoverageProblem, w: np.ndarray, budget: int) -> np.ndarray:
    """Greedy column picks (in pick order); see the module docstring."""
    csc, csr = problem.csc, problem.matrix
    need = problem.need.astype(np.int64)
    resid = need.copy()
    active = _satisfiable(problem, w)
    per_unit = np.where(active, w / np.maximum(need, 1), 0.0)
    col_of_entry = np.repeat(np.arange(problem.n_cols), np.diff(csc.indptr))
    gain = np.bincount(col_of_entry, weights=per_unit[csc.indices], minlength=problem.n_cols)
    chosen = np.zeros(problem.n_cols, bool)
    picks = []
    for _ in range(int(budget)):
        g = np.where(chosen, -1.0, gain)
        j = int(np.argmax(g)) if g.size else -1
        if j < 0 or g[j] <= 0:
            break
        chosen[j] = True
        picks.append(j)
        rows = csc.indices[csc.indptr[j]:csc.indptr[j + 1]]
        rows = rows[active[rows] & (resid[rows] > 0)]
        resid[rows] -= 1
        done = rows[resid[rows] == 0]
        # a satisfied row no longer adds gain to any of its columns
        for i in done:
            cols = csr.indices[csr.indptr[i]:csr.indptr[i + 1]]
            gain[cols] -= per_unit[i]
    return np.asarray(picks, dtype=np.int64)


def max_coverage(problem: CoverageProblem, weights, budget: int, *, method: str = "highs",
                 time_limit: float | None = None, seed=0,
                 mip_rel_gap: float = 0.0) -> BudgetPlacement:
    """At most ``budget`` columns maximising the weight of the satisfied rows.

    Parameters
    ----------
    problem : CoverageProblem
        Rows with their needs (costs are ignored: every column counts one).
    weights : array_like, shape (n_rows,)
        Weight of every row, >= 0.
    budget : int
        Most columns to choose (>= 0).
    method : {"highs", "greedy"}
    time_limit : float, optional
        Seconds HiGHS may run (greedy ignores it).
    seed : int, Generator or None
        HiGHS's ``random_seed``.
    mip_rel_gap : float
        Relative gap at which HiGHS stops (0: prove optimality).

    Returns
    -------
    BudgetPlacement

    Raises
    ------
    InputError
        Unknown method, negative budget, weights of the wrong shape or sign.
    """
    t0 = time.perf_counter()
    w = _check(problem, weights, budget, method)
    budget = int(budget)
    total = float(w.sum())
    active = _satisfiable(problem, w)
    reachable = float(w[active].sum())
    picks = _greedy(problem, w, budget)
    g_sel = np.sort(picks)
    g_val = float(w[satisfied_rows(problem, g_sel)].sum())
    if method == "greedy" or g_val >= reachable - 1e-9 * max(1.0, reachable):
        unit = bool(np.all(problem.need[active] == 1))
        bound = min(reachable, g_val / _E_RATIO) if unit else reachable
        if g_val >= reachable - 1e-9 * max(1.0, reachable):
            bound, status, msg = g_val, Status.OPTIMAL, "every satisfiable row is satisfied"
        else:
            status = Status.FEASIBLE
            msg = ("bound: greedy value / (1 - 1/e)" if unit else
                   "bound: total weight (needs above 1)")
        return BudgetPlacement(g_sel, g_val, total, float(bound), _gap(g_val, bound), status,
                               budget, method, time.perf_counter() - t0, msg,
                               {"greedy_value": g_val})
    return _highs_budget(problem, w, budget, active, g_sel, g_val, total, reachable,
                         time_limit=time_limit, seed=seed, mip_rel_gap=mip_rel_gap, t0=t0)


def _highs_budget(problem, w, budget, active, g_sel, g_val, total, reachable, *, time_limit,
                  seed, mip_rel_gap, t0) -> BudgetPlacement:
    """The exact MIP on the rows that count (module docstring)."""
    rows = np.flatnonzero(active)
    sub = problem.matrix[rows].tocsc()
    n_a, n_y = problem.n_cols, rows.size
    need = problem.need[rows].astype(np.float64)
    # columns a_0..a_{C-1}, then y_0..y_{R'-1}; rows 0..R'-1: A_i a - need_i y_i >= 0,
    # row R': sum a <= K. Column j of a holds its clause rows, then the budget row; y_i
    # holds -need_i in row i.
    a_ptr = sub.indptr.astype(np.int64)
    a_len = np.diff(a_ptr)
    start = np.zeros(n_a + n_y + 1, np.int64)
    start[1:n_a + 1] = np.cumsum(a_len + 1)
    start[n_a + 1:] = start[n_a] + np.arange(1, n_y + 1)
    index = np.empty(int(start[-1]), np.int64)
    value = np.ones(int(start[-1]))
    offs = np.arange(a_ptr[-1]) - np.repeat(a_ptr[:-1], a_len)
    index[np.repeat(start[:n_a], a_len) + offs] = sub.indices
    index[start[1:n_a + 1] - 1] = n_y
    index[start[n_a]:] = np.arange(n_y)
    value[start[n_a]:] = -need

    lp = highspy.HighsLp()
    lp.num_col_ = n_a + n_y
    lp.num_row_ = n_y + 1
    lp.col_cost_ = np.concatenate([np.zeros(n_a), -w[rows]])
    lp.col_lower_ = np.zeros(n_a + n_y)
    lp.col_upper_ = np.ones(n_a + n_y)
    lp.row_lower_ = np.concatenate([np.zeros(n_y), [-highspy.kHighsInf]])
    lp.row_upper_ = np.concatenate([np.full(n_y, highspy.kHighsInf), [float(budget)]])
    lp.sense_ = highspy.ObjSense.kMinimize
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.num_col_ = n_a + n_y
    lp.a_matrix_.num_row_ = n_y + 1
    lp.a_matrix_.start_ = start.astype(np.int32)
    lp.a_matrix_.index_ = index.astype(np.int32)
    lp.a_matrix_.value_ = value
    lp.integrality_ = [highspy.HighsVarType.kInteger] * (n_a + n_y)
    h = new_highs()
    integral = bool(np.all(w[rows] == np.round(w[rows])))
    set_mip_limits(h, time_limit=time_limit, seed=seed, mip_rel_gap=mip_rel_gap,
                   integral=integral)
    h.passModel(lp)
    sol = highspy.HighsSolution()
    x = np.zeros(n_a + n_y)
    x[g_sel] = 1.0
    x[n_a:] = satisfied_rows(problem, g_sel)[rows]
    sol.col_value = x.tolist()
    sol.value_valid = True
    h.setSolution(sol)
    h.run()
    status = h.getModelStatus()
    hinfo = h.getInfo()
    info = {"highs_status": status.name, "mip_node_count": int(hinfo.mip_node_count),
            "greedy_value": g_val}
    bound = -float(hinfo.mip_dual_bound)
    if not math.isfinite(bound):
        bound = reachable
    if integral:
        bound = math.floor(bound + 1e-6)
    bound = min(bound, reachable)
    if np.all(problem.need[rows] == 1):  # greedy's certificate holds too: keep the smaller
        bound = min(bound, g_val / _E_RATIO)
    sel, val = g_sel, g_val
    if int(hinfo.primal_solution_status) == int(highspy.SolutionStatus.kSolutionStatusFeasible):
        xa = np.asarray(h.getSolution().col_value)[:n_a] > 0.5
        cand = np.flatnonzero(xa)
        if cand.size <= budget:  # re-counted independently of HiGHS's y
            cval = float(w[satisfied_rows(problem, cand)].sum())
            if cval > val + 1e-9:
                sel, val = cand, cval
    bound = max(bound, val)
    if status == highspy.HighsModelStatus.kOptimal or val >= bound - 1e-9 * max(1.0, bound):
        st = Status.OPTIMAL if val >= bound - 1e-9 * max(1.0, bound) else Status.FEASIBLE
        msg = "" if st is Status.OPTIMAL else "HiGHS stopped at its gap tolerance"
    elif status in (highspy.HighsModelStatus.kTimeLimit, highspy.HighsModelStatus.kInterrupt,
                    highspy.HighsModelStatus.kIterationLimit,
                    highspy.HighsModelStatus.kSolutionLimit):
        st, msg = Status.LIMIT_REACHED, "time limit reached; best placement found so far"
    else:
        st, msg = Status.FEASIBLE, f"HiGHS ended with model status {status.name}"
    return BudgetPlacement(np.sort(sel), val, total, float(bound), _gap(val, bound), st,
                           budget, "highs", time.perf_counter() - t0, msg, info)
