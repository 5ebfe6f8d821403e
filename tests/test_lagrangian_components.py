"""Each component of the Lagrangian method on its own (``lpopt.solvers.lagrangian.*``).

The checks here use their own dense-matrix arithmetic (``_dense_cover``, ``_optimum``), not
the package's: a component is judged by an independent computation of what it claims.
The last test pins fixed-iteration runs on shipped OR-Library instances to the answers the
single-module implementation (before the package, commit fc36712) gave.
"""

from __future__ import annotations

import hashlib
import itertools
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lpopt.orlib import read_orlib
from lpopt.problem import CoverageProblem
from lpopt.solvers import solve
from lpopt.solvers.lagrangian import lagrangian, lagrangian_bound
from lpopt.solvers.lagrangian.budget import Budget, Stop
from lpopt.solvers.lagrangian.cft import ThreePhase
from lpopt.solvers.lagrangian.core import Core
from lpopt.solvers.lagrangian.driver import Search
from lpopt.solvers.lagrangian.dual import (
    StepRule,
    _step_factor,
    _subgradient,
    initial_multipliers,
    value,
)
from lpopt.solvers.lagrangian.layers import build_layers, layers_wanted
from lpopt.solvers.lagrangian.local_search import improve
from lpopt.solvers.lagrangian.lp_start import lp_roundings
from lpopt.solvers.lagrangian.options import _parse_options
from lpopt.solvers.lagrangian.primal import greedy_on_lagrangian_costs
from lpopt.solvers.lagrangian.state import Arrays, Context, Incumbent
from lpopt.solvers.lagrangian.weighting import (
    WeightingSearch,
    _weighting_search,
    start_state,
)

ORLIB = Path(__file__).parent / "data" / "orlib"
SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------ independent helpers

def _instance(seed, n_rows=40, n_cols=30, density=0.15, cover=1, kind="integer"):
    """A random multicover: every row has a column; costs unit, integer or real."""
    rng = np.random.default_rng(seed)
    dense = (rng.random((n_rows, n_cols)) < density).astype(np.int64)
    dense[np.arange(n_rows), rng.integers(0, n_cols, n_rows)] = 1
    costs = {"unit": np.ones(n_cols), "integer": rng.integers(1, 25, n_cols).astype(float),
             "real": np.round(rng.uniform(0.2, 4.0, n_cols), 3)}[kind]
    return CoverageProblem(dense, None, costs, name=f"c{seed}").with_cover(cover)[0]


def _instance_by_seed(seed, **kwargs):
    """:func:`_instance` with unit, integer or real costs as ``seed % 3``."""
    return _instance(seed, kind=("unit", "integer", "real")[seed % 3], **kwargs)


def _greedy_mask(arrays: Arrays) -> np.ndarray:
    """A feasible start: the greedy on the plain costs (u = 0)."""
    sel = np.zeros(arrays.n_cols, bool)
    greedy_on_lagrangian_costs(arrays, arrays.need.copy(), np.ones(arrays.n_cols, bool),
                               np.zeros(arrays.n_rows), sel)
    return sel


def _dense_cover(p: CoverageProblem, mask) -> np.ndarray:
    return p.matrix.toarray().astype(np.int64) @ np.asarray(mask, dtype=np.int64)


def _feasible(p: CoverageProblem, mask) -> bool:
    return bool(np.all(_dense_cover(p, mask) >= p.need))


def _optimum(p: CoverageProblem) -> float:
    """The cheapest feasible subset, by enumerating all of them."""
    best = np.inf
    for bits in itertools.product((False, True), repeat=p.n_cols):
        if _feasible(p, bits):
            best = min(best, float(p.costs[np.array(bits, dtype=bool)].sum()))
    return best


def _opts(p: CoverageProblem, options: dict | None, time_limit=None) -> dict:
    """Parsed options, as :func:`lagrangian` parses them."""
    return _parse_options(options, time_limit, bool(np.all(p.costs == p.costs[0])))


def _context(p: CoverageProblem, time_limit=None, seed=0, **options) -> Context:
    return Context.start(p, _opts(p, options or None, time_limit), time_limit, seed)


