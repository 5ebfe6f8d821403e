"""Block-sum probing (lpopt.solvers.probe): it never proves a budget a placement meets, and it
proves what branch and bound is needed for on instances with an integrality gap."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from _helpers import brute_force, random_problem

from lpopt.problem import CoverageProblem
from lpopt.solvers.probe import _safe_bound, band_order, prove_budget


def _triangles(k: int, costs=None) -> CoverageProblem:
    """``k`` disjoint odd cycles: rows {a,b}, {b,c}, {c,a}. LP 1.5 each, optimum 2 each."""
    rows, cols = [], []
    for t in range(k):
        a, b, c = 3 * t, 3 * t + 1, 3 * t + 2
        for i, (u, v) in enumerate([(a, b), (b, c), (c, a)]):
            rows += [3 * t + i] * 2
            cols += [u, v]
    m = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * k, 3 * k))
    return CoverageProblem(m, None, costs, name=f"triangles{k}")


@pytest.mark.parametrize("workers", [1, 2])
def test_proves_the_integrality_gap_of_disjoint_odd_cycles(workers):
    p = _triangles(4)  # LP 6, optimum 8: HiGHS would branch, the probe needs no branch
    assert brute_force(p) == 8
    r = prove_budget(p, 7, block_mass=1.5, workers=workers)
    assert r.proven and r.lower_bound == 8
    assert r.tightened >= 1 and r.n_blocks == 4
    # at the optimum itself there is nothing to prove
    r8 = prove_budget(p, 8, block_mass=1.5, workers=workers)
    assert not r8.proven
    assert r8.lower_bound is None or r8.lower_bound <= 8 + 1e-6


def test_a_budget_below_the_lp_is_proven_by_the_lp_alone():
    r = prove_budget(_triangles(3), 4)
    assert r.proven and r.lower_bound == 5 and r.tightened == 0
    assert "LP bound alone" in r.message


@pytest.mark.parametrize("seed", range(40))
def test_never_proves_a_budget_that_a_placement_meets(seed):
    kind = ("unit", "integer", "real")[seed % 3]
    p = random_problem(seed, n_rows=14, n_cols=12, density=0.3, cover=1 + seed % 3,
                       kind=kind)
    opt = brute_force(p)
    assert opt is not None
    for mass in (1.0, 2.5):
        r = prove_budget(p, opt, block_mass=mass, workers=1 + seed % 2)
        assert not r.proven, (seed, mass, r)
        if r.lower_bound is not None:
            assert r.lower_bound <= opt + 1e-6
        below = prove_budget(p, opt - (1 if kind != "real" else 1e-3), block_mass=mass,
                             workers=1 + seed % 2)
        # a proof below the optimum is allowed, never a bound above it
        if below.lower_bound is not None:
            assert below.lower_bound <= opt + 1e-6, (seed, mass, below)
        if below.proven and kind != "real":
            assert below.lower_bound == opt


def test_safe_bound_is_valid_for_any_multipliers():
    p = random_problem(3, n_rows=12, n_cols=10, density=0.3, cover=2, kind="integer")
    opt = brute_force(p)
    blk = np.arange(p.n_cols) % 3
    lo, hi = np.zeros(3), np.bincount(blk).astype(float)
    rng = np.random.default_rng(0)
    for _ in range(200):
        y = rng.normal(0, 5, p.n_rows + 1 + 3)
        # the cheapest placement obeys every row, the budget opt and the trivial block rows
        assert _safe_bound(p, blk, p.costs, y, budget=opt, lo=lo, hi=hi) <= opt + 1e-9
        assert _safe_bound(p, blk, p.costs, y, budget=None, lo=lo, hi=hi) <= opt + 1e-9


def test_band_order_follows_a_band():
    # rows are windows of 5 consecutive columns, columns shuffled: RCM recovers the line
    n = 60
    rng = np.random.default_rng(1)
    perm = rng.permutation(n)
    rows = [perm[i:i + 5] for i in range(n - 4)]
    m = sp.lil_matrix((len(rows), n))
    for i, r in enumerate(rows):
        m[i, r] = 1
    p = CoverageProblem(m.tocsr(), None, None)
    order = band_order(p)
    assert sorted(order.tolist()) == list(range(n))
    pos = np.empty(n, dtype=int)
    pos[order] = np.arange(n)
    line = pos[perm]  # position in the RCM order of the i-th column along the band
    assert abs(np.corrcoef(line, np.arange(n))[0, 1]) > 0.99


def test_highs_after_lagrangian_is_proven_optimal_by_the_probe():
    from lpopt.problem import check_feasible
    from lpopt.solvers import Status, solve

    p = _triangles(4)
    r = solve(p, "highs", seed=0, options={"warm_start": "lagrangian", "probe": True,
                                           "probe_block_mass": 1.5})
    assert r.status is Status.OPTIMAL and r.objective == 8 and r.lower_bound == 8
    assert check_feasible(p, r.selected).ok
    assert r.info["probe"]["proven"] and r.info["highs_skipped"]
    # off, or 'auto' on a small matrix: HiGHS proves it by branching, no probe runs
    for probe in (False, "auto"):
        r = solve(p, "highs", seed=0, options={"warm_start": "lagrangian", "probe": probe})
        assert r.status is Status.OPTIMAL and r.objective == 8
        assert "probe" not in r.info


@pytest.mark.parametrize("bad", [{"probe": "yes"}, {"probe_share": 1.0},
                                 {"probe_block_mass": 0}, {"probe_block_mass": True}])
def test_bad_probe_options_are_refused(bad):
    from lpopt.errors import InputError
    from lpopt.solvers import solve

    with pytest.raises(InputError, match=next(iter(bad))):
        solve(_triangles(2), "highs", options={"warm_start": "lagrangian", **bad})


def test_each_probe_lp_gets_its_own_time_limit():
    # HiGHS measures time_limit against the run time summed over an object's runs: without
    # the offset, a long proof's later LPs would stop at once ("time limit reached")
    from lpopt.solvers.probe import _Model

    p = _triangles(6)
    model = _Model(p, np.arange(p.n_cols) // 3, budget=11.0)
    for _ in range(300):
        status, v, _ = model.solve(model.costs, False, 0.05)
        assert status == "ok"
    assert model.h.getRunTime() > 0.05
