"""Scenario TOML loading, validation, provenance dict, replace, build_environment."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from _helpers import EXAMPLE_PLAN as EXAMPLE
from _helpers import ROOT

import lpopt.scenario as scenario_mod
from lpopt.config import RgbdConfig
from lpopt.errors import InputError
from lpopt.geometry import save_trajectories_csv, straight_trajectories
from lpopt.scenario import (
    FloorplanConfig,
    Scenario,
    TrajectoriesConfig,
    build_environment,
    list_scenarios,
    load_scenario,
)


def _toml(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_builtins_listed():
    items = {s["name"]: s for s in list_scenarios()}
    assert {"corridor", "willow"} <= set(items)
    for s in items.values():
        assert s["description"] and Path(s["path"]).is_file()


def test_corridor_builtin_defaults():
    s = load_scenario("corridor")
    assert s.name == "corridor" and s.source == "corridor"
    assert s.floorplan == FloorplanConfig(kind="corridor", width_m=4.0, length_m=70.0)
    assert s.trajectories.kind == "straight" and s.trajectories.count == 100
    d = s.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert set(d) == {"name", "description", "source", "floorplan", "trajectories", "robot",
                      "noise", "camera", "rgbd", "placement", "candidates", "zones"}
    assert d["camera"]["far_m"] == 1.7


def test_willow_builtin_resolves_packaged_map():
    s = load_scenario("willow")
    assert s.floorplan.kind == "ros_map"
    assert Path(s.floorplan.path).is_file()
    assert Path(s.floorplan.path).parent.name == "data"
    assert s.trajectories.count == 1000


def test_relative_paths_resolve_against_toml_folder(tmp_path, monkeypatch):
    sub = tmp_path / "building"
    sub.mkdir()
    shutil.copy(EXAMPLE, sub / "plan.geojson")
    p = _toml(sub, '[floorplan]\nkind = "geojson"\npath = "plan.geojson"\n'
                   '[trajectories]\nkind = "rooms"\ncount = 4\nseed = 3\n')
    monkeypatch.chdir(tmp_path)  # the working directory must not matter
    s = load_scenario(p)
    assert Path(s.floorplan.path) == (sub / "plan.geojson").resolve()
    assert s.name == "s"
    env = build_environment(p)
    assert len(env.trajectories) == 4 and env.n_candidates > 0
    # a path works wherever a name does, also given as a string
    assert load_scenario(str(p)).to_dict() == s.to_dict()


@pytest.mark.parametrize("text,match", [
    ("[floorplan]\nkind = \"corridor\"\nwidht_m = 3\n", "unknown key 'widht_m'"),
    ("[cameras]\nfar_m = 1\n", "unknown key or section 'cameras'"),
    ("colour = \"red\"\n", "unknown key or section 'colour'"),
    ("[floorplan]\nwidth_m = -4\n", r"\[floorplan\] width_m must be > 0"),
    ("[floorplan]\nkind = \"cad\"\n", r"\[floorplan\] kind must be one of"),
    ("[floorplan]\nkind = \"geojson\"\n", "path is required"),
    ("[trajectories]\ncount = 7\n", "count must be even"),
    ("[trajectories]\nkind = \"rooms\"\ncount = 1.5\n", "count must be an integer"),
    ("[camera]\nfar_m = \"far\"\n", r"\[camera\] far_m must be a number"),
    ("[rgbd]\nenabled = 1\n", r"\[rgbd\] enabled must be true or false"),
    ("[placement]\ngrid = \"tri\"\n", r"\[placement\] grid must be one of"),
    ("[robot]\nts_s = nan\n", r"\[robot\] ts_s must be finite"),
    ("floorplan = 3\n", r"\[floorplan\] must be a table"),
    ("[floorplan\n", "not valid TOML"),
])
def test_bad_scenarios(tmp_path, text, match):
    with pytest.raises(InputError, match=match):
        load_scenario(_toml(tmp_path, text))


def test_unknown_name():
    with pytest.raises(InputError, match="neither a built-in"):
        load_scenario("atlantis")


def test_replace_sections():
    s = load_scenario("corridor")
    t = s.replace(rgbd={"enabled": False})
    assert t.rgbd.enabled is False and s.rgbd.enabled is True
    assert t.rgbd.far_m == s.rgbd.far_m and t.camera == s.camera
    assert s.replace(rgbd=RgbdConfig(enabled=False, far_m=s.rgbd.far_m)) == t
    with pytest.raises(InputError, match="unknown section"):
        s.replace(lidar={})
    with pytest.raises(InputError, match=r"\[rgbd\] unknown key"):
        s.replace(rgbd={"range": 3})
    with pytest.raises(InputError, match="must be a TrajectoriesConfig"):
        Scenario(name="x", source="x", trajectories=FloorplanConfig())


def test_build_environment_is_deterministic():
    s = load_scenario(ROOT / "experiments" / "example_plan.toml")
    a = build_environment(s)
    scenario_mod._CACHE.clear()
    b = build_environment(s)
    assert a is not b and a.candidates is not b.candidates
    assert np.array_equal(a.candidates, b.candidates)
    assert len(a.trajectories) == len(b.trajectories) == 200
    for x, y in zip(a.trajectories, b.trajectories):
        assert np.array_equal(x.xy, y.xy) and np.array_equal(x.theta, y.theta)
    # sensor noise and xi do not change the arrays: the cache hands back the same ones
    c = build_environment(s.replace(rgbd={"enabled": False}, placement={"xi_m": 0.5}))
    assert c.candidates is b.candidates and c.scenario.placement.xi_m == 0.5
    with pytest.raises(ValueError):
        b.candidates[0, 0] = 1.0


def test_corridor_environment():
    env = build_environment("corridor")
    assert env.n_candidates == 435
    assert len(env.trajectories) == 100
    assert env.summary()["mean_steps"] == 1157


def test_csv_trajectories_scenario(tmp_path):
    trajs = straight_trajectories((20.0, 4.0), count=4)
    save_trajectories_csv(tmp_path / "paths.csv", trajs)
    p = _toml(tmp_path, '[floorplan]\nkind = "corridor"\nlength_m = 20.0\n'
                        '[trajectories]\nkind = "csv"\npath = "paths.csv"\n')
    env = build_environment(p)
    assert [t.name for t in env.trajectories] == [t.name for t in trajs]
    assert all(t.start_room != t.end_room for t in env.trajectories)
    bad = _toml(tmp_path, '[floorplan]\nkind = "corridor"\nlength_m = 10.0\n'
                          '[trajectories]\nkind = "csv"\npath = "paths.csv"\n', "bad.toml")
    with pytest.raises(InputError, match="outside the free space"):
        build_environment(bad)


def test_trajectories_config_units():
    cfg = TrajectoriesConfig(max_turn_rate_deg_s=90.0)
    assert cfg.max_turn_rate_radps == pytest.approx(np.pi / 2)


def test_geojson_scenario_without_trajectories_walks_room_to_room(tmp_path):
    import shapely

    shutil.copy(EXAMPLE, tmp_path / "plan.geojson")
    p = _toml(tmp_path, '[floorplan]\nkind = "geojson"\npath = "plan.geojson"\n')
    s = load_scenario(p)
    assert s.trajectories.kind == "rooms" and s.to_dict()["trajectories"]["kind"] == "rooms"
    env = build_environment(p)
    assert len(env.trajectories) == 100
    free = env.plan.free
    for t in env.trajectories:
        assert t.start_room != t.end_room
        assert free.covers(shapely.LineString(t.xy)), t.name
    summary = env.summary()
    assert summary["n_rooms_unreachable"] == 0 and summary["unreachable_rooms"] == []
    assert summary["n_rooms_with_trajectories"] == env.plan.n_rooms
    # the corridor keeps its straight paths (and its Table III numbers)
    assert load_scenario(_toml(tmp_path, "", "c.toml")).trajectories.kind == "straight"


def test_straight_trajectories_through_walls_are_refused(tmp_path):
    shutil.copy(EXAMPLE, tmp_path / "plan.geojson")
    p = _toml(tmp_path, '[floorplan]\nkind = "geojson"\npath = "plan.geojson"\n'
                        '[trajectories]\nkind = "straight"\ncount = 20\n')
    with pytest.raises(InputError, match=r"trajectory \d+ \('straight-[ew]-\d\d'\) .*"
                                         r"\(-?\d+\.\d{3}, -?\d+\.\d{3}\) m") as exc:
        build_environment(p)
    assert "\n" not in str(exc.value)