@st.composite
def tiny_problems(draw):
    """Up to 10 columns: small enough to enumerate every subset."""
    seed = draw(st.integers(0, 2**32 - 1))
    return _instance(seed, n_rows=draw(st.integers(1, 12)), n_cols=draw(st.integers(1, 10)),
                     density=draw(st.sampled_from([0.2, 0.4, 0.7])),
                     cover=draw(st.integers(1, 3)),
                     kind=draw(st.sampled_from(["unit", "integer", "real"])))


# ------------------------------------------------------------------ state

@pytest.mark.parametrize("seed", range(4))
def test_arrays_name_the_structure_and_count_the_cover(seed):
    p = _instance(seed, cover=1 + seed % 3)
    a = Arrays.of(p)
    assert (a.n_rows, a.n_cols) == (p.n_rows, p.n_cols)
    dense = p.matrix.toarray()
    for i in range(p.n_rows):
        assert a.row_cols[a.row_ptr[i]:a.row_ptr[i + 1]].tolist() == \
            np.flatnonzero(dense[i]).tolist()
    for j in range(p.n_cols):
        assert a.col_rows[a.col_ptr[j]:a.col_ptr[j + 1]].tolist() == \
            np.flatnonzero(dense[:, j]).tolist()
    mask = np.random.default_rng(seed).random(p.n_cols) < 0.4
    assert a.coverage(mask).tolist() == _dense_cover(p, mask).tolist()
    assert a.covers(mask) == _feasible(p, mask)
    assert a.residual_need(mask).tolist() == \
        np.maximum(p.need - _dense_cover(p, mask), 0).tolist()
    cols = np.flatnonzero(~mask).astype(np.int64)
    sub = Arrays.of_columns(p, cols, a.need)
    assert sub.n_cols == cols.size and sub.costs.tolist() == p.costs[cols].tolist()
    assert sub.coverage(np.ones(cols.size, bool)).tolist() == \
        _dense_cover(p, ~mask).tolist()


def test_incumbent_keeps_the_cheaper_placement_and_rounds_the_bound_up():
    costs = np.array([3.0, 2.0, 4.0])
    inc = Incumbent(costs, integral=True, mip_rel_gap=0.0, started=time.perf_counter())
    assert inc.lower_bound() is None and not inc.is_proven() and inc.proof_threshold() == np.inf
    assert inc.offer([0, 2], "a") and inc.cost == 7.0 and inc.columns.tolist() == [0, 2]
    assert not inc.offer([2, 0], "b") and inc.source == "a"       # not cheaper
    assert inc.offer([1, 2], "c") and inc.cost == 6.0
    inc.offer_bound(5.2, np.zeros(2))
    inc.offer_bound(4.0, np.ones(2))                                # smaller: ignored
    assert inc.bound == 5.2 and inc.lower_bound() == 6.0 and inc.is_proven()
    assert inc.proof_threshold() == pytest.approx(5.0 + 2e-6)
    real = Incumbent(np.array([1.5, 2.5]), integral=False, mip_rel_gap=0.5, started=0.0)
    real.offer([1], "x")
    real.offer_bound(1.0, np.zeros(1))
    assert real.lower_bound() == 1.0 and not real.is_proven()    # gap (2.5 - 1) / 2.5
    real.offer_bound(1.5, np.zeros(1))
    assert real.is_proven()                                      # gap 0.4 <= 0.5
    assert real.proof_threshold() == pytest.approx(1.25)         # 2.5 (1 - 0.5)


# ------------------------------------------------------------------ dual

@settings(max_examples=60, **SETTINGS)
@given(tiny_problems(), st.integers(0, 2**32 - 1), st.sampled_from([0.1, 1.0, 10.0]))
def test_lagrangian_value_is_a_lower_bound_on_the_enumerated_optimum(p, seed, scale):
    u = np.random.default_rng(seed).exponential(scale, p.n_rows)
    lval = value(Arrays.of(p), u)
    dense = p.matrix.toarray()
    by_formula = p.need @ u + np.minimum(0.0, p.costs - dense.T @ u).sum()
    assert lval == pytest.approx(by_formula, rel=1e-12, abs=1e-12)
    assert lval == lagrangian_bound(p, u)
    assert lval <= _optimum(p) + 1e-9


