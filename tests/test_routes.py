"""``[trajectories] kind = "routes"``: every ordered pair of reachable rooms, copies times."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from _helpers import EXAMPLE_PLAN
import shapely
from scipy import stats
from shapely.geometry import box

from lpopt.checks import check_memory
from lpopt.errors import InputError
from lpopt.geometry import FloorPlan, Room, kinematic_residual
from lpopt.geometry.trajectories import (
    check_in_free_space,
    room_reachability,
    route_trajectories,
)
from lpopt.scenario import (
    Scenario,
    TrajectoriesConfig,
    environment_memory,
    make_trajectories,
    scenario_from_mapping,
    unreachable_rooms,
)

TURN = 1.0


@pytest.fixture(scope="module")
def routes(example_plan):
    return route_trajectories(example_plan, seed=2, max_turn_rate_radps=TURN)


def _pair(plan, t):
    return plan.rooms[t.start_room].name, plan.rooms[t.end_room].name


def test_one_path_per_ordered_reachable_pair(example_plan, routes):
    reach = room_reachability(example_plan)["reachable"]
    want = {(a, b) for a in reach for b in reach if a != b}
    got = [_pair(example_plan, t) for t in routes]
    assert len(got) == len(want) == 30 and set(got) == want
    for k, t in enumerate(routes):
        m = re.fullmatch(r"routes-(\d{4}) (\S+)->(\S+)", t.name)
        assert m and int(m[1]) == k and (m[2], m[3]) == _pair(example_plan, t)
        # the path really starts and ends in its pair's rooms (shapely, not room_of)
        first, last = shapely.points(t.xy[[0, -1]])
        assert example_plan.rooms[t.start_room].polygon.covers(first)
        assert example_plan.rooms[t.end_room].polygon.covers(last)


def test_every_route_keeps_clearance_turn_rate_and_the_motion_model(example_plan, routes):
    check_in_free_space(example_plan, routes)
    boundary = example_plan.free.boundary
    for t in routes:
        assert np.abs(t.omega).max() <= TURN
        assert shapely.distance(shapely.points(t.xy), boundary).min() >= 0.3 - 1e-9
        assert max(kinematic_residual(t)) < 1e-9
        assert np.allclose(t.v, 0.6)  # no speed jitter by default


def test_copies_walk_each_pair_that_often_with_different_cells(example_plan):
    trajs = route_trajectories(example_plan, copies=2, seed=5)
    pairs = [_pair(example_plan, t) for t in trajs]
    assert len(trajs) == 60 and all(pairs.count(p) == 2 for p in set(pairs))
    # the two copies of a pair start or end at different cells (the lateral variation)
    by_pair: dict = {}
    for t in trajs:
        by_pair.setdefault(_pair(example_plan, t), []).append(t)
    assert all(not np.allclose(a.xy[[0, -1]], b.xy[[0, -1]]) for a, b in by_pair.values())


def test_speed_jitter_draws_a_speed_per_path_within_its_bounds(example_plan):
    jit = 0.3
    trajs = route_trajectories(example_plan, copies=2, seed=7, speed_jitter=jit,
                               max_turn_rate_radps=TURN)
    speeds = np.array([t.v[0] for t in trajs])
    assert len(trajs) == 60
    for t in trajs:
        assert np.all(t.v == t.v[0])  # one speed along a path
        assert np.abs(t.omega).max() <= TURN  # the bound holds at that speed
        # samples sit v ts apart (stretched by the model's omega ts / 2 term)
        steps = np.linalg.norm(np.diff(t.xy, axis=0), axis=1)
        want = t.v[0] * t.ts_s * np.sqrt(1 + (t.omega[:-1] * t.ts_s / 2) ** 2)
        assert np.allclose(steps, want, rtol=1e-9, atol=1e-12)
    assert speeds.min() >= 0.6 * (1 - jit) and speeds.max() <= 0.6 * (1 + jit)
    u = speeds / 0.6 - 1
    assert stats.kstest(u, stats.uniform(loc=-jit, scale=2 * jit).cdf).pvalue > 0.01


def test_routes_are_seeded(example_plan, routes):
    again = route_trajectories(example_plan, seed=2, max_turn_rate_radps=TURN)
    other = route_trajectories(example_plan, seed=3, max_turn_rate_radps=TURN)
    assert all(np.array_equal(a.xy, b.xy) for a, b in zip(routes, again))
    assert [t.name for t in other] == [t.name for t in routes]  # the same pairs, in order
    assert sum(np.array_equal(a.xy[0], b.xy[0]) for a, b in zip(routes, other)) < 5


def test_iid_routes_draw_pairs_with_replacement(example_plan):
    trajs = route_trajectories(example_plan, seed=4, sampling="iid")
    pairs = [_pair(example_plan, t) for t in trajs]
    assert len(trajs) == 30  # as many as the design
    assert len(set(pairs)) < 30  # drawn: some pair twice, some never (at this seed)
    assert all(t.name.startswith(f"routes-{k:04d} ") for k, t in enumerate(trajs))
    check_in_free_space(example_plan, trajs)


def test_unreachable_rooms_are_left_out(caplog):
    # rooms a, b joined by a door; c beyond a gap narrower than the walker
    free = box(0, 0, 4, 4).union(box(4, 1.5, 5, 2.5)).union(box(5, 0, 9, 4)) \
        .union(box(9, 1.95, 10, 2.05)).union(box(10, 0, 14, 4))
    rooms = (Room("a", box(0, 0, 4.5, 4)), Room("b", box(4.5, 0, 9.5, 4)),
             Room("c", box(9.5, 0, 14, 4)))
    plan = FloorPlan(free=free, walls=np.zeros((0, 2, 2)), rooms=rooms, name="three")
    trajs = route_trajectories(plan, seed=0)
    assert sorted(_pair(plan, t) for t in trajs) == [("a", "b"), ("b", "a")]
    assert "c" in caplog.text and "unreachable" in caplog.text
    cfg = TrajectoriesConfig(kind="routes")
    assert unreachable_rooms(plan, cfg) == ("c",)


def test_bad_inputs_name_the_key(example_plan):
    with pytest.raises(InputError, match="copies must be an integer >= 1, got 0"):
        route_trajectories(example_plan, copies=0)
    with pytest.raises(InputError, match=r"speed_jitter must be a number in \[0, 0.5\], got 0.6"):
        route_trajectories(example_plan, speed_jitter=0.6)
    with pytest.raises(InputError, match=r"\[trajectories\] speed_jitter must be <= 0.5"):
        TrajectoriesConfig(kind="routes", speed_jitter=0.7)
    with pytest.raises(InputError, match=r"speed_jitter = 0.1 applies to kind = 'rooms' or "
                                         r"'routes' only, got kind = 'lanes'"):
        TrajectoriesConfig(kind="lanes", speed_jitter=0.1)


def _scenario(tmp_path, **traj) -> Scenario:
    return scenario_from_mapping({"name": "r", "floorplan": {"kind": "geojson",
                                                             "path": str(EXAMPLE_PLAN)},
                                  "trajectories": {"kind": "routes", **traj}},
                                 source="test", base_dir=tmp_path)


def test_scenario_routes_ignore_count(tmp_path, example_plan, routes):
    scen = _scenario(tmp_path, count=5, seed=2, copies=1)
    trajs = make_trajectories(example_plan, scen.trajectories, scen.robot)
    assert len(trajs) == 30  # count is ignored: pairs x copies
    assert all(np.array_equal(a.xy, b.xy) and a.name == b.name for a, b in zip(trajs, routes))
    jit = make_trajectories(example_plan, dataclasses.replace(scen.trajectories, speed_jitter=0.2),
                            scen.robot)
    assert len({t.v[0] for t in jit}) == 30


def test_memory_estimate_counts_pairs_times_copies(tmp_path, monkeypatch):
    # 111 rooms in a 111 m x 4 m strip: 12,210 ordered pairs
    rooms = tuple(Room(f"r{i:03d}", box(i, 0, i + 1, 4)) for i in range(111))
    plan = FloorPlan(free=box(0, 0, 111, 4), walls=np.zeros((0, 2, 2)), rooms=rooms,
                     name="strip")
    scen = _scenario(tmp_path, copies=3, speed_jitter=0.5)
    parts = dict(environment_memory(scen, plan))
    (line,) = [k for k in parts if "trajectory steps" in k]
    step = 0.6 * 0.5 * 0.1  # the slowest jittered speed
    steps = 12210 * 3 * ((111 + 4) / step + 1)
    assert float(line.split()[0]) == pytest.approx(steps, rel=1e-2)
    assert "12210 ordered pairs of 111 rooms x copies = 3" in line
    assert any("planning-grid cells" in k for k in parts)
    monkeypatch.setenv("LPOPT_MAX_MEMORY_GB", "1")
    with pytest.raises(InputError, match="12210 ordered pairs"):
        check_memory(environment_memory(scen, plan), "scenario 'r'")
