"""One suite run on every registered solver (sklearn test_common style), then per-method checks."""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest
import scipy.optimize
import scipy.sparse as sp
from _helpers import random_problem

import lpopt.solvers as solvers
from lpopt.errors import InputError
from lpopt.orlib import read_orlib
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.solvers import METHODS, Placement, Status, solve

ORLIB = Path(__file__).resolve().parent / "data" / "orlib"  # see its README.md
ALL = list(METHODS)
EXACT = [m for m in METHODS if METHODS[m].exact]
HEURISTIC = [m for m in METHODS if not METHODS[m].exact]


def _instance(seed: int, n_rows=40, n_cols=25, weighted=True):
    """A random instance of this file: density 0.25, cover 1 to 3 by seed."""
    return random_problem(seed, n_rows, n_cols, density=0.25, cover=1 + seed % 3,
                          kind="integer" if weighted else "unit", name=f"rand{seed}")


PROBLEMS = [_instance(s, weighted=bool(s % 2)) for s in range(6)]


# ---------------------------------------------------------------- common suite

@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("index", range(len(PROBLEMS)))
def test_every_placement_is_feasible(method, index):
    p = PROBLEMS[index]
    r = solve(p, method, seed=0)
    assert isinstance(r, Placement) and r.method == method and r.runtime_s >= 0
    assert r.status in (Status.OPTIMAL, Status.FEASIBLE)
    assert check_feasible(p, r.selected).ok
    assert r.objective == pytest.approx(p.costs[r.selected].sum())
    assert np.all(np.diff(r.selected) > 0)  # sorted, distinct
    if r.lower_bound is not None:
        assert r.lower_bound <= r.objective + 1e-9
        assert r.gap == pytest.approx((r.objective - r.lower_bound) / r.objective)


@pytest.mark.parametrize("method", ALL)
def test_same_seed_same_answer(method):
    p = _instance(42, n_rows=60, n_cols=40)
    a, b = solve(p, method, seed=7), solve(p, method, seed=7)
    assert a.status == b.status and a.objective == b.objective
    assert np.array_equal(a.selected, b.selected)
    g = solve(p, method, seed=np.random.default_rng(3))
    assert check_feasible(p, g.selected).ok


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("shape", [(0, 0), (0, 5), (4, 0)])
def test_empty_problem_gives_empty_placement(method, shape):
    p = CoverageProblem(sp.csr_matrix(shape), need=np.zeros(shape[0], dtype=int))
    r = solve(p, method)
    assert r.status is Status.OPTIMAL and r.selected.size == 0 and r.objective == 0


@pytest.mark.parametrize("method", ALL)
def test_row_with_no_column_is_infeasible_and_named(method):
    dense = np.array([[1, 1, 0], [0, 1, 1], [0, 0, 0], [1, 0, 1]])
    r = solve(CoverageProblem(dense), method)
    assert r.status is Status.INFEASIBLE and r.selected is None and r.objective is None
    assert "row 2" in r.message


@pytest.mark.parametrize("method", ALL)
def test_row_needing_more_than_its_columns_is_infeasible(method):
    p = CoverageProblem(np.array([[1, 1, 0], [0, 1, 1]]), need=[1, 3])
    r = solve(p, method)
    assert r.status is Status.INFEASIBLE and "row 1" in r.message and "needs 3" in r.message


@pytest.mark.parametrize("index", range(len(PROBLEMS)))
def test_bound_ordering_lp_ilp_heuristics(index):
    p = PROBLEMS[index]
    results = {m: solve(p, m, seed=1) for m in ALL}
    lp_bound = results["lp-round"].lower_bound
    opt = results["ilp"].objective
    assert results["ilp"].status is Status.OPTIMAL
    assert results["highs"].objective == pytest.approx(opt)
    assert lp_bound <= opt + 1e-7
    for m in HEURISTIC:
        assert opt <= results[m].objective + 1e-9
    assert results["greedy-prune"].objective <= results["greedy"].objective


@pytest.mark.parametrize("method", ALL)
def test_bad_options_and_arguments(method):
    p = PROBLEMS[0]
    with pytest.raises(InputError, match="has no option 'bogus'"):
        solve(p, method, options={"bogus": 1})
    with pytest.raises(InputError, match="time_limit: must be a positive"):
        solve(p, method, time_limit=-1)
    with pytest.raises(InputError, match="seed: must be None"):
        solve(p, method, seed=-3)


