"""The calibrated model is the default model (one place: lpopt/data/calibration.toml)."""

from __future__ import annotations

import json
import sys
import tomllib
from importlib import resources
from pathlib import Path

import pytest
from _helpers import run_cli

from lpopt.config import PlacementConfig, RgbdConfig, default_rows
from lpopt.provenance import write_meta
from lpopt.scenario import SECTION_TYPES, load_scenario

ROOT = Path(__file__).resolve().parents[1]
CAL = tomllib.loads(resources.files("lpopt").joinpath("data", "calibration.toml").read_text())


def test_calibrated_values_are_the_config_defaults():
    assert PlacementConfig().xi_m == CAL["placement"]["xi_m"]
    assert RgbdConfig().far_m == CAL["rgbd"]["far_m"]
    assert "calibrated" in CAL["placement"]["xi_m_source"]


def test_user_scenario_without_sections_runs_the_calibrated_model(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text('name = "mine"\n[floorplan]\nkind = "corridor"\nlength_m = 10.0\n')
    mine = load_scenario(toml)
    builtin = load_scenario("corridor")
    assert mine.placement.xi_m == builtin.placement.xi_m == CAL["placement"]["xi_m"]
    assert mine.rgbd.far_m == builtin.rgbd.far_m == CAL["rgbd"]["far_m"]
    example = load_scenario(ROOT / "experiments" / "example_plan.toml")
    assert example.placement.xi_m == CAL["placement"]["xi_m"]


@pytest.mark.parametrize("name", ["corridor", "willow"])
def test_builtins_do_not_repeat_the_calibrated_values(name):
    # One place only: a built-in that pins xi_m or far_m itself would not follow a new
    # calibration.
    text = (resources.files("lpopt") / "scenarios" / f"{name}.toml").read_text()
    data = tomllib.loads(text)
    assert "xi_m" not in data.get("placement", {})
    assert "far_m" not in data.get("rgbd", {})


def test_scenarios_defaults_lists_every_key_with_unit_and_source():
    r = run_cli("scenarios", "--defaults", "--json")
    assert r.returncode == 0, r.stderr
    out = r.stdout
    rows = json.loads(out)["defaults"]
    keys = {(r["section"], r["key"]) for r in rows}
    assert len(keys) == len(default_rows(SECTION_TYPES))
    assert {"floorplan", "trajectories", "robot", "noise", "camera", "rgbd",
            "placement"} <= {r["section"] for r in rows}
    xi = next(r for r in rows if (r["section"], r["key"]) == ("placement", "xi_m"))
    assert xi["default"] == CAL["placement"]["xi_m"] and xi["unit"] == "m"
    assert "calibrated" in xi["source"]
    assert all(r["source"] for r in rows)
    r = run_cli("scenarios", "--defaults")
    assert r.returncode == 0, r.stderr
    text = r.stdout
    assert f"xi_m = {CAL['placement']['xi_m']!r} [m]" in text


def test_calibrate_write_updates_the_one_place(tmp_path):
    calibrate = _calibrate_module()
    out = tmp_path / "calibration.toml"
    calibrate.write_calibration(out, 0.5, 'scan "A"', 4.25, "scan B")
    got = tomllib.loads(out.read_text())
    assert got["placement"] == {"xi_m": 0.5, "xi_m_source": 'scan "A"'}
    assert got["rgbd"] == {"far_m": 4.25, "far_m_source": "scan B"}
    assert calibrate.CALIBRATION == ROOT / "lpopt" / "data" / "calibration.toml"


def _calibrate_module():
    sys.path.insert(0, str(ROOT / "experiments"))
    try:
        import calibrate
    finally:
        sys.path.pop(0)
    return calibrate


def test_calibration_takes_the_middle_of_the_widest_stretch_with_one_row():
    # Rows of (n = 1, n = 2, ...): the n = 1 count 12 holds on [0.40, 0.47]; the whole row is
    # constant on [0.40, 0.41] and, wider, on [0.44, 0.47]; 0.48 leaves the n = 1 count, so
    # its row (equal to its neighbour's from n = 2 on) must not extend the stretch.
    rows = {0.39: (13, 26), 0.40: (12, 25), 0.41: (12, 25), 0.42: (12, 24), 0.43: (12, 26),
            0.44: (12, 23), 0.45: (12, 23), 0.46: (12, 23), 0.47: (12, 23), 0.48: (11, 23)}
    calibrate = _calibrate_module()
    got = calibrate.widest_stable_stretch(lambda x: rows[round(x, 2)], 0.39, 0.48, 0.01, 12,
                                          lambda msg: None)
    assert got[0] == pytest.approx(0.455) and got[1:3] == (0.44, 0.47)
    assert got[3] == (12, 23) and got[4:] == (0.40, 0.47)
    # equal widths: the lowest stretch is taken
    rows[0.46] = rows[0.47] = (12, 22)
    got = calibrate.widest_stable_stretch(lambda x: rows[round(x, 2)], 0.39, 0.48, 0.01, 12,
                                          lambda msg: None)
    assert got[1:3] == (0.40, 0.41) and got[3] == (12, 25)
    with pytest.raises(ValueError, match="count 10"):
        calibrate.widest_stable_stretch(lambda x: rows[round(x, 2)], 0.39, 0.48, 0.01, 10,
                                        lambda msg: None)


def test_every_sidecar_records_the_calibration_in_force(tmp_path):
    # A scenario file that leaves xi_m and far_m to the defaults says nothing of them, so
    # the sidecar must.
    out = write_meta(tmp_path / "r.csv", seed=0)
    meta = json.loads(out.read_text())
    assert meta["calibration"] == {"xi_m": CAL["placement"]["xi_m"],
                                   "far_m": CAL["rgbd"]["far_m"]}


def test_calibrate_step_finds_the_run_then_the_stablest_row():
    # A synthetic step function: the n = 1 count is 12 on [0.40, 0.47]; the row's second
    # entry changes at 0.43, so the widest stretch of one row is [0.43, 0.47].
    class Counts:
        def count(self, x, n=1):
            x = round(x, 3)
            one = 13 if x < 0.40 else 12 if x <= 0.47 else 11
            return one if n == 1 else (25 if x < 0.43 else 23)

        def row(self, x, cover=(1, 2)):
            return tuple(self.count(x, n) for n in cover)

    calibrate = _calibrate_module()
    value, a, b, got, p, q, row = calibrate.calibrate_step(
        Counts(), "xi_m", 12, (0.30, 0.60, 0.02), 5, 0.001, 4, lambda msg: None)
    assert (got, row) == (12, (12, 23))
    assert (a, b) == (0.40, 0.47) and (p, q) == (0.43, 0.47) and value == 0.45
