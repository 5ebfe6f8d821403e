"""open-rmf building plans (``[floorplan] kind = "rmf_building"``) and lane trajectories."""

from __future__ import annotations

import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from _helpers import run_cli
from shapely.geometry import MultiLineString, Polygon

import lpopt
from lpopt.errors import InputError
from lpopt.geometry.rmf import WALL_THICKNESS_M, load_rmf_building, rmf_levels
from lpopt.geometry.trajectories import kinematic_residual, lane_trajectories
from lpopt.scenario import build_environment, load_scenario

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(lpopt.__file__).resolve().parent / "data" / "rmf"
SPEED, TS, CLEARANCE, TURN = 0.6, 0.1, 0.3, math.radians(60.0)

#: Every shipped level: (file, level, free area m^2, walls, doors, floors, rooms, lanes,
#: waypoints). Free area = floors minus the 0.1 m walls, largest piece only.
LEVELS = [
    ("office", "L1", 167.6, 33, 3, 4, 5, 30, 14),
    ("hotel", "L1", 623.8, 56, 5, 3, 5, 58, 11),
    ("hotel", "L2", 506.7, 99, 7, 5, 14, 32, 3),
    ("hotel", "L3", 506.7, 99, 7, 5, 14, 32, 3),
    ("clinic", "L1", 2173.8, 360, 76, 2, 47, 91, 18),
    ("clinic", "L2", 1856.3, 259, 56, 1, 28, 78, 12),
]


@functools.lru_cache(maxsize=None)
def _plan(building: str, level: str):
    return load_rmf_building(DATA / f"{building}.building.yaml", level)


def _raw_level(building: str, level: str) -> dict:
    text = (DATA / f"{building}.building.yaml").read_text()
    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))["levels"][level]


def test_shipped_files_list_their_levels():
    assert rmf_levels(DATA / "clinic.building.yaml") == ["L1", "L2"]
    assert rmf_levels(DATA / "hotel.building.yaml") == ["L1", "L2", "L3"]
    assert rmf_levels(DATA / "office.building.yaml") == ["L1"]


@pytest.mark.parametrize("building,level,area,n_walls,n_doors,n_floors,n_rooms,n_lanes,n_wp",
                         LEVELS, ids=[f"{b}-{lv}" for b, lv, *_ in LEVELS])
def test_every_shipped_level_loads_plausibly(building, level, area, n_walls, n_doors,
                                             n_floors, n_rooms, n_lanes, n_wp):
    plan = _plan(building, level)
    raw = _raw_level(building, level)
    m = plan.meta
    assert m["kind"] == "rmf_building" and m["level"] == level
    assert plan.name == f"{building}-{level}"
    # counts are those of the file (no wall of the shipped files passes through a door)
    assert len(plan.walls) == n_walls == len(raw["walls"])
    assert m["n_doors"] == n_doors == len(raw["doors"])
    assert m["n_floors"] == n_floors == len(raw["floors"])
    assert m["n_lanes"] == n_lanes == len(raw["lanes"]) == m["lanes"].n_lanes
    assert m["n_waypoints"] == n_wp
    assert plan.n_rooms == n_rooms >= 1
    # areas in m^2: the free space is the floors minus the walls' footprint
    assert plan.free_area_m2 == pytest.approx(area, abs=0.1)
    s = m["scale_m_per_px"]
    xy = np.array([[v[0] * s, -v[1] * s] for v in raw["vertices"]])
    floors = shapely.union_all([Polygon(xy[f["vertices"]]) for f in raw["floors"]])
    kept = plan.free_area_m2 + sum(d["area_m2"] for d in m["dropped_components"])
    assert plan.free_area_m2 < floors.area
    assert floors.area - kept < 0.2 * floors.area  # the walls take a few per cent
    # the free space is one connected polygon; the pieces cut off are listed
    assert plan.free.geom_type == "Polygon"
    assert m["n_free_components"] == 1 + len(m["dropped_components"])
    for d in m["dropped_components"]:
        assert d["area_m2"] > 0 and not plan.free.contains(shapely.Point(d["x_m"], d["y_m"]))
    # walls: centre lines inside the floors (up to half a thickness), none inside free space
    assert np.all(np.linalg.norm(plan.walls[:, 1] - plan.walls[:, 0], axis=1) > 0)
    mids = plan.walls.mean(axis=1)
    assert not plan.contains(mids).any()
    # rooms partition (part of) the free space, names unique, areas positive
    names = [r.name for r in plan.rooms]
    assert len(set(names)) == len(names)
    total = sum(r.area_m2 for r in plan.rooms)
    assert total == pytest.approx(plan.free_area_m2, rel=1e-6)
    for r in plan.rooms:
        assert r.area_m2 > 0 and plan.free.buffer(1e-6).covers(r.polygon)
    # every named vertex on a lane is a waypoint; rooms holding one are named after it
    wp_names = {n for n, _ in m["lanes"].waypoints}
    assert len(wp_names) == n_wp
    for room, wps in m["room_waypoints"].items():
        if wps:
            assert room in wps or room.rsplit("-", 1)[0] in wps
    # lanes lie in the plan's frame: every waypoint is in the free space
    lanes = m["lanes"]
    assert plan.contains(lanes.xy[[i for _, i in lanes.waypoints]]).all()


