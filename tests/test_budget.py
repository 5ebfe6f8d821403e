"""Budget mode: K markers that satisfy the most clause weight, exact and greedy.

Brute force over every set of at most K columns on small random instances is the reference;
on a small corridor the budget K equal to the minimum-cover optimum covers every clause and
K one less provably does not. The CLI is used end to end (``place --budget``, ``--pareto``).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _helpers import brute_force_budget, run_cli

from lpopt.budget import pareto_curve, place_budget
from lpopt.coverage import build_coverage
from lpopt.errors import InputError
from lpopt.placement import place_on_coverage
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.scenario import build_environment, load_scenario
from lpopt.solvers import Status
from lpopt.solvers.budget import max_coverage

SMALL = """name = "budget-corridor"
[floorplan]
kind = "corridor"
length_m = 40.0
[trajectories]
count = 10
[rgbd]
enabled = false
"""


def _value(problem, weights, selected):
    """Satisfied weight counted independently: dense column sums against the needs."""
    dense = problem.matrix.toarray().astype(int)
    cover = dense[:, list(selected)].sum(axis=1) if len(selected) else np.zeros(len(dense))
    return float(np.asarray(weights)[cover >= problem.need].sum())


def _instances(n, seed):
    rng = np.random.default_rng(seed)
    for t in range(n):
        R, C = int(rng.integers(3, 11)), int(rng.integers(2, 8))
        A = (rng.random((R, C)) < 0.35).astype(int)
        need = np.ones(R, int) if t % 2 == 0 else rng.integers(1, 3, R)
        need = np.minimum(need, np.maximum(A.sum(axis=1), 1))  # some rows stay uncoverable
        w = rng.integers(0, 5, R).astype(float) if t % 3 else rng.uniform(0, 3, R)
        yield CoverageProblem(A, need=need), w


@pytest.mark.parametrize("seed", range(3))
def test_exact_equals_brute_force_and_greedy_is_never_better(seed):
    for problem, w in _instances(12, seed):
        for k in range(4):
            best = brute_force_budget(problem, w, k)
            exact = max_coverage(problem, w, k, method="highs")
            greedy = max_coverage(problem, w, k, method="greedy")
            for res in (exact, greedy):
                assert res.n_selected <= k
                assert math.isclose(_value(problem, w, res.selected), res.value, abs_tol=1e-9)
                assert res.upper_bound >= best - 1e-9  # a valid bound
                assert 0.0 <= res.gap <= 1.0
            assert exact.status is Status.OPTIMAL
            assert math.isclose(exact.value, best, abs_tol=1e-9)
            assert greedy.value <= exact.value + 1e-9
            if greedy.status is Status.OPTIMAL:
                assert math.isclose(greedy.value, best, abs_tol=1e-9)


def test_greedy_bound_is_the_approximation_ratio_with_unit_needs():
    rng = np.random.default_rng(11)
    A = (rng.random((40, 12)) < 0.2).astype(int)
    w = rng.uniform(0.5, 2.0, 40)
    p = CoverageProblem(A)
    g = max_coverage(p, w, 3, method="greedy")
    reachable = w[A.sum(axis=1) > 0].sum()
    assert g.status is Status.FEASIBLE
    assert math.isclose(g.upper_bound, min(reachable, g.value / (1 - 1 / math.e)))
    assert g.upper_bound >= max_coverage(p, w, 3, method="highs").value - 1e-9


def test_time_limit_returns_the_best_placement_and_its_bound():
    rng = np.random.default_rng(2)
    A = (rng.random((2500, 250)) < 0.03).astype(int)
    w = rng.uniform(0.1, 1.0, 2500)
    p = CoverageProblem(A)
    res = max_coverage(p, w, 12, method="highs", time_limit=0.05)
    greedy = max_coverage(p, w, 12, method="greedy")
    assert res.status in (Status.LIMIT_REACHED, Status.OPTIMAL)
    assert res.n_selected <= 12 and res.value >= greedy.value - 1e-9  # warm start kept
    assert res.upper_bound >= res.value
    if res.status is Status.LIMIT_REACHED:
        assert res.gap > 0 or res.upper_bound == res.value


def test_bad_arguments():
    p = CoverageProblem([[1, 0], [0, 1]])
    with pytest.raises(InputError, match="budget mode supports"):
        max_coverage(p, [1, 1], 1, method="lp-round")
    with pytest.raises(InputError, match="--budget"):
        max_coverage(p, [1, 1], -1)
    with pytest.raises(InputError, match="weights"):
        max_coverage(p, [1, 1, 1], 1)


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    d = tmp_path_factory.mktemp("budget")
    (d / "small.toml").write_text(SMALL)
    scen = load_scenario(d / "small.toml")
    return d, scen, build_coverage(scen, show_progress=False)


def test_budget_at_the_optimum_covers_every_clause_and_one_less_does_not(corridor):
    """Criterion: K = minimum-cover optimum covers every clause; K - 1 provably not."""
    _, _, cov = corridor
    opt = place_on_coverage(cov, method="highs").placement
    assert opt.status is Status.OPTIMAL
    k = int(opt.objective)
    assert k >= 2
    at = place_budget(cov, k, method="highs")
    assert at.placement.status is Status.OPTIMAL
    assert check_feasible(cov.problem, at.placement.selected).ok
    assert at.satisfied.all() and at.within_xi.all()
    assert math.isclose(at.placement.value, cov.clause_weight.sum())
    below = place_budget(cov, k - 1, method="highs")
    assert below.placement.n_selected <= k - 1
    assert not check_feasible(cov.problem, below.placement.selected).ok
    # proven: HiGHS's bound with K - 1 markers is below the total weight
    assert below.placement.upper_bound < cov.clause_weight.sum() - 1e-9
    greedy = place_budget(cov, k - 1, method="greedy")
    assert greedy.placement.value <= below.placement.value + 1e-9


def test_pareto_curve_is_monotone_and_ends_at_full_coverage(corridor):
    _, _, cov = corridor
    k = int(place_on_coverage(cov, method="highs").placement.objective)
    curve = pareto_curve(cov, k, method="highs", show_progress=False)
    assert list(curve["budget"]) == list(range(k + 1))
    assert (np.diff(curve["covered_weight"]) >= -1e-9).all()
    assert (curve["n_markers"] <= curve["budget"]).all()
    assert curve["fraction_within_xi"].iloc[0] == 0.0  # every corridor path needs a marker
    assert curve["fraction_within_xi"].iloc[-1] == 1.0
    assert curve["weight_fraction"].iloc[-1] == 1.0
    assert (curve["upper_bound_fraction"] >= curve["weight_fraction"] - 1e-12).all()


def test_place_budget_cli_end_to_end(corridor):
    d, scen, cov = corridor
    env = {**os.environ, "LPOPT_CACHE_DIR": str(d / "cache")}
    for method in ("highs", "greedy"):
        out = d / f"b_{method}.csv"
        r = run_cli("place", d / "small.toml", "--budget", 2, "--method", method, "--out", out,
                    "--json", env=env)
        assert r.returncode == 0, r.stderr
        res = json.loads(r.stdout)
        placed = pd.read_csv(out)
        assert len(placed) == res["n_selected"] <= 2
        sel = placed["candidate"].to_numpy()
        np.testing.assert_allclose(placed[["x_m", "y_m"]].to_numpy(), cov.candidates[sel],
                                   atol=1e-6)
        value = _value(cov.problem, cov.clause_weight, sel)
        assert math.isclose(res["objective"], value)
        exact = place_budget(cov, 2, method="highs").placement.value
        assert value <= exact + 1e-9  # never better than the exact optimum
        meta = json.loads(Path(str(out) + ".meta.json").read_text())
        assert meta["mode"] == "budget" and meta["budget"] == 2
        assert meta["status"] == res["status"]
    # the Pareto CSV and figure, written together
    r = run_cli("place", d / "small.toml", "--pareto", d / "par.csv", "--out", d / "full.csv",
                "--json", env=env)
    assert r.returncode == 0, r.stderr
    curve = pd.read_csv(d / "par.csv")
    assert curve["fraction_within_xi"].iloc[-1] == 1.0
    assert len(curve) == json.loads(r.stdout)["n_selected"] + 1
    png = (d / "par.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    assert (d / "par.csv.meta.json").is_file()


def test_budget_cli_bad_input_is_one_line(corridor):
    d, _, _ = corridor
    env = {**os.environ, "LPOPT_CACHE_DIR": str(d / "cache")}
    r = run_cli("place", d / "small.toml", "--budget", 2, "--method", "lp-round", "--out",
                d / "x.csv", env=env)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "budget mode" in r.stderr and not (d / "x.csv").exists()
    r = run_cli("place", d / "small.toml", "--budget", 2, "--miss-prob", 0.4, "--out",
                d / "x.csv", env=env)
    assert r.returncode == 2 and "--miss-prob" in r.stderr


def test_budget_with_installed_markers_counts_them_free(corridor):
    d, scen, _ = corridor
    (d / "fixed.csv").write_text("x_m,y_m\n10.0,2.0\n")
    scen_f = scen.replace(candidates={"fixed_path": str(d / "fixed.csv")})
    env = build_environment(scen_f)
    cov_f = build_coverage(scen_f, env=env, show_progress=False)
    res = place_budget(cov_f, 1, method="highs", fixed=env.fixed_candidates)
    assert set(env.fixed_candidates.tolist()) <= set(res.placement.selected.tolist())
    assert res.n_added <= 1 and res.n_fixed == 1
    best = max(_value(cov_f.problem, cov_f.clause_weight,
                      list(env.fixed_candidates) + ([j] if j >= 0 else []))
               for j in range(-1, cov_f.n_candidates))
    assert math.isclose(res.placement.value, best)
