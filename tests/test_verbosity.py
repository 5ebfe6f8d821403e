"""``-v`` / ``-vv`` only add log lines: they never change or break a solve."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from _helpers import run_cli

from lpopt.problem import CoverageProblem, check_feasible
from lpopt.problem_io import save_problem
from lpopt.solvers import METHODS, solve

LEVELS = {"": logging.WARNING, "-v": logging.INFO, "-vv": logging.DEBUG}


def _problem() -> CoverageProblem:
    rng = np.random.default_rng(3)
    mat = (rng.random((40, 25)) < 0.15).astype(np.int8)
    mat[np.arange(40), rng.integers(0, 25, 40)] = 1
    return CoverageProblem(mat, name="random").with_cover(2)[0]


@pytest.mark.parametrize("level", list(LEVELS.values()), ids=["quiet", "info", "debug"])
@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_solves_at_every_log_level(method, level, caplog):
    p = _problem()
    base = solve(p, method, seed=0)
    with caplog.at_level(level, logger="lpopt"):
        got = solve(p, method, seed=0)
    assert got.status == base.status and got.status.value in ("OPTIMAL", "FEASIBLE")
    assert got.objective == base.objective
    assert check_feasible(p, got.selected)


@pytest.mark.parametrize("flag", list(LEVELS))
@pytest.mark.parametrize("method", ["highs", "lp-round", "ilp"])
def test_cli_verbosity_keeps_json_and_status(method, flag, tmp_path):
    path = tmp_path / "p.npz"
    save_problem(path, _problem())
    r = run_cli(*([flag] if flag else []), "solve", path, "--method", method, "--seed", 0,
                "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    want = solve(_problem(), method, seed=0)
    assert (d["status"], d["objective"]) == (want.status.value, want.objective), d
    if flag == "-vv" and method == "highs":
        assert "HiGHS:" in r.stderr  # the solver's log reaches stderr at debug level


def test_place_with_debug_logging(tmp_path, cache_env):
    scen = tmp_path / "mini.toml"
    scen.write_text('name = "mini"\n[floorplan]\nkind = "corridor"\nlength_m = 15.0\n'
                    '[trajectories]\nkind = "straight"\ncount = 6\n')
    r = run_cli("-vv", "place", scen, "--no-rgbd", "--out", tmp_path / "x.csv", "--json",
                env=cache_env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout)["status"] == "OPTIMAL"
