"""Fresh-path checks and placements that hold for the generator (lpopt.guarantee)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from scipy import stats

from lpopt.cli import main
from lpopt.errors import InputError
from lpopt.guarantee import (
    check_fresh_paths,
    clopper_pearson_upper,
    fresh_scenario,
    fresh_seed,
    merge_coverage,
    paths_for_guarantee,
    place_with_guarantee,
)
from lpopt.placement import place_on_coverage, write_placement_csv
from lpopt.problem import check_feasible
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.coverage import build_coverage
from lpopt.verify import verify_placement


# -- the bound --------------------------------------------------------------------------------

@pytest.mark.parametrize("k,n,c", [(0, 1, 0.95), (0, 2995, 0.95), (1, 10, 0.9), (3, 1000, 0.95),
                                   (10, 1000, 0.99), (499, 1000, 0.5), (7, 8, 0.95)])
def test_clopper_pearson_is_the_beta_quantile(k, n, c):
    assert clopper_pearson_upper(k, n, c) == pytest.approx(stats.beta.ppf(c, k + 1, n - k),
                                                           rel=1e-9, abs=1e-12)


def test_clopper_pearson_definition_and_edges():
    # the bound is the p at which seeing <= k violations has probability exactly 1 - C
    for k, n in ((0, 50), (2, 50), (20, 300)):
        p = clopper_pearson_upper(k, n, 0.95)
        assert stats.binom.cdf(k, n, p) == pytest.approx(0.05, rel=1e-6)
    assert clopper_pearson_upper(5, 5) == 1.0
    ups = [clopper_pearson_upper(k, 100) for k in range(101)]
    assert all(a < b for a, b in zip(ups, ups[1:-1])) and ups[-1] == 1.0
    for bad in ((-1, 5), (6, 5), (0, 0)):
        with pytest.raises(InputError):
            clopper_pearson_upper(*bad)
    with pytest.raises(InputError):
        clopper_pearson_upper(0, 5, 1.0)


def test_clopper_pearson_covers_at_its_level():
    """Over many binomial draws the bound lies below the true p at most 1 - C of the time."""
    rng = np.random.default_rng(11)
    for p in (0.002, 0.03, 0.2):
        ks = rng.binomial(400, p, size=2000)
        below = np.mean([clopper_pearson_upper(int(k), 400, 0.9) < p for k in ks])
        assert below <= 0.1 + 3 * math.sqrt(0.1 * 0.9 / 2000)


def test_paths_for_guarantee_is_the_smallest_sufficient_n():
    for eps, c in ((0.001, 0.95), (0.01, 0.95), (0.05, 0.99), (0.2, 0.5)):
        n = paths_for_guarantee(eps, c)
        assert (1 - eps) ** n <= 1 - c < (1 - eps) ** (n - 1)
        assert clopper_pearson_upper(0, n, c) <= eps < clopper_pearson_upper(0, n - 1, c)
    with pytest.raises(InputError):
        paths_for_guarantee(0.0, 0.95)


# -- fresh batches ----------------------------------------------------------------------------

def test_fresh_seed_is_reproducible_distinct_and_never_the_sample_seed():
    s = load_scenario("clinic")
    seeds = [fresh_seed(s, 0, r) for r in range(50)] + [fresh_seed(s, 1, r) for r in range(50)]
    assert len(set(seeds)) == len(seeds)
    assert s.trajectories.seed not in seeds
    assert fresh_seed(s, 3, 2) == fresh_seed(s, 3, 2)


def test_fresh_scenario_keeps_the_building_and_draws_iid():
    s = load_scenario("corridor")
    f = fresh_scenario(s, 7, 3)
    assert (f.trajectories.count, f.trajectories.seed, f.trajectories.sampling) == (7, 3, "iid")
    for sec in ("floorplan", "robot", "noise", "camera", "rgbd", "placement", "candidates"):
        assert getattr(f, sec) == getattr(s, sec)
    assert f.name == s.name
    csv = s.replace(trajectories={"kind": "csv", "path": "x.csv"})
    with pytest.raises(InputError, match="no generator"):
        fresh_scenario(csv, 10, 0)


def _small_corridor(count=4, length=30.0):
    s = load_scenario("corridor").replace(floorplan={"length_m": length},
                                          trajectories={"count": count})
    return with_sensors(s, False)


def test_fresh_paths_differ_by_seed_and_repeat_with_a_seed():
    s = _small_corridor()
    a = build_environment(fresh_scenario(s, 6, 1)).trajectories
    b = build_environment(fresh_scenario(s, 6, 1)).trajectories
    c = build_environment(fresh_scenario(s, 6, 2)).trajectories
    assert all(np.array_equal(x.xy, y.xy) for x, y in zip(a, b))
    assert not all(np.array_equal(x.xy, y.xy) for x, y in zip(a, c))


def test_merge_coverage_feasibility_is_both_feasibilities():
    s = _small_corridor()
    cov_a = build_coverage(s, show_progress=False)
    f = fresh_scenario(s, 6, 5)
    cov_b = build_coverage(f, show_progress=False)
    m = merge_coverage(cov_a, cov_b)
    assert m.n_clauses == cov_a.n_clauses + cov_b.n_clauses
    assert m.n_trajectories == cov_a.n_trajectories + cov_b.n_trajectories
    rng = np.random.default_rng(0)
    for _ in range(40):
        sel = np.flatnonzero(rng.random(cov_a.n_candidates) < 0.3)
        both = (check_feasible(cov_a.problem, sel).ok
                and check_feasible(cov_b.problem, sel).ok)
        assert check_feasible(m.problem, sel).ok == both
    # the incidence maps b's rows to b's trajectories, shifted
    within = m.trajectories_within(np.zeros(m.n_clauses, bool))
    assert within.shape == (m.n_trajectories,)


# -- constraint generation --------------------------------------------------------------------

@pytest.fixture(scope="module")
def guaranteed():
    s = _small_corridor()
    cov = build_coverage(s, show_progress=False)
    res = place_with_guarantee(s, cov, eps=0.05, confidence=0.9, method="highs", seed=0,
                               max_rounds=8)
    return s, cov, res


def test_guarantee_stops_and_certifies_with_an_unused_check_batch(guaranteed):
    s, cov, res = guaranteed
    assert 1 <= len(res.rounds) <= 8
    assert res.certified, res.statement()
    last = res.rounds[-1]
    assert last.n_violating == 0 and last.added == ()
    # batch sizes follow the alpha-spending of the module docstring
    for r in res.rounds:
        assert r.alpha == pytest.approx(0.1 / 2 ** r.round)
        assert r.check_paths == paths_for_guarantee(0.05, 1 - r.alpha)
    # the certifying batch was never used to build: its seed is none of the build seeds,
    # and the placement's clauses come from the sample and the earlier rounds' violators only
    build_seeds = {s.trajectories.seed} | {r.check_seed for r in res.rounds[:-1]}
    assert last.check_seed not in build_seeds
    assert res.coverage.n_trajectories == cov.n_trajectories + sum(len(r.added)
                                                                  for r in res.rounds)
    assert res.added_paths == sum(len(r.added) for r in res.rounds)
    assert "at most 0.05" in res.statement() and "confidence 0.9" in res.statement()


def test_guarantee_placement_is_feasible_on_every_batch_it_used(guaranteed):
    s, cov, res = guaranteed
    sel = res.outcome.placement.selected
    assert check_feasible(res.coverage.problem, sel).ok
    xy = np.asarray(cov.candidates)[sel]
    assert verify_placement(s, xy, show_progress=False).n_violating == 0
    for r in res.rounds:
        if not r.added:
            continue
        batch = fresh_scenario(s, r.check_paths, r.check_seed)
        env = build_environment(batch)
        sub = dataclasses.replace(env, trajectories=tuple(env.trajectories[i] for i in r.added))
        assert verify_placement(batch, xy, env=sub, show_progress=False).n_violating == 0
    # and the certifying batch itself, drawn again, shows no violation
    last = res.rounds[-1]
    chk = check_fresh_paths(s, xy, n_paths=last.check_paths, seed=last.check_seed)
    assert chk.n_violating == 0


def test_augment_only_adds_markers_and_bounds_the_union(guaranteed):
    s, cov, res = guaranteed
    assert res.strategy == "augment"
    assert all(r.dropped_markers == () for r in res.rounds)
    sizes = [r.n_markers for r in res.rounds]
    assert sizes == sorted(sizes)
    assert sizes[-1] == len(res.outcome.placement.selected)
    assert sum(len(r.new_markers) for r in res.rounds) == sizes[-1]
    plain = place_on_coverage(cov, method="highs").placement
    pl = res.outcome.placement
    assert pl.objective == len(pl.selected) >= plain.objective
    if len(res.rounds) > 1:  # the exact problem over the same clauses bounds it from below
        union = pl.info["union"]
        assert plain.objective <= union["lower_bound"] <= union["objective"] <= pl.objective
        assert pl.lower_bound == union["lower_bound"]
        assert (pl.status.name == "OPTIMAL") == (pl.lower_bound == pl.objective)


def test_resolve_strategy_reoptimises_every_round():
    s = _small_corridor()
    cov = build_coverage(s, show_progress=False)
    res = place_with_guarantee(s, cov, eps=0.05, confidence=0.9, strategy="resolve",
                               max_rounds=4)
    assert res.strategy == "resolve" and 1 <= len(res.rounds) <= 4
    # each round's problem holds the previous one's clauses: its optimum never drops
    objs = [r.objective for r in res.rounds if r.status == "OPTIMAL"]
    assert objs == sorted(objs)
    assert check_feasible(res.coverage.problem, res.outcome.placement.selected).ok
    with pytest.raises(InputError, match="strategy"):
        place_with_guarantee(s, cov, eps=0.05, strategy="other")


def test_guarantee_gives_up_after_max_rounds_without_certifying():
    s = _small_corridor()
    cov = build_coverage(s, show_progress=False)
    res = place_with_guarantee(s, cov, eps=0.05, confidence=0.9, method="greedy",
                               max_rounds=1)
    if res.rounds[0].n_violating:  # the 4-path sample does not hold for random offsets
        assert not res.certified and res.status == "NOT_CERTIFIED"
        assert "not certified" in res.statement()
    assert len(res.rounds) == 1


def test_guarantee_with_a_failing_solver_ends_not_certified():
    s = _small_corridor()
    cov = build_coverage(s, show_progress=False)

    def no_placement(c, **kw):
        out = place_on_coverage(c, **kw)
        pl = dataclasses.replace(out.placement, selected=None)
        return dataclasses.replace(out, placement=pl)

    res = place_with_guarantee(s, cov, eps=0.1, solve=no_placement)
    assert not res.certified and len(res.rounds) == 1 and res.rounds[0].check_paths == 0


# -- the command line -------------------------------------------------------------------------

def _scenario_file(tmp_path, count=4):
    p = tmp_path / "short.toml"
    p.write_text('name = "short"\n[floorplan]\nkind = "corridor"\nwidth_m = 4.0\n'
                 f'length_m = 30.0\n[trajectories]\nkind = "straight"\ncount = {count}\n')
    return p


def test_verify_paths_needs_no_force_and_prints_the_bound(tmp_path):
    scen = _scenario_file(tmp_path)
    out = tmp_path / "p.csv"
    r = CliRunner().invoke(main, ["place", str(scen), "--no-rgbd", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["verify", str(scen), str(out), "--no-rgbd", "--paths", "40",
                                  "--seed", "3", "--json"])
    assert r.exit_code in (0, 3), r.output
    d = json.loads(r.stdout)
    fp = d["fresh_paths"]
    assert d["paths"] == "fresh" and fp["n_paths"] == 40 and fp["seed"] == 3
    k = fp["n_violating"]
    assert k == d["n_violating"]
    assert fp["upper_bound"] == pytest.approx(
        1.0 if k == 40 else stats.beta.ppf(0.95, k + 1, 40 - k))
    assert (r.exit_code == 3) == (k > 0)
    r = CliRunner().invoke(main, ["verify", str(scen), str(out), "--no-rgbd", "--paths", "40",
                                  "--seed", "3"])
    assert "fresh paths:" in r.stdout and "Clopper-Pearson" in r.stdout
    # on its own sample it says so
    r = CliRunner().invoke(main, ["verify", str(scen), str(out), "--no-rgbd"])
    assert r.exit_code == 0 and "made from" in r.stderr


def test_place_guarantee_reports_rounds_in_json_and_sidecar(tmp_path):
    scen = _scenario_file(tmp_path)
    out = tmp_path / "g.csv"
    r = CliRunner().invoke(main, ["place", str(scen), "--no-rgbd", "--guarantee", "0.05",
                                  "--confidence", "0.9", "--out", str(out), "--json"])
    assert r.exit_code in (0, 4), r.output
    d = json.loads(r.stdout)
    g = d["guarantee"]
    assert g["eps"] == 0.05 and g["confidence"] == 0.9 and g["rounds"]
    assert {"check_seed", "check_paths", "n_violating", "markers_added"} <= set(g["rounds"][0])
    meta = json.loads((tmp_path / "g.csv.meta.json").read_text())
    assert meta["guarantee"]["statement"] == g["statement"]
    assert meta["confidence"] == 0.9
    r = CliRunner().invoke(main, ["place", str(scen), "--no-rgbd", "--guarantee", "0.05",
                                  "--miss-prob", "0.1", "--out", str(out), "--force"])
    assert r.exit_code == 2 and "--guarantee" in r.stderr


def test_zero_clause_results_say_why_in_text_and_json(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text('name = "tiny"\n[floorplan]\nkind = "corridor"\nwidth_m = 4.0\n'
                 'length_m = 10.0\n[trajectories]\nkind = "straight"\ncount = 4\n')
    out = tmp_path / "t.csv"
    r = CliRunner().invoke(main, ["place", str(p), "--no-rgbd", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["n_clauses"] == 0 and d["n_selected"] == 0
    why = d["no_clause_reason"]
    # the reason is measured, not asserted: the EKF without markers stays below xi
    assert 0 < why["max_uncertainty_m"] <= why["xi_m"] == 0.4125
    assert why["start"] == "known" and "known pose" in why["message"]
    assert json.loads((tmp_path / "t.csv.meta.json").read_text())["no_clause_reason"] == why
    r = CliRunner().invoke(main, ["place", str(p), "--no-rgbd", "--out", str(out), "--force"])
    assert "0 clauses: every path stays within xi" in r.stdout
    r = CliRunner().invoke(main, ["coverage", str(p), "--no-rgbd", "--out",
                                  str(tmp_path / "c.npz"), "--json"])
    assert json.loads(r.stdout)["no_clause_reason"]["max_uncertainty_m"] == \
        pytest.approx(why["max_uncertainty_m"])
    # a scenario with clauses carries no such key
    r = CliRunner().invoke(main, ["place", str(_scenario_file(tmp_path)), "--no-rgbd", "--out",
                                  str(tmp_path / "q.csv"), "--json"])
    assert "no_clause_reason" not in json.loads(r.stdout)