def test_scale_and_y_flip_follow_the_measurement(tmp_path):
    # 200 px = 10 m; y points down in the drawing, up in the plan
    p = _building(tmp_path, {"vertices": _square_vertices(), "floors": [_floor([0, 1, 2, 3])],
                             "measurements": [[0, 1, {"distance": [3, 10.0]}]]})
    plan = load_rmf_building(p, "L1")
    assert plan.meta["scale_m_per_px"] == pytest.approx(0.05)
    assert plan.bounds == pytest.approx((0.0, -10.0, 10.0, 0.0))
    assert plan.free_area_m2 == pytest.approx(100.0)


def test_a_door_cuts_the_wall_it_stands_in(tmp_path):
    # a 10 m x 10 m floor split by a wall at x = 5 m that runs through a 1 m door at
    # y in [-6, -5] m; a lane through the door's middle
    verts = _square_vertices() + [[100, 0, 0, ""], [100, 200, 0, ""], [100, 100, 0, ""],
                                  [100, 120, 0, ""], [50, 110, 0, "west"],
                                  [150, 110, 0, "east"]]
    lv = {"vertices": verts, "floors": [_floor([0, 1, 2, 3])],
          "walls": [[4, 5, {}]], "doors": [[6, 7, {"name": [1, "d1"]}]],
          "lanes": [[8, 9, {"bidirectional": [4, True]}]],
          "measurements": [[0, 1, {"distance": [3, 10.0]}]]}
    plan = load_rmf_building(_building(tmp_path, lv), "L1")
    assert len(plan.walls) == 2  # the wall minus the door
    lengths = sorted(np.linalg.norm(plan.walls[:, 1] - plan.walls[:, 0], axis=1))
    assert lengths == pytest.approx([4.0, 5.0])
    assert plan.free.geom_type == "Polygon"  # the door joins the two halves
    assert sorted(r.name for r in plan.rooms) == ["east", "west"]  # the door closes rooms
    trajs = lane_trajectories(plan, plan.meta["lanes"], count=2, seed=0, speed_mps=SPEED,
                              ts_s=TS, clearance_m=CLEARANCE, max_turn_rate_radps=TURN)
    assert {t.name.split(" ")[1] for t in trajs} == {"west->east", "east->west"}


