"""Poor samples are warnings naming their numbers (issue 27, item 5).

Each warning is checked twice on a small plan: it appears, with numbers that match what
was made, when the sample is poor, and it does not appear when nothing is poor.
"""

from __future__ import annotations

import logging
import re

import numpy as np
import pytest
import yaml

from lpopt.geometry.rmf import WALL_THICKNESS_M, load_rmf_building
from lpopt.geometry.rosmap import clean_free_mask
from lpopt.geometry.trajectories import (
    lane_trajectories,
    room_trajectories,
    route_trajectories,
    waypoint_trajectories,
)


def _warnings(caplog, pattern: str) -> list[re.Match]:
    """Matches of ``pattern`` among the WARNING records (each must be one line)."""
    out = []
    for r in caplog.records:
        if r.levelno == logging.WARNING:
            msg = r.getMessage()
            m = re.search(pattern, msg)
            if m:
                assert "\n" not in msg
                out.append(m)
    return out


def _info(caplog, pattern: str) -> list[str]:
    return [r.getMessage() for r in caplog.records
            if r.levelno == logging.INFO and re.search(pattern, r.getMessage())]


# -- repeated routes ------------------------------------------------------------------------


def _level(verts, lanes, walls=None, size_px=200):
    """One open-rmf level: a size_px square floor measured as size_px / 20 m, with lanes."""
    sq = [[0, 0, 0, ""], [size_px, 0, 0, ""], [size_px, size_px, 0, ""], [0, size_px, 0, ""]]
    level = {"vertices": sq + verts,
             "floors": [{"vertices": [0, 1, 2, 3],
                         "parameters": {"texture_name": [1, "blue_linoleum"]}}],
             "walls": [[0, 1, {}], [1, 2, {}], [2, 3, {}], [3, 0, {}]] + (walls or []),
             "lanes": [[a + 4, b + 4, {"bidirectional": [4, True]}] for a, b in lanes],
             "measurements": [[0, 1, {"distance": [3, size_px / 20]}]]}
    return level


def _rmf(tmp_path, level, name="t"):
    p = tmp_path / f"{name}.building.yaml"
    p.write_text(yaml.safe_dump({"coordinate_system": "reference_image", "name": name,
                                 "levels": {"L1": level}}))
    return load_rmf_building(p, "L1")


@pytest.fixture(scope="module")
def three_waypoints(tmp_path_factory):
    # 10 m x 10 m; waypoints a (2, -2), b (8, -2), c (8, -8) joined a-b-c: 6 routes
    lv = _level([[40, 40, 0, "a"], [160, 40, 0, "b"], [160, 160, 0, "c"]], [(0, 1), (1, 2)])
    return _rmf(tmp_path_factory.mktemp("lanes"), lv)


def test_lane_count_above_the_routes_is_a_warning_naming_both(three_waypoints, caplog):
    plan = three_waypoints
    with caplog.at_level(logging.INFO, logger="lpopt"):
        trajs = lane_trajectories(plan, plan.meta["lanes"], count=20, seed=0)
    (m,) = _warnings(caplog, r"(\d+) paths from (\d+) routes \(each walked ([\d.]+) times")
    n_routes = len({t.name.split(" ", 1)[1] for t in trajs})
    assert n_routes == 6
    assert (int(m[1]), int(m[2])) == (20, n_routes)
    assert float(m[3]) == pytest.approx(20 / 6, rel=1e-2)


@pytest.mark.parametrize("sampling", ["default", "iid"])
def test_lane_count_within_the_routes_is_quiet(three_waypoints, caplog, sampling):
    plan = three_waypoints
    with caplog.at_level(logging.INFO, logger="lpopt"):
        trajs = lane_trajectories(plan, plan.meta["lanes"], count=6, seed=0,
                                  sampling=sampling)
    assert len(trajs) == 6
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


def test_waypoint_copies_without_jitter_are_a_warning(tmp_path, caplog):
    csv = tmp_path / "w.csv"
    csv.write_text("trajectory,x_m,y_m\np,1,1\np,5,1\nq,1,2\nq,5,2\nq,5,4\n")
    kw = dict(speed_mps=0.6, ts_s=0.1, max_turn_rate_radps=1.0)
    with caplog.at_level(logging.INFO, logger="lpopt"):
        trajs = waypoint_trajectories(csv, copies=3, **kw)
    (m,) = _warnings(caplog, r"(\d+) paths from (\d+) routes \(each walked ([\d.]+) times")
    assert (int(m[1]), int(m[2]), float(m[3])) == (len(trajs), 2, 3.0) and len(trajs) == 6
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="lpopt"):
        spread = waypoint_trajectories(csv, copies=3, jitter_m=0.1, seed=1, **kw)
        one = waypoint_trajectories(csv, copies=1, **kw)
    assert len(spread) == 6 and len(one) == 2
    assert not _warnings(caplog, r"paths from \d+ routes")
    # the jittered copies really differ, so the warning's premise holds only without jitter
    assert len({round(float(t.xy[0, 1]), 9) for t in spread}) == 6


