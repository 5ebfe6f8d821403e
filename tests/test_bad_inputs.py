"""Issue 29, causes 6-10: every bad input is one line naming it, exit code 2, nothing written.

A table of cases, each run through the command line (``click.testing.CliRunner`` on
``lpopt.cli.main``, whose ``result.stderr`` is the command's own stderr): malformed files
(cause 6), numeric keys outside their documented range (7), input that used to be accepted
(8), scheduler and worker options (9), output paths and OS errors (10). For every case: exit
code 2, exactly one line on stderr, naming the file or key (and the offending value where
there is one), no traceback, no file created or changed in the working folder (no output,
no sidecar, no temporary), within 10 s.

Besides the table: every numeric scenario key has a documented range that its default lies
in; a room or scenario named like mathtext draws literally; the OS error of a full disk or
a file-size limit names the file; NOT_FOUND / NOT_CERTIFIED placements carry a warning into
every export.
"""

from __future__ import annotations

import dataclasses
import json
import resource
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from _helpers import run_process
from click.testing import CliRunner

from lpopt.cli import main
from lpopt.config import value_range
from lpopt.scenario import SECTION_TYPES, build_environment, list_scenarios, load_scenario

ROOT = Path(__file__).resolve().parents[1]

#: The base scenario: a 4 m x 20 m corridor, two straight paths, no RGB-D (builds in ms).
BASE = {"name": "mini", "floorplan": {"kind": "corridor", "width_m": 4.0, "length_m": 20.0},
        "trajectories": {"kind": "straight", "count": 2}, "rgbd": {"enabled": False}}
#: Random bytes that are not UTF-8 text (checked in test_random_bytes_are_not_text).
RANDOM = np.random.default_rng(29).bytes(4096)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return repr(v)
    return str(v)