@pytest.mark.parametrize("seed", range(6))
def test_the_subgradient_matches_finite_differences_of_l(seed):
    p = _instance(seed, n_rows=30, n_cols=25, density=0.2, cover=1 + seed % 3, kind="real")
    a = Arrays.of(p)
    u = np.random.default_rng(seed).uniform(0.05, 1.5, p.n_rows)
    rcost = np.empty(p.n_cols)
    value(a, u, rcost)
    s = np.empty(p.n_rows)
    norm = _subgradient(a.col_ptr, a.col_rows, a.need.astype(float), u, rcost, s)
    assert norm == pytest.approx(float(s @ s))
    h = 1e-7
    checked = 0
    for i in range(p.n_rows):
        cols = a.row_cols[a.row_ptr[i]:a.row_ptr[i + 1]]
        if np.min(np.abs(rcost[cols])) < 10 * h:
            continue          # a kink of L within the step: no derivative there
        e = np.zeros(p.n_rows)
        e[i] = h
        fd = (value(a, u + e) - value(a, u - e)) / (2 * h)
        assert fd == pytest.approx(s[i], abs=1e-5), i
        checked += 1
    assert checked >= p.n_rows // 2


def test_the_subgradient_is_projected_on_u_at_least_zero():
    p = _instance(3, n_rows=20, n_cols=15, density=0.5, kind="real")
    a = Arrays.of(p)
    u = np.zeros(p.n_rows)
    u[::2] = 5.0                      # large: many columns with rc < 0, rows over-covered
    rcost = np.empty(p.n_cols)
    value(a, u, rcost)
    s = np.empty(p.n_rows)
    _subgradient(a.col_ptr, a.col_rows, a.need.astype(float), u, rcost, s)
    raw = p.need - p.matrix.toarray()[:, rcost < 0].sum(axis=1)
    assert np.all(s[u > 0] == raw[u > 0])
    assert np.all(s[u == 0] == np.maximum(raw[u == 0], 0))


def test_the_step_factor_rule():
    assert _step_factor(np.array([10.0, 9.0, 10.0]), 0.4) == 0.2            # spread 10 %
    assert _step_factor(np.array([10.0, 10.00001, 10.0]), 0.4) == pytest.approx(0.6)
    assert _step_factor(np.array([10.0, 10.00001]), 1.9) == 2.0               # capped at 2
    assert _step_factor(np.array([10.0, 10.05]), 0.4) == 0.4                 # in between


@pytest.mark.parametrize("seed", range(4))
def test_step_rule_keeps_the_best_bound_and_its_multipliers(seed):
    p = _instance(seed, n_rows=12, n_cols=10, density=0.3, cover=1 + seed % 2)
    a = Arrays.of(p)
    u = initial_multipliers(a)
    rule = StepRule(0.5, u)
    rcost, s = np.empty(p.n_cols), np.empty(p.n_rows)
    need = a.need.astype(float)
    first, flag = rule.steps(a, need, np.ones(p.n_cols, bool), u, _optimum(p), np.inf, 60,
                             rcost, s)
    assert 1 <= first <= 60 and flag in (0, 1) and (flag == 1) == (first < 60)
    assert rule.best == pytest.approx(value(a, rule.best_u), rel=1e-12, abs=1e-12)
    assert rule.best <= _optimum(p) + 1e-9 and np.all(u >= 0)
    done, flag = rule.steps(a, need, np.ones(p.n_cols, bool), u, 1.0, -np.inf, 5, rcost, s)
    assert (done, flag) == (1, 2)                        # stop_at reached at once
    assert rule.state[2] == first + 1                    # steps counted across calls


# ------------------------------------------------------------------ primal greedy

def _cft_scores(p, resid, active, u, selected):
    """CFT's greedy scores the slow way (inf where a column cannot be picked)."""
    dense = p.matrix.toarray().astype(bool)
    scores = np.full(p.n_cols, np.inf)
    for j in range(p.n_cols):
        open_rows = dense[:, j] & (resid > 0)
        mu = int(open_rows.sum())
        if selected[j] or not active[j] or mu == 0:
            continue
        gamma = p.costs[j] - float(np.sum(u[open_rows]))
        scores[j] = gamma / mu if gamma > 0 else gamma * mu
    return scores


