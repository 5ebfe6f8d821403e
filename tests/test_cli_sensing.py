"""``lpopt coverage / place / verify``: JSON contracts, quiet pipes, progress on a TTY, errors."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pandas as pd
import pytest
from _helpers import corridor_toml, run_cli

from lpopt.problem import check_feasible
from lpopt.problem_io import load_problem

SCEN = corridor_toml(count=8, extra="[rgbd]\nfar_m = 3.5\n")


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    d = tmp_path_factory.mktemp("scen")
    (d / "mini.toml").write_text(SCEN)
    return d / "mini.toml"


def test_coverage_json_is_one_object_and_stderr_is_silent(scenario, tmp_path, cache_env):
    out = tmp_path / "c.npz"
    r = run_cli("coverage", scenario, "--no-rgbd", "--out", out, "--json", env=cache_env)
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    d = json.loads(r.stdout)
    assert set(d) >= {"n_trajectories", "n_candidates", "n_clauses_raw", "n_clauses", "nnz",
                      "runtime_s"}
    assert d["n_trajectories"] == 8 and d["n_clauses"] > 0
    loaded = load_problem(out)
    assert loaded.problem.n_rows == d["n_clauses"] and loaded.problem.nnz == d["nnz"]
    # the npz goes straight into lpopt solve
    s = run_cli("solve", out, "--method", "highs", "--json", env=cache_env)
    sol = json.loads(s.stdout)
    assert sol["status"] == "OPTIMAL"
    assert check_feasible(loaded.problem, sol["selected"]).ok


def test_place_then_verify(scenario, tmp_path, cache_env):
    csv = tmp_path / "p.csv"
    r = run_cli("place", scenario, "--rgbd", "--cover", 2, "--out", csv, "--json", env=cache_env)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for k in ("method", "status", "objective", "lower_bound", "gap", "n_selected", "selected",
              "runtime_s", "n_rows", "n_cols", "n_candidates", "n_clauses"):
        assert k in d
    df = pd.read_csv(csv)
    assert list(df.columns) == ["candidate", "x_m", "y_m"] and len(df) == d["n_selected"]
    meta = json.loads(Path(str(csv) + ".meta.json").read_text())
    assert meta["cover_n"] == 2 and meta["scenario"]["name"] == "mini"
    v = run_cli("verify", scenario, csv, "--rgbd", "--json", env=cache_env)
    assert v.returncode == 0, v.stderr
    vd = json.loads(v.stdout)
    assert vd["n_trajectories"] == 8 and vd["n_violating"] == 0
    assert vd["max_uncertainty_m"] <= 0.2
    # Monte Carlo next to 1 - zeta, with n read from the placement's sidecar
    mc = run_cli("verify", scenario, csv, "--rgbd", "--miss-prob", 0.4, "--runs", 20, "--json",
                 env=cache_env)
    md = json.loads(mc.stdout)
    assert md["cover_n"] == 2 and len(md["trajectories"]) == 8
    from lpopt.zeta import zeta

    for t in md["trajectories"]:
        assert 0.0 <= t["violation_rate"] <= 1.0
        assert t["success_zeta"] == pytest.approx(1 - zeta(t["n_landmarks_met"], 2, 0.4))


def test_place_with_miss_probability_searches_n(scenario, tmp_path, cache_env):
    csv = tmp_path / "p.csv"
    r = run_cli("place", scenario, "--no-rgbd", "--miss-prob", 0.4, "--confidence", 0.95,
                "--out", csv, "--json", env=cache_env)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["cover_search_status"] == "FOUND"
    assert d["cover_n"] == d["cover_n_found"] >= 2
    assert min(d["success_per_trajectory"]) > 0.95


def test_place_passes_method_options_and_records_them(scenario, tmp_path, cache_env):
    csv = tmp_path / "p.csv"
    r = run_cli("place", scenario, "--no-rgbd", "--method", "lagrangian", "--option",
                "lp_init=false", "--option", "max_iterations=300", "--option",
                "step_factor=0.5", "--out", csv, "--json", env=cache_env)
    assert r.returncode == 0, r.stderr
    want = {"lp_init": False, "max_iterations": 300, "step_factor": 0.5}
    d = json.loads(r.stdout)
    assert d["options"] == want and d["method"] == "lagrangian"
    meta = json.loads(Path(str(csv) + ".meta.json").read_text())
    assert meta["options"] == want and meta["method"] == "lagrangian" and meta["seed"] == 0
    v = run_cli("verify", scenario, csv, "--no-rgbd", "--json", env=cache_env)
    assert v.returncode == 0 and json.loads(v.stdout)["n_violating"] == 0
    plain = run_cli("place", scenario, "--no-rgbd", "--out", tmp_path / "q.csv", "--json",
                    env=cache_env)
    assert json.loads(plain.stdout)["options"] == {}


def test_progress_bar_on_a_terminal_only(scenario, tmp_path, cache_env):
    # a real process: its stderr must be a terminal (``python -m lpopt.cli`` runs too)
    master, slave = pty.openpty()
    # a fresh pty is 0 columns wide, which tqdm honours by printing nothing; make it 100
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    try:
        proc = subprocess.Popen([sys.executable, "-m", "lpopt.cli", "coverage", str(scenario),
                                 "--out", str(tmp_path / "t.npz")], stdout=subprocess.PIPE,
                                stderr=slave, env=cache_env, text=True)
        os.close(slave)
        chunks = []
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
        proc.wait(timeout=300)
    finally:
        os.close(master)
    tty_err = b"".join(chunks).decode(errors="replace")
    assert proc.returncode == 0
    assert "clauses" in tty_err and "traj" in tty_err  # tqdm's bar
    piped = run_cli("coverage", scenario, "--out", tmp_path / "u.npz", env=cache_env)
    assert piped.returncode == 0 and piped.stderr == ""


@pytest.mark.parametrize("args, match", [
    (["coverage", "nope-scenario", "--out", "x.npz"], "nope-scenario"),
    (["coverage", "{scen}", "--out", "x.txt"], ".npz"),
    (["verify", "{scen}", "missing.csv"], "missing.csv"),
    (["place", "{scen}", "--method", "magic", "--out", "x.csv"], "magic"),
    (["place", "{scen}", "--method", "lagrangian", "--option", "lp_sahre=0.2", "--out",
      "x.csv"], "--option lp_sahre=0.2: method 'lagrangian' has no option 'lp_sahre' (its "
                "options: core, core_per_row"),
    (["place", "{scen}", "--method", "highs", "--option", "mip_rel_gap=2", "--out", "x.csv"],
     "options['mip_rel_gap']"),
    (["place", "{scen}", "--method", "highs", "--option", "mip_rel_gap=0.1", "--budget", "3",
      "--out", "x.csv"], "--option: the budget mode"),
])
def test_errors_are_one_line_without_partial_files(args, match, scenario, tmp_path, cache_env):
    args = [a.replace("{scen}", str(scenario)) for a in args]
    r = run_cli(*args, env=cache_env, cwd=tmp_path)
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and match in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not any(p.suffix in (".npz", ".csv") for p in tmp_path.iterdir())


def test_verify_rejects_a_csv_without_coordinates(scenario, tmp_path, cache_env):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    r = run_cli("verify", scenario, bad, env=cache_env)
    assert r.returncode == 2 and "x_m" in r.stderr