def toml(data: dict) -> str:
    """A flat scenario TOML (top-level strings, one level of tables, [[zones]])."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, (dict, list))]
    for sec, table in data.items():
        if isinstance(table, dict):
            lines.append(f"[{sec}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
        elif isinstance(table, list):
            for entry in table:
                lines.append(f"[[{sec}]]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"


def scenario(d: Path, name: str = "s.toml", **sections) -> Path:
    """BASE with ``sections`` merged in (a section given as None is removed)."""
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in BASE.items()}
    for sec, table in sections.items():
        if table is None:
            data.pop(sec, None)
        elif isinstance(table, dict):
            data[sec] = {**data.get(sec, {}), **table}
        else:
            data[sec] = table
    p = d / name
    p.write_text(toml(data))
    return p


def placement(d: Path, scen: Path, name: str = "p.csv", meta: dict | None = None) -> Path:
    """A valid one-marker placement CSV of ``scen`` (candidate 0), with an optional sidecar."""
    c = build_environment(load_scenario(scen)).candidates[0]
    p = d / name
    p.write_text(f"candidate,x_m,y_m\n0,{float(c[0])!r},{float(c[1])!r}\n")
    if meta is not None:
        (d / f"{name}.meta.json").write_text(json.dumps(
            {"lpopt_version": "0.1.0", "code_version": "test", **meta}))
    return p


def rmf_building(d: Path, vertex=(200, 0)) -> Path:
    verts = [[0, 0, 0, ""], [float(vertex[0]), float(vertex[1]), 0, ""], [200, 200, 0, ""],
             [0, 200, 0, ""]]
    level = {"vertices": verts, "floors": [{"vertices": [0, 1, 2, 3]}],
             "walls": [[0, 1, {}], [1, 2, {}], [2, 3, {}], [3, 0, {}]],
             "measurements": [[0, 1, {"distance": [3, 10.0]}], [2, 3, {"distance": [3, 10.0]}]]}
    p = d / "b.building.yaml"
    p.write_text(yaml.safe_dump({"name": "b", "levels": {"L1": level}}))
    return p


# ------------------------------------------------------------------------- the cases
# Each case: (id, setup(d) -> argv, words the one stderr line must contain). ``setup`` writes
# the bad input into the working folder d and returns the command line.

def _plot(scen):
    return ["plot", scen, "--out", "out.png"]


def _geo(d, text, name="plan.geojson"):
    (d / name).write_text(text)
    return scenario(d, floorplan={"kind": "geojson", "path": name, "width_m": 4.0,
                                  "length_m": 20.0},
                    trajectories={"kind": "rooms", "count": 2})


NESTED = "[" * 200_000 + "]" * 200_000


def _key(section, key, value):
    """A case for one numeric key out of range: refused naming [section] key."""
    def setup(d):
        return _plot(scenario(d, **{section: {key: value}}))
    return (f"{section}.{key}={value!r}", setup, [f"[{section}] {key}"])


def _waypoints(d, text, **extra):
    (d / "w.csv").write_text(text) if isinstance(text, str) else (d / "w.csv").write_bytes(text)
    return scenario(d, trajectories={"kind": "waypoints", "path": "w.csv", **extra})


def _csv_traj(d, data):
    (d / "t.csv").write_bytes(data)
    return scenario(d, trajectories={"kind": "csv", "path": "t.csv"})


def _ros(d, data):
    (d / "map.yaml").write_bytes(data)
    return scenario(d, floorplan={"kind": "ros_map", "path": "map.yaml"},
                    trajectories={"kind": "rooms", "count": 2})


def _rmf(d, building):
    return scenario(d, floorplan={"kind": "rmf_building", "path": building.name,
                                  "level": "L1"},
                    trajectories={"kind": "rooms", "count": 2})


CASES = [
    # -- cause 6: malformed files
    ("geojson-features-not-objects",
     lambda d: _plot(_geo(d, json.dumps({"type": "FeatureCollection",
                                         "features": [1, "x", None]}))),
     ["plan.geojson", "feature 0", "Feature object"]),
    ("geojson-properties-not-object",
     lambda d: _plot(_geo(d, json.dumps({"type": "FeatureCollection",
                                         "features": [{"type": "Feature", "properties": [1],
                                                       "geometry": None}]}))),
     ["plan.geojson", "feature 0", "properties"]),
    ("geojson-200000-nested-brackets", lambda d: _plot(_geo(d, NESTED)),
     ["plan.geojson", "deeply"]),
    ("allowed-area-json-200000-nested-brackets",
     lambda d: ((d / "area.json").write_text(NESTED),
                _plot(scenario(d, candidates={"kind": "file", "path": "area.json"})))[1],
     ["area.json", "deeply"]),
    ("scenario-toml-200000-nested-brackets",
     lambda d: ((d / "deep.toml").write_text("a = " + NESTED), _plot(d / "deep.toml"))[1],
     ["deep.toml", "deeply"]),
    ("map-yaml-is-a-list", lambda d: _plot(_ros(d, b"- 1\n- 2\n")),
     ["map.yaml", "mapping", "list"]),
    ("map-yaml-random-bytes", lambda d: _plot(_ros(d, RANDOM)), ["map.yaml", "utf-8"]),
    ("map-yaml-200000-nested-brackets", lambda d: _plot(_ros(d, NESTED.encode())),
     ["map.yaml", "nesting"]),
    ("rmf-building-is-a-list",
     lambda d: ((d / "b.building.yaml").write_text("- 1\n- 2\n"),
                _plot(_rmf(d, d / "b.building.yaml")))[1],
     ["b.building.yaml", "levels"]),
    ("rmf-building-random-bytes",
     lambda d: ((d / "b.building.yaml").write_bytes(RANDOM),
                _plot(_rmf(d, d / "b.building.yaml")))[1],
     ["b.building.yaml", "cannot be read"]),
    ("trajectory-csv-random-bytes", lambda d: _plot(_csv_traj(d, RANDOM)),
     ["t.csv", "UTF-8"]),
    ("trajectory-csv-nul-byte",
     lambda d: _plot(_csv_traj(d, b"trajectory,step,x_m,y_m,theta_rad,v_mps,omega_radps\n"
                                  b"a,0,1,2\x00,0,0.6,0\n")),
     ["t.csv", "line 2"]),
    ("waypoint-csv-random-bytes", lambda d: _plot(_waypoints(d, RANDOM)), ["w.csv", "UTF-8"]),
    ("waypoint-time-1e308",
     lambda d: _plot(_waypoints(d, "trajectory,x_m,y_m,t_s\na,1,1,0\na,10,1,1e308\n")),
     ["w.csv", "line 3", "t_s", "1e308"]),
    ("waypoint-time-slower-than-a-walker",
     lambda d: _plot(_waypoints(d, "trajectory,x_m,y_m,t_s\na,1,1,0\na,10,1,1e8\n")),
     ["w.csv", "speed"]),
    ("waypoint-coordinate-1e308",
     lambda d: _plot(_waypoints(d, "trajectory,x_m,y_m\na,1,1\na,1e308,1\n")),
     ["w.csv", "line 3", "x_m"]),
    ("placement-non-numeric-index-verify",
     lambda d: ["verify", scenario(d), (d / "p.csv", (d / "p.csv").write_text(
         "candidate,x_m,y_m\nabc,1.0,1.0\n"))[0]],
     ["p.csv", "row 2", "candidate", "'abc'"]),
    ("placement-non-numeric-index-plot",
     lambda d: ["plot", scenario(d), "--placement", (d / "p.csv", (d / "p.csv").write_text(
         "candidate,x_m,y_m\nabc,1.0,1.0\n"))[0], "--out", "out.png"],
     ["p.csv", "row 2", "'abc'"]),
    ("placement-non-numeric-index-export",
     lambda d: ["export", scenario(d), (d / "p.csv", (d / "p.csv").write_text(
         "candidate,x_m,y_m\n1.5,1.0,1.0\n"))[0], "--out", "out.yaml"],
     ["p.csv", "row 2", "'1.5'"]),
    # -- cause 7: numeric keys out of range
    _key("robot", "wheel_diameter_right_m", 1e-300),
    _key("robot", "wheel_diameter_right_m", 1e308),
    _key("robot", "wheel_diameter_left_m", 1e-300),
    _key("robot", "wheel_diameter_left_m", 1e308),
    _key("robot", "interaxle_m", 1e-300),
    _key("robot", "interaxle_m", 1e308),
    _key("camera", "far_m", 1e308),
    _key("camera", "far_m", 1e6),
    _key("camera", "near_m", 1e6),
    _key("camera", "mount_x_m", 1e308),
    _key("rgbd", "far_m", 1e6),
    _key("rgbd", "near_m", 1e308),
    _key("rgbd", "mount_x_m", -1e308),
    _key("rgbd", "min_wall_length_m", 1e308),
    _key("placement", "xi_m", 1e308),
    _key("placement", "wall_margin_m", 1e308),
    _key("floorplan", "walker_width_m", 1e3),
    _key("floorplan", "walker_width_m", 1e6),
    _key("floorplan", "width_m", 1e308),
    _key("floorplan", "length_m", 1e308),
    _key("floorplan", "min_obstacle_area_m2", 1e308),
    _key("floorplan", "simplify_tolerance_m", 1e308),
    _key("floorplan", "min_wall_length_m", 1e308),
    _key("floorplan", "door_width_m", 1e308),
    _key("floorplan", "min_room_area_m2", 1e308),
    _key("trajectories", "grid_resolution_m", 1e3),
    _key("trajectories", "grid_resolution_m", 1e-300),
    _key("trajectories", "smoothing_m", 1e9),
    _key("trajectories", "jitter_m", 1e308),
    _key("trajectories", "copies", 10**6),
    _key("trajectories", "count", 10**7),
    _key("trajectories", "max_turn_rate_deg_s", 1e308),
    _key("trajectories", "clearance_m", 1e308),
    _key("trajectories", "weight", 1e308),
    _key("trajectories", "starts_per_room", 10**9),
    _key("trajectories", "walkers", 10**9),
    ("zones.xi_m=1e308", lambda d: _plot(_zone(d)), ["[[zones]] entry 1", "xi_m", "1e+308"]),
    ("waypoint-copies-beyond-memory",
     lambda d: _plot(_waypoints(d, "trajectory,x_m,y_m\na,1,2\na,19,2\n", copies=10**4)),
     ["copies = 10000", "memory"]),
    ("verify-runs-1e9",
     lambda d: ["verify", scenario(d), placement(d, scenario(d)), "--miss-prob", "0.1",
                "--runs", str(10**9)],
     ["--runs 1000000000", "EKF steps", "LPOPT_MAX_STEPS"]),
    # -- cause 8: bad input that used to be accepted
    ("trajectory-csv-header-only",
     lambda d: ["place", _csv_traj(d, b"trajectory,step,x_m,y_m,theta_rad,v_mps,omega_radps\n"),
                "--out", "out.csv"],
     ["t.csv", "no rows"]),
    ("candidate-csv-no-rows",
     lambda d: ((d / "c.csv").write_text("x_m,y_m\n"),
                ["place", scenario(d, candidates={"kind": "file", "path": "c.csv"}),
                 "--out", "out.csv"])[1],
     ["c.csv", "no rows"]),
    ("export-z-nan",
     lambda d: ["export", scenario(d), placement(d, scenario(d)), "--z", "nan", "--out",
                "out.yaml"],
     ["--z", "nan"]),
    ("export-z-inf",
     lambda d: ["export", scenario(d), placement(d, scenario(d)), "--z", "-inf", "--out",
                "out.yaml"],
     ["--z", "inf"]),
    ("rmf-vertex-1e308-px", lambda d: _plot(_rmf(d, rmf_building(d, vertex=(1e308, 0)))),
     ["b.building.yaml", "vertex 1", "1e+308"]),
    # -- cause 9: scheduler and workers
    ("scheduler-file-missing",
     lambda d: ["place", scenario(d), "--out", "out.csv", "--scheduler", "missing.json"],
     ["missing.json", "no such file"]),
    ("scheduler-file-is-a-folder",
     lambda d: ((d / "sched.json").mkdir(),
                ["coverage", scenario(d), "--out", "out.npz", "--scheduler", "sched.json"])[1],
     ["sched.json", "folder"]),
    ("workers-above-the-cap",
     lambda d: ["place", scenario(d), "--out", "out.csv", "--scheduler", "local",
                "--workers", "100000"],
     ["--workers", "100000", "per CPU"]),
    ("reproduce-workers-above-the-cap",
     lambda d: ["reproduce", "table3", "--out", "res", "--workers", "100000"],
     ["--workers", "100000"]),
    # -- cause 10: output folders checked before any work, foreign files guarded
    ("place-out-under-a-file",
     lambda d: ((d / "own.csv").write_text("mine\n"),
                ["place", scenario(d), "--out", "own.csv/p.csv"])[1],
     ["own.csv/p.csv", "is a file, not a folder"]),
    ("coverage-out-under-a-file",
     lambda d: ((d / "own.csv").write_text("mine\n"),
                ["coverage", scenario(d), "--out", "own.csv/sub/c.npz"])[1],
     ["own.csv/sub/c.npz", "is a file, not a folder"]),
    ("plot-out-under-a-file",
     lambda d: ((d / "own.csv").write_text("mine\n"),
                ["plot", scenario(d), "--out", "own.csv/p.png"])[1],
     ["own.csv/p.png", "not a folder"]),
    ("export-out-under-a-file",
     lambda d: ((d / "own.csv").write_text("mine\n"),
                ["export", scenario(d), placement(d, scenario(d)), "--out", "own.csv/m.yaml"])[1],
     ["own.csv/m.yaml", "not a folder"]),
    ("verify-report-under-a-file",
     lambda d: ((d / "own.csv").write_text("mine\n"),
                ["verify", scenario(d), placement(d, scenario(d)), "--report",
                 "own.csv/r.csv"])[1],
     ["--report", "own.csv/r.csv", "not a folder"]),
    ("generate-out-under-a-file",
     lambda d: ((d / "own.csv").write_text("mine\n"),
                ["generate", "office", "--out", "own.csv/g.geojson"])[1],
     ["own.csv/g.geojson", "not a folder"]),
    ("reproduce-foreign-table3-csv",
     lambda d: ((d / "res").mkdir(), (d / "res" / "table3.csv").write_text("my data\n"),
                ["reproduce", "table3", "--out", "res"])[2],
     ["res/table3.csv", "--force"]),
    ("reproduce-foreign-figure",
     lambda d: ((d / "res").mkdir(), (d / "res" / "fig4_zeta_boxplot.png").write_text("x"),
                ["reproduce", "table3", "--out", "res"])[2],
     ["fig4_zeta_boxplot.png", "--force"]),
    ("reproduce-out-under-a-file",
     lambda d: ((d / "own.csv").write_text("mine\n"),
                ["reproduce", "table3", "--out", "own.csv/res"])[1],
     ["own.csv", "not a folder"]),
]


def _zone(d: Path) -> Path:
    p = scenario(d)
    p.write_text(p.read_text() + '[[zones]]\npolygon = [[0.0, 0.0], [5.0, 0.0], [5.0, 4.0]]\n'
                                 'xi_m = 1e308\n')
    return p


def _snapshot(d: Path) -> dict:
    """Every file under d but the cache, with its bytes' hash and mtime."""
    out = {}
    for p in d.rglob("*"):
        if "cache" in p.relative_to(d).parts:
            continue
        out[p.relative_to(d)] = (p.is_dir(), None if p.is_dir() else hash(p.read_bytes()))
    return out