def test_unknown_method_lists_the_methods():
    with pytest.raises(InputError, match="greedy, greedy-prune, ilp, highs, lp-round"):
        solve(PROBLEMS[0], "simplex")
    with pytest.raises(InputError, match="problem: must be a CoverageProblem"):
        solve(np.eye(2), "greedy")


def test_placement_is_frozen_and_status_is_a_string():
    r = solve(PROBLEMS[0], "greedy")
    with pytest.raises(AttributeError):
        r.objective = 0
    assert Status.OPTIMAL == "OPTIMAL" and str(Status.LIMIT_REACHED) == "LIMIT_REACHED"
    assert all(METHODS[m].description for m in METHODS)


def test_an_infeasible_answer_from_a_method_never_escapes(monkeypatch):
    """The registry's last check: a buggy method's uncovering placement is dropped."""
    def broken(problem, **_):
        return solvers.make_placement(problem, np.array([0]), Status.OPTIMAL)
    registry = dict(METHODS)
    registry["broken"] = solvers.Method(broken, "returns column 0", True, MappingProxyType({}))
    monkeypatch.setattr(solvers, "METHODS", MappingProxyType(registry))
    r = solve(PROBLEMS[0], "broken")
    assert r.selected is None and r.status is Status.ERROR


def test_a_crashing_method_becomes_an_error_status(monkeypatch):
    def crash(problem, **_):
        raise RuntimeError("boom")
    registry = dict(METHODS)
    registry["crash"] = solvers.Method(crash, "raises", False, MappingProxyType({}))
    monkeypatch.setattr(solvers, "METHODS", MappingProxyType(registry))
    r = solve(PROBLEMS[0], "crash")
    assert r.status is Status.ERROR and "boom" in r.message and r.selected is None


# ---------------------------------------------------------------- greedy

def _reference_greedy(p: CoverageProblem) -> list[int]:
    """Re-sort after every pick, literally: recompute every column's score each step."""
    dense = p.matrix.toarray().astype(int)
    resid = p.need.astype(int).copy()
    chosen: list[int] = []
    while np.any(resid > 0):
        score = (dense[resid > 0]).sum(axis=0).astype(float)
        score[chosen] = 0
        eff = score / p.costs
        j = int(np.flatnonzero(eff == eff.max())[0])  # lowest index among ties
        chosen.append(j)
        resid -= dense[:, j]
    return chosen


@pytest.mark.parametrize("seed", range(12))
def test_greedy_equals_the_literal_resorting_greedy(seed):
    p = _instance(seed + 50, n_rows=50, n_cols=30, weighted=bool(seed % 2))
    r = solve(p, "greedy")
    assert r.info["pick_order"] == _reference_greedy(p)


def test_greedy_on_the_paper_table_1():
    # Seed Table I: the first landmark placed is l2, the column with most ones.
    dense = np.array([[1, 1, 0, 0, 0, 0, 0, 1, 1, 0], [0, 1, 1, 0, 0, 1, 0, 0, 0, 0],
                      [0, 1, 0, 1, 0, 0, 0, 0, 0, 0], [1, 0, 1, 0, 1, 0, 1, 0, 0, 1],
                      [0, 0, 1, 0, 1, 0, 1, 0, 0, 1]])
    r = solve(CoverageProblem(dense), "greedy")
    assert r.info["pick_order"][:2] == [1, 2] and r.objective == 2


@pytest.mark.parametrize("seed", range(6))
def test_greedy_prune_is_minimal_and_a_subset_of_greedy(seed):
    p = _instance(seed + 80, weighted=bool(seed % 2))
    g, gp = solve(p, "greedy"), solve(p, "greedy-prune")
    assert set(gp.selected) <= set(g.selected)
    for j in gp.selected:
        assert not check_feasible(p, np.setdiff1d(gp.selected, [j])).ok


# ---------------------------------------------------------------- lp-round

@pytest.mark.parametrize("seed", range(4))
def test_lp_round_bound_is_the_lp_value(seed):
    p = _instance(seed + 200, weighted=True)
    r = solve(p, "lp-round", seed=0)
    lp = scipy.optimize.linprog(p.costs, A_ub=-p.matrix.astype(float), b_ub=-p.need,
                                bounds=(0, 1), method="highs")
    assert r.lower_bound == pytest.approx(lp.fun, rel=1e-7)
    assert check_feasible(p, r.selected).ok