def test_separate_floors_are_separate_rooms_and_unconnected_pieces_are_listed(tmp_path):
    # two 10 m x 10 m floors side by side (one named by its waypoint) and a 1 m x 1 m
    # closet closed by walls
    verts = _square_vertices() + [[400, 0, 0, ""], [400, 200, 0, ""], [50, 50, 0, "lab"],
                                  [260, 150, 0, ""], [280, 150, 0, ""], [280, 170, 0, ""],
                                  [260, 170, 0, ""]]
    lv = {"vertices": verts, "floors": [_floor([0, 1, 2, 3]), _floor([1, 4, 5, 2])],
          "walls": [[7, 8, {}], [8, 9, {}], [9, 10, {}], [10, 7, {}]],
          "measurements": [[0, 1, {"distance": [3, 10.0]}]]}
    plan = load_rmf_building(_building(tmp_path, lv), "L1")
    assert plan.n_rooms == 2
    assert sorted(r.name for r in plan.rooms) == ["L1-room-01", "lab"]
    (closet,) = plan.meta["dropped_components"]
    t = WALL_THICKNESS_M
    assert closet["area_m2"] == pytest.approx((1.0 - t) ** 2, abs=1e-3)


# slow: the clinic and the hotel (the fast lane: the office)
@pytest.mark.parametrize("building, level, count", [
    pytest.param("clinic", "L1", 200, marks=pytest.mark.slow),
    pytest.param("hotel", "L1", 110, marks=pytest.mark.slow), ("office", "L1", 100)])
def test_every_lane_trajectory_keeps_its_clearance_checked_with_shapely(building, level, count):
    plan = _plan(building, level)
    lanes = plan.meta["lanes"]
    trajs = lane_trajectories(plan, lanes, count=count, seed=3, speed_mps=SPEED, ts_s=TS,
                              clearance_m=CLEARANCE, max_turn_rate_radps=TURN)
    assert len(trajs) == count
    # independent check: distance from each sample to every wall and to the boundary
    obstacles = shapely.union_all([MultiLineString(list(plan.walls)),
                                   plan.free.boundary])
    shapely.prepare(obstacles)
    shapely.prepare(plan.free)
    wp = dict(lanes.waypoints)
    for t in trajs:
        pts = shapely.points(t.xy)
        assert shapely.covers(plan.free, pts).all(), t.name
        assert shapely.distance(pts, obstacles).min() >= CLEARANCE - 1e-9, t.name
        assert np.abs(t.omega).max() <= TURN, t.name
        pos, head = kinematic_residual(t)
        assert pos < 1e-9 and head < 1e-9
        assert np.allclose(t.v, SPEED)
        a, b = t.name.split(" ")[1].split("->")
        assert np.allclose(t.xy[0], lanes.xy[wp[a]])  # starts on its waypoint
        # and ends near the other one (the last partial step is not taken)
        assert np.linalg.norm(t.xy[-1] - lanes.xy[wp[b]]) < 0.1


@pytest.mark.slow
def test_clinic_room_to_room_trajectories_keep_their_clearance_checked_with_shapely():
    """The Table IV paths of the built-in clinic (all 1000): every sample at least the
    scenario's clearance from every wall and from the free space's boundary."""
    scen = load_scenario("clinic")
    env = build_environment(scen)
    plan = env.plan
    clearance = scen.trajectories.clearance_m
    assert len(env.trajectories) == 1000
    obstacles = shapely.union_all([MultiLineString(list(plan.walls)), plan.free.boundary])
    shapely.prepare(obstacles)
    shapely.prepare(plan.free)
    worst = np.inf
    for t in env.trajectories:
        pts = shapely.points(t.xy)
        assert shapely.covers(plan.free, pts).all(), t.name
        worst = min(worst, float(shapely.distance(pts, obstacles).min()))
        assert np.abs(t.omega).max() <= math.radians(scen.trajectories.max_turn_rate_deg_s) + 1e-9
    assert worst >= clearance - 1e-6, worst