@pytest.fixture()
def work(tmp_path, monkeypatch):
    monkeypatch.setenv("LPOPT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("LPOPT_DASK_SCHEDULER", raising=False)
    monkeypatch.delenv("LPOPT_MAX_STEPS", raising=False)
    monkeypatch.setenv("LPOPT_MAX_MEMORY_GB", "0.1")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def invoke(args):
    t0 = time.perf_counter()
    r = CliRunner().invoke(main, [str(a) for a in args])
    return r, time.perf_counter() - t0


def assert_refused(r, elapsed, words):
    assert r.exit_code == 2, (r.exit_code, r.stdout, r.stderr, r.exception)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("lpopt: error: "), lines[0]
    assert "Traceback" not in r.stderr + r.stdout
    assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert elapsed < 10.0, elapsed
    return lines[0]


@pytest.mark.parametrize("setup, words", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(work, setup, words):
    argv = setup(work)
    before = _snapshot(work)
    r, elapsed = invoke(argv)
    assert_refused(r, elapsed, words)
    assert _snapshot(work) == before  # no output, no sidecar, no temporary, nothing changed


def test_random_bytes_are_not_text():
    with pytest.raises(UnicodeDecodeError):
        RANDOM.decode("utf-8")


def test_the_table_has_a_case_for_every_cause():
    ids = " ".join(c[0] for c in CASES)
    for word in ("geojson", "nested", "map-yaml", "rmf-building", "random-bytes", "1e308",
                 "non-numeric", "wheel_diameter", "interaxle", "far_m", "walker_width_m",
                 "grid_resolution_m", "smoothing_m", "jitter_m", "copies", "runs",
                 "header-only", "candidate-csv", "z-nan", "vertex", "scheduler", "workers",
                 "under-a-file", "reproduce-foreign"):
        assert word in ids, word


# ----------------------------------------------------------------- cause 7: the ranges

def _numeric_fields():
    for sec, cls in SECTION_TYPES.items():
        for f in dataclasses.fields(cls):
            if isinstance(f.default, (int, float)) and not isinstance(f.default, bool):
                yield sec, cls, f


def test_every_numeric_key_has_a_documented_range_holding_its_default():
    fields = list(_numeric_fields())
    assert len(fields) > 50
    for sec, cls, f in fields:
        md = f.metadata
        assert md["lo"] is not None and md["hi"] is not None, (sec, f.name)
        assert md["lo"] <= f.default <= md["hi"], (sec, f.name, f.default)
        assert value_range(md), (sec, f.name)


@pytest.mark.parametrize("where", ["hi", "lo"])
def test_each_bound_is_accepted_and_just_beyond_it_refused_naming_the_key(where):
    from lpopt.config import section_from_mapping
    from lpopt.errors import InputError

    for sec, cls, f in _numeric_fields():
        if sec == "zones":
            continue  # a zone needs a room or polygon besides; its xi_m is checked above
        md = f.metadata
        bound = md[where]
        integer = isinstance(f.default, int)
        if where == "lo" and md["lo_open"]:
            inside, outside = (bound + 1 if integer else bound + 1e-9 * max(abs(bound), 1)), bound
        else:
            step = 1 if integer else 1e-6 * max(abs(bound), 1)
            inside, outside = bound, (bound + step if where == "hi" else bound - step)
        base = _valid_base(sec, f.name, inside)
        try:
            section_from_mapping(cls, base)
        except InputError as exc:
            if "must be" in str(exc) and f.name in str(exc):
                raise AssertionError(f"[{sec}] {f.name} = {inside!r} (its bound) refused: "
                                     f"{exc}") from None
            # another key's cross-check (e.g. near_m < far_m): not this key's range
        with pytest.raises(InputError, match=rf"\[{sec}\] {f.name}"):
            section_from_mapping(cls, _valid_base(sec, f.name, outside))


def _valid_base(sec, key, value):
    """A mapping that sets ``key`` and whatever keys it must agree with."""
    m = {key: value}
    if sec == "trajectories":
        m.setdefault("kind", "rooms")
        if key == "speed_jitter":
            m["kind"] = "rooms"
        if key == "count" and value == 0:
            m["kind"] = "routes"
    return m


def test_builtin_scenarios_and_every_experiment_toml_still_load():
    paths = [s["name"] for s in list_scenarios()] + sorted(
        str(p) for p in (ROOT / "experiments").glob("*.toml"))
    assert len(paths) >= 10
    for p in paths:
        load_scenario(p)


def test_tiny_smoothing_is_no_smoothing_not_a_crash():
    from lpopt.geometry.generate import generate_plan
    from lpopt.geometry.trajectories import room_trajectories

    plan = generate_plan("office", 400.0, 0)
    a = room_trajectories(plan, count=2, seed=0, smoothing_m=1e-300)
    b = room_trajectories(plan, count=2, seed=0, smoothing_m=0.0)
    assert len(a) == len(b) == 2
    for s, t in zip(a, b):
        np.testing.assert_array_equal(s.xy, t.xy)


def test_memory_estimate_of_waypoint_copies_names_the_parameters(tmp_path, monkeypatch):
    from lpopt.errors import InputError
    from lpopt.geometry.trajectories import waypoint_trajectories

    (tmp_path / "w.csv").write_text("trajectory,x_m,y_m\na,0,0\na,100,0\nb,0,1\nb,50,1\n")
    monkeypatch.setenv("LPOPT_MAX_MEMORY_GB", "0.01")
    # 150 m at 0.06 m per step: about 2500 steps; x 10^4 copies = 2.5e7 steps, 1.6 GB
    with pytest.raises(InputError, match=r"2\.5\d*e\+07 trajectory steps .*2 paths.*copies = "
                                         r"10000"):
        waypoint_trajectories(tmp_path / "w.csv", speed_mps=0.6, ts_s=0.1,
                              max_turn_rate_radps=1.0, copies=10**4)
    # below the line it runs: 2 copies of 2 paths
    assert len(waypoint_trajectories(tmp_path / "w.csv", speed_mps=0.6, ts_s=0.1,
                                     max_turn_rate_radps=1.0, copies=2)) == 4


def test_runs_estimate_follows_the_stop_line(work, monkeypatch):
    scen = scenario(work)
    pl = placement(work, scen)
    steps = sum(t.n_steps for t in build_environment(load_scenario(scen)).trajectories)
    monkeypatch.setenv("LPOPT_MAX_STEPS", str(10 * steps))
    r, _ = invoke(["verify", scen, pl, "--miss-prob", "0.1", "--runs", "10"])
    assert r.exit_code in (0, 3), r.stderr  # exactly at the line: runs
    r, elapsed = invoke(["verify", scen, pl, "--miss-prob", "0.1", "--runs", "11"])
    line = assert_refused(r, elapsed, ["--runs 11", f"{steps} steps"])
    assert f"{11 * steps:.3g}" in line


# ------------------------------------------------------------- cause 6: literal text

def test_mathtext_room_and_scenario_names_draw_literally(work):
    name = r"$\frac{a$"
    plan = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"kind": "free"},
         "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [20, 0], [20, 4], [0, 4]]]}},
        {"type": "Feature", "properties": {"kind": "room", "name": "west"},
         "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [10, 4], [0, 4]]]}},
        {"type": "Feature", "properties": {"kind": "room", "name": name},
         "geometry": {"type": "Polygon", "coordinates": [[[10, 0], [20, 0], [20, 4],
                                                          [10, 4]]]}}]}
    (work / "plan.geojson").write_text(json.dumps(plan))
    (work / "w.csv").write_text("trajectory,x_m,y_m\na,1,2\na,19,2\n")
    scen = scenario(work, name="m.toml", floorplan={"kind": "geojson", "path": "plan.geojson"},
                    trajectories={"kind": "waypoints", "path": "w.csv"})
    scen.write_text(scen.read_text().replace('name = "mini"', 'name = "$x^2$ \\\\ $\\\\frac{a$"'))
    pl = placement(work, scen)
    for argv, out in ((["plot", scen, "--placement", pl, "--rooms", "--ids"], "a.png"),
                      (["plot", scen], "b.svg"),
                      (["export", scen, pl, "--format", "sheet"], "c.pdf")):
        r, _ = invoke([*argv, "--out", out])
        assert r.exit_code == 0, r.stderr
        assert (work / out).stat().st_size > 1000
    svg = (work / "b.svg").read_text()
    assert "frac{a$" in svg  # the room label as text, not parsed (svg.fonttype path: glyphs)


