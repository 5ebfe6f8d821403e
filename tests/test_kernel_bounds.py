"""The early end of bounded starts in ``_kernels.violation_steps`` changes no stop.

``violation_steps`` sets aside a start that another active start bounds in the PSD order and
decides it at the end of the trajectory or propagates it again (docs/model.md, "Early end of
a start"). Its stops must be exactly those of the plain batched loop
(``_propagate(..., suspend=False)``, the kernel before the change) on real trajectories of the
corridor and Willow, with and without RGB-D, at the built-in bound and at a tight one. The
test also checks that both branches ran: starts decided without propagation to the end, and
starts propagated again because the start bounding them exceeded xi.
"""

from __future__ import annotations

import numpy as np
import pytest

from lpopt import _kernels
from lpopt.coverage import setup_from_environment
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.sensors.ekf import reset_covariances, trajectory_states
from lpopt.sensors.linearise import linearise
from lpopt.sensors.visibility import visible_candidates


def _inputs(traj, setup):
    states = trajectory_states(traj)
    lin = linearise(states, traj.ts_s, setup.robot, setup.noise,
                    walls=setup.walls if setup.use_walls else None,
                    rgbd=setup.rgbd if setup.use_walls else None)
    vis = visible_candidates(states[:, :3], setup.candidates, setup.walls, setup.camera)
    is_start = np.asarray((vis != 0).sum(axis=1)).ravel() > 0
    is_start[0] = True
    P0 = reset_covariances(states[:, 2], setup.robot, setup.noise, setup.camera,
                           base=setup.reset_base)
    xi = float(setup.placement.xi_m)
    return (np.ascontiguousarray(lin.F), np.ascontiguousarray(lin.Q),
            np.ascontiguousarray(lin.meas_ptr, dtype=np.int64),
            np.ascontiguousarray(lin.meas_h).reshape(-1, 5), np.ascontiguousarray(lin.meas_var),
            np.ascontiguousarray(P0), is_start, xi * xi)


def _check(scenario, trajs) -> dict:
    """Assert the stops on ``trajs(env)``; return how many set-aside starts took each branch."""
    seen = {"set_aside": 0, "decided": 0, "again": 0, "enveloped": 0}
    env = build_environment(scenario)
    setup = setup_from_environment(env, scenario)
    for t in trajs(env):
        F, Q, ptr, H, var, P0, is_start, xi2 = _inputs(t, setup)
        starts, stops = _kernels.violation_steps(F, Q, ptr, H, var, P0, is_start, xi2)
        st = np.flatnonzero(is_start).astype(np.int64)
        xi2 = np.full(F.shape[0], xi2)  # _propagate takes the bound per step ([[zones]])
        near2 = (1 - _kernels._BOUND_MARGIN) * xi2
        plain = _kernels._propagate(F, Q, ptr, H, var, st, np.ascontiguousarray(P0[st]), xi2,
                                    False, _kernels._BOUND_TOL, near2)[0]
        assert np.array_equal(starts, st)
        assert np.array_equal(stops, plain)
        # which branch each set-aside start took
        s1, dom, _, _, _ = _kernels._propagate(F, Q, ptr, H, var, st,
                                               np.ascontiguousarray(P0[st]), xi2, True,
                                               _kernels._BOUND_TOL, near2)
        aside = dom >= 0
        seen["set_aside"] += int(aside.sum())
        seen["decided"] += int((aside & (plain < 0)).sum())
        seen["again"] += int((aside & (plain >= 0)).sum())
        # the envelope starts of violation_steps (suspend=2): slots past the real starts
        dom2 = _kernels._propagate(F, Q, ptr, H, var, st, np.ascontiguousarray(P0[st]), xi2, 2,
                                   _kernels._BOUND_TOL, near2)[1]
        seen["enveloped"] += int((dom2[:len(st)] >= len(st)).sum())
    return seen


def _corridor(rgbd, xi_m):
    scen = with_sensors(load_scenario("corridor"), rgbd).replace(trajectories={"count": 8})
    if xi_m is not None:
        scen = scen.replace(placement={"xi_m": xi_m})
    return scen, lambda env: env.trajectories[:4]


def _willow(rgbd, xi_m):
    scen = with_sensors(load_scenario("willow"), rgbd)
    if xi_m is not None:
        scen = scen.replace(placement={"xi_m": xi_m})
    return scen, lambda env: env.trajectories[::250]


CASES = [(build, rgbd, xi_m) for build, tight in ((_corridor, 0.09), (_willow, 0.075))
         for xi_m in (None, tight) for rgbd in (False, True)]


@pytest.mark.parametrize("rgbd", [False, True])
@pytest.mark.parametrize("xi_m", [None, 0.09])
def test_bounded_starts_keep_every_stop_on_the_corridor(rgbd, xi_m):
    _check(*_corridor(rgbd, xi_m))


# slow: each Willow case on its own; in the fast lane the next test checks them all
@pytest.mark.slow
@pytest.mark.parametrize("rgbd", [False, True])
@pytest.mark.parametrize("xi_m", [None, 0.075])
def test_bounded_starts_keep_every_stop_on_willow(rgbd, xi_m):
    _check(*_willow(rgbd, xi_m))


