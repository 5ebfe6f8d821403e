"""Placements verified by the full EKF, and the verifier's own behaviour."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from lpopt.coverage import build_coverage
from lpopt.errors import InputError
from lpopt.placement import landmarks_met_along, place_on_coverage
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.verify import landmark_encounters, verify_placement


# slow: the built-in corridor's 100 paths, with and without RGB-D; the fast lane runs every
# test on 30 of its 70 m paths without RGB-D
@pytest.fixture(scope="module", params=[
    pytest.param((False, 30), id="no_rgbd-30"),
    pytest.param((False, None), id="no_rgbd", marks=pytest.mark.slow),
    pytest.param((True, None), id="rgbd", marks=pytest.mark.slow)])
def corridor_placement(request):
    rgbd, count = request.param
    scen = with_sensors(load_scenario("corridor"), rgbd)
    if count is not None:
        scen = scen.replace(trajectories={"count": count})
    env = build_environment(scen)
    cov = build_coverage(scen, env=env, workers=2, show_progress=False)
    sel = place_on_coverage(cov, cover_n=1, method="highs").placement.selected
    return scen, env, cov.candidates[sel]


def test_exact_placement_keeps_the_bound_in_the_full_ekf(corridor_placement):
    scen, env, xy = corridor_placement
    res = verify_placement(scen, xy, env=env, show_progress=False)
    assert len(res.trajectories) == scen.trajectories.count
    assert res.n_violating == 0
    assert res.max_uncertainty_m <= scen.placement.xi_m
    # without walls, no 70 m path keeps the bound without meeting a landmark
    if not scen.rgbd.enabled:
        assert min(t.n_landmarks_met for t in res.trajectories) >= 1


def test_check_is_not_vacuous(corridor_placement):
    scen, env, xy = corridor_placement
    assert verify_placement(scen, np.zeros((0, 2)), env=env, show_progress=False).n_violating > 0
    violating = sum(
        verify_placement(scen, np.delete(xy, i, axis=0), env=env,
                         show_progress=False).n_violating > 0
        for i in range(len(xy)))
    assert violating >= 1


def test_monte_carlo_extremes(corridor_placement):
    scen, env, xy = corridor_placement
    never = verify_placement(scen, xy, env=env, miss_prob=0.0, runs=3, seed=1,
                             show_progress=False)
    always = verify_placement(scen, xy, env=env, miss_prob=1.0, runs=2, seed=1,
                              show_progress=False)
    none = verify_placement(scen, np.zeros((0, 2)), env=env, show_progress=False)
    assert never.violation_rate == 0.0
    bad = np.array([t.max_uncertainty_m > scen.placement.xi_m for t in none.trajectories])
    np.testing.assert_array_equal([t.violation_rate for t in always.trajectories],
                                  bad.astype(float))


def test_monte_carlo_is_seeded(corridor_placement):
    scen, env, xy = corridor_placement
    a = verify_placement(scen, xy, env=env, miss_prob=0.4, runs=5, seed=3, show_progress=False)
    b = verify_placement(scen, xy, env=env, miss_prob=0.4, runs=5, seed=3, show_progress=False)
    assert [t.violation_rate for t in a.trajectories] == [t.violation_rate for t in b.trajectories]


def test_landmarks_met_matches_verifier(corridor_placement):
    scen, env, xy = corridor_placement
    res = verify_placement(scen, xy, env=env, show_progress=False)
    m = landmarks_met_along(scen, xy, env=env)
    assert m.tolist() == [t.n_landmarks_met for t in res.trajectories]


def test_encounters_split_runs_of_consecutive_steps():
    vis = sp.csr_matrix(np.array([[1, 0], [1, 1], [0, 1], [1, 0], [1, 0]], dtype=bool))
    steps, lms, enc, n = landmark_encounters(vis)
    assert n == 3  # landmark 0: steps 0-1 and 3-4; landmark 1: steps 1-2
    runs = {(int(l), tuple(steps[enc == e].tolist())) for e in range(n)
            for l in set(lms[enc == e].tolist())}
    assert runs == {(0, (0, 1)), (0, (3, 4)), (1, (1, 2))}


@pytest.mark.parametrize("kwargs, match", [
    ({"miss_prob": 1.5}, "miss_prob"),
    ({"miss_prob": float("nan")}, "miss_prob"),
    ({"runs": -1}, "runs"),
])
def test_bad_arguments(kwargs, match):
    scen = load_scenario("corridor").replace(floorplan={"length_m": 10.0},
                                             trajectories={"count": 2})
    with pytest.raises(InputError, match=match):
        verify_placement(scen, np.zeros((0, 2)), show_progress=False, **kwargs)


def test_non_finite_landmarks_rejected():
    scen = load_scenario("corridor").replace(floorplan={"length_m": 10.0},
                                             trajectories={"count": 2})
    with pytest.raises(InputError, match="finite"):
        verify_placement(scen, [[np.nan, 1.0]], show_progress=False)