@pytest.mark.parametrize("seed", range(8))
def test_the_greedy_picks_the_least_cft_score_every_time(seed):
    p = _instance_by_seed(seed + 9, n_rows=25, n_cols=20, density=0.2, cover=1 + seed % 3)
    a = Arrays.of(p)
    rng = np.random.default_rng(seed)
    u = np.zeros(p.n_rows) if seed % 4 == 0 else rng.exponential(3.0, p.n_rows)  # u = 0: ties
    active = rng.random(p.n_cols) < 0.9
    sel = np.zeros(p.n_cols, bool)
    picks, n_open = greedy_on_lagrangian_costs(a, a.need.copy(), active, u, sel)
    # replay the picks: each has the least score of its turn (up to the rounding of the
    # kernel's incremental scores), the lowest index of the least when they tie exactly
    resid, taken = a.need.copy(), np.zeros(p.n_cols, bool)
    for j in picks:
        scores = _cft_scores(p, resid, active, u, taken)
        least = scores.min()
        assert scores[j] <= least + 1e-9 * max(1.0, abs(least))
        if seed % 4 == 0:
            assert j == np.flatnonzero(scores == least)[0]
        taken[j] = True
        resid = np.maximum(resid - p.matrix.toarray()[:, j], 0)
    assert n_open == int(np.count_nonzero(resid))
    if n_open:          # rows left open: no active column covers one of them
        assert np.all(np.isinf(_cft_scores(p, resid, active, u, taken)))
    assert sel.tolist() == taken.tolist()
    assert (n_open == 0) == _feasible(p, sel)


@settings(max_examples=60, **SETTINGS)
@given(tiny_problems(), st.integers(0, 2**32 - 1))
def test_the_greedy_returns_a_feasible_cover_with_the_fixed_columns(p, seed):
    a = Arrays.of(p)
    rng = np.random.default_rng(seed)
    fixed = rng.random(p.n_cols) < 0.3
    sel = fixed.copy()
    picks, n_open = greedy_on_lagrangian_costs(a, a.residual_need(fixed), ~fixed,
                                               rng.exponential(1.0, p.n_rows), sel)
    assert n_open == 0 and _feasible(p, sel)
    assert np.all(sel[fixed]) and not np.any(fixed[picks])


# ------------------------------------------------------------------ local search

@settings(max_examples=80, **SETTINGS)
@given(tiny_problems(), st.integers(0, 2**32 - 1), st.integers(1, 5))
def test_local_search_never_costs_more_and_keeps_feasibility(p, seed, passes):
    a = Arrays.of(p)
    rng = np.random.default_rng(seed)
    sel = rng.random(p.n_cols) < 0.7
    greedy_on_lagrangian_costs(a, a.residual_need(sel), ~sel, np.zeros(p.n_rows), sel)
    assert _feasible(p, sel)
    before = float(p.costs[sel].sum())
    saved = improve(a, sel, rng.permutation(p.n_cols), passes)
    after = float(p.costs[sel].sum())
    assert _feasible(p, sel)
    assert after <= before + 1e-9 and saved == pytest.approx(before - after, abs=1e-9)


# ------------------------------------------------------------------ weighting search

@pytest.mark.parametrize("seed", range(4))
def test_weighting_search_offers_only_cheaper_feasible_placements(seed):
    p = _instance_by_seed(seed + 21, n_rows=40, n_cols=30, density=0.12, cover=1 + seed % 2)
    a = Arrays.of(p)
    start = np.ones(p.n_cols, bool)
    state = start_state(a, start)
    assert state.cover.tolist() == _dense_cover(p, start).tolist()
    assert state.ints[0] == 0 and state.ints[1] == p.n_cols     # none short, all selected
    target = float(p.costs.sum())
    for call in range(3):
        out = np.zeros(p.n_cols, bool)
        found = _weighting_search(a.row_ptr, a.row_cols, a.col_ptr, a.col_rows, a.need,
                                  a.costs, *state, target, 300, call, out)
        if np.isfinite(found):
            assert _feasible(p, out) and found == pytest.approx(p.costs[out].sum())
            assert found < target
            target = found
        # the incremental cover is the cover of the current selection
        assert state.cover.tolist() == _dense_cover(p, state.selected).tolist()


