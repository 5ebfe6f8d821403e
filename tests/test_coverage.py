"""Clause generation: compiled kernel vs naive reference, workers, empty clauses, npz."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lpopt.coverage import (
    CoverageResult,
    build_coverage,
    setup_from_environment,
    trajectory_clauses,
    trajectory_clauses_reference,
)
from lpopt.errors import InfeasibleBoundError, InputError
from lpopt.problem_io import load_problem
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.sensors.ekf import trajectory_states


@pytest.fixture(scope="module")
def short_corridor():
    """The built-in corridor cut to 15 m and 6 paths, so that the naive reference is quick."""
    base = load_scenario("corridor")
    return base.replace(floorplan={"length_m": 15.0}, trajectories={"count": 6})


def _same_clauses(scenario, trajs):
    env = build_environment(scenario)
    setup = setup_from_environment(env, scenario)
    n_clauses = 0
    for t in trajs(env):
        st = trajectory_states(t)
        fast = trajectory_clauses(st, t.ts_s, setup)
        ref = trajectory_clauses_reference(st, t.ts_s, setup)
        assert fast.n_starts == ref.n_starts
        assert sorted(fast.as_sets(), key=lambda c: c[0]) == sorted(ref.as_sets(),
                                                                   key=lambda c: c[0])
        n_clauses += fast.n_clauses
    return n_clauses


def _opening(traj, k):
    """The first ``k`` poses of ``traj``."""
    return dataclasses.replace(traj, xy=traj.xy[:k], theta=traj.theta[:k], v=traj.v[:k],
                               omega=traj.omega[:k])


@pytest.mark.parametrize("paths", [pytest.param(range(6), id="all", marks=pytest.mark.slow),
                                   pytest.param((4,), id="1of6")])
@pytest.mark.parametrize("rgbd", [False, True])
def test_compiled_equals_reference_on_corridor(short_corridor, rgbd, paths):
    # slow: all 6 paths (the naive reference costs seconds per path); the fast lane
    # compares path 4 (central: clauses with and without RGB-D)
    scen = with_sensors(short_corridor, rgbd)
    # xi small enough that clauses appear on a 15 m corridor, and a depth range short
    # enough that central paths see no wall, so both configurations emit clauses
    scen = scen.replace(placement={"xi_m": 0.12}, rgbd={"far_m": 3.5})
    n = _same_clauses(scen, lambda env: [env.trajectories[i] for i in paths])
    assert n > 0


@pytest.mark.slow
@pytest.mark.parametrize("rgbd", [False, True])
def test_compiled_equals_reference_on_willow(rgbd):
    # with RGB-D, Willow's walls keep f(P) below the built-in xi on every path: test just
    # above f(P_reset) = 0.067 m, where clauses appear
    # The naive reference costs about 25 s per Willow path, so the test takes the opening
    # poses of the second path: 600 of its 767 without RGB-D (155 clauses; dead reckoning
    # reaches xi only after about 23 m), 400 with (84 clauses).
    scen = with_sensors(load_scenario("willow"), rgbd)
    if rgbd:
        scen = scen.replace(placement={"xi_m": 0.07})
    k = 400 if rgbd else 600
    n = _same_clauses(scen, lambda env: [_opening(env.trajectories[1], k)])
    assert n > 0


def test_workers_do_not_change_the_npz(tmp_path, short_corridor):
    scen = with_sensors(short_corridor, True).replace(placement={"xi_m": 0.12},
                                                      rgbd={"far_m": 3.5})
    a = build_coverage(scen, workers=1, show_progress=False)
    b = build_coverage(scen, workers=2, show_progress=False)
    a.save(tmp_path / "a.npz")
    b.save(tmp_path / "b.npz")
    la, lb = load_problem(tmp_path / "a.npz"), load_problem(tmp_path / "b.npz")
    assert (la.problem.matrix != lb.problem.matrix).nnz == 0
    np.testing.assert_array_equal(la.problem.need, lb.problem.need)
    assert la.extras.keys() == lb.extras.keys()
    for k in la.extras:
        np.testing.assert_array_equal(la.extras[k], lb.extras[k])
    meta_a = {k: v for k, v in la.meta.items() if k != "runtime_s"}
    meta_b = {k: v for k, v in lb.meta.items() if k != "runtime_s"}
    assert meta_a == meta_b


def test_npz_round_trip_and_provenance(tmp_path, short_corridor):
    scen = with_sensors(short_corridor, False)
    cov = build_coverage(scen, show_progress=False)
    cov.save(tmp_path / "c.npz")
    back = CoverageResult.load(tmp_path / "c.npz")
    assert (back.problem.matrix != cov.problem.matrix).nnz == 0
    np.testing.assert_array_equal(back.candidates, cov.candidates)
    assert back.scenario == scen.to_dict()
    assert back.n_clauses_raw == cov.n_clauses_raw >= cov.n_clauses
    # every stored clause is reproduced by its recorded trajectory and start
    env = build_environment(scen)
    setup = setup_from_environment(env, scen)
    rows = back.problem.matrix
    for r in range(0, rows.shape[0], max(1, rows.shape[0] // 25)):
        t = env.trajectories[back.clause_trajectory[r]]
        tc = trajectory_clauses(trajectory_states(t), t.ts_s, setup)
        clauses = {(q, k): s for q, k, s in tc.as_sets()}
        got = clauses[(int(back.clause_start[r]), int(back.clause_stop[r]))]
        assert got == frozenset(rows.indices[rows.indptr[r]:rows.indptr[r + 1]].tolist())


def test_loading_a_plain_problem_as_coverage_is_an_error(tmp_path):
    import scipy.sparse as sp

    from lpopt.problem import CoverageProblem
    from lpopt.problem_io import save_problem

    save_problem(tmp_path / "p.npz", CoverageProblem(sp.csr_matrix(np.eye(2, dtype=bool))))
    with pytest.raises(InputError, match="not a coverage file"):
        CoverageResult.load(tmp_path / "p.npz")


def test_clause_semantics_by_hand():
    """A start's clause is the union of V_{q+1..k} for its first violating k."""
    base = load_scenario("corridor").replace(floorplan={"length_m": 12.0},
                                             trajectories={"count": 2},
                                             placement={"xi_m": 0.1})
    scen = with_sensors(base, False)
    env = build_environment(scen)
    setup = setup_from_environment(env, scen)
    t = env.trajectories[0]
    st = trajectory_states(t)
    tc = trajectory_clauses(st, t.ts_s, setup)
    from lpopt.sensors.visibility import visible_candidates

    vis = visible_candidates(st[:, :3], setup.candidates, setup.walls, setup.camera).tocsr()
    starts_expected = [0] + [k for k in range(1, len(st)) if vis[k].nnz > 0]
    assert tc.n_starts == len(starts_expected)
    for q, k, s in tc.as_sets():
        assert q in starts_expected and k > q
        assert s == frozenset(vis[q + 1:k + 1].indices.tolist())


