"""Trajectories: straight corridor paths, room-to-room paths (Willow, GeoJSON), CSV I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import box

from lpopt.errors import InputError
from lpopt.geometry import (
    FloorPlan,
    Room,
    Trajectory,
    corridor,
    kinematic_residual,
    load_trajectories_csv,
    room_trajectories,
    save_trajectories_csv,
    straight_trajectories,
)


def _unicycle_residual(t: Trajectory) -> float:
    """Independent re-statement of the discrete unicycle (docs/model.md, "State and motion")."""
    ts, worst = t.ts_s, 0.0
    for k in range(t.n_steps - 1):
        x, y = t.xy[k]
        th, v, w = t.theta[k], t.v[k], t.omega[k]
        nx = x + v * math.cos(th) * ts - v * math.sin(th) * w * ts ** 2 / 2
        ny = y + v * math.sin(th) * ts + v * math.cos(th) * w * ts ** 2 / 2
        worst = max(worst, math.hypot(nx - t.xy[k + 1, 0], ny - t.xy[k + 1, 1]),
                    abs(th + w * ts - t.theta[k + 1]))
    return worst


def test_straight_paths_are_the_papers():
    plan = corridor(4.0, 70.0)
    trajs = straight_trajectories(plan, count=100, speed_mps=0.6, ts_s=0.1, margin_m=0.3)
    assert len(trajs) == 100
    east = [t for t in trajs if np.allclose(t.theta, 0)]
    west = [t for t in trajs if np.allclose(t.theta, math.pi)]
    assert len(east) == len(west) == 50
    offsets = np.array(sorted(t.xy[0, 1] for t in east))
    assert np.allclose(np.diff(offsets), np.diff(offsets)[0])  # evenly spread
    assert offsets[0] == pytest.approx(0.3) and offsets[-1] == pytest.approx(3.7)
    assert np.allclose(sorted(t.xy[0, 1] for t in west), offsets)
    for t in trajs:
        assert np.allclose(np.diff(t.xy[:, 1]), 0)
        assert np.allclose(np.linalg.norm(np.diff(t.xy, axis=0), axis=1), 0.06)
        assert plan.contains(t.xy).all()
        assert t.start_room != t.end_room and t.start_room >= 0
        assert t.poses.shape == (t.n_steps, 3)
    assert _unicycle_residual(trajs[0]) < 1e-12 and _unicycle_residual(trajs[-1]) < 1e-12
    assert straight_trajectories((70.0, 4.0))[0].n_steps == trajs[0].n_steps


@pytest.mark.parametrize("kwargs,match", [({"count": 3}, "even"), ({"count": 0}, "even"),
                                          ({"margin_m": 2.5}, "margin_m"),
                                          ({"speed_mps": 0.0}, "speed_mps"),
                                          ({"ts_s": float("nan")}, "ts_s")])
def test_straight_bad_inputs(kwargs, match):
    with pytest.raises(InputError, match=match):
        straight_trajectories(corridor(), **kwargs)


def _check_room_trajectories(plan: FloorPlan, trajs, *, clearance_m, max_turn_rate_radps,
                             speed_mps=0.6, ts_s=0.1):
    """Criterion 3 with shapely directly, not the FloorPlan helpers."""
    free, boundary = plan.free, plan.free.boundary
    for t in trajs:
        pts = shapely.points(t.xy)
        assert shapely.covers(free, pts).all(), t.name
        assert shapely.distance(pts, boundary).min() >= clearance_m - 1e-9, t.name
        assert np.abs(t.omega).max() <= max_turn_rate_radps + 1e-12, t.name
        start = [i for i, r in enumerate(plan.rooms) if r.polygon.covers(pts[0])]
        end = [i for i, r in enumerate(plan.rooms) if r.polygon.covers(pts[-1])]
        assert t.start_room in start and t.end_room in end, t.name
        assert t.start_room != t.end_room, t.name
        assert np.allclose(t.v, speed_mps) and t.ts_s == ts_s
        # sample spacing is v ts, stretched by the model's second-order term (omega ts / 2)
        steps = np.linalg.norm(np.diff(t.xy, axis=0), axis=1)
        want = speed_mps * ts_s * np.sqrt(1 + (t.omega[:-1] * ts_s / 2) ** 2)
        assert np.allclose(steps, want, rtol=1e-9, atol=1e-12), t.name


@pytest.mark.parametrize("every", [pytest.param(1, marks=pytest.mark.slow), 10])
def test_willow_room_trajectories_criterion_3(willow_env, every):
    # slow: the independent checks on all 1000 paths (14 s); the fast lane checks every 10th
    trajs = willow_env.trajectories
    cfg = willow_env.scenario.trajectories
    assert len(trajs) == 1000
    _check_room_trajectories(willow_env.plan, trajs[::every], clearance_m=cfg.clearance_m,
                             max_turn_rate_radps=cfg.max_turn_rate_radps)
    assert max(kinematic_residual(t)[0] for t in trajs) < 1e-9
    for t in trajs[:20]:
        assert _unicycle_residual(t) < 1e-9
    pairs = {(t.start_room, t.end_room) for t in trajs}
    assert len(pairs) > 200  # many distinct room pairs, not one path repeated


def test_geojson_room_trajectories_criterion_3(example_plan):
    trajs = room_trajectories(example_plan, count=200, seed=11, clearance_m=0.35,
                              max_turn_rate_radps=0.8)
    assert len(trajs) == 200
    _check_room_trajectories(example_plan, trajs, clearance_m=0.35, max_turn_rate_radps=0.8)
    assert all(_unicycle_residual(t) < 1e-9 for t in trajs[:20])
    rooms_used = {t.start_room for t in trajs} | {t.end_room for t in trajs}
    assert rooms_used == set(range(example_plan.n_rooms))


def test_room_trajectories_are_seeded(example_plan, willow_env):
    a = room_trajectories(example_plan, count=30, seed=5)
    b = room_trajectories(example_plan, count=30, seed=5)
    c = room_trajectories(example_plan, count=30, seed=6)
    assert all(np.array_equal(x.xy, y.xy) and np.array_equal(x.omega, y.omega)
               for x, y in zip(a, b))
    assert not all(np.array_equal(x.xy[[0, -1]], y.xy[[0, -1]]) for x, y in zip(a, c))
    # draws are sequential: a shorter run is a prefix of the scenario's 1000 trajectories
    cfg = willow_env.scenario.trajectories
    head = room_trajectories(willow_env.plan, count=15, seed=cfg.seed,
                             clearance_m=cfg.clearance_m,
                             max_turn_rate_radps=cfg.max_turn_rate_radps)
    assert all(np.array_equal(x.xy, y.xy) for x, y in zip(head, willow_env.trajectories[:15]))


def test_room_trajectories_need_two_rooms():
    one = FloorPlan(free=box(0, 0, 10, 4), walls=np.zeros((0, 2, 2)),
                    rooms=(Room("only", box(0, 0, 10, 4)),), name="one-room")
    with pytest.raises(InputError, match="at least two rooms"):
        room_trajectories(one, count=5)
    # two rooms, but the passage between them is narrower than the walker
    free = box(0, 0, 4, 4).union(box(4, 1.9, 6, 2.1)).union(box(6, 0, 10, 4))
    two = FloorPlan(free=free, walls=np.zeros((0, 2, 2)),
                    rooms=(Room("a", box(0, 0, 4, 4)), Room("b", box(6, 0, 10, 4))), name="split")
    with pytest.raises(InputError, match="no two rooms are connected"):
        room_trajectories(two, count=5)
    assert room_trajectories(corridor(), count=0) == ()


@pytest.mark.parametrize("kwargs,match", [({"count": -1}, "count"),
                                          ({"clearance_m": -0.1}, "clearance_m"),
                                          ({"max_turn_rate_radps": 0}, "max_turn_rate_radps"),
                                          ({"starts_per_room": 0}, "starts_per_room")])
def test_room_trajectories_bad_inputs(example_plan, kwargs, match):
    with pytest.raises(InputError, match=match):
        room_trajectories(example_plan, **kwargs)


def test_trajectory_validation():
    with pytest.raises(InputError, match="theta must have 3 samples"):
        Trajectory(xy=np.zeros((3, 2)), theta=np.zeros(2), v=np.zeros(3), omega=np.zeros(3),
                   ts_s=0.1)
    with pytest.raises(InputError, match="ts_s"):
        Trajectory(xy=np.zeros((1, 2)), theta=np.zeros(1), v=np.zeros(1), omega=np.zeros(1),
                   ts_s=0.0)
    with pytest.raises(InputError, match="finite"):
        Trajectory(xy=np.full((1, 2), np.nan), theta=np.zeros(1), v=np.zeros(1),
                   omega=np.zeros(1), ts_s=0.1)
    t = Trajectory(xy=np.zeros((2, 2)), theta=np.zeros(2), v=np.zeros(2), omega=np.zeros(2),
                   ts_s=0.1)
    with pytest.raises(ValueError):
        t.xy[0, 0] = 1.0  # read-only: environments share arrays through a cache


def test_csv_roundtrip_is_exact(tmp_path, example_plan):
    trajs = (room_trajectories(example_plan, count=5, seed=2)
             + straight_trajectories(corridor(4, 20), count=2))
    p = tmp_path / "t.csv"
    save_trajectories_csv(p, trajs)
    back = load_trajectories_csv(p, ts_s=0.1)
    assert [t.name for t in back] == [t.name for t in trajs]
    for a, b in zip(trajs, back):
        for f in ("xy", "theta", "v", "omega"):
            assert np.array_equal(getattr(a, f), getattr(b, f))
    p2 = tmp_path / "office.csv"
    save_trajectories_csv(p2, trajs[:5])
    rooms = load_trajectories_csv(p2, ts_s=0.1, plan=example_plan)
    assert [(t.start_room, t.end_room) for t in rooms] == \
        [(t.start_room, t.end_room) for t in trajs[:5]]


def _write(tmp_path, text):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return p


HEADER = "trajectory,step,x_m,y_m,theta_rad,v_mps,omega_radps\n"


@pytest.mark.parametrize("body,match", [
    ("trajectory,step,x_m,y_m\n", "missing column 'theta_rad'"),
    (HEADER + "a,0,1,1,0,0.6,0\na,2,1.06,1,0,0.6,0\n", "step must be 1"),
    (HEADER + "a,0,1,1,0,0.6,0\na,1,x,1,0,0.6,0\n", "numbers"),
    (HEADER + "a,0,1,1,0,0.6,0\na,1,1.5,1,0,0.6,0\n", "inconsistent with the unicycle"),
    (HEADER + "a,0,1,1,0,0.6,0\na,1,1.06,1,0,0.6,nan\n", "finite"),
    ("", "empty"),
])
def test_csv_bad_files(tmp_path, body, match):
    with pytest.raises(InputError, match=match):
        load_trajectories_csv(_write(tmp_path, body), ts_s=0.1)


def test_csv_outside_free_space_and_missing(tmp_path):
    p = _write(tmp_path, HEADER + "a,0,-1,1,0,0.6,0\na,1,-0.94,1,0,0.6,0\n")
    with pytest.raises(InputError, match="step 0 .* outside the free space"):
        load_trajectories_csv(p, ts_s=0.1, plan=corridor())
    with pytest.raises(InputError, match="does not exist"):
        load_trajectories_csv(tmp_path / "none.csv", ts_s=0.1)


def test_csv_trajectory_through_a_thin_wall_is_refused(tmp_path):
    # two rooms behind a 2 cm wall: no sample of the path lands in the wall, a segment does
    plan = FloorPlan(free=box(0, 0, 5, 4).union(box(5.02, 0, 10, 4)), walls=np.zeros((0, 2, 2)),
                     name="two-halls")
    k = 20
    ok = Trajectory(xy=np.column_stack([1.0 + 0.06 * np.arange(k), np.full(k, 1.0)]),
                    theta=np.zeros(k), v=np.full(k, 0.6), omega=np.zeros(k), ts_s=0.1, name="a")
    k = 100
    xs = 1.01 + 0.06 * np.arange(k)  # 4.97 and 5.03 straddle the wall
    bad = Trajectory(xy=np.column_stack([xs, np.full(k, 2.0)]), theta=np.zeros(k),
                     v=np.full(k, 0.6), omega=np.zeros(k), ts_s=0.1, name="b")
    assert plan.contains(bad.xy).all()
    save_trajectories_csv(tmp_path / "p.csv", [ok, bad])
    with pytest.raises(InputError, match=r"trajectory 1 \('b'\) leaves the free space of "
                                         r"'two-halls' between step 66 and 67 at \(5\.00\d, "
                                         r"2\.000\) m") as exc:
        load_trajectories_csv(tmp_path / "p.csv", ts_s=0.1, plan=plan)
    assert "p.csv" in str(exc.value) and "\n" not in str(exc.value)
    # within the 1 mm tolerance of the free space is fine
    k = 10
    edge = Trajectory(xy=np.column_stack([1.0 + 0.06 * np.arange(k), np.full(k, 4.0005)]),
                      theta=np.zeros(k), v=np.full(k, 0.6), omega=np.zeros(k), ts_s=0.1, name="e")
    save_trajectories_csv(tmp_path / "e.csv", [edge])
    assert load_trajectories_csv(tmp_path / "e.csv", ts_s=0.1, plan=plan)[0].name == "e"
