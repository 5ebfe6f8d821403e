"""``[trajectories] sampling``: "default" is each generator's design, "iid" independent draws.

iid paths must be independent draws from the default design's marginal distribution
(docs/model.md, "Sampling"); default must stay what it was.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _helpers import ROOT
import yaml
from scipy import stats

from lpopt.errors import InputError
from lpopt.geometry import corridor
from lpopt.geometry.rmf import load_rmf_building
from lpopt.geometry.planning import TreePlanner
from lpopt.geometry.trajectories import (
    _planning_grid,
    check_in_free_space,
    lane_trajectories,
    room_trajectories,
    straight_trajectories,
    waypoint_trajectories,
)
from lpopt.scenario import TrajectoriesConfig, load_floorplan, load_scenario, make_trajectories


def _same(a, b) -> bool:
    return len(a) == len(b) and all(
        x.name == y.name and (x.start_room, x.end_room) == (y.start_room, y.end_room)
        and all(np.array_equal(getattr(x, f), getattr(y, f)) for f in ("xy", "theta", "v",
                                                                        "omega"))
        for x, y in zip(a, b))


# -- straight -----------------------------------------------------------------------------


def test_iid_straight_offsets_are_uniform_and_directions_fair():
    plan = corridor(4.0, 30.0)
    margin = 0.3
    trajs = straight_trajectories(plan, count=401, margin_m=margin, seed=7, sampling="iid")
    assert len(trajs) == 401  # odd counts are fine for independent draws
    y = np.array([t.xy[0, 1] for t in trajs])
    assert y.min() >= margin and y.max() <= 4.0 - margin
    for t in trajs:
        assert np.allclose(t.xy[:, 1], t.xy[0, 1])  # straight along the corridor
        assert plan.contains(t.xy).all()
    # uniform on [margin, width - margin]: a lenient KS test at a fixed seed
    assert stats.kstest(y, stats.uniform(loc=margin, scale=4.0 - 2 * margin).cdf).pvalue > 0.01
    east = np.array([np.allclose(t.theta, 0.0) for t in trajs])
    west = np.array([np.allclose(t.theta, math.pi) for t in trajs])
    assert (east ^ west).all()
    assert stats.binomtest(int(east.sum()), len(trajs), 0.5).pvalue > 0.01
    # the offsets are not the default's grid: almost surely all distinct
    assert len(np.unique(y)) == len(y)
    # both directions span the same interval as the default design
    d = straight_trajectories(plan, count=10, margin_m=margin)
    assert {len(t.xy) for t in trajs} == {len(t.xy) for t in d}


def test_iid_straight_is_seeded():
    plan = corridor(4.0, 20.0)
    a = straight_trajectories(plan, count=20, seed=1, sampling="iid")
    b = straight_trajectories(plan, count=20, seed=1, sampling="iid")
    c = straight_trajectories(plan, count=20, seed=2, sampling="iid")
    assert _same(a, b)
    assert not any(np.array_equal(x.xy, y.xy) for x, y in zip(a, c))
    # the default design ignores the seed (it is deterministic)
    assert _same(straight_trajectories(plan, count=20, seed=1),
                 straight_trajectories(plan, count=20, seed=2))


def test_straight_counts_per_sampling():
    plan = corridor(4.0, 20.0)
    assert len(straight_trajectories(plan, count=1, sampling="iid")) == 1
    with pytest.raises(InputError, match="even"):
        straight_trajectories(plan, count=3)
    with pytest.raises(InputError, match="count must be an integer >= 1"):
        straight_trajectories(plan, count=0, sampling="iid")
    with pytest.raises(InputError, match=r"sampling must be one of .*'random'"):
        straight_trajectories(plan, count=2, sampling="random")
    # through the scenario section
    assert TrajectoriesConfig(kind="straight", count=7, sampling="iid").count == 7
    with pytest.raises(InputError, match=r"\[trajectories\] count must be even"):
        TrajectoriesConfig(kind="straight", count=7)
    with pytest.raises(InputError, match=r"\[trajectories\] sampling must be one of"):
        TrajectoriesConfig(sampling="IID")


# -- rooms --------------------------------------------------------------------------------


def _start_cells(monkeypatch, plan, **kw):
    """(trajectories, start cell of every planned path per start room) of one call."""
    seen: list[int] = []
    real = TreePlanner.path

    def spy(self, source, target):
        seen.append(int(source))
        return real(self, source, target)

    monkeypatch.setattr(TreePlanner, "path", spy)
    trajs = room_trajectories(plan, **kw)
    monkeypatch.undo()
    grid = _planning_grid(plan, 0.2, 0.3, 2.0, 1.0)
    per_room: dict[int, set] = {}
    for c in seen:
        per_room.setdefault(int(grid.room[c]), set()).add(c)
    return trajs, per_room


def test_iid_room_starts_are_not_restricted_to_a_pool(example_plan, monkeypatch):
    n, pool = 300, 8
    iid, cells = _start_cells(monkeypatch, example_plan, count=n, seed=3, starts_per_room=pool,
                              sampling="iid")
    assert len(iid) == n
    check_in_free_space(example_plan, iid)
    assert sum(len(c) for c in cells.values()) > pool * example_plan.n_rooms
    assert min(len(c) for c in cells.values()) > pool
    # the default design starts from a pool of at most `pool` cells per room
    default, pools = _start_cells(monkeypatch, example_plan, count=n, seed=3, starts_per_room=pool)
    assert len(default) == n and max(len(c) for c in pools.values()) <= pool
    for t in iid:
        assert t.start_room != t.end_room
        ends = example_plan.room_of(t.xy[[0, -1]])
        assert (int(ends[0]), int(ends[1])) == (t.start_room, t.end_room)
        assert np.abs(t.omega).max() <= 1.0
        assert example_plan.clearance(t.xy).min() >= 0.3 - 1e-9


def test_iid_room_pairs_are_uniform(example_plan):
    trajs = room_trajectories(example_plan, count=600, seed=9, sampling="iid")
    n = example_plan.n_rooms
    starts = np.bincount([t.start_room for t in trajs], minlength=n)
    ends = np.bincount([t.end_room for t in trajs], minlength=n)
    # uniform ordered pairs: start and end rooms uniform (no rejections on this plan)
    assert stats.chisquare(starts).pvalue > 0.001 and stats.chisquare(ends).pvalue > 0.001


def test_iid_rooms_are_seeded(example_plan):
    a = room_trajectories(example_plan, count=25, seed=5, sampling="iid")
    b = room_trajectories(example_plan, count=25, seed=5, sampling="iid")
    c = room_trajectories(example_plan, count=25, seed=6, sampling="iid")
    assert _same(a, b)
    assert not all(np.array_equal(x.xy[[0, -1]], y.xy[[0, -1]]) for x, y in zip(a, c))


def test_tree_cache_is_bounded(example_plan):
    grid = _planning_grid(example_plan, 0.2, 0.3, 2.0, 1.0)
    sources = np.flatnonzero(grid.component == np.bincount(grid.component).argmax())[:40]
    target = int(sources[-1])
    unbounded = TreePlanner(grid.graph)
    want = [unbounded.path(int(s), target) for s in sources[:10]]  # unbounded: 10 trees
    assert len(unbounded.trees) == 10
    planner = TreePlanner(grid.graph, max_trees=5)
    for s in sources:
        planner.path(int(s), target)
        assert len(planner.trees) <= 5
    assert list(planner.trees) == [int(s) for s in sources[-5:]]  # the most recent five
    # a cache hit refreshes the tree; paths do not depend on the cache
    planner.path(int(sources[-5]), target)
    assert next(reversed(planner.trees)) == int(sources[-5])
    for s, p in zip(sources[:10], want):
        assert np.array_equal(planner.path(int(s), target), p)


# -- lanes and waypoints ------------------------------------------------------------------


@pytest.fixture(scope="module")
def lanes_plan(tmp_path_factory):
    sq = [[0, 0, 0, ""], [200, 0, 0, ""], [200, 200, 0, ""], [0, 200, 0, ""]]
    wps = [[40, 40, 0, "a"], [160, 40, 0, "b"], [160, 160, 0, "c"]]
    level = {"vertices": sq + wps,
             "floors": [{"vertices": [0, 1, 2, 3],
                         "parameters": {"texture_name": [1, "blue_linoleum"]}}],
             "walls": [[0, 1, {}], [1, 2, {}], [2, 3, {}], [3, 0, {}]],
             "lanes": [[4, 5, {"bidirectional": [4, True]}], [5, 6, {"bidirectional": [4, True]}]],
             "measurements": [[0, 1, {"distance": [3, 10.0]}]]}
    p = tmp_path_factory.mktemp("lanes") / "l.building.yaml"
    p.write_text(yaml.safe_dump({"coordinate_system": "reference_image", "name": "l",
                                 "levels": {"L1": level}}))
    return load_rmf_building(p, "L1")


def test_iid_lanes_draw_routes_with_replacement(lanes_plan):
    lanes = lanes_plan.meta["lanes"]
    default = lane_trajectories(lanes_plan, lanes, count=18, seed=2)
    iid = lane_trajectories(lanes_plan, lanes, count=18, seed=2, sampling="iid")
    route = [t.name.split(" ", 1)[1] for t in default]
    drawn = [t.name.split(" ", 1)[1] for t in iid]
    # default: each of the 6 routes three times, every route once before any repeats
    assert sorted(set(route)) == sorted(set(route[:6])) and len(set(route)) == 6
    assert all(route.count(r) == 3 for r in set(route))
    # iid: routes of the same set, with replacement (unequal counts at this seed)
    assert set(drawn) <= set(route)
    assert sorted(drawn.count(r) for r in set(route)) != [3] * 6
    assert len(set(drawn[:6])) < 6  # a repeat before every route was walked
    # each iid path is exactly its route's path
    by_route = {t.name.split(" ", 1)[1]: t for t in default}
    for t in iid:
        assert np.array_equal(t.xy, by_route[t.name.split(" ", 1)[1]].xy)
    assert _same(default, lane_trajectories(lanes_plan, lanes, count=18, seed=2,
                                            sampling="default"))
    again = lane_trajectories(lanes_plan, lanes, count=18, seed=2, sampling="iid")
    other = lane_trajectories(lanes_plan, lanes, count=18, seed=3, sampling="iid")
    assert _same(iid, again) and [t.name for t in other] != [t.name for t in iid]


def test_iid_waypoints_draw_paths_with_fresh_jitter(tmp_path):
    csv = tmp_path / "w.csv"
    csv.write_text("trajectory,x_m,y_m\np,1,1\np,9,1\nq,1,5\nq,9,5\nq,9,8\n")
    kw = dict(speed_mps=0.6, ts_s=0.1, max_turn_rate_radps=1.0, jitter_m=0.1, copies=10)
    iid = waypoint_trajectories(csv, seed=4, sampling="iid", **kw)
    assert len(iid) == 20
    base = [t.name.split("#")[0] for t in iid]
    assert set(base) == {"p", "q"} and base.count("p") != 10  # drawn, not 10 + 10
    assert [t.name.split("#")[1] for t in iid] == [str(k) for k in range(20)]
    # fresh offsets: straight path p at y = 1 +- 2 sigma, every draw its own
    ys = [t.xy[0, 1] for t in iid if t.name.startswith("p#")]
    assert all(abs(y - 1.0) <= 0.2 + 1e-9 for y in ys) and len(set(ys)) == len(ys)
    assert _same(iid, waypoint_trajectories(csv, seed=4, sampling="iid", **kw))
    seven = waypoint_trajectories(csv, seed=4, sampling="iid", count=7, **kw)
    assert _same(seven, iid[:7])  # count draws; the draws are sequential
    with pytest.raises(InputError, match="count must be an integer >= 1, got 0"):
        waypoint_trajectories(csv, seed=4, sampling="iid", count=0, **kw)
    assert not _same(iid, waypoint_trajectories(csv, seed=5, sampling="iid", **kw))


def test_iid_is_refused_for_a_csv():
    with pytest.raises(InputError, match=r"sampling = 'iid' .* kind = 'csv': a CSV holds "
                                         r"fixed paths; there is no generator to draw from"):
        TrajectoriesConfig(kind="csv", path="x.csv", sampling="iid")


# -- the default is unchanged ---------------------------------------------------------------


@pytest.mark.parametrize("name,count", [("corridor", None), ("clinic", 12), ("willow", 12),
                                        pytest.param("experiments/rmf_clinic_lanes.toml",
                                                     30, marks=pytest.mark.slow),
                                        ("experiments/own_inputs.toml", None),
                                        ("experiments/example_plan.toml", 20)])
def test_default_sampling_is_the_designs(name, count):
    scen = load_scenario(ROOT / name if name.endswith(".toml") else name)
    plan = load_floorplan(scen.floorplan)
    cfg = scen.trajectories if count is None else dataclasses.replace(scen.trajectories,
                                                                      count=count)
    assert cfg.sampling == "default"  # no built-in scenario sets it
    got = make_trajectories(plan, cfg, scen.robot)
    explicit = make_trajectories(plan, dataclasses.replace(cfg, sampling="default"),
                                 scen.robot)
    assert _same(got, explicit)
    iid = make_trajectories(plan, dataclasses.replace(cfg, sampling="iid"), scen.robot)
    # iid makes `count` paths (waypoints' default design makes paths x copies instead)
    assert len(iid) == (cfg.count if cfg.kind == "waypoints" else len(got))
    assert not _same(iid, got)