# -- rooms never visited ----------------------------------------------------------------------


def test_unvisited_rooms_are_a_warning_naming_count_and_rooms(example_plan, caplog):
    with caplog.at_level(logging.INFO, logger="lpopt"):
        trajs = room_trajectories(example_plan, count=2, seed=4)
    (m,) = _warnings(caplog, r"(\d+) of (\d+) reachable rooms are never visited .*: (.*)$")
    seen = {t.start_room for t in trajs} | {t.end_room for t in trajs}
    missed = [r.name for i, r in enumerate(example_plan.rooms) if i not in seen]
    assert int(m[1]) == len(missed) >= 2 and int(m[2]) == example_plan.n_rooms
    assert m[3].split(", ") == missed


def test_every_room_visited_is_quiet(example_plan, caplog):
    with caplog.at_level(logging.INFO, logger="lpopt"):
        trajs = room_trajectories(example_plan, count=120, seed=4)
        routes = route_trajectories(example_plan, seed=4)
    assert {t.start_room for t in trajs} | {t.end_room for t in trajs} == \
        set(range(example_plan.n_rooms))
    assert len(routes) == example_plan.n_rooms * (example_plan.n_rooms - 1)
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


# -- rejected draws and skipped routes --------------------------------------------------------


def test_many_rejected_room_draws_are_a_warning_with_counts(example_plan, caplog):
    # a 0.5 rad/s turn-rate bound: most room paths through the office's doors break it
    with caplog.at_level(logging.INFO, logger="lpopt"):
        trajs = room_trajectories(example_plan, count=20, seed=3, max_turn_rate_radps=0.5)
    assert len(trajs) == 20
    (m,) = _warnings(caplog, r"room trajectories on .*: (\d+) of (\d+) draws rejected "
                             r"\((\d+)%: (.*)\)")
    n_rej, draws = int(m[1]), int(m[2])
    assert draws == len(trajs) + n_rej and n_rej > 0.1 * draws
    assert int(m[3]) == round(100 * n_rej / draws)
    parts = dict((k, int(n)) for n, k in (p.split(" ", 1) for p in m[4].split(", ")))
    assert sum(parts.values()) == n_rej and parts.get("turn rate", 0) > 0


def test_skipped_routes_are_a_warning_with_counts(example_plan, caplog):
    with caplog.at_level(logging.INFO, logger="lpopt"):
        trajs = route_trajectories(example_plan, seed=3, max_turn_rate_radps=0.5, max_tries=2)
    (m,) = _warnings(caplog, r"(\d+) of (\d+) paths skipped \((\d+) of (\d+) room pairs\) "
                             r"after 2 draws each \((.*)\): (.*)$")
    n_pairs = example_plan.n_rooms * (example_plan.n_rooms - 1)
    assert int(m[2]) == int(m[4]) == n_pairs
    assert int(m[1]) == int(m[3]) == n_pairs - len(trajs) > 0
    kinds = dict((k, int(n)) for n, k in (p.split(" ", 1) for p in m[5].split(", ")))
    assert sum(kinds.values()) == int(m[1])
    names = [r.name for r in example_plan.rooms]
    made = {(names[t.start_room], names[t.end_room]) for t in trajs}
    for pair in m[6].removesuffix(" ...").split("; "):
        assert tuple(pair.split("->")) not in made


def test_lane_routes_skipped_for_the_turn_rate_are_counted(tmp_path, caplog):
    # a -> b -> d turns back by about 175 degrees: no curve within 60 deg/s follows it
    lv = _level([[40, 40, 0, "a"], [160, 40, 0, "b"], [40, 52, 0, "d"]], [(0, 1), (1, 2)])
    plan = _rmf(tmp_path, lv)
    with caplog.at_level(logging.INFO, logger="lpopt"):
        trajs = lane_trajectories(plan, plan.meta["lanes"], count=4, seed=0,
                                  max_turn_rate_radps=np.radians(60))
    (m,) = _warnings(caplog, r"(\d+) of (\d+) waypoint routes are skipped \((\d+) over the "
                             r"turn-rate bound .*, (\d+) lacking clearance .*; (\d+) pairs not "
                             r"joined by lanes\): (.*)$")
    routes = {t.name.split(" ", 1)[1] for t in trajs}
    assert "a->d" not in routes and "d->a" not in routes
    assert int(m[1]) == 2 and int(m[2]) == 2 + len(routes) == 6
    assert (int(m[3]), int(m[4]), int(m[5])) == (2, 0, 0)
    assert "a->d: turn rate" in m[6] and "d->a: turn rate" in m[6]