def test_lp_round_rounds_option():
    p = _instance(9)
    r = solve(p, "lp-round", seed=0, options={"rounds": 0})
    assert check_feasible(p, r.selected).ok and r.info["rounds_done"] == 0
    with pytest.raises(InputError, match=r"options\['rounds'\]"):
        solve(p, "lp-round", options={"rounds": -1})


# ---------------------------------------------------------------- highs specifics

def test_highs_writes_the_model(tmp_path):
    import highspy

    p = _instance(5)
    out = tmp_path / "model.mps"
    r = solve(p, "highs", options={"write_model": str(out)})
    assert r.status is Status.OPTIMAL and out.is_file()
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.readModel(str(out))
    h.run()
    assert h.getInfo().objective_function_value == pytest.approx(r.objective)
    assert h.getNumCol() == p.n_cols and h.getNumRow() == p.n_rows
    with pytest.raises(InputError, match="must end in .mps or .lp"):
        solve(p, "highs", options={"write_model": str(tmp_path / "m.txt")})


def test_highs_without_warm_start_same_optimum():
    p = _instance(11)
    a = solve(p, "highs", options={"warm_start": False})
    b = solve(p, "highs")
    assert a.objective == b.objective and "warm_start_objective" in b.info


# ---------------------------------------------------------------- OR-Library end to end

@pytest.mark.parametrize("method", EXACT)
@pytest.mark.parametrize("name, unit, best", [("scp41", False, 429), ("scpe1", False, 5)])
def test_orlib_small_instances_reach_the_known_optimum(method, name, unit, best):
    p = read_orlib(ORLIB / f"{name}.txt", unit_costs=unit)
    r = solve(p, method, time_limit=60, seed=0)
    assert r.status is Status.OPTIMAL and r.objective == best and r.lower_bound == best
    assert check_feasible(p, r.selected).ok


@pytest.mark.parametrize("method", HEURISTIC)
def test_orlib_heuristics_are_feasible_and_not_below_optimum(method):
    p = read_orlib(ORLIB / "scp41.txt")
    r = solve(p, method, seed=0)
    assert check_feasible(p, r.selected).ok and r.objective >= 429
    if r.lower_bound is not None:
        assert r.lower_bound <= 429


@pytest.mark.parametrize("method", EXACT)
def test_short_time_limit_never_returns_an_uncovering_placement(method):
    p = read_orlib(ORLIB / "scpcyc07.txt", unit_costs=True)
    r = solve(p, method, time_limit=1.0, seed=0)
    assert r.status in (Status.FEASIBLE, Status.LIMIT_REACHED, Status.OPTIMAL)
    if r.selected is not None:
        assert check_feasible(p, r.selected).ok
        assert r.lower_bound is not None and r.lower_bound <= r.objective
    if r.status is Status.OPTIMAL:  # only on a very fast machine
        assert r.objective == r.lower_bound


def test_highs_warm_start_inconsistency_is_caught():
    """HiGHS 1.16 (presolve + setSolution) calls the start point optimal on this instance.

    The true optimum (brute force over 2^11 subsets) is 4.692 with columns 1, 8, 10.
    """
    dense = np.array([[0, 1, 0, 0, 1, 0, 0, 0, 0, 1, 1], [0, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1],
                      [1, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0], [0, 1, 1, 1, 0, 1, 0, 0, 1, 0, 0],
                      [1, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1], [0, 0, 0, 0, 0, 0, 1, 0, 1, 0, 1]])
    costs = [4.471, 1.399, 2.75, 4.563, 1.6, 2.372, 0.206, 1.652, 3.1, 0.421, 0.193]
    p = CoverageProblem(dense, np.full(6, 2), costs)
    masks = ((np.arange(2**11)[:, None] >> np.arange(11)) & 1)
    ok = np.all(masks @ dense.T >= 2, axis=1)
    best = (masks[ok] @ np.array(costs)).min()
    for method in EXACT:
        r = solve(p, method, seed=0)
        assert r.status is Status.OPTIMAL and r.objective == pytest.approx(best)
