"""The ``lagrangian`` method: a valid bound, feasible placements, seeding, anytime behaviour."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from _helpers import brute_force, random_problem
from hypothesis import strategies as st

from lpopt.errors import InputError
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.solvers import METHODS, Status, solve
from lpopt.solvers.greedy import kernel_arrays
from lpopt.solvers.lagrangian import (
    LAGRANGIAN_OPTIONS,
    _greedy_lagrangian,
    _local_search,
    _weighting_search,
    _wls_can_add,
    _wls_flip,
    _wls_gain,
    _wls_init,
    lagrangian_bound,
)
from lpopt.solvers.lp import dual_bound

FAST = {"max_iterations": 400, "heuristic_iterations": 10}


@st.composite
def small_instances(draw):
    n_cols = draw(st.integers(1, 13))
    n_rows = draw(st.integers(1, 14))
    density = draw(st.sampled_from([0.2, 0.35, 0.5, 0.75]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    dense = (rng.random((n_rows, n_cols)) < density).astype(int)
    dense[np.arange(n_rows), rng.integers(0, n_cols, n_rows)] = 1
    kind = draw(st.sampled_from(["unit", "integer", "real"]))
    costs = {"unit": np.ones(n_cols), "integer": rng.integers(1, 20, n_cols).astype(float),
             "real": np.round(rng.uniform(0.1, 5.0, n_cols), 3)}[kind]
    cover = draw(st.integers(1, 3))
    p, _ = CoverageProblem(dense, None, costs).with_cover(cover)
    options = draw(st.sampled_from([None, FAST, {**FAST, "core": True, "core_per_row": 1},
                                    {**FAST, "local_search": False},
                                    {**FAST, "lp_init": False}, {**FAST, "lp_init": "pdlp"},
                                    {**FAST, "lp_init": "simplex"},
                                    {**FAST, "layers": True},
                                    {**FAST, "layers": True, "lp_init": False}]))
    return p, options


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(small_instances())
def test_bound_never_above_brute_force_optimum(case):
    p, options = case
    best = brute_force(p)
    r = solve(p, "lagrangian", seed=0, options=options)
    assert best is not None  # every row has a column and need <= row size
    assert r.status in (Status.OPTIMAL, Status.FEASIBLE), r.message
    assert check_feasible(p, r.selected).ok
    assert r.objective >= best - 1e-9
    assert r.lower_bound is not None and r.lower_bound <= best + 1e-9
    assert r.info["best_bound"] <= best + 1e-9
    if r.status is Status.OPTIMAL:
        assert r.objective == pytest.approx(best, rel=1e-9, abs=1e-9)


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6), st.integers(1, 3), st.sampled_from(["unit", "integer", "real"]))
def test_bound_never_above_highs_optimum(seed, cover, kind):
    p = random_problem(seed, n_rows=50, n_cols=35, density=0.12, cover=cover, kind=kind)
    exact = solve(p, "highs", seed=0)
    assert exact.status is Status.OPTIMAL
    r = solve(p, "lagrangian", seed=1, options=FAST)
    assert check_feasible(p, r.selected).ok
    assert r.lower_bound <= exact.objective + 1e-7
    assert r.objective >= exact.objective - 1e-7
    assert r.lower_bound <= r.objective + 1e-9


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.integers(0, 10**6), st.integers(1, 3))
def test_lagrangian_bound_is_below_the_lp_value_for_any_multipliers(seed, cover):
    p = random_problem(seed % 1000, n_rows=30, n_cols=20, density=0.2, cover=cover,
                       kind="real")
    rng = np.random.default_rng(seed)
    lp = scipy.optimize.linprog(p.costs, A_ub=-p.matrix.astype(float), b_ub=-p.need,
                                bounds=(0, 1), method="highs")
    for scale in (0.1, 1.0, 5.0):
        u = rng.exponential(scale, p.n_rows)
        assert lagrangian_bound(p, u) <= lp.fun + 1e-7


@pytest.mark.parametrize("kind", ["unit", "integer", "real"])
@pytest.mark.parametrize("cover", [1, 2, pytest.param(3, marks=pytest.mark.slow)])
def test_multicover_placements_are_feasible_and_bounded(kind, cover):
    # slow: cover 3 (the fast lane: covers 1 and 2 at every cost kind)
    p = random_problem(7 + cover, n_rows=120, n_cols=80, density=0.1, cover=cover, kind=kind)
    r = solve(p, "lagrangian", seed=3, options={"max_iterations": 3000})
    exact = solve(p, "highs", seed=0, time_limit=60)
    assert check_feasible(p, r.selected).ok
    assert r.objective == pytest.approx(p.costs[r.selected].sum())
    assert r.lower_bound <= r.objective + 1e-9
    if exact.status is Status.OPTIMAL:
        assert r.lower_bound <= exact.objective + 1e-7 <= r.objective + 2e-7
    assert r.gap == pytest.approx((r.objective - r.lower_bound) / r.objective)
    for key in ("iterations", "best_bound", "time_to_best_s", "core_size", "stopped_by"):
        assert key in r.info


def test_integer_costs_round_the_bound_up():
    p = random_problem(3, n_rows=80, n_cols=60, density=0.1, kind="integer")
    r = solve(p, "lagrangian", seed=0, options={"max_iterations": 2000})
    assert r.lower_bound == np.ceil(r.info["best_bound"] - 1e-6)


@pytest.mark.parametrize("options", [{"max_iterations": 1500},
                                     {"max_iterations": 1500, "core": True}])
def test_same_seed_same_answer(options):
    p = random_problem(11, n_rows=150, n_cols=400, density=0.03, cover=2, kind="unit")
    a = solve(p, "lagrangian", seed=5, options=options)
    b = solve(p, "lagrangian", seed=5, options=options)
    assert np.array_equal(a.selected, b.selected) and a.lower_bound == b.lower_bound
    assert a.info["iterations"] == b.info["iterations"]
    assert a.info["greedy_runs"] == b.info["greedy_runs"]
    c = solve(p, "lagrangian", seed=np.random.default_rng(1), options=options)
    assert check_feasible(p, c.selected).ok


def test_time_limit_returns_a_feasible_placement_and_a_valid_bound():
    # Unit costs, need 2, a large LP gap: the bound cannot close it within the time.
    p = random_problem(5, n_rows=400, n_cols=1500, density=0.01, cover=2, kind="unit")
    r = solve(p, "lagrangian", time_limit=0.3, seed=0)
    assert r.status in (Status.LIMIT_REACHED, Status.OPTIMAL)
    assert check_feasible(p, r.selected).ok
    assert r.lower_bound is not None and r.lower_bound <= r.objective
    lp = scipy.optimize.linprog(p.costs, A_ub=-p.matrix.astype(float), b_ub=-p.need,
                                bounds=(0, 1), method="highs")
    assert r.info["best_bound"] <= lp.fun + 1e-6
    if r.status is Status.LIMIT_REACHED:
        assert r.info["stopped_by"] == "time" and "time limit" in r.message


def test_a_tiny_time_limit_still_gives_the_greedy_placement():
    p = random_problem(6, n_rows=300, n_cols=3000, density=0.02, kind="integer")
    r = solve(p, "lagrangian", time_limit=1e-4, seed=0)
    assert r.selected is not None and check_feasible(p, r.selected).ok
    assert r.status in (Status.LIMIT_REACHED, Status.OPTIMAL)


def test_iteration_limit_without_proof_is_feasible_status():
    p = random_problem(8, n_rows=200, n_cols=300, density=0.03, cover=2, kind="unit")
    r = solve(p, "lagrangian", seed=0, options={"max_iterations": 50})
    assert r.info["iterations"] <= 50 + 20
    if r.status is not Status.OPTIMAL:
        assert r.status is Status.FEASIBLE and r.info["stopped_by"] in ("iterations", "stall")
    assert check_feasible(p, r.selected).ok


def test_proof_gives_optimal_when_the_lp_is_integral():
    # Disjoint rows, one cheap column each: L(u) reaches the optimum.
    dense = np.kron(np.eye(6, dtype=int), np.ones((1, 3), dtype=int))
    costs = np.tile([3.0, 1.0, 2.0], 6)
    r = solve(CoverageProblem(dense, None, costs), "lagrangian", seed=0)
    assert r.status is Status.OPTIMAL and r.objective == 6 and r.lower_bound == 6
    assert r.gap == 0


def test_mip_rel_gap_stops_early_with_a_certified_gap():
    p = random_problem(9, n_rows=150, n_cols=200, density=0.04, kind="integer")
    r = solve(p, "lagrangian", seed=0, options={"mip_rel_gap": 0.5, "max_iterations": 5000})
    assert r.gap <= 0.5 and r.status in (Status.FEASIBLE, Status.OPTIMAL)
    assert check_feasible(p, r.selected).ok


def test_core_on_a_wide_instance_keeps_the_bound_valid():
    p = random_problem(12, n_rows=40, n_cols=2000, density=0.02, kind="integer")
    r = solve(p, "lagrangian", seed=0, options={"max_iterations": 3000})
    assert r.info["core_size"] < p.n_cols  # 'auto' picked a core (n_cols > 10 n_rows)
    exact = solve(p, "highs", seed=0, time_limit=60)
    assert check_feasible(p, r.selected).ok
    assert r.lower_bound <= exact.objective + 1e-7 <= r.objective + 2e-7


def test_empty_and_infeasible_problems_behave_like_every_method():
    for shape in [(0, 0), (0, 5), (4, 0)]:
        p = CoverageProblem(sp.csr_matrix(shape), need=np.zeros(shape[0], dtype=int))
        r = solve(p, "lagrangian")
        assert r.status is Status.OPTIMAL and r.selected.size == 0 and r.objective == 0
    r = solve(CoverageProblem(np.array([[1, 1, 0], [0, 0, 0]])), "lagrangian")
    assert r.status is Status.INFEASIBLE and "row 1" in r.message and r.selected is None
    r = solve(CoverageProblem(np.array([[1, 1, 0], [0, 1, 1]]), need=[1, 3]), "lagrangian")
    assert r.status is Status.INFEASIBLE and "needs 3" in r.message


@pytest.mark.parametrize("options, match", [
    ({"max_iterations": 0}, r"options\['max_iterations'\].*got 0"),
    ({"max_iterations": 2.5}, r"options\['max_iterations'\]"),
    ({"mip_rel_gap": 1.0}, r"options\['mip_rel_gap'\].*got 1.0"),
    ({"step_factor": 0}, r"options\['step_factor'\]"),
    ({"fix_fraction": 1.5}, r"options\['fix_fraction'\]"),
    ({"refine_fraction": 1.0}, r"options\['refine_fraction'\]"),
    ({"heuristic_iterations": -1}, r"options\['heuristic_iterations'\]"),
    ({"core": "yes"}, r"options\['core'\].*'yes'"),
    ({"core_per_row": 0}, r"options\['core_per_row'\]"),
    ({"local_search": 1}, r"options\['local_search'\]"),
    ({"max_stall_restarts": -1}, r"options\['max_stall_restarts'\]"),
    ({"layers": "yes"}, r"options\['layers'\].*'yes'"),
    ({"layers_share": 0}, r"options\['layers_share'\]"),
    ({"layers_share": 1.0}, r"options\['layers_share'\]"),
    ({"bogus": 1}, "has no option 'bogus'"),
])
def test_bad_options_name_the_option_and_value(options, match):
    with pytest.raises(InputError, match=match):
        solve(random_problem(1), "lagrangian", options=options)


def test_registered_with_documented_options():
    m = METHODS["lagrangian"]
    assert not m.exact and dict(m.options) == LAGRANGIAN_OPTIONS
    assert all(isinstance(v, str) and v for v in LAGRANGIAN_OPTIONS.values())


def test_lagrangian_bound_rejects_bad_multipliers():
    p = random_problem(2)
    with pytest.raises(InputError, match="u: must be"):
        lagrangian_bound(p, -np.ones(p.n_rows))
    with pytest.raises(InputError, match="u: must be"):
        lagrangian_bound(p, np.ones(p.n_rows + 1))


# ---------------------------------------------------------------- kernels

def test_local_search_does_a_two_for_one_swap():
    # Columns 0 and 1 cover rows {0, 1} and {2, 3}; column 2 covers all four at cost 1.5.
    dense = np.array([[1, 0, 1], [1, 0, 1], [0, 1, 1], [0, 1, 1]])
    p = CoverageProblem(dense, None, [1.0, 1.0, 1.5])
    rp, rc, cp_, cr, need, costs = kernel_arrays(p)
    sel = np.array([True, True, False])
    saved = _local_search(rp, rc, cp_, cr, need, costs, sel, np.arange(3), 10)
    assert sel.tolist() == [False, False, True] and saved == pytest.approx(0.5)


@pytest.mark.parametrize("seed", range(8))
def test_local_search_keeps_feasibility_and_never_costs_more(seed):
    p = random_problem(seed, n_rows=80, n_cols=60, density=0.08, cover=1 + seed % 3,
                       kind=["unit", "integer", "real"][seed % 3])
    rp, rc, cp_, cr, need, costs = kernel_arrays(p)
    rng = np.random.default_rng(seed)
    sel = rng.random(p.n_cols) < 0.6
    if not check_feasible(p, np.flatnonzero(sel)).ok:
        sel[:] = True
    before = costs[sel].sum()
    saved = _local_search(rp, rc, cp_, cr, need, costs, sel, rng.permutation(p.n_cols), 20)
    assert check_feasible(p, np.flatnonzero(sel)).ok
    assert costs[sel].sum() == pytest.approx(before - saved) and saved >= 0
    # no selected column is redundant afterwards
    for j in np.flatnonzero(sel):
        assert not check_feasible(p, np.setdiff1d(np.flatnonzero(sel), [j])).ok


@pytest.mark.parametrize("seed", range(6))
def test_greedy_on_lagrangian_costs_covers_the_residual_needs(seed):
    p = random_problem(seed + 30, n_rows=70, n_cols=50, density=0.1, cover=1 + seed % 3)
    rp, rc, cp_, cr, need, costs = kernel_arrays(p)
    u = np.random.default_rng(seed).exponential(2.0, p.n_rows)
    sel = np.zeros(p.n_cols, dtype=np.bool_)
    picks, n_open = _greedy_lagrangian(rp, rc, cp_, cr, need, costs,
                                       np.ones(p.n_cols, np.bool_), u, sel)
    assert n_open == 0 and check_feasible(p, picks).ok
    assert sorted(picks.tolist()) == np.flatnonzero(sel).tolist()


@pytest.mark.parametrize("seed", range(6))
def test_weighting_search_keeps_its_scores_and_finds_only_cheaper_feasible_placements(seed):
    kind = ["unit", "integer", "real"][seed % 3]
    p = random_problem(seed + 90, n_rows=100, n_cols=70, density=0.08, cover=1 + seed % 3,
                       kind=kind)
    rp, rc, cp_, cr, need, costs = kernel_arrays(p)
    start = np.ones(p.n_cols, np.bool_)
    state = _wls_init(rp, rc, cp_, cr, need, costs, start)
    dense = p.matrix.toarray().astype(np.int64)
    target = float(costs.sum())
    for chunk in range(4):
        out = np.zeros(p.n_cols, np.bool_)
        found = _weighting_search(rp, rc, cp_, cr, need, costs, *state, target, 500,
                                  seed * 10 + chunk, out)
        sel, cover, w, score, slot = state[:5]
        # the incremental scores equal their definition: stored for the selected columns,
        # summed on demand (_wls_gain) for the others
        assert np.array_equal(cover, dense @ sel.astype(np.int64))
        crit = (cover <= need) * w
        short = (cover < need) * w
        assert np.allclose(score[sel], -(dense * crit[:, None]).sum(0)[sel])
        gain = np.array([_wls_gain(cp_, cr, need, cover, w, k) for k in range(p.n_cols)])
        assert np.allclose(gain[~sel], (dense * short[:, None]).sum(0)[~sel])
        # every row lists exactly its selected columns
        for i in range(p.n_rows):
            listed = slot[rp[i]:rp[i] + cover[i]]
            assert sorted(listed.tolist()) == np.flatnonzero(sel & (dense[i] > 0)).tolist()
        assert state[10][0] == int(np.sum(cover < need)) and state[10][1] == int(sel.sum())
        unc = state[6][:state[10][0]]
        assert sorted(unc.tolist()) == np.flatnonzero(cover < need).tolist()
        if np.isfinite(found):
            assert found < target and check_feasible(p, np.flatnonzero(out)).ok
            assert costs[out].sum() == pytest.approx(found)
            target = found


@pytest.mark.parametrize("cover", [1, 2, 3])
@pytest.mark.parametrize("seed", [0] + [pytest.param(s, marks=pytest.mark.slow)
                                        for s in (1, 2, 3)])
def test_unit_cost_weighting_search_reaches_the_optimum(seed, cover):
    # slow: seeds 1 to 3 (the fast lane: seed 0 at every cover factor)
    # Unit costs (lpopt's landmarks): LP roundings and the CFT phases alone miss the
    # optimum on most of these at 300 iterations (21 of 36 with weighting_ratio=0, seeds
    # 0-11); the weighting search's steps, due even when max_iterations ends the run,
    # close them all.
    p = random_problem(200 + seed, n_rows=150, n_cols=120, density=0.05, cover=cover,
                       kind="unit")
    exact = solve(p, "highs", seed=0, time_limit=60)
    assert exact.status is Status.OPTIMAL
    r = solve(p, "lagrangian", seed=0, options={"max_iterations": 300})
    assert check_feasible(p, r.selected).ok
    assert r.objective == exact.objective
    assert r.lower_bound <= exact.objective
    again = solve(p, "lagrangian", seed=0, options={"max_iterations": 300})
    assert np.array_equal(again.selected, r.selected)
    assert again.info["weighting_steps"] == r.info["weighting_steps"]


def test_configuration_checking_waits_for_a_neighbour_to_flip():
    # Columns 0 and 1 share row 0; column 2 shares no row with column 0.
    p = CoverageProblem(np.array([[1, 1, 0], [1, 0, 0], [0, 0, 1]]))
    rp, rc, cp_, cr, need, costs = kernel_arrays(p)
    state = _wls_init(rp, rc, cp_, cr, need, costs, np.ones(3, np.bool_))
    (sel, cover, w, score, slot, _, unc, upos, slist, spos, ints, _, row_flip,
     left_at) = state
    assert all(_wls_can_add(cp_, cr, row_flip, left_at, k) for k in range(3))

    def flip(j, add):
        _wls_flip(rp, cp_, cr, need, j, add, sel, cover, w, score, slot, unc, upos, slist,
                  spos, ints, row_flip, left_at)

    flip(0, False)
    assert not _wls_can_add(cp_, cr, row_flip, left_at, 0)   # it just left
    flip(2, False)
    flip(2, True)
    assert not _wls_can_add(cp_, cr, row_flip, left_at, 0)   # no neighbour of 0 flipped
    flip(1, False)
    assert _wls_can_add(cp_, cr, row_flip, left_at, 0)       # column 1 shares row 0
    assert sorted(unc[:ints[0]].tolist()) == [0, 1] and cover.tolist() == [0, 0, 1]


# ---------------------------------------------------------------- LP-dual start

def interval_problem(n_cols=40, width=6, cover=1):
    """Unit-cost rows that are all windows of ``width`` consecutive columns (tie-heavy)."""
    rows = [list(range(s, s + width)) for s in range(n_cols - width + 1)]
    dense = np.zeros((len(rows), n_cols), dtype=int)
    for i, r in enumerate(rows):
        dense[i, r] = 1
    return CoverageProblem(dense).with_cover(cover)[0]


@pytest.mark.parametrize("cover", [1, 2, 3])
def test_lp_start_gives_the_lp_bound_on_a_tie_heavy_instance(cover):
    p = interval_problem(cover=cover)
    lp = scipy.optimize.linprog(p.costs, A_ub=-p.matrix.astype(float), b_ub=-p.need,
                                bounds=(0, 1), method="highs")
    r = solve(p, "lagrangian", seed=0, options={"max_iterations": 50})
    assert r.info["lp_init_bound"] == pytest.approx(lp.fun, abs=1e-5)
    assert r.info["lp_init_bound"] <= lp.fun + 1e-7
    assert r.lower_bound == np.ceil(lp.fun - 1e-6)
    exact = solve(p, "highs", seed=0)
    assert r.lower_bound <= exact.objective
    assert check_feasible(p, r.selected).ok


@pytest.mark.parametrize("seed", range(5))
def test_lp_dual_bound_equals_the_kernel_value(seed):
    p = random_problem(seed, cover=2, kind="real")
    u = np.random.default_rng(seed).exponential(0.5, p.n_rows)
    assert dual_bound(p, u) == pytest.approx(lagrangian_bound(p, u), rel=1e-12, abs=1e-9)


def test_lp_init_option_is_checked():
    with pytest.raises(InputError, match="lp_init"):
        solve(random_problem(0), "lagrangian", options={"lp_init": "barrier"})
    with pytest.raises(InputError, match="lp_share"):
        solve(random_problem(0), "lagrangian", options={"lp_share": 1.5})


# ----------------------------------------------------------------------------- layers

@pytest.mark.parametrize("kind", ["unit", "integer", "real"])
@pytest.mark.parametrize("cover", [2, 3])
@pytest.mark.parametrize("seed", range(3))
def test_layers_give_a_feasible_multicover_and_a_valid_bound(seed, cover, kind):
    p = random_problem(20 + seed, n_rows=70, n_cols=45, density=0.15, cover=cover, kind=kind)
    exact = solve(p, "highs", seed=0, time_limit=60)
    assert exact.status is Status.OPTIMAL
    r = solve(p, "lagrangian", seed=seed, options={**FAST, "layers": True})
    assert check_feasible(p, r.selected).ok
    assert r.lower_bound <= exact.objective + 1e-7 <= r.objective + 2e-7
    lay = r.info["layers"]
    # one layer per unit of the largest need, each a cover of what was still short
    assert len(lay["built"]) == len(lay["layers"]) == int(p.need.max())
    assert lay["union"] == pytest.approx(sum(lay["built"]))
    # pruning, re-layering and the local search only ever lower the cost
    assert lay["cost"] <= lay["union"] + 1e-9
    assert sum(lay["layers"]) <= lay["union"] + 1e-9
    assert r.objective <= lay["cost"] + 1e-9


@pytest.mark.parametrize("cover", [2, 3])
def test_the_first_layers_dual_bounds_the_multicover_by_b_times_the_cover_lp(cover):
    # every row needs `cover` (windows of 6 columns): L_b(u_1) >= b * LP_1, and <= LP_b
    p = interval_problem(n_cols=40, width=6, cover=cover)
    assert np.all(p.need == cover)
    a = -p.matrix.astype(float)
    lp1 = scipy.optimize.linprog(p.costs, A_ub=a, b_ub=-np.ones(p.n_rows), bounds=(0, 1),
                                 method="highs").fun
    lpb = scipy.optimize.linprog(p.costs, A_ub=a, b_ub=-p.need, bounds=(0, 1),
                                 method="highs").fun
    r = solve(p, "lagrangian", seed=0, options={**FAST, "layers": True})
    assert cover * lp1 - 1e-6 <= r.info["lp_init_bound"] <= lpb + 1e-7
    assert r.info["best_bound"] >= cover * lp1 - 1e-6
    assert check_feasible(p, r.selected).ok


def test_layers_under_a_time_limit_are_feasible_and_bounded():
    p = random_problem(5, n_rows=150, n_cols=100, density=0.06, cover=3, kind="unit")
    r = solve(p, "lagrangian", seed=0, time_limit=2.0, options={"layers": True})
    assert check_feasible(p, r.selected).ok
    assert len(r.info["layers"]["built"]) == 3
    exact = solve(p, "highs", seed=0, time_limit=30)
    assert exact.status is Status.OPTIMAL
    assert r.lower_bound <= exact.objective + 1e-7 <= r.objective + 2e-7


def test_layers_only_for_multicover_and_by_default_only_for_large_problems():
    one = random_problem(2, cover=1)
    r = solve(one, "lagrangian", seed=0, options={**FAST, "layers": True})
    assert "layers" not in r.info          # nothing to layer with need 1
    small = random_problem(2, cover=3)
    r = solve(small, "lagrangian", seed=0, time_limit=2.0)
    assert "layers" not in r.info          # 'auto': below 2e5 nonzeros
    r = solve(small, "lagrangian", seed=0, time_limit=2.0, options={"layers": False})
    assert "layers" not in r.info


_WARM_UP_CHECK = r"""
import importlib, json, sys
from lpopt.problem import check_feasible
from lpopt.solvers import solve