# -- floor area dropped by the loaders --------------------------------------------------------


def _closet_level(side_px):
    # a 20 m x 10 m floor (400 x 200 px) with a closed square closet of side_px pixels
    s = side_px
    verts = [[0, 0, 0, ""], [400, 0, 0, ""], [400, 200, 0, ""], [0, 200, 0, ""],
             [300, 50, 0, ""], [300 + s, 50, 0, ""], [300 + s, 50 + s, 0, ""],
             [300, 50 + s, 0, ""]]
    return {"vertices": verts,
            "floors": [{"vertices": [0, 1, 2, 3],
                        "parameters": {"texture_name": [1, "blue_linoleum"]}}],
            "walls": [[4, 5, {}], [5, 6, {}], [6, 7, {}], [7, 4, {}]],
            "measurements": [[0, 1, {"distance": [3, 20.0]}]]}


@pytest.mark.parametrize("side_m,material", [(4.0, True), (1.0, False)])
def test_rmf_dropped_floor_is_a_warning_only_when_material(tmp_path, caplog, side_m, material):
    p = tmp_path / "c.building.yaml"
    p.write_text(yaml.safe_dump({"coordinate_system": "reference_image", "name": "c",
                                 "levels": {"L1": _closet_level(side_m * 20)}}))
    with caplog.at_level(logging.INFO, logger="lpopt"):
        plan = load_rmf_building(p, "L1")
    (closet,) = plan.meta["dropped_components"]
    area = (side_m - WALL_THICKNESS_M) ** 2
    assert closet["area_m2"] == pytest.approx(area, abs=1e-3)
    found = _warnings(caplog, r"(\d+) free pieces cut off by walls are dropped \(([\d.]+) m\^2, "
                              r"([\d.]+)% of the free area")
    if material:  # 15.2 m^2: above 10 m^2 (7.6 % of 200 m^2)
        (m,) = found
        assert int(m[1]) == 1 and float(m[2]) == pytest.approx(area, abs=0.05)
        total = plan.free_area_m2 + area
        assert float(m[3]) == pytest.approx(100 * area / total, abs=0.05)
    else:  # 0.81 m^2, 0.4 %: information only
        assert not found
        assert _info(caplog, r"1 free pieces cut off by walls are dropped \(0\.8 m\^2")


@pytest.mark.parametrize("island_px,material", [(40 * 40, True), (5 * 5, False)])
def test_ros_map_dropped_components_are_a_warning_only_when_material(caplog, island_px,
                                                                     material):
    # 0.1 m pixels: a 30 m x 30 m free block (900 m^2) and a separate square island
    free = np.zeros((400, 400), dtype=bool)
    free[10:310, 10:310] = True
    side = int(round(island_px ** 0.5))
    free[330:330 + side, 330:330 + side] = True
    with caplog.at_level(logging.INFO, logger="lpopt"):
        mask = clean_free_mask(free, 0.1, walker_width_m=0.3, where="test map")
    assert mask.sum() == 300 * 300  # the island is gone
    found = _warnings(caplog, r"test map: (\d+) free components apart from the largest are "
                              r"dropped \(([\d.]+) m\^2, ([\d.]+)%")
    if material:  # 16 m^2
        (m,) = found
        assert int(m[1]) == 1 and float(m[2]) == pytest.approx(16.0, abs=0.2)
        assert float(m[3]) == pytest.approx(100 * 16 / 916, abs=0.1)
    else:  # 0.25 m^2 of 900: information
        assert not found and _info(caplog, r"test map: 1 free components")


def test_ros_map_with_one_component_says_nothing(caplog):
    free = np.zeros((100, 100), dtype=bool)
    free[10:90, 10:90] = True
    with caplog.at_level(logging.INFO, logger="lpopt"):
        clean_free_mask(free, 0.1, walker_width_m=0.3, where="test map")
    assert not [r for r in caplog.records if "test map" in r.getMessage()]
