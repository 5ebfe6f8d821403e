"""Where a path starts ([trajectories] start): the keys, the clause model of every mode
against a naive reference, the chain's verification and why a coverage has no clause."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

from lpopt.cache import scenario_key
from lpopt.coverage import (
    ClauseJob,
    build_coverage,
    chain_clauses,
    chain_clauses_reference,
    setup_from_environment,
    trajectory_clauses,
    trajectory_clauses_reference,
)
from lpopt.errors import InputError
from lpopt.placement import place_on_coverage
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.sensors.ekf import (
    diffuse_posterior,
    given_start_covariance,
    reference_step,
    reset_covariances,
)
from lpopt.sensors.linearise import linearise
from lpopt.sensors.models import camera_rows
from lpopt.sensors.visibility import visible_candidates
from lpopt.verify import no_clause_reason, verify_placement


def _f(P):
    return float(np.sqrt(np.max(np.linalg.eigvalsh(P[:2, :2]))))


def _cut(traj, lo, hi):
    return dataclasses.replace(traj, xy=traj.xy[lo:hi], theta=traj.theta[lo:hi],
                               v=traj.v[lo:hi], omega=traj.omega[lo:hi])


def _states(traj):
    return np.column_stack([traj.xy, traj.theta, traj.v, traj.omega]).astype(np.float64)


def _old_reference(states, ts_s, setup):
    """The per-start loop as it was before start modes: P_reset at q = 0 and every
    sighting step, clause V_{q+1} ∪ ... ∪ V_k at the first violation."""
    lin = linearise(states, ts_s, setup.robot, setup.noise,
                    walls=setup.walls if setup.use_walls else None,
                    rgbd=setup.rgbd if setup.use_walls else None)
    vis = visible_candidates(states[:, :3], setup.candidates, setup.walls, setup.camera)
    vis = [set(vis.indices[vis.indptr[k]:vis.indptr[k + 1]].tolist())
           for k in range(states.shape[0])]
    P0 = reset_covariances(states[:, 2], setup.robot, setup.noise, setup.camera)
    xi = setup.xi_steps(states)
    out = []
    for q in range(states.shape[0]):
        if q and not vis[q]:
            continue
        P = P0[q].copy()
        for k in range(q + 1, states.shape[0]):
            P = reference_step(lin, P, k)
            if _f(P) > xi[k]:
                out.append((q, k, frozenset(set().union(*vis[q + 1:k + 1]))))
                break
    return out


@pytest.fixture(scope="module")
def corridor():
    return load_scenario("corridor").replace(floorplan={"length_m": 15.0},
                                             trajectories={"count": 6})


@pytest.fixture(scope="module")
def corridor_env(corridor):
    return build_environment(corridor)


# ----------------------------------------------------------------------------- the keys


def test_defaults_and_chains():
    cfg = load_scenario("corridor").trajectories
    assert (cfg.start, cfg.start_sigma_m, cfg.start_sigma_theta_deg, cfg.walkers) == \
        ("known", 0.1, 2.0, 1)
    assert cfg.chains(3) == [(0, 1), (1, 2), (2, 3)]
    s = load_scenario("corridor")
    for n, w in [(10, 3), (7, 7), (3, 5), (1000, 10), (11, 1)]:
        chains = s.replace(trajectories={"start": "chained", "walkers": w}).trajectories \
            .chains(n)
        sizes = [hi - lo for lo, hi in chains]
        assert chains[0][0] == 0 and chains[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(chains, chains[1:]))  # consecutive
        assert len(chains) == min(n, w) and max(sizes) - min(sizes) <= 1
        assert sizes == sorted(sizes, reverse=True)


@pytest.mark.parametrize("key, value", [("start", "docked"), ("start_sigma_m", 0.0),
                                        ("start_sigma_m", 100.5), ("start_sigma_m", "0.1"),
                                        ("start_sigma_theta_deg", -1.0),
                                        ("start_sigma_theta_deg", 181.0), ("walkers", 0),
                                        ("walkers", 1.5)])
def test_bad_values_name_the_key(key, value):
    with pytest.raises(InputError, match=rf"\[trajectories\] {key}.*{value!r}"):
        load_scenario("corridor").replace(trajectories={key: value})


def test_cache_key_follows_the_start_keys():
    s = load_scenario("corridor")
    keys = {scenario_key(s.replace(trajectories=kw)) for kw in
            ({"start": "chained"}, {"start": "chained", "walkers": 2}, {"start": "given"},
             {"start": "given", "start_sigma_m": 0.2}, {"start": "marker"})}
    assert len(keys) == 5 and scenario_key(s) not in keys
    assert scenario_key(s) == scenario_key(s.replace(trajectories={"start": "known"}))


# ------------------------------------------------------------- clauses against a reference


# slow: the pre-issue reference on paths 0, 2 and 4; the fast lane compares path 1 (central)
@pytest.mark.parametrize("paths", [pytest.param(slice(0, None, 2), id="3of6",
                                                marks=pytest.mark.slow),
                                   pytest.param(slice(1, 2), id="1of6")])
def test_known_is_unchanged(corridor, corridor_env, paths):
    scen = corridor.replace(placement={"xi_m": 0.12})
    setup = setup_from_environment(corridor_env, scen)
    n = 0
    for t in corridor_env.trajectories[paths]:
        got = trajectory_clauses(_states(t), t.ts_s, setup).as_sets()
        assert got == _old_reference(_states(t), t.ts_s, setup)
        n += len(got)
    assert n > 0
    a = build_coverage(scen, env=corridor_env, show_progress=False)
    b = build_coverage(scen.replace(trajectories={"start": "known"}), env=corridor_env,
                       show_progress=False)
    for name in ("clause_trajectory", "clause_start", "clause_stop", "clause_multiplicity",
                 "clause_traj_ptr", "clause_traj_idx"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert (a.problem.matrix != b.problem.matrix).nnz == 0
    # one walker per trip is the known start
    c = build_coverage(scen.replace(trajectories={"start": "chained", "walkers": 6}),
                       env=corridor_env, show_progress=False)
    assert (a.problem.matrix != c.problem.matrix).nnz == 0
    assert np.array_equal(a.clause_traj_idx, c.clause_traj_idx)


def _random_parts(env, rng, n_trips):
    parts = []
    for _ in range(n_trips):
        t = env.trajectories[int(rng.integers(len(env.trajectories)))]
        lo = int(rng.integers(0, t.n_steps - 60))
        parts.append(_cut(t, lo, lo + int(rng.integers(25, 60))))
    return [(_states(t), t.ts_s) for t in parts]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("mode, extra", [("chained", {}), ("marker", {}), ("given", {}),
                                         ("given", {"start_sigma_m": 0.15,
                                                    "start_sigma_theta_deg": 6.0})])
def test_kernel_equals_reference_on_random_instances(corridor, corridor_env, seed, mode,
                                                     extra):
    rng = np.random.default_rng(seed)
    rgbd = bool(seed % 2)
    scen = with_sensors(corridor, rgbd).replace(
        placement={"xi_m": float(rng.uniform(0.075, 0.11))}, rgbd={"far_m": 3.5},
        trajectories={"start": mode, **extra})
    setup = setup_from_environment(corridor_env, scen)
    parts = _random_parts(corridor_env, rng, 4 if mode == "chained" else 1)
    if mode == "chained":
        fast, ref = chain_clauses(parts, setup), chain_clauses_reference(parts, setup)
        assert np.array_equal(fast.offsets, ref.offsets)
    else:
        fast = trajectory_clauses(*parts[0], setup)
        ref = trajectory_clauses_reference(*parts[0], setup)
    assert fast.n_starts == ref.n_starts
    assert fast.as_sets() == ref.as_sets()


def test_chains_make_spanning_clauses(corridor, corridor_env):
    scen = corridor.replace(placement={"xi_m": 0.09}, trajectories={"start": "chained"})
    setup = setup_from_environment(corridor_env, scen)
    parts = [(_states(_cut(t, 0, 120)), t.ts_s) for t in corridor_env.trajectories[:3]]
    got = chain_clauses(parts, setup)
    assert got.as_sets() == chain_clauses_reference(parts, setup).as_sets()
    trip = np.searchsorted(got.offsets, [got.starts, got.stops], side="right") - 1
    assert np.any(trip[0] != trip[1])  # some clause runs over a junction
    # a chain of one trip is that trajectory's clauses
    one = chain_clauses(parts[:1], setup)
    assert one.as_sets() == trajectory_clauses(*parts[0], setup).as_sets()


def test_marker_asks_for_a_marker_at_every_first_pose(corridor, corridor_env, caplog):
    scen = corridor.replace(trajectories={"start": "marker"})
    known = build_coverage(corridor, env=corridor_env, show_progress=False)
    with caplog.at_level(logging.WARNING, logger="lpopt.coverage"):
        cov = build_coverage(scen, env=corridor_env, show_progress=False)
    setup = setup_from_environment(corridor_env, scen)
    v0 = []
    for t in corridor_env.trajectories:
        vis = visible_candidates(_states(t)[:1, :3], setup.candidates, setup.walls,
                                 setup.camera)
        v0.append(frozenset(vis.indices.tolist()))
    rows = {frozenset(cov.problem.matrix[r].indices.tolist()) for r in range(cov.n_clauses)}
    known_rows = {frozenset(known.problem.matrix[r].indices.tolist())
                  for r in range(known.n_clauses)}
    assert set(v0) <= rows and known_rows <= rows
    # one more start per path, less the reset start at step 0 of a path that sees nothing
    assert cov.n_starts == known.n_starts + len(v0) - sum(not v for v in v0)
    for i, v in enumerate(v0):
        assert ((i, 0, 0) in cov.empty_clauses) == (not v)
    assert any(v0)
    if not all(v0):
        assert "first pose sees no candidate" in caplog.text


def test_given_is_monotone_in_the_start_sigma(corridor, corridor_env):
    t = corridor_env.trajectories[0]
    st = _states(t)
    scen = corridor.replace(placement={"xi_m": 0.1})
    stops = []
    for sigma in (0.02, 0.04, 0.06, 0.08, 0.095, 0.2):
        s = scen.replace(trajectories={"start": "given", "start_sigma_m": sigma,
                                       "start_sigma_theta_deg": 1.0})
        setup = setup_from_environment(corridor_env, s)
        first = [c for c in trajectory_clauses(st, t.ts_s, setup).as_sets() if c[0] == 0]
        stops.append(first[0][1] if first else st.shape[0])
    # a wider start exceeds xi no later; past xi itself it is the first pose's clause
    assert stops == sorted(stops, reverse=True) and stops[-1] == 0 and stops[0] > 0
    # given with f(P_0) > xi is marker
    wide = setup_from_environment(corridor_env, scen.replace(
        trajectories={"start": "given", "start_sigma_m": 5.0}))
    marker = setup_from_environment(corridor_env, scen.replace(
        trajectories={"start": "marker"}))
    assert trajectory_clauses(st, t.ts_s, wide).as_sets() == \
        trajectory_clauses(st, t.ts_s, marker).as_sets()


def test_given_start_covariance_and_the_diffuse_posterior(corridor, corridor_env):
    s = corridor
    P = given_start_covariance(0.1, 2.0, s.robot, s.noise)
    assert np.allclose(np.diag(P)[:3], [0.01, 0.01, np.radians(2.0) ** 2])
    R = reset_covariances(np.zeros(1), s.robot, s.noise, s.camera)[0]
    assert np.array_equal(P[3:, 3:], R[3:, 3:]) and np.all(P[:3, 3:] == 0)
    assert _f(P) == pytest.approx(0.1)
    # from a diffuse pose, one sighting anywhere in the detection area ends below P_reset
    setup = setup_from_environment(corridor_env, s)
    n = 0
    for t in corridor_env.trajectories[:2]:
        st = _states(t)
        vis = visible_candidates(st[:, :3], setup.candidates, setup.walls, setup.camera)
        vis = vis.toarray() if hasattr(vis, "toarray") else np.asarray(vis)
        for k in range(0, st.shape[0], 7):
            Pr = reset_covariances(st[k:k + 1, 2], s.robot, s.noise, s.camera)[0]
            for j in np.flatnonzero(vis[k]):
                H, var = camera_rows(st[k], np.array([*setup.candidates[j], 0.0]), s.camera)
                post = diffuse_posterior(Pr[3:, 3:], H, var)
                assert np.linalg.eigvalsh(Pr - post).min() > -1e-12
                n += 1
    assert n > 20
    assert diffuse_posterior(R[3:, 3:], np.zeros((0, 5)), np.zeros(0)) is None


def test_chunks_never_split_a_chain(corridor, corridor_env):
    scen = corridor.replace(placement={"xi_m": 0.12},
                            trajectories={"start": "chained", "walkers": 4})
    a = build_coverage(scen, env=corridor_env, show_progress=False, chunk_steps=1)
    b = build_coverage(scen, env=corridor_env, show_progress=False, chunk_steps=10**9)
    assert a.n_clauses > 0
    for name in ("clause_trajectory", "clause_start", "clause_stop", "clause_multiplicity",
                 "clause_traj_ptr", "clause_traj_idx"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert (a.problem.matrix != b.problem.matrix).nnz == 0
    setup = setup_from_environment(corridor_env, scen)
    job = ClauseJob(setup, chain_starts=(0, 2, 4, 5))
    with pytest.raises(ValueError, match="does not begin a walker's chain"):
        job.run_chunk(1, corridor_env.trajectories[1:3])


def test_spanning_clauses_count_for_every_trip_they_touch(corridor, corridor_env):
    scen = corridor.replace(placement={"xi_m": 0.12},
                            trajectories={"start": "chained", "walkers": 2})
    cov = build_coverage(scen, env=corridor_env, show_progress=False)
    steps = np.array([t.n_steps for t in corridor_env.trajectories])
    chains = scen.trajectories.chains(len(steps))
    n_span = 0
    for r in range(cov.n_clauses):
        t, q, k = int(cov.clause_trajectory[r]), int(cov.clause_start[r]), \
            int(cov.clause_stop[r])
        hi = next(b for a, b in chains if a <= t < b)
        ends = np.cumsum(steps[t:hi])  # chain steps from trip t's step 0
        first = t + int(np.searchsorted(ends, q + 1 if k > q else q, side="right"))
        last = t + int(np.searchsorted(ends, k, side="right"))
        assert last < hi  # the window stays in the walker's chain
        touched = set(range(first, last + 1))
        n_span += len(touched) > 1
        assert touched <= set(cov.clause_traj_idx[cov.clause_traj_ptr[r]:
                                                  cov.clause_traj_ptr[r + 1]].tolist())
    assert n_span > 0


# ------------------------------------------------------------------ solve and verify


@pytest.fixture(scope="module")
def walkers():
    """Four 70 m corridor paths without RGB-D (dead reckoning between markers), walked by
    two walkers."""
    return with_sensors(load_scenario("corridor").replace(trajectories={"count": 4}), False)


def test_chained_needs_at_least_as_many_markers_and_verifies(walkers):
    env = build_environment(walkers)
    known = build_coverage(walkers, env=env, show_progress=False)
    out = {}
    for name, scen in [("known", walkers),
                       ("chained", walkers.replace(trajectories={"start": "chained",
                                                                 "walkers": 2})),
                       ("marker", walkers.replace(trajectories={"start": "marker"})),
                       ("given", walkers.replace(trajectories={"start": "given",
                                                               "start_sigma_m": 0.3}))]:
        cov = known if name == "known" else build_coverage(scen, env=env,
                                                           show_progress=False)
        assert not cov.empty_clauses
        pl = place_on_coverage(cov, cover_n=1, method="highs").placement
        xy = cov.candidates[pl.selected]
        out[name] = len(pl.selected)
        res = verify_placement(scen, xy, env=env, show_progress=False)
        assert res.n_violating == 0, (name, res.violations()[:1])
        assert len(res.trajectories) == 4
        assert verify_placement(scen, np.zeros((0, 2)), env=env,
                                show_progress=False).n_violating > 0
    assert out["chained"] >= out["known"] and out["marker"] >= out["known"]


def test_marker_verification_fails_at_a_first_pose_without_a_marker(walkers):
    env = build_environment(walkers)
    scen = walkers.replace(trajectories={"start": "marker"})
    res = verify_placement(scen, np.zeros((0, 2)), env=env, show_progress=False)
    assert res.n_violating == 4
    assert all(v["step"] == 0 and v["uncertainty_m"] > 100 for v in res.violations())


def test_chained_verification_carries_the_covariance(walkers):
    env = build_environment(walkers)
    scen = walkers.replace(trajectories={"start": "chained", "walkers": 1})
    alone = verify_placement(walkers, np.zeros((0, 2)), env=env, show_progress=False)
    chain = verify_placement(scen, np.zeros((0, 2)), env=env, show_progress=False)
    f_alone = [t.max_uncertainty_m for t in alone.trajectories]
    f_chain = [t.max_uncertainty_m for t in chain.trajectories]
    assert f_chain[0] == f_alone[0]  # the first trip starts as known
    assert all(b > a for a, b in zip(f_alone[1:], f_chain[1:]))
    # the chain's trip j starts where trip j-1 ended: its first f(P) is that last one
    # (the junction applies only the encoder rows, which do not see the pose)
    lm = np.zeros((0, 2))
    from lpopt.verify import trace_trajectory  # noqa: PLC0415
    ends = [trace_trajectory(scen, lm, j, env=env).uncertainty_m for j in range(4)]
    for a, b in zip(ends, ends[1:]):
        assert b[0] == pytest.approx(a[-1], rel=1e-6)
    assert np.array_equal(ends[0], trace_trajectory(walkers, lm, 0, env=env).uncertainty_m)


# ------------------------------------------------------------------- no clause: why


@pytest.fixture(scope="module")
def short():
    return load_scenario("corridor").replace(floorplan={"length_m": 10.0},
                                             trajectories={"count": 4})


def test_no_clause_reason_known_and_given(short):
    env = build_environment(short)
    for scen, word in [(short, "known pose"),
                       (short.replace(trajectories={"start": "given"}), "start = 'given'")]:
        cov = build_coverage(scen, env=env, show_progress=False)
        assert cov.n_clauses == 0
        why = no_clause_reason(scen, env)
        assert set(why) == {"max_uncertainty_m", "xi_m", "start", "message"}
        assert why["start"] == scen.trajectories.start
        assert why["xi_m"] == scen.placement.xi_m
        assert 0 < why["max_uncertainty_m"] <= why["xi_m"]
        ref = verify_placement(scen, np.zeros((0, 2)), env=env, show_progress=False)
        assert why["max_uncertainty_m"] == ref.max_uncertainty_m
        assert f"{why['max_uncertainty_m']:.4f} m" in why["message"]
        assert "over 4 paths" in why["message"] and word in why["message"]
        assert "'chained'" in why["message"]


def test_chaining_the_short_corridor_gives_clauses(short):
    # no RGB-D (the walls would localise the walker) and 5 paths each way: the straight
    # paths go there and back, and the heading error of a return trip undoes the outward
    # one's, so 4 paths chained stay within xi
    short = with_sensors(short.replace(trajectories={"count": 10}), False)
    env = build_environment(short)
    assert build_coverage(short, env=env, show_progress=False).n_clauses == 0
    chained = short.replace(trajectories={"start": "chained"})
    cov = build_coverage(chained, env=env, show_progress=False)
    assert cov.n_clauses > 0  # a day of dead reckoning exceeds xi
    assert verify_placement(chained, np.zeros((0, 2)), env=env,
                            show_progress=False).n_violating > 0
    many = short.replace(trajectories={"start": "chained", "walkers": 10})
    assert build_coverage(many, env=env, show_progress=False).n_clauses == 0
    why = no_clause_reason(many, env)
    assert why["start"] == "chained" and "10 walkers" in why["message"]
    assert why["max_uncertainty_m"] <= why["xi_m"]
