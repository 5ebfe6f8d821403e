"""Property tests: the exact methods equal a brute-force optimum on random small instances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from _helpers import brute_force
from hypothesis import strategies as st

from lpopt.problem import CoverageProblem, check_feasible
from lpopt.solvers import METHODS, Status, solve


@st.composite
def instances(draw):
    n_cols = draw(st.integers(1, 14))
    n_rows = draw(st.integers(1, 16))
    density = draw(st.sampled_from([0.2, 0.3, 0.45, 0.7]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    dense = (rng.random((n_rows, n_cols)) < density).astype(int)
    if draw(st.integers(0, 9)) > 0:  # mostly no empty row, so most instances are feasible
        dense[np.arange(n_rows), rng.integers(0, n_cols, n_rows)] = 1
    kind = draw(st.sampled_from(["unit", "integer", "real"]))
    costs = {"unit": np.ones(n_cols), "integer": rng.integers(1, 20, n_cols).astype(float),
             "real": np.round(rng.uniform(0.1, 5.0, n_cols), 3)}[kind]
    cover = draw(st.integers(1, 3))
    strict = cover > 1 and draw(st.integers(0, 9)) == 0
    p, _ = CoverageProblem(dense, None, costs).with_cover(cover, strict=strict)
    return p


def _equal_brute_force(p):
    best = brute_force(p)
    for method in [m for m in METHODS if METHODS[m].exact]:
        r = solve(p, method, seed=0)
        if best is None:
            assert r.status is Status.INFEASIBLE and r.selected is None
            continue
        assert r.status is Status.OPTIMAL, (method, r.message)
        assert check_feasible(p, r.selected).ok
        assert r.objective == pytest.approx(best, rel=1e-9, abs=1e-9), method
    for method in [m for m in METHODS if not METHODS[m].exact]:
        r = solve(p, method, seed=0)
        if best is None:
            assert r.status is Status.INFEASIBLE
            continue
        assert check_feasible(p, r.selected).ok
        assert r.objective >= best - 1e-9
        if r.lower_bound is not None:
            assert r.lower_bound <= best + 1e-7


# slow: 260 instances (about 10 s of CPU); the fast lane draws 40 (derandomized too)
@pytest.mark.parametrize("examples", [pytest.param(260, marks=pytest.mark.slow), 40])
def test_exact_methods_equal_brute_force(examples):
    settings(max_examples=examples, deadline=None, derandomize=True,
             suppress_health_check=[HealthCheck.too_slow])(given(instances())(_equal_brute_force))()
