"""Issue 29, cause 5: exact methods and small (or large) costs.

HiGHS's tolerances are absolute, so with costs below about 1e-5 per column it proved
"optimal" placements up to 33.7x the optimum. :func:`lpopt.solvers.solve` now scales the
costs of every LP/MIP method by a power of 2 (the largest cost in [1, 2)) and scales the
answer back, and keeps an OPTIMAL claim only when it holds on the recomputed objective.

The property test draws costs from 1e-9 to 1e9 (one scale per instance, sometimes mixed
over four decades around it) and checks every exact method against brute force: no wrong
OPTIMAL claim and no bound above the optimum. Before the scaling, 44 of 608 such answers
were wrong (highs 19, ilp 18, lp-round 7 of 152 each, at scales 1e-9 to 1e-6).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _helpers import brute_force
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lpopt.problem import CoverageProblem, check_feasible
from lpopt.solvers import Placement, Status, _checked_claim, cost_scale, solve

EXACT = ["highs", "ilp", "lp-round", "lagrangian"]


@st.composite
def scaled_instances(draw):
    n_cols = draw(st.integers(2, 10))
    n_rows = draw(st.integers(2, 12))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    dense = (rng.random((n_rows, n_cols)) < 0.35).astype(int)
    dense[np.arange(n_rows), rng.integers(0, n_cols, n_rows)] = 1
    kind = draw(st.sampled_from(["unit", "integer", "real"]))
    base = {"unit": np.ones(n_cols), "integer": rng.integers(1, 20, n_cols).astype(float),
            "real": rng.uniform(0.1, 5.0, n_cols)}[kind]
    costs = base * 10.0 ** draw(st.integers(-9, 9))
    if draw(st.booleans()):
        costs = costs * 10.0 ** rng.integers(-2, 3, n_cols)
    p, _ = CoverageProblem(dense, None, costs).with_cover(draw(st.integers(1, 2)))
    return p


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(scaled_instances())
def test_no_wrong_optimal_claim_at_any_cost_scale(p):
    best = brute_force(p)
    tol = 1e-9 * (best or 0.0)
    for method in EXACT:
        r = solve(p, method, seed=0)
        if best is None:
            assert r.status is Status.INFEASIBLE, method
            continue
        assert r.selected is not None and check_feasible(p, r.selected).ok, method
        assert r.objective == pytest.approx(float(p.costs[r.selected].sum()), rel=1e-12)
        assert r.objective >= best - tol, method
        if r.status is Status.OPTIMAL:
            assert r.objective <= best + tol, (method, r.objective / best, r.info)
        if r.lower_bound is not None:
            assert r.lower_bound <= best + tol, (method, r.lower_bound / best)
        if method in ("highs", "ilp"):
            assert r.status is Status.OPTIMAL, (method, r.message)


def test_cost_scale_is_a_power_of_two_bringing_the_largest_cost_to_one():
    for top in (1e-9, 3e-7, 0.5, 0.999, 1.0, 7.0, 2.0**24, 2.0**24 + 2, 1e9):
        p = CoverageProblem([[1, 1]], None, [top / 3, top])
        s = cost_scale(p)
        assert math.frexp(s)[0] == 0.5  # a power of 2: scaling is exact
        if 1.0 <= top <= 2.0**24:
            assert s == 1.0
        else:
            assert 1.0 <= top * s < 2.0
            assert (p.costs * s / s == p.costs).all()


def test_small_cost_answer_is_reported_in_the_original_costs():
    p = CoverageProblem([[1, 1, 0], [0, 1, 1], [1, 0, 1]], None, [2e-9, 3e-9, 2.5e-9])
    r = solve(p, "highs", seed=0)
    assert r.status is Status.OPTIMAL and r.info["cost_scale"] == 2.0**29
    assert r.objective == pytest.approx(4.5e-9, rel=1e-12)
    assert r.lower_bound == pytest.approx(4.5e-9, rel=1e-9)


def test_a_bound_above_the_placement_cost_is_no_proof():
    p = CoverageProblem([[1, 1]], None, [1.0, 2.0])
    claimed = Placement(np.array([1]), 2.0, Status.OPTIMAL, lower_bound=2.0,
                        info={"raw_lower_bound": 2.5})
    out = _checked_claim(p, claimed, "highs")
    assert out.status is Status.FEASIBLE and out.lower_bound is None
    assert "exceeds the cost" in out.message
    unproven = Placement(np.array([1]), 2.0, Status.OPTIMAL, lower_bound=1.0)
    out = _checked_claim(p, unproven, "highs")
    assert out.status is Status.FEASIBLE and out.lower_bound == 1.0
    fine = Placement(np.array([0]), 1.0, Status.OPTIMAL, lower_bound=1.0)
    assert _checked_claim(p, fine, "highs") is fine
