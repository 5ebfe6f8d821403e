"""HiGHS warm-started from the Lagrangian method, and lp-round's choice of LP algorithm."""

from __future__ import annotations

import numpy as np
import pytest
from _helpers import random_problem

from lpopt.errors import InputError
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.solvers import Status, solve


def _case_problem(seed: int, n: int, weighted: bool):
    return random_problem(1000 + seed, n_rows=30, n_cols=20, density=0.25, cover=n,
                          kind="integer" if weighted else "unit", name=f"warm{seed}")


CASES = [(s, n, w) for s in range(2) for n in (1, 2, 3) for w in (False, True)]
IDS = [f"seed{s}-n{n}-{'weighted' if w else 'unit'}" for s, n, w in CASES]
_OPTIMA: dict = {}


def _optimum(case) -> float:
    if case not in _OPTIMA:
        ref = solve(_case_problem(*case), "highs", seed=0)
        assert ref.status is Status.OPTIMAL
        _OPTIMA[case] = ref.objective
    return _OPTIMA[case]


def _assert_valid(problem, placement):
    assert placement.selected is not None
    report = check_feasible(problem, placement.selected)
    assert report.ok, report


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_lagrangian_warm_start_same_optimum(case):
    p = _case_problem(*case)
    opt = _optimum(case)
    r = solve(p, "highs", seed=0, options={"warm_start": "lagrangian"})
    _assert_valid(p, r)
    assert r.status is Status.OPTIMAL
    assert r.objective == pytest.approx(opt)
    assert r.lower_bound <= opt + 1e-9
    assert r.gap == pytest.approx(0.0, abs=1e-9)
    assert r.info["warm_start"] == "lagrangian"
    lag = r.info["lagrangian_bound"]
    assert lag is not None and lag <= opt + 1e-9
    bounds = [b for b in (lag, r.info["highs_bound"]) if b is not None]
    assert r.lower_bound == pytest.approx(min(max(bounds), r.objective))
    if r.info.get("highs_skipped"):
        assert r.info["highs_bound"] is None


@pytest.mark.parametrize("case", CASES[:4], ids=IDS[:4])
def test_lagrangian_warm_start_with_time_limit(case):
    p = _case_problem(*case)
    r = solve(p, "highs", seed=1, time_limit=20,
              options={"warm_start": "lagrangian", "lagrangian_share": 0.1})
    _assert_valid(p, r)
    assert r.objective == pytest.approx(_optimum(case))
    assert r.lower_bound <= _optimum(case) + 1e-9


@pytest.mark.parametrize("warm", [True, False, "greedy"])
def test_other_warm_starts_unchanged(warm):
    case = CASES[3]
    p = _case_problem(*case)
    r = solve(p, "highs", seed=0, options={"warm_start": warm})
    _assert_valid(p, r)
    assert r.status is Status.OPTIMAL and r.objective == pytest.approx(_optimum(case))
    assert "lagrangian_bound" not in r.info


def test_lagrangian_bound_alone_proves_optimality():
    # Every column is the only cover of its row: the Lagrangian bound (u = costs) is exact.
    costs = np.array([3.0, 1.0, 4.0, 1.0, 5.0])
    p = CoverageProblem(np.eye(5, dtype=int), None, costs, name="diag")
    r = solve(p, "highs", options={"warm_start": "lagrangian"})
    _assert_valid(p, r)
    assert r.status is Status.OPTIMAL
    assert r.objective == pytest.approx(costs.sum())
    assert r.info["highs_skipped"] is True
    assert r.info["highs_bound"] is None
    assert r.info["lagrangian_bound"] == pytest.approx(costs.sum())
    assert r.lower_bound == pytest.approx(costs.sum()) and r.gap == 0.0


@pytest.mark.parametrize("algorithm", ["simplex", "ipm", "pdlp"])
@pytest.mark.parametrize("case", CASES[:6], ids=IDS[:6])
def test_lp_round_algorithms(case, algorithm):
    p = _case_problem(*case)
    r = solve(p, "lp-round", seed=0, options={"lp_algorithm": algorithm})
    _assert_valid(p, r)
    assert r.lower_bound is not None
    assert r.lower_bound <= _optimum(case) + 1e-6
    assert r.objective >= _optimum(case) - 1e-9
    assert r.info["lp_algorithm"] == algorithm


def test_lp_round_default_is_simplex():
    p = _case_problem(*CASES[1])
    a = solve(p, "lp-round", seed=0)
    b = solve(p, "lp-round", seed=0, options={"lp_algorithm": "simplex"})
    assert a.info["lp_algorithm"] == "simplex"
    assert a.objective == b.objective and a.lower_bound == b.lower_bound


