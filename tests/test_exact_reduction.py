"""Exact methods, lp-round and the Lagrangian method solve the column-reduced problem; the
greedy columns keep the row-reduced one.

``place_on_coverage`` hands ``highs``, ``ilp``, ``lp-round`` and ``lagrangian`` the problem
after the column pass (:meth:`lpopt.placement.PreparedCover.column_reduction`: multicover
column dominance on top of the row reductions). The exact optimum must equal the optimum of
the row-reduced problem, every bound must stay at or below it, every placement must be
feasible for the original clauses (independent checker), installed markers included, and the
greedy columns must keep solving the row-reduced matrix.
"""

from __future__ import annotations

import numpy as np
import pytest

from lpopt.placement import coverage_for, place_on_coverage, prepare_cover, raw_problem
from lpopt.problem import check_feasible
from lpopt.scenario import load_scenario, with_sensors
from lpopt.solvers import Status, solve


@pytest.fixture(scope="module")
def cov(tmp_path_factory):
    scen = with_sensors(load_scenario("corridor"), False).replace(trajectories={"count": 24})
    return coverage_for(scen, cache_dir=tmp_path_factory.mktemp("cache"), show_progress=False)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_exact_methods_solve_the_column_reduced_problem(cov, n):
    prep = prepare_cover(cov, n)
    rows_only = prep.reduction.problem
    second = prep.column_reduction()
    assert second.problem.n_cols < rows_only.n_cols  # the column pass removes something here
    original = raw_problem(cov).with_cover(n)[0]
    ref = solve(rows_only, "highs")
    assert ref.status == Status.OPTIMAL
    for method in ("highs", "ilp"):
        out = place_on_coverage(cov, method=method, prepared=prep)
        pl = out.placement
        assert pl.status == Status.OPTIMAL and pl.objective == ref.objective
        assert (out.n_rows, out.n_cols) == (second.problem.n_rows, second.problem.n_cols)
        assert check_feasible(original, pl.selected).ok
        assert len(pl.selected) == ref.objective
        assert out.reduction["n_cols_before"] == original.n_cols
        assert out.reduction["n_cols_after"] == second.problem.n_cols
    for method in ("lp-round", "lagrangian"):
        out = place_on_coverage(cov, method=method, prepared=prep, seed=0)
        pl = out.placement
        assert (out.n_rows, out.n_cols) == (second.problem.n_rows, second.problem.n_cols)
        assert check_feasible(original, pl.selected).ok
        assert len(pl.selected) >= ref.objective
        assert pl.lower_bound is not None and pl.lower_bound <= ref.objective + 1e-6
    for method in ("greedy", "greedy-prune"):
        out = place_on_coverage(cov, method=method, prepared=prep)
        assert (out.n_rows, out.n_cols) == (rows_only.n_rows, rows_only.n_cols)
        assert check_feasible(original, out.placement.selected).ok


def test_column_reduction_with_installed_markers(cov):
    fixed = np.array([3, 40, 77])
    out = place_on_coverage(cov, method="highs", cover_n=2, fixed=fixed)
    original = raw_problem(cov).with_cover(2)[0]
    sel = out.placement.selected
    assert set(fixed.tolist()) <= set(sel.tolist()) and out.n_fixed == 3
    assert check_feasible(original, sel).ok
    # the markers added are the optimum of what the installed ones leave
    free = place_on_coverage(cov, method="highs", cover_n=2)
    assert len(sel) - 3 <= free.placement.objective
