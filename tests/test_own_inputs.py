"""Bring your own inputs: waypoint paths, candidate files, installed markers, zones, weights.

Every feature is also used end to end from the CLI (``lpopt place`` / ``lpopt verify``) on a
small L-shaped GeoJSON building written here: a 40 m hall and a 40 m wing, 3 m wide.
"""

from __future__ import annotations

import json
import re
from itertools import combinations

import numpy as np
import pandas as pd
import pytest
from _helpers import run_cli

from lpopt.coverage import (
    ClauseJob,
    build_coverage,
    setup_from_environment,
    trajectory_clauses,
    trajectory_clauses_reference,
)
from lpopt.errors import InputError
from lpopt.geometry.trajectories import kinematic_residual, waypoint_trajectories
from lpopt.placement import coverage_for, place_on_coverage, read_placement_csv
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.reduce import fix_columns
from lpopt.scenario import build_environment, load_scenario
from lpopt.sensors.ekf import trajectory_states
from lpopt.solvers import solve
from lpopt.verify import verify_placement

HALL = [[0, 0], [40, 0], [40, 3], [0, 3], [0, 0]]
WING = [[0, 3], [3, 3], [3, 40], [0, 40], [0, 3]]
L_SHAPE = [[0, 0], [40, 0], [40, 3], [3, 3], [3, 40], [0, 40], [0, 0]]


def _feature(kind, coords, **props):
    return {"type": "Feature", "properties": {"kind": kind, **props},
            "geometry": {"type": "Polygon", "coordinates": [coords]}}


def _write_building(folder):
    plan = {"type": "FeatureCollection", "name": "ell",
            "features": [_feature("free", L_SHAPE), _feature("room", HALL, name="hall"),
                         _feature("room", WING, name="wing")]}
    (folder / "ell.geojson").write_text(json.dumps(plan))
    # right-angle corners: hall -> corner -> wing, and a zig-zag in the hall
    (folder / "paths.csv").write_text(
        "trajectory,x_m,y_m,weight\n"
        "to_wing,38,1.5,2\nto_wing,1.5,1.5,2\nto_wing,1.5,38,2\n"
        "to_hall,1.5,38,1\nto_hall,1.5,1.5,1\nto_hall,38,1.5,1\n"
        "zigzag,36,0.8,1\nzigzag,24,0.8,1\nzigzag,24,2.2,1\nzigzag,10,2.2,1\n")


def _write_scenario(folder, extra="", name="ell"):
    if not (folder / "ell.geojson").exists():
        _write_building(folder)
    path = folder / f"{name}.toml"
    path.write_text('name = "ell"\n[floorplan]\nkind = "geojson"\npath = "ell.geojson"\n'
                    '[trajectories]\nkind = "waypoints"\npath = "paths.csv"\n'
                    '[rgbd]\nenabled = false\n' + extra)
    return path


@pytest.fixture(scope="module")
def ell(tmp_path_factory):
    """The building, its base scenario and one coverage cache shared by the module's tests
    (the CLI runs and the in-process builds then make each coverage matrix once)."""
    d = tmp_path_factory.mktemp("ell")
    path = _write_scenario(d)
    return d, path, {"LPOPT_CACHE_DIR": str(d / "cache")}


def _coverage(scen, ell):
    return coverage_for(scen, cache_dir=ell[0] / "cache", show_progress=False)


# -- waypoints ---------------------------------------------------------------------------