def test_weighting_search_runs_the_steps_due_and_improves_the_incumbent():
    p = _instance(5, n_rows=40, n_cols=30, density=0.12, kind="unit")
    ctx = _context(p)
    ctx.incumbent.offer(np.arange(p.n_cols), "all")
    ws = WeightingSearch(ratio=3.0, on_full=True)
    ctx.budget.iterations, ctx.counters.greedy_runs = 10, 2
    ws.run_due(ctx, core=None)
    assert ws.steps == int(3.0 * (10 + 10 * 2))
    assert ctx.incumbent.cost < p.n_cols and _feasible(p, np.isin(np.arange(p.n_cols),
                                                                  ctx.incumbent.columns))
    ws.run_due(ctx, core=None)                 # nothing more is due
    assert ws.steps == 90


# ------------------------------------------------------------------ core

def test_the_core_keeps_the_incumbent_and_maps_its_columns():
    p = _instance(7, n_rows=10, n_cols=200, density=0.1, kind="integer")
    full = Arrays.of(p)
    inc = Incumbent(p.costs, True, 0.0, 0.0)
    inc.offer(np.flatnonzero(_greedy_mask(full)), "greedy")
    core = Core(p, full, enabled=True, per_row=1)
    u = initial_multipliers(full)
    lval = core.build(u, inc)
    assert lval == pytest.approx(value(full, u)) and inc.bound == lval
    assert core.n_pricings == 1 and core.sizes == [core.size] and core.size < p.n_cols
    assert set(inc.columns.tolist()) <= set(core.cols.tolist())
    assert core.arrays.n_cols == core.size
    assert core.mask_of(inc.columns).sum() == inc.columns.size
    assert core.cols[core.mask_of(inc.columns)].tolist() == inc.columns.tolist()
    arrays = core.arrays
    core.build(u, inc)                                   # same core: same arrays
    assert core.arrays is arrays and core.n_pricings == 2 and len(core.sizes) == 1
    outside = np.setdiff1d(np.arange(p.n_cols), core.cols)[:1]
    with pytest.raises(AssertionError, match="outside the core"):
        core.mask_of(outside)
    whole = Core(p, full, enabled=False, per_row=1)
    assert whole.build(u, inc) is None and whole.size == p.n_cols


# ------------------------------------------------------------------ budget

def test_the_budget_stops_for_each_reason_in_order():
    inc = Incumbent(np.array([1.0, 1.0]), True, 0.0, 0.0)
    b = Budget(None, 5)
    assert b.steps_left(3) == 3 and b.seconds_left() == np.inf
    b.check(inc, 4)
    assert b.steps_left(3) == 1
    b.check(inc, 1, iterations=False)                  # past the limit, not counted
    with pytest.raises(Stop):
        b.check(inc)
    assert b.stopped_by == "iterations" and b.steps_left(3) == 0
    late = Budget(0.0, None)                           # deadline already passed
    with pytest.raises(Stop):
        late.check(inc)
    assert late.stopped_by == "time" and late.seconds_left() <= 0
    inc.offer([0], "one")
    target = Budget(None, None)
    target.target = 1.0
    with pytest.raises(Stop):
        target.check(inc)
    assert target.stopped_by == "target"
    inc.offer_bound(1.0, np.zeros(1))                  # proven beats every other reason
    late = Budget(0.0, 0)
    with pytest.raises(Stop):
        late.check(inc)
    assert late.stopped_by == "proof"


# ------------------------------------------------------------------ phases, layers, LP

