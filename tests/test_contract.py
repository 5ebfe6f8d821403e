"""The public contract of every registered method, checked from the registries.

In the manner of scikit-learn's ``utils/estimator_checks.py`` (``parametrize_with_checks``):
every cover method of :data:`lpopt.solvers.METHODS` and every budget method of
:data:`lpopt.solvers.budget.BUDGET_METHODS` is run through the same checks, so a method
added to a registry is checked without a line written here. The references are
independent of every solver: optima by enumerating every subset
(:func:`_helpers.brute_force`), feasibility by :func:`lpopt.problem.check_feasible` and
by counting the columns of each row here.

A cover method (``solve(problem, method)``) must

- return a placement that the independent checker accepts, with the objective its costs
  sum to and the registry name (``check_feasible_placement``);
- sandwich the brute-force optimum: ``lower_bound <= optimum <= objective``
  (``check_bound_and_objective_sandwich_the_optimum``);
- say OPTIMAL only at the optimum and with a bound that proves it, and reach OPTIMAL
  whenever the registry calls it exact (``check_optimal_only_at_the_optimum``);
- report INFEASIBLE with no placement when a row cannot be covered, OPTIMAL with none
  when nothing needs covering (``check_infeasible_and_empty_problems``);
- under a time limit far too short for the instance, return a feasible placement and say
  LIMIT_REACHED unless it proves the known optimum; an exact method never says FEASIBLE
  then; a limit that does not strike changes neither status nor objective
  (``check_time_limit_is_honoured``). Statuses and bounds only, no wall clock;
- give the same answer for the same seed (``check_same_seed_same_answer``).

A budget method (``max_coverage(problem, weights, budget, method=...)``) must choose at most
``budget`` columns whose satisfied weight (counted here) is its value, with
``value <= optimum <= upper_bound``, OPTIMAL only at the optimum, LIMIT_REACHED or a proof
under a short time limit, and the same answer for the same seed.

A check that a method fails is a finding: it is listed in :data:`KNOWN_FAILURES` with the
reason and runs as ``xfail(strict=True)``, so that the fix shows up as an XPASS failure.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from _helpers import ORLIB, brute_force, brute_force_budget, random_problem

from lpopt.orlib import read_orlib
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.solvers import METHODS, Status, solve
from lpopt.solvers.budget import BUDGET_METHODS, max_coverage

#: Absolute slack of the comparisons with a brute-force optimum (costs are integers or
#: have 3 decimals; HiGHS's own tolerances are far below this on these instances).
TOL = 1e-6

#: (registry, method, check name) -> reason: the checks a method is known to fail.
KNOWN_FAILURES: dict[tuple[str, str, str], str] = {}


# ------------------------------------------------------------------ instances

def _small_instances() -> list[CoverageProblem]:
    """Brute-forceable instances (at most 12 columns): every cost kind and cover 1 to 3."""
    out = []
    for seed in range(9):
        kind = ("unit", "integer", "real")[seed % 3]
        out.append(random_problem(500 + seed, n_rows=8 + seed % 5, n_cols=8 + seed % 5,
                                  density=0.3, cover=1 + seed % 3, kind=kind))
    # greedy's trap: column 0 covers the most rows, but columns 1 and 2 cover all of them
    dense = np.zeros((6, 3), int)
    dense[:4, 0] = 1
    dense[[0, 1, 4], 1] = dense[[2, 3, 5], 2] = 1
    out.append(CoverageProblem(dense, name="trap"))  # optimum 2; greedy takes 3
    # every column of row 0 needed (need = its columns), duplicated rows and columns
    dense = np.array([[1, 1, 0, 0, 0, 0], [0, 1, 1, 1, 0, 0], [0, 1, 1, 1, 0, 0],
                      [0, 0, 0, 1, 1, 1], [1, 0, 0, 0, 1, 1], [1, 0, 0, 0, 1, 1]])
    out.append(CoverageProblem(dense, [2, 1, 1, 2, 1, 1], [2.0, 1.0, 1.0, 1.5, 1.5, 3.0],
                               name="tight"))
    # costs over eight orders of magnitude in one instance, and a single column
    rng = np.random.default_rng(9)
    dense = (rng.random((10, 9)) < 0.4).astype(int)
    dense[np.arange(10), rng.integers(0, 9, 10)] = 1
    out.append(CoverageProblem(dense, None, 10.0 ** rng.integers(-4, 5, 9), name="spread"))
    out.append(CoverageProblem([[1], [1]], [1, 1], [2.5], name="one"))
    return out


SMALL = _small_instances()


@cache
def _optimum(index: int) -> float:
    best = brute_force(SMALL[index])
    assert best is not None, SMALL[index].name  # every row has a column: all feasible
    return best


@cache
def _solved(method: str, index: int, seed: int = 0):
    """One solve per (method, instance, seed) and worker, shared by the checks."""
    return solve(SMALL[index], method, seed=seed)


def _hard_instance() -> tuple[CoverageProblem, float]:
    """OR-Library scp41 (200 x 1000) and its proven optimum 429 (tests/data/orlib)."""
    return read_orlib(ORLIB / "scp41.txt"), 429.0


# ------------------------------------------------------------------ cover checks

def check_feasible_placement(method: str) -> None:
    for i, p in enumerate(SMALL):
        r = _solved(method, i)
        assert r.selected is not None, (p.name, r.status, r.message)
        sel = np.asarray(r.selected)
        assert sel.dtype.kind == "i" and np.array_equal(sel, np.unique(sel)), sel
        assert sel.size == 0 or (0 <= sel.min() and sel.max() < p.n_cols)
        assert check_feasible(p, sel).ok, (p.name, check_feasible(p, sel))
        # and by counting here: every row has at least its need among the chosen columns
        counts = p.matrix.toarray()[:, sel].sum(axis=1)
        assert (counts >= p.need).all(), p.name
        assert r.objective == pytest.approx(float(p.costs[sel].sum()), abs=TOL)
        assert r.n_selected == sel.size and r.method == method


def check_bound_and_objective_sandwich_the_optimum(method: str) -> None:
    for i, p in enumerate(SMALL):
        r, best = _solved(method, i), _optimum(i)
        assert r.objective >= best - TOL, (p.name, r.objective, best)
        if r.lower_bound is not None:
            assert r.lower_bound <= best + TOL, (p.name, r.lower_bound, best)
            if r.gap is not None:
                want = 0.0 if r.objective == 0 else (r.objective - r.lower_bound) / r.objective
                assert r.gap == pytest.approx(max(want, 0.0), abs=1e-9), p.name


def check_optimal_only_at_the_optimum(method: str) -> None:
    for i, p in enumerate(SMALL):
        r, best = _solved(method, i), _optimum(i)
        if r.status is Status.OPTIMAL:
            assert r.objective == pytest.approx(best, abs=TOL), (p.name, r.objective, best)
            assert r.lower_bound is not None, p.name  # a claim needs a proof
            assert r.lower_bound >= best - TOL * 10, (p.name, r.lower_bound, best)
        else:
            assert r.status is Status.FEASIBLE, (p.name, r.status, r.message)
            assert not METHODS[method].exact, (p.name, "an exact method did not prove",
                                               r.status, r.message)


def check_infeasible_and_empty_problems(method: str) -> None:
    short = CoverageProblem([[1, 0, 0], [1, 1, 0]], need=[2, 1], name="short")
    r = solve(short, method, seed=0)
    assert r.status is Status.INFEASIBLE and r.selected is None and r.objective is None
    assert "row 0" in r.message
    nothing = CoverageProblem([[1, 0], [0, 1]], need=[0, 0], name="nothing")
    r = solve(nothing, method, seed=0)
    assert r.status is Status.OPTIMAL and r.selected.size == 0 and r.objective == 0


def check_time_limit_is_honoured(method: str) -> None:
    p, best = _hard_instance()
    r = solve(p, method, time_limit=1e-9, seed=0)
    assert r.status in (Status.LIMIT_REACHED, Status.FEASIBLE, Status.OPTIMAL), r.status
    assert r.selected is not None and check_feasible(p, r.selected).ok, r.message
    assert r.objective >= best - TOL
    if r.lower_bound is not None:
        assert r.lower_bound <= best + TOL
    if r.status is Status.OPTIMAL:
        assert r.objective == best and r.lower_bound >= best - TOL, (r.objective, r.lower_bound)
    elif METHODS[method].exact:
        # an exact method stopped short of its proof says so
        assert r.status is Status.LIMIT_REACHED, (r.status, r.message)
    # a limit that does not strike changes nothing: no LIMIT_REACHED, no greedy fallback
    for i in (0, 4):
        r = solve(SMALL[i], method, time_limit=600.0, seed=0)
        assert r.status is _solved(method, i).status, (SMALL[i].name, r.status, r.message)
        assert r.objective == pytest.approx(_solved(method, i).objective, abs=TOL)
        assert "fallback" not in r.info


def check_same_seed_same_answer(method: str) -> None:
    medium = random_problem(77, n_rows=60, n_cols=40, density=0.12, cover=2, kind="integer")
    for p in (SMALL[4], medium):
        a, b = solve(p, method, seed=3), solve(p, method, seed=3)
        assert a.status is b.status, (a.status, b.status)
        assert np.array_equal(a.selected, b.selected) and a.objective == b.objective
        assert a.lower_bound == b.lower_bound
        # a Generator seed too: two generators of the same seed, the same answer
        g1, g2 = (solve(p, method, seed=np.random.default_rng(11)) for _ in range(2))
        assert np.array_equal(g1.selected, g2.selected), (g1.objective, g2.objective)


COVER_CHECKS = [check_feasible_placement, check_bound_and_objective_sandwich_the_optimum,
                check_optimal_only_at_the_optimum, check_infeasible_and_empty_problems,
                check_time_limit_is_honoured, check_same_seed_same_answer]


# ------------------------------------------------------------------ budget checks

def _budget_instances() -> list[tuple[CoverageProblem, np.ndarray, int]]:
    """(problem, row weights, budget): needs 1 and 2, integer and real weights, K 0 to 3."""
    out = []
    rng = np.random.default_rng(41)
    for t in range(8):
        n_rows, n_cols = int(rng.integers(5, 13)), int(rng.integers(4, 10))
        dense = (rng.random((n_rows, n_cols)) < 0.35).astype(int)
        need = np.ones(n_rows, int) if t % 2 == 0 else rng.integers(1, 3, n_rows)
        need = np.minimum(need, np.maximum(dense.sum(axis=1), 1))  # some rows uncoverable
        w = rng.integers(0, 5, n_rows).astype(float) if t % 3 else rng.uniform(0, 3, n_rows)
        out.append((CoverageProblem(dense, need=need, name=f"b{t}"), w, t % 4))
    # rows of need 0 (always satisfied), a weight of 0, and a budget above the columns
    dense = np.array([[1, 0, 0], [0, 1, 0], [0, 1, 1], [1, 1, 1]])
    out.append((CoverageProblem(dense, need=[0, 1, 2, 1], name="b-edges"),
                np.array([1.0, 0.0, 2.0, 0.5]), 1))
    out.append((CoverageProblem(dense, need=[1, 1, 2, 3], name="b-all"),
                np.array([1.0, 1.0, 1.0, 1.0]), 5))
    return out


BUDGET = _budget_instances()


@cache
def _budget_optimum(index: int) -> float:
    p, w, k = BUDGET[index]
    return brute_force_budget(p, w, k)


@cache
def _budget_solved(method: str, index: int):
    p, w, k = BUDGET[index]
    return max_coverage(p, w, k, method=method, seed=0)


def _satisfied_weight(p: CoverageProblem, w, selected) -> float:
    counts = p.matrix.toarray()[:, np.asarray(selected, dtype=np.int64)].sum(axis=1)
    return float(np.asarray(w)[counts >= p.need].sum())


def check_budget_feasible_and_valued(method: str) -> None:
    for i, (p, w, k) in enumerate(BUDGET):
        r = _budget_solved(method, i)
        sel = np.asarray(r.selected)
        assert sel.size <= k and np.array_equal(sel, np.unique(sel)), (p.name, sel, k)
        assert sel.size == 0 or (0 <= sel.min() and sel.max() < p.n_cols)
        assert r.value == pytest.approx(_satisfied_weight(p, w, sel), abs=TOL), p.name
        assert r.total_weight == pytest.approx(float(np.sum(w))) and r.method == method


def check_budget_bounds_sandwich_the_optimum(method: str) -> None:
    for i, (p, w, k) in enumerate(BUDGET):
        r, best = _budget_solved(method, i), _budget_optimum(i)
        assert r.value <= best + TOL <= r.upper_bound + 2 * TOL, (p.name, r.value, best,
                                                                   r.upper_bound)
        assert 0.0 <= r.gap <= 1.0


def check_budget_optimal_only_at_the_optimum(method: str) -> None:
    for i, (p, w, k) in enumerate(BUDGET):
        r, best = _budget_solved(method, i), _budget_optimum(i)
        if r.status is Status.OPTIMAL:
            assert r.value == pytest.approx(best, abs=TOL), (p.name, r.value, best)
        else:
            assert r.status is Status.FEASIBLE, (p.name, r.status, r.message)


def check_budget_time_limit_is_honoured(method: str) -> None:
    rng = np.random.default_rng(2)
    p = CoverageProblem((rng.random((2500, 250)) < 0.03).astype(int))
    w = rng.uniform(0.1, 1.0, 2500)
    r = max_coverage(p, w, 12, method=method, time_limit=1e-9, seed=0)
    assert r.status in (Status.LIMIT_REACHED, Status.FEASIBLE, Status.OPTIMAL), r.status
    assert r.n_selected <= 12
    assert r.value == pytest.approx(_satisfied_weight(p, w, r.selected), abs=TOL)
    assert r.upper_bound >= r.value - TOL
    if r.status is Status.OPTIMAL:
        assert r.upper_bound == pytest.approx(r.value, abs=TOL)  # a claim needs a proof
    elif r.status is Status.LIMIT_REACHED:
        assert r.gap == pytest.approx((r.upper_bound - r.value) / r.upper_bound, abs=1e-9)


def check_budget_same_seed_same_answer(method: str) -> None:
    for p, w, k in BUDGET[1::3]:
        a, b = (max_coverage(p, w, k + 1, method=method, seed=5) for _ in range(2))
        assert np.array_equal(a.selected, b.selected) and a.value == b.value
        assert a.status is b.status and a.upper_bound == b.upper_bound


BUDGET_CHECKS = [check_budget_feasible_and_valued, check_budget_bounds_sandwich_the_optimum,
                 check_budget_optimal_only_at_the_optimum, check_budget_time_limit_is_honoured,
                 check_budget_same_seed_same_answer]


# ------------------------------------------------------------------ parametrisation

def _cases(registry: str, methods, checks):
    """One pytest case per (method, check), known failures as strict xfails."""
    for method in methods:
        for check in checks:
            reason = KNOWN_FAILURES.get((registry, method, check.__name__))
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            yield pytest.param(method, check, id=f"{method}-{check.__name__}", marks=marks)


@pytest.mark.parametrize("method, check", list(_cases("cover", METHODS, COVER_CHECKS)))
def test_cover_method_contract(method, check):
    check(method)


@pytest.mark.parametrize("method, check", list(_cases("budget", BUDGET_METHODS,
                                                      BUDGET_CHECKS)))
def test_budget_method_contract(method, check):
    check(method)


def test_the_checks_cover_every_registered_method_and_can_fail():
    """Every method of both registries is checked, and a wrong answer is caught."""
    ids = {c.id for c in _cases("cover", METHODS, COVER_CHECKS)}
    assert {i.split("-check_")[0] for i in ids} == set(METHODS)
    ids = {c.id for c in _cases("budget", BUDGET_METHODS, BUDGET_CHECKS)}
    assert {i.split("-check_")[0] for i in ids} == set(BUDGET_METHODS)
    # the references themselves: the trap's optimum is 2 (greedy would take 3), a placement
    # one column short fails the checker, and the budget optimum counts satisfied rows
    trap = [p.name for p in SMALL].index("trap")
    p = SMALL[trap]
    assert _optimum(trap) == 2.0
    assert check_feasible(p, [1, 2]).ok and not check_feasible(p, [0, 1]).ok
    assert math.isclose(brute_force_budget(p, np.ones(6), 1), 4.0)
    assert math.isclose(brute_force_budget(p, np.ones(6), 0), 0.0)