def test_literal_text_keeps_the_label_exactly(work):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from lpopt.plotting import literal_text

    @literal_text
    def draw(label):
        fig = Figure()
        ax = fig.add_subplot()
        return fig, ax.text(0, 0, label), ax.set_title(label)

    fig, text, title = draw(r"$\frac{a$ \$5 and $x$")
    assert not text.get_parse_math() and not title.get_parse_math()
    FigureCanvasAgg(fig).draw()  # with mathtext: a ParseException
    assert text.get_text() == r"$\frac{a$ \$5 and $x$"


# ------------------------------------------------------------------ cause 10: OS errors

def test_full_disk_names_the_file_being_written(work, monkeypatch):
    scen = scenario(work)
    pl = placement(work, scen)
    real = Path.write_text

    def full(self, *a, **k):
        if ".lpopt-tmp" in self.name:
            raise OSError(28, "No space left on device")  # as write() raises it: no name
        return real(self, *a, **k)

    before = _snapshot(work)
    monkeypatch.setattr(Path, "write_text", full)
    r, elapsed = invoke(["export", scen, pl, "--out", "m.yaml"])
    line = assert_refused(r, elapsed, ["m.yaml", "No space left on device"])
    assert "m.yaml.meta.json" in line  # written together: both named
    assert _snapshot(work) == before


