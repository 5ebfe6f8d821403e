"""Synthetic buildings (lpopt.geometry.generate, ``lpopt generate``, kind = "generated")."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
import shapely
from _helpers import run_cli

from lpopt.config import CameraConfig
from lpopt.errors import InputError
from lpopt.geometry import candidate_grid, load_geojson, room_trajectories, save_geojson
from lpopt.geometry.generate import FAMILIES, WALL_THICKNESS_M, generate_plan
from lpopt.scenario import build_environment, load_floorplan, load_scenario

CASES = [(f, s, seed) for f in FAMILIES for s, seed in ((1000, 0), (3000, 7))]


def _non_circulation(plan):
    circ = set(plan.meta["circulation"])
    return [r for r in plan.rooms if r.name not in circ]


@pytest.mark.parametrize("family", FAMILIES)
def test_same_seed_same_bytes_other_seed_other_plan(tmp_path, family):
    a, b, c = tmp_path / "a.geojson", tmp_path / "b.geojson", tmp_path / "c.geojson"
    save_geojson(a, generate_plan(family, 2500, 11))
    save_geojson(b, generate_plan(family, 2500, 11))
    save_geojson(c, generate_plan(family, 2500, 12))
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


@pytest.mark.parametrize("family,size,seed", CASES)
def test_free_space_is_one_polygon_and_every_room_has_a_door(family, size, seed):
    plan = generate_plan(family, size, seed)
    assert plan.free.geom_type == "Polygon" and plan.free.is_valid
    names = [r.name for r in plan.rooms]
    assert len(set(names)) == len(names) and set(plan.meta["circulation"]) <= set(names)
    free = plan.free
    for room in plan.rooms:
        assert room.polygon.area > 0
        assert free.buffer(1e-9).covers(room.polygon), room.name
    rooms = _non_circulation(plan)
    assert len(rooms) >= 3
    for room in rooms:
        rest = free.difference(room.polygon)
        # the room meets the rest of the free space only along its door openings
        opening = room.polygon.boundary.intersection(rest).length
        assert opening >= 0.9 - 1e-9, room.name
        assert opening < room.polygon.length / 2, room.name
    assert plan.meta["n_doors"] >= len(rooms)


@pytest.mark.parametrize("family,size,seed", CASES)
def test_walls_are_straight_axis_aligned_and_on_the_plan(family, size, seed):
    plan = generate_plan(family, size, seed)
    w = plan.walls
    d = w[:, 1] - w[:, 0]
    length = np.linalg.norm(d, axis=1)
    assert length.min() > 0
    assert np.all((np.abs(d[:, 0]) < 1e-9) | (np.abs(d[:, 1]) < 1e-9))  # straight, axis-aligned
    ends = shapely.points(w.reshape(-1, 2))
    assert shapely.distance(ends, plan.free.boundary).max() < 1e-9
    x0, y0, x1, y1 = plan.bounds
    assert w[..., 0].min() >= x0 - 1e-9 and w[..., 0].max() <= x1 + 1e-9
    assert w[..., 1].min() >= y0 - 1e-9 and w[..., 1].max() <= y1 + 1e-9
    # with no length filter the walls trace the whole boundary
    assert length.sum() == pytest.approx(plan.free.boundary.length)
    # door jambs are one wall thick; the scenario default (0.3 m) leaves them out
    short = generate_plan(family, size, seed, min_wall_length_m=0.3)
    assert len(short.walls) < len(w)
    assert length.min() == pytest.approx(WALL_THICKNESS_M)


def test_generated_plans_round_trip_exactly(tmp_path):
    for family in FAMILIES:
        plan = generate_plan(family, 1500, 3, min_wall_length_m=0.3)
        out = tmp_path / f"{family}.geojson"
        save_geojson(out, plan)
        back = load_geojson(out)
        assert np.array_equal(back.walls, plan.walls)
        assert back.free.equals(plan.free)
        assert [r.name for r in back.rooms] == [r.name for r in plan.rooms]
        assert all(a.polygon.equals(b.polygon) for a, b in zip(back.rooms, plan.rooms))


@pytest.mark.parametrize("family", FAMILIES)
def test_candidates_scale_with_size(family):
    cam = CameraConfig()
    counts = {}
    for size in (1000, 4000, 20000):
        plan = generate_plan(family, size, 5)
        counts[size] = len(candidate_grid(plan, cam))
        # the footprint is the size, except below the smallest mall / terminal
        smallest = {"office": 0, "mall": 1400, "terminal": 1900}[family]
        assert plan.meta["footprint_m2"] == pytest.approx(max(size, smallest), rel=0.35 if
                                                          size < smallest else 0.01)
        assert plan.free_area_m2 < plan.meta["footprint_m2"]
    assert 700 <= counts[1000] <= 4000
    lo, hi = (1.5, 4.0) if family == "terminal" else (3.0, 5.5)
    assert lo <= counts[4000] / counts[1000] <= hi
    assert 3.5 <= counts[20000] / counts[4000] <= 6.5
    assert counts[20000] <= 40000


def test_room_trajectories_reach_every_room(caplog):
    plan = generate_plan("office", 900, 4)
    with caplog.at_level(logging.WARNING, logger="lpopt.geometry.trajectories"):
        trajs = room_trajectories(plan, count=60, seed=2)
    assert not [r for r in caplog.records if "unreachable" in r.getMessage()]
    assert len(trajs) == 60
    assert all(t.start_room != t.end_room for t in trajs)
    # samples keep the default clearance from every wall
    xy = np.concatenate([t.xy for t in trajs])
    assert plan.contains(xy).all() and plan.clearance(xy).min() >= 0.3 - 1e-9
    used = {t.start_room for t in trajs} | {t.end_room for t in trajs}
    assert len(used) >= plan.n_rooms // 2


@pytest.mark.parametrize("kwargs,match", [
    ({"family": "castle", "size_m2": 1000}, "family must be one of"),
    ({"family": "office", "size_m2": 50}, r"size_m2 \(--size\) must be a number in"),
    ({"family": "office", "size_m2": float("nan")}, "size_m2"),
    ({"family": "office", "size_m2": 1000, "seed": -1}, "seed must be an integer >= 0"),
    ({"family": "office", "size_m2": 1000, "seed": 1.5}, "seed must be an integer"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(InputError, match=match):
        generate_plan(**kwargs)


def _scenario(tmp_path, floorplan: str, traj: str = 'kind = "rooms"\ncount = 10\nseed = 1\n'):
    p = tmp_path / "s.toml"
    p.write_text(f'name = "gen"\n[floorplan]\n{floorplan}\n[trajectories]\n{traj}')
    return p


def test_scenario_kind_generated_matches_the_cli_file(tmp_path):
    fp = 'kind = "generated"\nfamily = "mall"\nsize_m2 = 3000\nseed = 9\n'
    scen = load_scenario(_scenario(tmp_path, fp))
    assert (scen.floorplan.family, scen.floorplan.size_m2, scen.floorplan.seed) == \
        ("mall", 3000.0, 9)
    plan = load_floorplan(scen.floorplan)
    out = tmp_path / "mall.geojson"
    res = run_cli("generate", "mall", "--size", 3000, "--seed", 9, "--out", out, "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["n_walls"] == len(plan.walls) and summary["n_rooms"] == plan.n_rooms
    assert summary["n_candidates"] == len(candidate_grid(plan, CameraConfig()))
    from_file = load_floorplan(load_scenario(_scenario(
        tmp_path, f'kind = "geojson"\npath = "{out.name}"\n')).floorplan)
    assert np.array_equal(from_file.walls, plan.walls) and from_file.free.equals(plan.free)


@pytest.mark.parametrize("floorplan,match", [
    ('kind = "generated"\nfamly = "office"', "unknown key 'famly'"),
    ('kind = "generated"\nfamily = "castle"', r"\[floorplan\] family must be one of"),
    ('kind = "generated"\nsize_m2 = 10', r"\[floorplan\] size_m2 must be >= 200"),
    ('kind = "generated"\nsize_m2 = 1e9', r"\[floorplan\] size_m2 must be <= 200000"),
    ('kind = "generated"\nseed = -3', r"\[floorplan\] seed must be >= 0"),
    ('kind = "generated"\nseed = 1.5', r"\[floorplan\] seed must be an integer"),
])
def test_scenario_keys_are_validated(tmp_path, floorplan, match):
    with pytest.raises(InputError, match=match):
        load_scenario(_scenario(tmp_path, floorplan))


def test_cli_errors_are_one_line_exit_2(tmp_path):
    res = run_cli("generate", "office", "--size", 10, "--out", tmp_path / "x.geojson")
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "size_m2 (--size)" in res.stderr
    assert not (tmp_path / "x.geojson").exists()
    res = run_cli("generate", "castle", "--out", tmp_path / "x.geojson")
    assert res.returncode == 2


def test_generated_office_end_to_end_place_greedy(tmp_path):
    fp = 'kind = "generated"\nfamily = "office"\nsize_m2 = 600\nseed = 2\n'
    path = _scenario(tmp_path, fp)
    env = build_environment(path)
    assert env.plan.n_rooms >= 10 and len(env.trajectories) == 10
    assert {t.start_room for t in env.trajectories} != {-1}
    out = tmp_path / "placement.csv"
    res = run_cli("place", path, "--method", "greedy", "--no-rgbd", "--no-cache", "--out", out,
                  "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["n_candidates"] == env.n_candidates and summary["n_clauses"] > 0
    assert summary["n_selected"] >= 1 and out.exists()
    xy = np.loadtxt(out, delimiter=",", skiprows=1, usecols=(1, 2), ndmin=2)
    assert len(xy) == summary["n_selected"] and env.plan.contains(xy).all()