def test_empty_clauses_are_reported_not_dropped():
    """Candidates only at one end: a start far from them has nothing to cover its clause."""
    base = load_scenario("corridor").replace(floorplan={"length_m": 30.0},
                                             trajectories={"count": 2},
                                             placement={"xi_m": 0.1})
    scen = with_sensors(base, False)
    env = build_environment(scen)
    few = env.candidates[env.candidates[:, 0] < 2.0]
    env2 = dataclasses.replace(env, candidates=few)
    cov = build_coverage(scen, env=env2, show_progress=False)
    assert cov.empty_clauses
    t, q, k = cov.empty_clauses[0]
    assert 0 <= t < 2 and k > q
    assert (np.diff(cov.problem.matrix.indptr) == 0).any()  # kept as an uncoverable row
    with pytest.raises(InfeasibleBoundError, match="trajectory"):
        build_coverage(scen, env=env2, strict=True, show_progress=False)


def test_xi_below_reset_uncertainty_is_an_input_error():
    scen = with_sensors(load_scenario("corridor"), False).replace(
        floorplan={"length_m": 10.0}, trajectories={"count": 2}, placement={"xi_m": 0.001})
    with pytest.raises(InputError, match="xi_m"):
        build_coverage(scen, show_progress=False)


def test_bad_workers():
    with pytest.raises(InputError, match="workers"):
        build_coverage(load_scenario("corridor"), workers=0)