@pytest.mark.parametrize("pi", [0.2, 0.5, 0.9])
def test_refinement_fixes_part_of_the_incumbent_covering_pi_of_the_rows(pi):
    p = _instance(11, n_rows=50, n_cols=40, density=0.1, cover=2)
    ctx = _context(p)
    core = Core(p, ctx.full, enabled=False, per_row=5)
    core.build(None, ctx.incumbent)
    sel = _greedy_mask(ctx.full)
    ctx.incumbent.offer(np.flatnonzero(sel), "greedy")
    phases = ThreePhase(ctx, core, WeightingSearch(0.0, False))
    fixed = phases.refinement_fixing(initial_multipliers(ctx.full), pi)
    assert np.all(sel[fixed]) and fixed.any()
    satisfied = _dense_cover(p, fixed) >= p.need
    assert satisfied.sum() >= pi * p.n_rows or fixed.sum() == sel.sum()


@pytest.mark.parametrize("cover", [2, 3])
def test_layers_stack_set_covers_into_a_multicover(cover):
    p = _instance(13, n_rows=30, n_cols=40, density=0.15, cover=cover)
    ctx = _context(p, layers=True, lp_init=False)
    assert layers_wanted(ctx)
    calls = []

    def solve_sub(sub, opts, time_limit, seed, u0, x0, target):
        calls.append((sub.n_rows, int(sub.need.max()), opts["layers"]))
        r = solve(sub, "greedy")
        return r.selected, 7, 1

    assert build_layers(ctx, False, solve_sub) is None      # no LP: no u_1
    assert _feasible(p, np.isin(np.arange(p.n_cols), ctx.incumbent.columns))
    info = ctx.counters.layers
    assert len(info["built"]) == cover and info["cost"] == ctx.incumbent.cost
    assert calls[0][1] == 1 and all(not layers for _, _, layers in calls)
    assert ctx.budget.iterations == 7 * len(calls) and ctx.counters.greedy_runs == len(calls)
    assert not layers_wanted(_context(_instance(13, cover=1), layers=True))


def test_lp_roundings_offer_feasible_placements_only():
    p = _instance(17, n_rows=40, n_cols=30, density=0.12, cover=2, kind="real")
    ctx = _context(p)
    lp_roundings(ctx, np.random.default_rng(0).random(p.n_cols))
    assert ctx.incumbent.source == "LP rounding"
    assert _feasible(p, np.isin(np.arange(p.n_cols), ctx.incumbent.columns))


# ------------------------------------------------------------------ driver

@settings(max_examples=20, **SETTINGS)
@given(st.integers(0, 10**6), st.integers(1, 400))
def test_the_driver_respects_the_iteration_budget(seed, max_iterations):
    p = _instance_by_seed(seed, n_rows=60, n_cols=45, density=0.08, cover=1 + seed % 3)
    opts = {"max_iterations": max_iterations, "lp_init": False, "layers": False}
    search = Search(p, _opts(p, opts), None, seed)
    with pytest.raises(Stop):
        search.run()
    budget = search.ctx.budget
    assert budget.iterations <= max_iterations
    assert budget.stopped_by in ("iterations", "proof", "stall")
    r = lagrangian(p, seed=seed, options=opts)
    assert r.info["iterations"] == budget.iterations and r.info["stopped_by"] == budget.stopped_by


def test_the_driver_stops_at_the_deadline():
    p = _instance(19, n_rows=400, n_cols=300, density=0.02, cover=2, kind="unit")
    opts = {"lp_init": False, "layers": False, "max_stall_restarts": None}
    lagrangian(p, seed=0, options={**opts, "max_iterations": 50})   # compile first
    parsed = _opts(p, {**opts, "max_iterations": None}, 1.0)
    t0 = time.perf_counter()
    search = Search(p, parsed, 1.0, 0)
    with pytest.raises(Stop):
        search.run()
    elapsed = time.perf_counter() - t0
    assert search.ctx.budget.stopped_by in ("time", "proof")
    assert elapsed < 1.0 + 1.5      # one weighting chunk or phase step may overrun