def test_lane_trajectories_visit_every_route_before_repeating_and_are_seeded():
    plan = _plan("hotel", "L1")
    kw = dict(speed_mps=SPEED, ts_s=TS, clearance_m=CLEARANCE, max_turn_rate_radps=TURN)
    a = lane_trajectories(plan, plan.meta["lanes"], count=130, seed=7, **kw)
    b = lane_trajectories(plan, plan.meta["lanes"], count=130, seed=7, **kw)
    c = lane_trajectories(plan, plan.meta["lanes"], count=130, seed=8, **kw)
    assert [t.name for t in a] == [t.name for t in b]
    assert all(np.array_equal(s.xy, t.xy) and np.array_equal(s.omega, t.omega)
               for s, t in zip(a, b))
    assert [t.name for t in a] != [t.name for t in c]
    routes = [t.name.split(" ")[1] for t in a]
    assert len(set(routes[:110])) == 110  # 11 waypoints: 110 ordered pairs, each once
    assert set(routes[110:]) <= set(routes[:110])


def test_lanes_scenario_and_build_are_deterministic(tmp_path):
    toml = _scenario(tmp_path, "office", "L1", count=40)
    e1 = build_environment(load_scenario(toml))
    s = load_scenario(toml)
    assert s.floorplan.kind == "rmf_building" and s.trajectories.kind == "lanes"
    assert s.floorplan.path == str(DATA / "office.building.yaml")
    e2 = build_environment(s.replace(trajectories={"seed": 5}))
    assert len(e1.trajectories) == 40
    assert [t.name for t in e1.trajectories] != [t.name for t in e2.trajectories]
    summary = e1.summary()
    assert summary["n_rooms"] == 5 and summary["n_candidates"] > 0