@pytest.mark.parametrize("method, options, name", [
    ("highs", {"warm_start": "cft"}, "warm_start"),
    ("highs", {"warm_start": 1.5}, "warm_start"),
    ("highs", {"warm_start": "lagrangian", "lagrangian_share": 0.0}, "lagrangian_share"),
    ("highs", {"warm_start": "lagrangian", "lagrangian_share": 1.0}, "lagrangian_share"),
    ("highs", {"lagrangian_share": "half"}, "lagrangian_share"),
    ("highs", {"lagrangian_iterations": 0}, "lagrangian_iterations"),
    ("highs", {"certify_gap": 0.0}, "certify_gap"),
    ("highs", {"certify_gap": 1.0}, "certify_gap"),
    ("highs", {"certify_gap": True}, "certify_gap"),
    ("highs", {"certify_gap": 0.01, "mip_rel_gap": 0.05}, "certify_gap"),
    ("lp-round", {"lp_algorithm": "barrier"}, "lp_algorithm"),
    ("lp-round", {"lp_algorithm": None}, "lp_algorithm"),
])
def test_bad_options(method, options, name):
    p = _case_problem(*CASES[0])
    with pytest.raises(InputError, match=name):
        solve(p, method, options=options)


def test_highs_runs_after_an_unproven_lagrangian_bound():
    # On this weighted single cover the Lagrangian bound (23) does not prove 26: HiGHS runs.
    case = (0, 1, True)
    p = _case_problem(*case)
    r = solve(p, "highs", seed=0, options={"warm_start": "lagrangian"})
    _assert_valid(p, r)
    assert not r.info.get("highs_skipped")
    assert r.info["highs_bound"] is not None
    assert r.lower_bound == pytest.approx(max(r.info["highs_bound"], r.info["lagrangian_bound"]))
    assert r.status is Status.OPTIMAL and r.objective == pytest.approx(_optimum(case))


def _harder_problem(seed: int, n: int, weighted: bool):
    """60 x 40, sparser than the others: HiGHS needs branching, not only its root."""
    return random_problem(2000 + seed, n_rows=60, n_cols=40, density=0.12, cover=n,
                          kind="integer" if weighted else "unit", name=f"cert{seed}")


@pytest.mark.parametrize("case", [(s, n, w) for s in range(3) for n in (1, 2)
                                  for w in (False, True)])
@pytest.mark.parametrize("warm", [True, "lagrangian"])
def test_certify_gap_then_proves_the_optimum(case, warm):
    """certify_gap: the first stage's answer is within the gap of its own bound, its bound is
    below the optimum, and with no time limit the second stage ends at the optimum (the
    reference: HiGHS alone, proven)."""
    p = _harder_problem(*case)
    ref = solve(p, "highs", seed=0)
    assert ref.status is Status.OPTIMAL
    gap = 0.3
    r = solve(p, "highs", seed=0, options={"certify_gap": gap, "warm_start": warm})
    _assert_valid(p, r)
    assert r.status is Status.OPTIMAL
    assert r.objective == pytest.approx(ref.objective)
    first = r.info["certified"]
    assert first["lower_bound"] <= ref.objective + 1e-6
    assert first["objective"] >= ref.objective - 1e-9
    assert (first["objective"] - first["lower_bound"]) <= gap * first["objective"] + 1e-6
    # the second stage ran (not vacuous) in these cases: HiGHS stopped at the gap first
    if case[0] == 2:
        assert first["status"] != "OPTIMAL" and "prove_highs_status" in r.info


def test_certify_gap_keeps_the_first_stage_when_the_second_is_cut_short(monkeypatch):
    """A second stage that ends at its limit with nothing better keeps the first stage's
    placement and the larger bound, as LIMIT_REACHED."""
    import importlib

    from lpopt.solvers.result import make_placement

    H = importlib.import_module("lpopt.solvers.highs")  # the module, not the function

    p = _harder_problem(2, 1, False)  # its first stage at 30% stops short of a proof
    real = H._highs_with_retry
    calls = []

    def fake(problem, *, mip_rel_gap, **kw):
        calls.append(mip_rel_gap)
        if len(calls) == 1:  # the certified stage, for real
            return real(problem, mip_rel_gap=mip_rel_gap, **kw)
        return make_placement(problem, None, Status.LIMIT_REACHED, lower_bound=0.0,
                              message="time limit reached before any feasible placement")

    monkeypatch.setattr(H, "_highs_with_retry", fake)
    r = solve(p, "highs", seed=0, time_limit=60, options={"certify_gap": 0.3})
    assert calls == [0.3, 0.0]
    first = r.info["certified"]
    _assert_valid(p, r)
    assert r.objective == pytest.approx(first["objective"])
    assert r.lower_bound == pytest.approx(first["lower_bound"])
    if r.status is not Status.OPTIMAL:  # unless the first stage's bound proves it anyway
        assert r.status is Status.LIMIT_REACHED
        assert "certified stage" in r.message
