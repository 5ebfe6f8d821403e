"""``lpopt verify``: its exit code tells the truth, and it checks what it is given."""

from __future__ import annotations

import json
import os

import numpy as np
import pandas as pd
import pytest
from _helpers import run_cli

SCEN = """name = "{name}"
[floorplan]
kind = "corridor"
width_m = 4.0
length_m = {length}
[trajectories]
kind = "straight"
count = 8
"""


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("verify")
    (d / "mini.toml").write_text(SCEN.format(name="mini", length=25.0))
    (d / "other.toml").write_text(SCEN.format(name="other", length=25.0))
    (d / "longer.toml").write_text(SCEN.format(name="mini", length=30.0))
    env = {**os.environ, "LPOPT_CACHE_DIR": str(d / "cache")}
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", d / "p.csv", "--json", env=env)
    assert r.returncode == 0, r.stderr
    return d, env


def test_a_safe_placement_exits_zero(setup):
    d, env = setup
    r = run_cli("verify", d / "mini.toml", d / "p.csv", "--no-rgbd", "--json", env=env)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["n_violating"] == 0 and out["violating"] == []


def test_violations_exit_3_and_are_listed_in_json_and_report(setup):
    d, env = setup
    empty = d / "none.csv"
    empty.write_text("candidate,x_m,y_m\n")
    report = d / "report.csv"
    r = run_cli("verify", d / "mini.toml", empty, "--no-rgbd", "--json", "--report", report,
                env=env)
    assert r.returncode == 3, r.stderr
    out = json.loads(r.stdout)
    assert out["n_violating"] == 8 == len(out["violating"])
    xi = out["xi_m"]
    for v, t in zip(out["violating"], out["trajectories"]):
        assert v["uncertainty_m"] > xi and t["first_violation"]["step"] == v["step"]
        assert v["t_s"] == pytest.approx(0.1 * v["step"])
        assert 0.0 <= v["x_m"] <= 25.0 and 0.0 <= v["y_m"] <= 4.0
    df = pd.read_csv(report)
    assert list(df.trajectory) == [v["trajectory"] for v in out["violating"]]
    assert np.allclose(df.uncertainty_m, [v["uncertainty_m"] for v in out["violating"]],
                       atol=1e-6)
    meta = json.loads((d / "report.csv.meta.json").read_text())
    assert meta["scenario"]["name"] == "mini" and meta["n_violating"] == 8
    # Plain text: the same exit code, and the first violations named.
    r = run_cli("verify", d / "mini.toml", empty, "--no-rgbd", env=env)
    assert r.returncode == 3 and "first at step" in r.stdout


@pytest.mark.parametrize("scen, extra, what", [
    ("other.toml", ["--no-rgbd"], "made for scenario 'mini'"),
    ("longer.toml", ["--no-rgbd"], "building differs: [floorplan] length_m"),
    ("mini.toml", ["--rgbd"], "sensor configuration differs: [rgbd] enabled"),
])
def test_placement_for_another_scenario_is_refused_unless_forced(setup, scen, extra, what):
    d, env = setup
    r = run_cli("verify", d / scen, d / "p.csv", *extra, "--json", env=env)
    assert r.returncode == 2 and r.stdout == ""
    assert what in r.stderr and "--force" in r.stderr and len(r.stderr.splitlines()) == 1
    r = run_cli("verify", d / scen, d / "p.csv", *extra, "--json", "--force", env=env)
    assert r.returncode in (0, 3), r.stderr
    json.loads(r.stdout)


def test_unreadable_sidecar_is_named(setup, tmp_path):
    d, env = setup
    p = tmp_path / "p.csv"
    p.write_text((d / "p.csv").read_text())
    (tmp_path / "p.csv.meta.json").write_text("{not json")
    r = run_cli("verify", d / "mini.toml", p, "--no-rgbd", env=env)
    assert r.returncode == 2 and "p.csv.meta.json" in r.stderr