def test_set_aside_starts_were_decided_on_real_paths():
    # With RGB-D most starts are decided without being propagated to the end. The counts
    # are gathered here, over every case above: under pytest-xdist the cases may run in
    # another worker, so a count shared between tests would be empty.
    seen = {}
    for build, rgbd, xi_m in CASES:
        for key, value in _check(*build(rgbd, xi_m)).items():
            seen[key] = seen.get(key, 0) + value
    assert seen["decided"] > 1000, seen
    assert seen["enveloped"] > 100, seen


def _random_spd(rng, n, scale):
    a = rng.normal(size=(n, 5, 5)) * scale
    return a @ a.transpose(0, 2, 1) + 1e-6 * np.eye(5)


@pytest.mark.parametrize("seed", range(6))
def test_envelope_bounds_every_start_it_replaces(seed):
    # P_E - P_a is positive semidefinite for every start a the envelope replaces, the
    # starts it does not replace keep their columns and states, and f(E) leaves room below xi
    rng = np.random.default_rng(seed)
    n = 12
    base = _random_spd(rng, 1, 0.05)[0]
    near = base + _random_spd(rng, n, 1e-3 * rng.uniform(0.05, 2.0, size=(n, 1, 1)))
    near[::3] = base - 1e-3 * _random_spd(rng, len(near[::3]), 0.02)  # some narrower
    for a in near[::3]:
        w, v = np.linalg.eigh(a)
        a[:] = (v * np.maximum(w, 1e-9)) @ v.T
    P = np.zeros((25, n + 1))
    P[:, :n] = near.reshape(n, 25).T
    before = P.copy()
    slot_of = np.arange(n + 1)
    saved = np.zeros((n + 1, 25))
    dom = np.full(n + 1, -1)
    at = np.full(n + 1, -1)
    xi2 = 1.0
    m = _kernels._envelope(P, n, slot_of, saved, dom, at, 40, xi2, n, _kernels._BOUND_TOL,
                           np.empty((5, 5)))
    taken = np.flatnonzero(dom[:n] == n)
    assert m < n  # these starts are close enough and well below xi: an envelope is made
    E = P[:, m - 1].reshape(5, 5)
    assert slot_of[m - 1] == n and len(taken) >= _kernels._ENVELOPE_MIN + 1
    for i in taken:
        assert at[i] == 40 and np.array_equal(saved[i], before[:, i])
        assert np.linalg.eigvalsh(E - near[i]).min() >= -1e-15
    kept = sorted(slot_of[:m - 1].tolist())
    assert kept == sorted(set(range(n)) - set(taken.tolist()))
    for c in range(m - 1):
        assert np.array_equal(P[:, c], before[:, slot_of[c]])
    assert np.linalg.eigvalsh(E[:2, :2]).max() < _kernels._ENVELOPE_ROOM * xi2


def test_set_aside_start_is_propagated_again_when_its_bound_exceeds_xi():
    # dead reckoning only (no rows): P grows by Q = 1e-3 I each step. Start 2 begins wider
    # than start 1 is then, so at the first check (step 8) it bounds start 1, which is set
    # aside (start 0, the oldest, is the other candidate bound and stays); start 2 exceeds
    # xi first, so start 1 must be propagated again to its own stop.
    K = 200
    F = np.repeat(np.eye(5)[None], K, axis=0)
    Q = np.repeat((1e-3 * np.eye(5))[None], K, axis=0)
    P0 = np.repeat((1e-3 * np.eye(5))[None], K, axis=0)
    P0[2] = 5e-3 * np.eye(5)
    is_start = np.zeros(K, bool)
    is_start[[0, 1, 2]] = True
    ptr = np.zeros(K + 1, np.int64)
    H, var = np.zeros((0, 5)), np.zeros(0)
    xi2 = 0.1005
    starts, stops = _kernels.violation_steps(F, Q, ptr, H, var, P0, is_start, xi2)
    xi2 = np.full(K, xi2)  # _propagate takes the bound per step ([[zones]])
    _, dom, at, _, _ = _kernels._propagate(F, Q, ptr, H, var, starts,
                                           np.ascontiguousarray(P0[starts]), xi2, True,
                                           _kernels._BOUND_TOL, (1 - 1e-6) * xi2)
    assert dom.tolist() == [-1, 2, -1] and at[1] == 8  # start 1 set aside under start 2
    # by hand: start q exceeds at the first k with P0[q] + (k - q) 1e-3 > xi2
    assert stops.tolist() == [100, 101, 98]


@pytest.mark.parametrize("case", ["apart", "no_room"])
def test_no_envelope_when_starts_are_apart_or_near_xi(case):
    # starts farther apart than _ENVELOPE_EPS xi^2, or an envelope too close to xi: nothing
    # is set aside and no column moves
    rng = np.random.default_rng(7)
    n = 8
    base = _random_spd(rng, 1, 0.05)[0]
    near = base + _random_spd(rng, n, 0.2 if case == "apart" else 1e-4)
    P = np.zeros((25, n + 1))
    P[:, :n] = near.reshape(n, 25).T
    before = P.copy()
    dom = np.full(n + 1, -1)
    xi2 = 1.0 if case == "apart" else 0.5 * np.linalg.eigvalsh(near[:, :2, :2]).max()
    m = _kernels._envelope(P, n, np.arange(n + 1), np.zeros((n + 1, 25)), dom,
                           np.full(n + 1, -1), 40, xi2, n, _kernels._BOUND_TOL, np.empty((5, 5)))
    assert m == n and (dom == -1).all() and np.array_equal(P, before)
