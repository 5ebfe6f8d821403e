"""Budget mode on a scenario: K markers that do most good, and the Pareto curve.

:func:`place_budget` chooses at most K markers (besides any installed ones) that satisfy
the most clause weight (:func:`lpopt.solvers.budget.max_coverage`, exact with HiGHS or
greedy), where a clause weighs the sum of the weights of the distinct trajectories it
comes from (:attr:`lpopt.coverage.CoverageResult.clause_weight`). Every clause (merged
identical rows, no dominance reduction: a dominated clause still carries weight) keeps its
need min(n, |S|). :func:`pareto_curve` solves K = 0, 1, ..., K_max and reports, besides
the clause weight, the fraction of trajectories that stay within xi (a trajectory is within
xi iff every clause it emits is satisfied).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ._io import progress
from .checks import check_cover_n
from .coverage import CoverageResult
from .reduce import fix_columns
from .solvers.budget import BudgetPlacement, max_coverage, satisfied_rows

__all__ = ["BudgetOutcome", "place_budget", "pareto_curve", "PARETO_COLUMNS"]


@dataclass(frozen=True)
class BudgetOutcome:
    """A budget placement on a coverage result, in candidate indices.

    Attributes
    ----------
    placement : BudgetPlacement
        ``selected`` holds candidate indices, installed markers included; ``value`` and
        ``upper_bound`` include the weight the installed markers satisfy alone.
    cover_n : int
    n_fixed : int
        Installed markers (not counted in the budget).
    satisfied : (R,) bool
        Rows of the coverage problem the placement satisfies.
    within_xi : (T,) bool
        Trajectories all of whose clauses are satisfied.
    trajectory_weight : (T,) float64
    """

    placement: BudgetPlacement
    cover_n: int
    n_fixed: int
    satisfied: np.ndarray
    within_xi: np.ndarray
    trajectory_weight: np.ndarray

    @property
    def n_added(self) -> int:
        """Markers chosen by the solve (at most the budget)."""
        return self.placement.n_selected - self.n_fixed

    def summary(self) -> dict:
        """JSON keys of ``lpopt place --budget``."""
        p = self.placement
        n_t = int(self.within_xi.size)
        tw = float(self.trajectory_weight.sum())
        return {**p.to_dict(), "cover_n": self.cover_n, "n_fixed": self.n_fixed,
                "n_added": self.n_added,
                "weight_fraction": p.value / p.total_weight if p.total_weight else 1.0,
                "n_trajectories": n_t, "n_within_xi": int(self.within_xi.sum()),
                "fraction_within_xi": float(self.within_xi.mean()) if n_t else 1.0,
                "weighted_fraction_within_xi":
                    float(self.trajectory_weight[self.within_xi].sum() / tw) if tw else 1.0}


def place_budget(cov: CoverageResult, budget: int, *, cover_n: int = 1, method: str = "highs",
                 time_limit=None, seed=0, fixed=None) -> BudgetOutcome:
    """At most ``budget`` new markers maximising the satisfied clause weight.

    Parameters
    ----------
    cov : CoverageResult
    budget : int >= 0
        Markers to add (installed ``fixed`` markers come on top, at no cost).
    cover_n : int >= 1
        A clause is satisfied with min(n, |S|) markers.
    method : {"highs", "greedy"}
    time_limit, seed
        Passed to :func:`lpopt.solvers.budget.max_coverage`.
    fixed : array_like of int, optional
        Candidate indices of installed markers.
    """
    cover_n = check_cover_n(cover_n)
    prob, _ = cov.problem.with_cover(cover_n)
    w = cov.clause_weight
    fixed = np.zeros(0, np.int64) if fixed is None else np.unique(np.asarray(fixed, np.int64))
    t0 = time.perf_counter()
    if fixed.size:
        fx = fix_columns(prob, fixed)
        base = float(w.sum() - w[fx.rows].sum())  # rows the installed markers satisfy
        res = max_coverage(fx.problem, w[fx.rows], budget, method=method,
                           time_limit=time_limit, seed=seed)
        sel = fx.to_original(res.selected)
        res = BudgetPlacement(sel, res.value + base, float(w.sum()), res.upper_bound + base,
                              0.0, res.status, res.budget, res.method, 0.0, res.message,
                              res.info)
    else:
        res = max_coverage(prob, w, budget, method=method, time_limit=time_limit, seed=seed)
    sat = satisfied_rows(prob, res.selected)
    value = float(w[sat].sum())  # recounted on the full problem
    bound = max(res.upper_bound, value)
    gap = 0.0 if bound <= 0 else max(0.0, (bound - value) / bound)
    res = BudgetPlacement(res.selected, value, float(w.sum()), bound, gap, res.status,
                          int(budget), method, time.perf_counter() - t0, res.message, res.info)
    return BudgetOutcome(res, cover_n, int(fixed.size), sat, cov.trajectories_within(sat),
                         cov.trajectory_weight)


#: Columns of the Pareto CSV.
PARETO_COLUMNS = ("budget", "n_markers", "n_added", "method", "status", "covered_weight",
                  "total_weight", "weight_fraction", "upper_bound_fraction", "gap",
                  "n_trajectories", "n_within_xi", "fraction_within_xi",
                  "weighted_fraction_within_xi", "runtime_s")


def pareto_curve(cov: CoverageResult, k_max: int, *, cover_n: int = 1, method: str = "highs",
                 time_limit=None, seed=0, fixed=None, show_progress: bool = True) -> pd.DataFrame:
    """Budget placements for K = 0..k_max: markers against trajectories within xi.

    Returns
    -------
    pandas.DataFrame
        One row per K with the columns :data:`PARETO_COLUMNS` (``n_markers`` counts the
        installed markers too; ``upper_bound_fraction`` is the certified bound on the
        weight fraction; ``time_limit`` applies to each K).
    """
    rows = []
    for k in progress(range(int(k_max) + 1), desc="pareto", unit="K", enabled=show_progress):
        out = place_budget(cov, k, cover_n=cover_n, method=method, time_limit=time_limit,
                           seed=seed, fixed=fixed)
        s = out.summary()
        tot = s["total_weight"]
        rows.append({"budget": k, "n_markers": s["n_selected"], "n_added": s["n_added"],
                     "method": method, "status": s["status"], "covered_weight": s["objective"],
                     "total_weight": tot, "weight_fraction": s["weight_fraction"],
                     "upper_bound_fraction": s["upper_bound"] / tot if tot else 1.0,
                     "gap": s["gap"], "n_trajectories": s["n_trajectories"],
                     "n_within_xi": s["n_within_xi"],
                     "fraction_within_xi": s["fraction_within_xi"],
                     "weighted_fraction_within_xi": s["weighted_fraction_within_xi"],
                     "runtime_s": s["runtime_s"]})
    return pd.DataFrame(rows, columns=list(PARETO_COLUMNS))