#: Fixed-iteration runs and their answers from the single-module implementation (fc36712):
#: (instance, cover factor, seed, options, answer). ``selected_sha1``: the first 16 hex
#: digits of sha1 of the selected columns, comma-separated.
GOLDEN = [
    ("scp41", 2, 31, {"max_iterations": 5000, "lp_init": False, "layers": False,
                      "heuristic_iterations": 5, "max_stall_restarts": 2,
                      "refine_fraction": 0.6, "fix_fraction": 0.5},
     {"status": "FEASIBLE", "objective": 1153.0, "lower_bound": 1141.0, "n_selected": 111,
      "selected_sha1": "c139f1cb69b9c84c", "iterations": 5000,
      "best_bound": 1140.0033012695808, "greedy_runs": 48, "refinements": 6, "restarts": 0,
      "weighting_steps": 50000, "n_pricings": 0, "core_size": 1000,
      "best_source": "heuristic phase", "stopped_by": "iterations"}),
    ("scp41", 1, 34, {"max_iterations": 1000, "lp_init": False, "core": True,
                      "core_per_row": 1, "heuristic_iterations": 5, "max_stall_restarts": 2},
     {"status": "FEASIBLE", "objective": 434.0, "lower_bound": 411.0, "n_selected": 71,
      "selected_sha1": "53a07c74cf0ff2f4", "iterations": 1000,
      "best_bound": 410.0453630209831, "greedy_runs": 0, "refinements": 0, "restarts": 0,
      "weighting_steps": 10000, "n_pricings": 7, "core_size": 147, "best_source": "greedy",
      "stopped_by": "iterations"}),
    ("scpcyc06", 1, 24, {"max_iterations": 1000, "weighting_ratio": 20, "lp_init": False},
     {"status": "FEASIBLE", "objective": 60.0, "lower_bound": 48.0, "n_selected": 60,
      "selected_sha1": "95bde1368d892dd0", "iterations": 1000,
      "best_bound": 48.00000000000014, "greedy_runs": 101, "refinements": 0, "restarts": 0,
      "weighting_steps": 40200, "n_pricings": 0, "core_size": 192, "best_source": "greedy",
      "stopped_by": "iterations"}),
    ("scp41", 3, 13, {"max_iterations": 1000, "layers": True, "lp_init": False},
     {"status": "FEASIBLE", "objective": 2207.0, "lower_bound": 581.0, "n_selected": 163,
      "selected_sha1": "a565f67ab974dfe9", "iterations": 5901,
      "best_bound": 580.3682900432901, "greedy_runs": 1, "refinements": 0, "restarts": 0,
      "weighting_steps": 59010, "n_pricings": 0, "core_size": 1000, "best_source": "layers",
      "stopped_by": "iterations",
      "layers": {"built": [434.0, 908.0, 937.0], "layers": [418.0, 896.0, 937.0],
                 "union": 2279.0, "cost": 2207.0, "n_relayers": 3}}),
    ("rail516", 1, 8, {"max_iterations": 800},
     {"status": "FEASIBLE", "objective": 184.0, "lower_bound": 174.0, "n_selected": 157,
      "selected_sha1": "5347962060ac1dfe", "iterations": 800,
      "best_bound": 173.9806028369409, "greedy_runs": 0, "refinements": 0, "restarts": 0,
      "weighting_steps": 8000, "n_pricings": 8, "core_size": 2904,
      "best_source": "weighting search", "stopped_by": "iterations"}),
]


@pytest.mark.parametrize("name, cover, seed, options, want", GOLDEN,
                         ids=[f"{g[0]}-n{g[1]}-s{g[2]}" for g in GOLDEN])
def test_fixed_iteration_runs_give_the_answers_of_the_single_module(name, cover, seed,
                                                                    options, want):
    p = read_orlib(ORLIB / f"{name}.txt")
    if cover > 1:
        p = p.with_cover(cover)[0]
    r = solve(p, "lagrangian", seed=seed, options=options)
    sel = ",".join(map(str, r.selected))
    got = {"status": r.status.name, "objective": r.objective, "lower_bound": r.lower_bound,
           "n_selected": len(r.selected),
           "selected_sha1": hashlib.sha1(sel.encode()).hexdigest()[:16],
           **{k: r.info[k] for k in want if k in r.info and k != "layers"}}
    if "layers" in want:
        got["layers"] = {k: r.info["layers"][k] for k in want["layers"]}
    assert got == want