sys.path.insert(0, sys.argv[1])
from _helpers import random_problem  # noqa: E402

lag = importlib.import_module("lpopt.solvers.lagrangian")
mods = [lag, importlib.import_module("lpopt.solvers.greedy")]


def signatures():
    return {f"{m.__name__}.{k}": sorted(map(str, v.signatures)) for m in mods
            for k, v in vars(m).items() if hasattr(v, "signatures") and hasattr(v, "py_func")}


lag.warm_up()  # its first kernel call makes every lazy kernel numba's
before = signatures()
for p in (random_problem(7, 3000, 2500, 0.004, cover=2, kind="unit"),
          random_problem(8, 200, 4000, 0.03, cover=2, kind="integer")):
    assert p.nnz >= lag._WARM_NNZ, p.nnz
    r = solve(p, "lagrangian", seed=0, time_limit=1.5, options={"layers": True})
    assert check_feasible(p, r.selected).ok and "layers" in r.info
print(json.dumps({"before": before, "after": signatures()}))
"""


def test_the_warm_up_compiles_every_kernel_a_time_limited_run_calls():
    # in a fresh interpreter, so that no other test has compiled a kernel already
    r = subprocess.run([sys.executable, "-c", _WARM_UP_CHECK, str(Path(__file__).parent)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    before, after = out["before"], out["after"]
    compiled = [k for k, v in before.items() if v]
    # the kernels of layers, the subgradient, the greedy, local and weighting search, core
    for name in ("_fixed_cover", "_subgradient_steps", "_greedy_lagrangian",
                 "_local_search", "_weighting_search", "_row_best"):
        assert f"lpopt.solvers.lagrangian.{name}" in compiled, name
    new = {k: sorted(set(v) - set(before.get(k, []))) for k, v in after.items()}
    assert not {k: v for k, v in new.items() if v}