def test_rmf_scenario_keys_are_validated(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[floorplan]\nkind = "rmf_building"\npath = "x.building.yaml"\nlevel = 1\n')
    with pytest.raises(InputError, match="level must be a string"):
        load_scenario(bad)
    bad.write_text('[floorplan]\nkind = "rmf_building"\n')
    with pytest.raises(InputError, match="path is required when kind = 'rmf_building'"):
        load_scenario(bad)
    bad.write_text('[floorplan]\nkind = "rmf_building"\npath = "x.yaml"\nwall_thickness_m = 0\n')
    with pytest.raises(InputError, match="wall_thickness_m must be > 0"):
        load_scenario(bad)
    bad.write_text('[floorplan]\nkind = "rmf_building"\npath = "x.yaml"\nlevle = "L1"\n')
    with pytest.raises(InputError, match="unknown key 'levle'"):
        load_scenario(bad)
    # lanes need an rmf plan
    bad.write_text('[floorplan]\nkind = "corridor"\n[trajectories]\nkind = "lanes"\n')
    with pytest.raises(InputError, match="has no lane graph"):
        build_environment(load_scenario(bad))
    # a multi-level file needs its level named
    bad.write_text(f'[floorplan]\nkind = "rmf_building"\npath = "{DATA / "hotel.building.yaml"}"\n')
    with pytest.raises(InputError, match=r"has 3 levels \(L1, L2, L3\); choose one"):
        build_environment(load_scenario(bad))


def test_builtin_clinic_scenario_resolves_the_packaged_plan():
    s = load_scenario("clinic")
    assert s.floorplan.kind == "rmf_building" and s.floorplan.level == "L1"
    assert s.floorplan.path == str(DATA / "clinic.building.yaml")
    assert s.trajectories.kind == "rooms" and s.trajectories.count == 1000


# -- errors: one line naming the file, the level and the element ---------------------------


def _one_line(exc_info, *parts):
    msg = str(exc_info.value)
    assert "\n" not in msg
    for p in parts:
        assert p in msg, (p, msg)
    return msg


def test_error_missing_level(tmp_path):
    p = _building(tmp_path, _valid_level())
    with pytest.raises(InputError) as e:
        load_rmf_building(p, "L7")
    _one_line(e, str(p), "no level 'L7'", "L1")


def test_error_no_measurement(tmp_path):
    lv = _valid_level()
    del lv["measurements"]
    p = _building(tmp_path, lv)
    with pytest.raises(InputError) as e:
        load_rmf_building(p, "L1")
    _one_line(e, str(p), "level 'L1'", "no measurement", "no scale")


def test_error_wall_vertex_out_of_range(tmp_path):
    lv = _valid_level()
    lv["walls"] = [[0, 1, {}], [2, 99, {}]]
    p = _building(tmp_path, lv)
    with pytest.raises(InputError) as e:
        load_rmf_building(p, "L1")
    _one_line(e, str(p), "level 'L1'", "wall 1", "vertex index 99 out of range", "4 vertices")


def test_error_self_intersecting_floor(tmp_path):
    lv = _valid_level()
    lv["floors"] = [_floor([0, 2, 1, 3])]  # a bow tie
    p = _building(tmp_path, lv)
    with pytest.raises(InputError) as e:
        load_rmf_building(p, "L1")
    _one_line(e, str(p), "level 'L1'", "floor 0", "Self-intersection at (", "no self-intersection")


def test_error_malformed_yaml(tmp_path):
    p = tmp_path / "broken.building.yaml"
    p.write_text("levels:\n  L1:\n    vertices: [[0, 0, 0, ''], [1, 2\n    walls: {\n")
    with pytest.raises(InputError) as e:
        load_rmf_building(p, "L1")
    _one_line(e, str(p), "not valid YAML", "line")


def test_error_level_without_lanes_names_file_and_level(tmp_path):
    p = _building(tmp_path, _valid_level())
    plan = load_rmf_building(p, "L1")
    with pytest.raises(InputError) as e:
        lane_trajectories(plan, plan.meta["lanes"], count=3)
    _one_line(e, str(p), "level 'L1'", "has no lanes")


# -- end to end from the CLI -------------------------------------------------------------


def test_cli_place_greedy_on_an_rmf_lanes_scenario(tmp_path):
    toml = _scenario(tmp_path, "hotel", "L1", count=20)
    out = tmp_path / "p.csv"
    r = run_cli("place", toml, "--method", "greedy", "--no-rgbd", "--out", out, "--json",
                env_extra={"LPOPT_CACHE_DIR": tmp_path / "cache"}, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["method"] == "greedy" and res["status"] == "FEASIBLE"
    assert res["n_candidates"] > 0 and res["n_clauses"] > 0 and res["n_selected"] >= 1
    assert out.exists() and out.with_name(out.name + ".meta.json").exists()
    rows = out.read_text().strip().splitlines()
    assert rows[0] == "candidate,x_m,y_m" and len(rows) == 1 + res["n_selected"]


# -- helpers ------------------------------------------------------------------------------


def _square_vertices():
    # a 200 px square; the levels below measure its side as 10 m
    return [[0, 0, 0, ""], [200, 0, 0, ""], [200, 200, 0, ""], [0, 200, 0, ""]]


def _floor(idx):
    return {"vertices": idx, "parameters": {"texture_name": [1, "blue_linoleum"]}}


def _valid_level():
    return {"vertices": _square_vertices(), "floors": [_floor([0, 1, 2, 3])],
            "walls": [[0, 1, {}], [1, 2, {}], [2, 3, {}], [3, 0, {}]],
            "measurements": [[0, 1, {"distance": [3, 10.0]}]]}


def _building(tmp_path: Path, level: dict, name: str = "test") -> Path:
    p = tmp_path / f"{name}.building.yaml"
    p.write_text(yaml.safe_dump({"coordinate_system": "reference_image", "name": name,
                                 "levels": {"L1": level}}))
    return p


def _scenario(tmp_path: Path, building: str, level: str, *, count: int) -> Path:
    p = tmp_path / f"{building}_{level}.toml"
    p.write_text(f'name = "{building}_{level}"\n[floorplan]\nkind = "rmf_building"\n'
                 f'path = "{DATA / (building + ".building.yaml")}"\nlevel = "{level}"\n'
                 f'[trajectories]\nkind = "lanes"\ncount = {count}\nseed = 1\n')
    return p