def test_file_size_limit_names_the_file_in_a_real_process(work):
    scen = scenario(work)
    pl = placement(work, scen)
    before = _snapshot(work)

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (64, 64))

    r = run_process("export", scen, pl, "--out", "m.geojson", cwd=work, preexec_fn=limit,
                    timeout=120)  # the fixture set LPOPT_CACHE_DIR in this environment
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "m.geojson" in lines[0] and "File too large" in lines[0], lines
    assert _snapshot(work) == before


def test_reproduce_force_replaces_only_with_force(work):
    from lpopt.tables import output_files

    res = work / "res"
    res.mkdir()
    (res / "table3.csv").write_text("my data\n")
    files = dict(output_files("table3", res))
    assert not files[res / "table3.csv"](res / "table3.csv")
    # an earlier run's files are of the same kind (the repository's results/)
    for p, same_kind in output_files("table3", ROOT / "results"):
        if p.exists():
            assert same_kind(p), p


# ----------------------------------------------------- cause 10: NOT_FOUND in every export

@pytest.mark.parametrize("status", ["NOT_FOUND", "NOT_CERTIFIED"])
def test_exports_of_a_failed_placement_carry_a_warning(work, status):
    scen = scenario(work)
    pl = placement(work, scen, meta={"status": status, "cover_n": 1})
    for fmt, out in (("yaml", "m.yaml"), ("geojson", "m.geojson"), ("csv", "m.csv"),
                     ("sheet", "m.pdf")):
        r, _ = invoke(["export", scen, pl, "--out", out, "--json"])
        assert r.exit_code == 0, r.stderr
        warn = [ln for ln in r.stderr.splitlines() if ln.startswith("warning:")]
        assert len(warn) == 1 and status in warn[0] and "p.csv" in warn[0], r.stderr
        summary = json.loads(r.stdout)
        assert summary["placement_status"] == status and status in summary["warning"]
        meta = json.loads((work / f"{out}.meta.json").read_text())
        assert status in meta["warning"]
        if fmt == "yaml":
            head = (work / out).read_text().split("\n- ")[0]
            assert f"# WARNING: placement {pl} is marked {status}" in head
        if fmt == "geojson":
            assert json.loads((work / out).read_text())["lpopt"]["placement_status"] == status


def test_exports_of_a_good_placement_carry_no_warning(work):
    scen = scenario(work)
    pl = placement(work, scen, meta={"status": "OPTIMAL", "cover_n": 1})
    r, _ = invoke(["export", scen, pl, "--out", "m.yaml", "--json"])
    assert r.exit_code == 0 and "warning" not in r.stderr, r.stderr
    assert "placement_status" not in json.loads(r.stdout)
    assert "WARNING" not in (work / "m.yaml").read_text()