def test_waypoint_paths_with_right_angles_follow_the_unicycle(ell):
    scen = load_scenario(ell[1])
    env = build_environment(scen)
    by_name = {t.name: t for t in env.trajectories}
    assert set(by_name) == {"to_wing", "to_hall", "zigzag"}
    bound = scen.trajectories.max_turn_rate_radps
    for t in env.trajectories:
        pos, head = kinematic_residual(t)
        assert pos < 1e-9 and head < 1e-9  # every step is a step of the motion model
        assert np.abs(t.omega).max() <= bound
        assert np.allclose(np.diff(t.xy, axis=0).__pow__(2).sum(axis=1) ** 0.5,
                           scen.robot.speed_mps * scen.robot.ts_s, rtol=0.02)
    # the corner is really turned: from heading east-west to north
    w = by_name["to_wing"]
    assert np.isclose(np.cos(w.theta[0]), -1.0) and np.isclose(np.sin(w.theta[-1]), 1.0)
    assert np.linalg.norm(w.xy[0] - [38, 1.5]) < 1e-9
    assert np.linalg.norm(w.xy[-1] - [1.5, 38]) < 0.1
    assert by_name["to_wing"].weight == 2.0 and by_name["zigzag"].weight == 1.0
    rooms = env.plan.rooms
    assert rooms[w.start_room].name == "hall" and rooms[w.end_room].name == "wing"


def test_jitter_spreads_copies_and_is_seeded(tmp_path):
    _write_building(tmp_path)
    kw = dict(speed_mps=0.6, ts_s=0.1, max_turn_rate_radps=1.0, jitter_m=0.3, copies=4)
    a = waypoint_trajectories(tmp_path / "paths.csv", seed=3, **kw)
    b = waypoint_trajectories(tmp_path / "paths.csv", seed=3, **kw)
    c = waypoint_trajectories(tmp_path / "paths.csv", seed=4, **kw)
    assert len(a) == 12 and [t.name for t in a][:4] == [f"to_wing#{i}" for i in range(4)]
    assert all(np.array_equal(x.xy, y.xy) for x, y in zip(a, b))
    assert not all(np.array_equal(x.xy, y.xy) for x, y in zip(a, c))
    lateral = [t.xy[10, 1] for t in a[:4]]  # in the hall, heading west: y is the offset
    assert np.ptp(lateral) > 0.05 and max(abs(v - 1.5) for v in lateral) <= 0.6 + 1e-9
    for t in a:
        assert kinematic_residual(t)[0] < 1e-9


