"""The proportional odometry model ([noise] odometry = "proportional", Thrun's model)."""

from __future__ import annotations

import numpy as np
import pytest

from lpopt.config import NoiseConfig, RobotConfig
from lpopt.coverage import (
    setup_from_environment,
    trajectory_clauses,
    trajectory_clauses_reference,
)
from lpopt.errors import InputError
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.sensors.ekf import propagate_reference, trajectory_states
from lpopt.sensors.linearise import linearise
from lpopt.sensors.models import odometry_noise

PROP = NoiseConfig(odometry="proportional", odometry_alpha1=0.02, odometry_alpha2=0.003,
                   odometry_alpha3=0.05, odometry_alpha4=0.004)


def test_seed_model_adds_nothing_and_bad_name_is_an_error():
    st = np.array([[0.0, 0.0, 0.3, 0.6, 0.2]])
    assert not odometry_noise(st, 0.1, NoiseConfig()).any()
    with pytest.raises(InputError, match=r"\[noise\] odometry"):
        NoiseConfig(odometry="thrun")
    with pytest.raises(InputError, match="odometry_alpha3"):
        NoiseConfig(odometry_alpha3=-1.0)


def _pose_step(pose, u):
    """x' = x + d cos(th + r1), y' = y + d sin(th + r1), th' = th + r1 + r2 (u: (N, 3))."""
    x, y, th = pose
    r1, d, r2 = u.T
    return np.column_stack([x + d * np.cos(th + r1), y + d * np.sin(th + r1), th + r1 + r2])


@pytest.mark.parametrize("state", [[1.0, 2.0, 0.0, 0.6, 0.0], [0.0, 0.0, 0.7, 0.6, 0.5],
                                   [3.0, -1.0, -2.5, 0.3, -1.0]])
def test_matches_sampled_thrun_model(state):
    """The linearised covariance equals the covariance of sampled (r1, d, r2) noise pushed
    through the exact pose update, to sampling error (small noise: linear regime)."""
    ts = 0.1
    noise = NoiseConfig(odometry="proportional", odometry_alpha1=1e-4, odometry_alpha2=1e-4,
                        odometry_alpha3=1e-4, odometry_alpha4=1e-4)
    Q = odometry_noise(np.array(state), ts, noise)
    assert not Q[3:].any() and not Q[:, 3:].any()
    v, om = state[3], state[4]
    r, d = om * ts / 2, v * ts
    a1, a2, a3, a4 = 1e-4, 1e-4, 1e-4, 1e-4
    sd = np.sqrt([a1 * r**2 + a2 * d**2, a3 * d**2 + a4 * 2 * r**2, a1 * r**2 + a2 * d**2])
    rng = np.random.default_rng(0)
    u = np.array([r, d, r]) + rng.standard_normal((200_000, 3)) * sd
    pose = np.array(state[:3])
    emp = np.cov(_pose_step(pose, u).T)
    # sampling error of a covariance entry: about sqrt(Q_ii Q_jj / N)
    scale = np.sqrt(np.outer(np.diag(emp), np.diag(emp)) / u.shape[0])
    assert np.all(np.abs(Q[:3, :3] - emp) <= 6 * scale + 1e-15)
    assert np.all(np.linalg.eigvalsh(Q[:3, :3]) >= -1e-18)


def test_along_track_error_grows_where_walls_fix_only_the_side():
    """Straight along x: the seed's along-track variance barely moves (the encoders pin v),
    the proportional model's grows by a3 d^2 per step, sqrt(a3 D v ts) after D metres."""
    robot = RobotConfig()
    K = 500
    v = robot.speed_mps
    st = np.zeros((K, 5))
    st[:, 0] = np.arange(K) * v * robot.ts_s
    st[:, 3] = v
    P0 = np.diag([1e-4, 1e-4, 1e-4, 1e-6, 1e-6])
    seed = propagate_reference(linearise(st, robot.ts_s, robot, NoiseConfig()), P0, 0)
    prop = propagate_reference(linearise(st, robot.ts_s, robot, PROP), P0, 0)
    D = (K - 1) * v * robot.ts_s
    grown = prop[-1][0, 0] - seed[-1][0, 0]
    np.testing.assert_allclose(grown, PROP.odometry_alpha3 * D * v * robot.ts_s, rtol=1e-6)
    assert seed[-1][0, 0] - P0[0, 0] < 0.01 * grown


@pytest.mark.parametrize("paths", [pytest.param(range(4), id="all", marks=pytest.mark.slow),
                                   pytest.param((1,), id="1of4")])
@pytest.mark.parametrize("rgbd", [False, True])
def test_compiled_kernel_equals_reference(rgbd, paths):
    """Clause generation: compiled kernel and numpy reference agree under the model, and
    the model changes the clauses (slow: all 4 paths through the numpy reference; the fast
    lane compares one, which has clauses under both models, different ones)."""
    base = load_scenario("corridor").replace(floorplan={"length_m": 15.0},
                                             trajectories={"count": 4})
    scen = with_sensors(base, rgbd).replace(placement={"xi_m": 0.12}, rgbd={"far_m": 3.5})
    counts = {}
    for odo in ("seed", "proportional"):
        s = scen.replace(noise={"odometry": odo, "odometry_alpha3": 0.05,
                                "odometry_alpha2": 0.003})
        env = build_environment(s)
        setup = setup_from_environment(env, s)
        fast_all, n = [], 0
        for t in [env.trajectories[i] for i in paths]:
            st = trajectory_states(t)
            fast = trajectory_clauses(st, t.ts_s, setup)
            ref = trajectory_clauses_reference(st, t.ts_s, setup)
            assert fast.n_starts == ref.n_starts
            assert sorted(fast.as_sets()) == sorted(ref.as_sets())
            n += fast.n_clauses
            fast_all.append(sorted(fast.as_sets()))
        counts[odo] = (n, fast_all)
    assert counts["proportional"][0] > 0
    assert counts["proportional"][1] != counts["seed"][1]