def test_a_path_leaving_the_free_space_is_refused_naming_it_and_the_point(tmp_path):
    path = _write_scenario(tmp_path)
    (tmp_path / "paths.csv").write_text("trajectory,x_m,y_m\nshort_cut,38,1.5\nshort_cut,"
                                        "1.5,1.5\nshort_cut,10,10\n")
    r = run_cli("place", path, "--out", tmp_path / "p.csv", cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "short_cut" in lines[0]
    assert "outside the free space" in lines[0] or "leaves the free space" in lines[0]
    assert re.search(r"\(-?\d+\.\d+, -?\d+\.\d+\) m", lines[0])  # the point
    assert not (tmp_path / "p.csv").exists()


def test_odometry_timestamps_set_the_speed_and_order(tmp_path):
    rows = ["trajectory,x_m,y_m,t_s"]
    for k in range(0, 41)[::-1]:  # any order: sorted by time
        rows.append(f"log,{1 + 0.4 * k:.3f},{1.5 + 0.01 * np.sin(k):.4f},{k * 1.0}")
    (tmp_path / "odo.csv").write_text("\n".join(rows) + "\n")
    (t,) = waypoint_trajectories(tmp_path / "odo.csv", speed_mps=0.6, ts_s=0.1,
                                 max_turn_rate_radps=1.0)
    assert np.isclose(t.v[0], 0.4, rtol=0.01)  # 16 m in 40 s
    assert t.xy[0, 0] < t.xy[-1, 0]
    (tmp_path / "odo.csv").write_text("trajectory,x_m,y_m,t_s\nlog,1,1,0\nlog,2,1,1\n"
                                      "log,3,1,1\n")
    with pytest.raises(InputError, match=r"line 4.*repeats the timestamp"):
        waypoint_trajectories(tmp_path / "odo.csv", speed_mps=0.6, ts_s=0.1,
                              max_turn_rate_radps=1.0)


def test_waypoint_verify_end_to_end(ell):
    """Criterion: a waypoint CSV with right-angle corners imports and verifies."""
    tmp_path, path, cache = ell
    r = run_cli("place", path, "--out", tmp_path / "p.csv", "--json", cwd=tmp_path,
                env_extra=cache)
    assert r.returncode == 0, r.stderr
    placed = json.loads(r.stdout)
    assert placed["status"] == "OPTIMAL" and placed["n_selected"] >= 1
    r = run_cli("verify", path, tmp_path / "p.csv", "--json", cwd=tmp_path, env_extra=cache)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["n_trajectories"] == 3 and res["n_violating"] == 0
    assert res["max_uncertainty_m"] <= res["xi_m"]
    # without the markers the long paths exceed xi: the verification is not vacuous
    (tmp_path / "none.csv").write_text("candidate,x_m,y_m\n")
    r = run_cli("verify", path, tmp_path / "none.csv", "--json", "--force", cwd=tmp_path,
                env_extra=cache)
    assert r.returncode == 3 and json.loads(r.stdout)["n_violating"] >= 2


# -- candidates ---------------------------------------------------------------------------


def test_candidate_csv_instead_of_and_on_top_of_the_grid(tmp_path):
    base = build_environment(load_scenario(_write_scenario(tmp_path)))  # no clauses: cheap
    (tmp_path / "cands.csv").write_text("x_m,y_m\n2.0,1.0\n10.0,2.5\n1.5,15.0\n")
    only = build_environment(load_scenario(_write_scenario(
        tmp_path, '[candidates]\nkind = "file"\npath = "cands.csv"\n')))
    np.testing.assert_allclose(only.candidates, [[2, 1], [10, 2.5], [1.5, 15]])
    both = build_environment(load_scenario(_write_scenario(
        tmp_path, '[candidates]\nkind = "grid+file"\npath = "cands.csv"\n')))
    assert both.n_candidates == base.n_candidates + 3
    np.testing.assert_array_equal(both.candidates[:base.n_candidates], base.candidates)


def test_allowed_area_polygons_restrict_the_grid(tmp_path):
    base = build_environment(load_scenario(_write_scenario(tmp_path)))
    area = {"type": "FeatureCollection", "features": [_feature("x", WING)]}
    (tmp_path / "allowed.geojson").write_text(json.dumps(area))
    env = build_environment(load_scenario(_write_scenario(
        tmp_path, '[candidates]\nkind = "file"\npath = "allowed.geojson"\n')))
    in_wing = (base.candidates[:, 0] <= 3) & (base.candidates[:, 1] >= 3)
    np.testing.assert_array_equal(env.candidates, base.candidates[in_wing])
    assert 0 < env.n_candidates < base.n_candidates


def test_a_candidate_outside_the_free_space_names_file_and_row(tmp_path):
    (tmp_path / "cands.csv").write_text("x_m,y_m\n2.0,1.0\n10.0,10.0\n")
    path = _write_scenario(tmp_path, '[candidates]\nkind = "file"\npath = "cands.csv"\n')
    with pytest.raises(InputError, match=r"cands.csv' line 3: \(10.000, 10.000\) m is outside"):
        build_environment(load_scenario(path))
    r = run_cli("place", path, "--out", tmp_path / "p.csv", cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "cands.csv" in r.stderr and "line 3" in r.stderr


# -- installed markers ------------------------------------------------------------------


def test_fixed_markers_are_placed_free_and_only_the_missing_ones_are_added(ell):
    tmp_path, path, cache = ell
    scen = load_scenario(path)
    env = build_environment(scen)
    cov = _coverage(scen, ell)
    free = place_on_coverage(cov, method="highs").placement
    assert free.objective >= 2
    # install all but one of an optimal placement, off the grid by 0.3 m in y
    keep = free.selected[:-1]
    xy = cov.candidates[keep] + [0.0, 0.3]
    xy = np.clip(xy, 0.25, None)
    pd.DataFrame({"x_m": xy[:, 0], "y_m": xy[:, 1]}).to_csv(tmp_path / "fixed.csv",
                                                            index=False)
    r = run_cli("place", path, "--fixed", tmp_path / "fixed.csv", "--out", tmp_path / "pf.csv",
                "--json", cwd=tmp_path, env_extra=cache)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["n_fixed_given"] == len(keep) and res["n_fixed_new_candidates"] == len(keep)
    out = pd.read_csv(tmp_path / "pf.csv")
    assert list(out.columns) == ["candidate", "x_m", "y_m", "fixed"]
    fixed_rows = out[out["fixed"] == 1]
    np.testing.assert_allclose(np.sort(fixed_rows[["x_m", "y_m"]].to_numpy(), axis=0),
                               np.sort(xy, axis=0), atol=1e-6)
    assert res["n_added"] == int((out["fixed"] == 0).sum()) == res["objective"]
    assert res["n_added"] <= free.objective  # the installed markers did count
    meta = json.loads((tmp_path / "pf.csv.meta.json").read_text())
    assert meta["n_fixed_given"] == len(keep) and meta["n_added"] == res["n_added"]
    # the whole placement (installed + added) is feasible and verifies
    scen_f = load_scenario(path).replace(candidates={"fixed_path": str(tmp_path / "fixed.csv")})
    cov_f = _coverage(scen_f, ell)  # what the CLI built: from the cache
    assert check_feasible(cov_f.problem, out["candidate"].to_numpy()).ok
    r = run_cli("verify", path, tmp_path / "pf.csv", "--json", cwd=tmp_path, env_extra=cache)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["n_violating"] == 0
    assert len(read_placement_csv(tmp_path / "pf.csv", candidates_xy=env.candidates)) == len(out)


def test_fixed_markers_exact_against_brute_force():
    rng = np.random.default_rng(5)
    for trial in range(25):
        R, C = int(rng.integers(4, 10)), int(rng.integers(3, 8))
        A = (rng.random((R, C)) < 0.4).astype(int)
        A[np.arange(R), rng.integers(0, C, R)] = 1
        need = np.minimum(rng.integers(1, 3, R), A.sum(axis=1))
        p = CoverageProblem(A, need=need)
        fixed = rng.choice(C, size=int(rng.integers(1, 3)), replace=False)
        fx = fix_columns(p, fixed)
        pl = solve(fx.problem, "highs")
        full = fx.to_original(pl.selected)
        assert set(fixed) <= set(full.tolist()) and check_feasible(p, full).ok
        rest = [j for j in range(C) if j not in set(fixed)]
        best = min(k for k in range(len(rest) + 1) for c in combinations(rest, k)
                   if check_feasible(p, list(fixed) + list(c)).ok)
        assert pl.objective == best, trial


def test_a_fixed_marker_outside_the_building_is_one_line(tmp_path):
    path = _write_scenario(tmp_path)
    (tmp_path / "fixed.csv").write_text("x_m,y_m\n2,1\n15,15\n")
    r = run_cli("place", path, "--fixed", tmp_path / "fixed.csv", "--out", tmp_path / "p.csv",
                cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "fixed-marker CSV" in r.stderr and "line 3" in r.stderr
    assert not (tmp_path / "p.csv").exists()


# -- zones -------------------------------------------------------------------------------


def _zone_scenarios(ell):
    """The building without zones, with two zones that tighten or loosen xi, and with two
    that change nothing (a polygon outside the building, the hall at the global xi)."""
    plain = load_scenario(ell[1])
    xi = plain.placement.xi_m
    zoned = plain.replace(zones=[{"room": "wing", "xi_m": 0.3},
                                 {"polygon": [[10, 0], [14, 0], [14, 3], [10, 3]],
                                  "xi_m": xi + 0.1}])
    same = plain.replace(zones=[{"polygon": [[50, 50], [51, 50], [51, 51]], "xi_m": 0.3},
                                {"room": "hall", "xi_m": xi}])
    return plain, zoned, same, build_environment(plain)


def test_zones_that_change_nothing_leave_the_clauses_unchanged(ell):
    plain, zoned, same, env = _zone_scenarios(ell)
    results = {}
    for label, scen in (("plain", plain), ("zoned", zoned), ("same", same)):
        setup = setup_from_environment(env, scen)
        results[label] = [trajectory_clauses(trajectory_states(t), t.ts_s, setup)
                          for t in env.trajectories]
    for a, b in zip(results["plain"], results["same"]):  # zones that change nothing
        assert np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
        assert np.array_equal(a.starts, b.starts) and np.array_equal(a.stops, b.stops)
    n_plain = sum(r.n_clauses for r in results["plain"])
    n_zoned = sum(r.n_clauses for r in results["zoned"])
    assert n_zoned != n_plain


@pytest.mark.slow
def test_zones_clause_kernel_equals_the_naive_reference(ell):
    # slow: the naive reference on the 73 m path through both zones (about 40 s); the fast
    # lane checks the same per-step bound kernel against numpy on random systems
    # (test_kernels.py::test_violation_steps_per_step_bound_equal_numpy)
    _, zoned, _, env = _zone_scenarios(ell)
    setup = setup_from_environment(env, zoned)
    (t,) = [t for t in env.trajectories if t.name == "to_wing"]  # through both zones
    st = trajectory_states(t)
    fast = trajectory_clauses(st, t.ts_s, setup)
    assert fast.as_sets() == trajectory_clauses_reference(st, t.ts_s, setup).as_sets()
    assert fast.n_clauses > 0


def test_zones_from_toml_and_verify_uses_the_same_per_step_bound(ell):
    tmp_path, base, cache = ell
    path = _write_scenario(tmp_path, '[[zones]]\nroom = "wing"\nxi_m = 0.3\n', name="zoned")
    scen = load_scenario(path)
    assert scen.zones[0].room == "wing" and scen.zones[0].xi_m == 0.3
    r = run_cli("place", path, "--out", tmp_path / "pz.csv", "--json", cwd=tmp_path,
                env_extra=cache)
    assert r.returncode == 0, r.stderr
    n_zoned = json.loads(r.stdout)["n_selected"]
    plain = load_scenario(base)
    cov_plain = _coverage(plain, ell)
    pl = place_on_coverage(cov_plain, method="highs").placement
    assert n_zoned > pl.objective  # the tighter wing needs more markers
    env = build_environment(scen)
    res_plain_on_zoned = verify_placement(scen, cov_plain.candidates[pl.selected], env=env,
                                          show_progress=False)
    res_plain = verify_placement(plain, cov_plain.candidates[pl.selected],
                                 show_progress=False)
    assert res_plain.n_violating == 0
    assert res_plain_on_zoned.n_violating >= 1  # verify applies the wing's 0.3 m
    v = res_plain_on_zoned.violations()[0]
    assert v["xi_m"] == 0.3 and v["uncertainty_m"] > 0.3
    r = run_cli("verify", path, tmp_path / "pz.csv", "--json", cwd=tmp_path, env_extra=cache)
    assert r.returncode == 0 and json.loads(r.stdout)["n_violating"] == 0


def test_bad_zone_is_one_line(tmp_path):
    path = _write_scenario(tmp_path, '[[zones]]\nroom = "attic"\nxi_m = 0.3\n')
    r = run_cli("place", path, "--out", tmp_path / "p.csv", cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "attic" in r.stderr and "hall" in r.stderr
    path = _write_scenario(tmp_path, '[[zones]]\npolygon = [[0, 0], [1, 1]]\nxi_m = 0.3\n')
    with pytest.raises(InputError, match="not a valid polygon"):
        load_scenario(path)
    path = _write_scenario(tmp_path, '[[zones]]\nroom = "wing"\n')
    with pytest.raises(InputError, match="xi_m is required"):
        load_scenario(path)


# -- weights -----------------------------------------------------------------------------


def test_clause_weight_is_the_sum_over_distinct_trajectories(ell):
    scen = load_scenario(ell[1])
    env = build_environment(scen)
    cov = _coverage(scen, ell)
    weights = np.array([t.weight for t in env.trajectories])
    np.testing.assert_array_equal(cov.trajectory_weight, weights)
    setup = setup_from_environment(env, scen)
    owners: dict[frozenset, set] = {}
    for i, t in enumerate(env.trajectories):
        for _, _, clause in trajectory_clauses(trajectory_states(t), t.ts_s,
                                               setup).as_sets():
            owners.setdefault(clause, set()).add(i)
    rows = [frozenset(cov.problem.matrix[r].indices.tolist()) for r in range(cov.n_clauses)]
    assert set(rows) == set(owners)
    want = np.array([sum(weights[i] for i in owners[c]) for c in rows])
    np.testing.assert_allclose(cov.clause_weight, want)
    assert (cov.clause_weight > 1).any() and (cov.clause_weight == 2).any()
    # the incidence does not depend on how clause generation is cut into chunks: one chunk
    # of all trajectories (merged inside the worker) against one chunk per trajectory
    # (merged across chunks by the RowMerger)
    one = ClauseJob(setup).run_chunk(0, env.trajectories)
    per = build_coverage(scen, env=env, show_progress=False, chunk_steps=1)
    for ptr, idx in ((one.traj_ptr, one.traj_idx), (per.clause_traj_ptr, per.clause_traj_idx)):
        np.testing.assert_array_equal(ptr, cov.clause_traj_ptr)
        np.testing.assert_array_equal(idx, cov.clause_traj_idx)
    # a trajectory is within xi iff all its clauses are satisfied
    sat = np.zeros(cov.n_clauses, bool)
    within = cov.trajectories_within(sat)
    assert not within.any()
    mine = [r for r, c in enumerate(rows) if 2 in owners[c]]
    sat[mine] = True
    assert cov.trajectories_within(sat).tolist() == [False, False, True]


def test_trace_and_its_plot_show_the_zone_bound(ell):
    # the trace of a path through the tighter wing carries the per-step bound, and its plot
    # draws that bound (not the scenario's single xi_m); without zones it carries none
    from lpopt.plotting import plot_trace  # noqa: PLC0415 (matplotlib: only this test)
    from lpopt.verify import trace_trajectory  # noqa: PLC0415

    tmp_path, base, _ = ell
    path = _write_scenario(tmp_path, '[[zones]]\nroom = "wing"\nxi_m = 0.3\n', name="zoned")
    scen = load_scenario(path)
    env = build_environment(scen)
    k = next(i for i, t in enumerate(env.trajectories) if t.name == "to_wing")
    tr = trace_trajectory(scen, np.zeros((0, 2)), k, env=env)
    assert tr.xi_steps_m is not None and tr.xi_steps_m.shape == tr.t_s.shape
    assert tr.xi_steps_m.min() == 0.3 and tr.xi_steps_m.max() == scen.placement.xi_m
    assert tr.first_violation["xi_m"] == tr.xi_steps_m[tr.first_violation["step"]]
    fig = plot_trace(env, tr, np.zeros((0, 2)))
    ax = fig.axes[0]
    bound = [ln for ln in ax.get_lines() if ln.get_label().startswith("xi per zone")]
    assert len(bound) == 1 and set(np.round(bound[0].get_ydata(), 9)) == {0.3, scen.placement.xi_m}
    plain = trace_trajectory(load_scenario(base), np.zeros((0, 2)), k)
    assert plain.xi_steps_m is None
