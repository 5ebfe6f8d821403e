"""``lpopt solve``: JSON contract, human output, npz input, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from lpopt.cli import main
from lpopt.orlib import read_orlib
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.problem_io import save_problem

ORLIB = Path(__file__).resolve().parent / "data" / "orlib"  # see its README.md
KEYS = ["method", "status", "objective", "lower_bound", "gap", "n_selected", "selected",
        "runtime_s", "n_rows", "n_cols", "options"]


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("method", ["greedy", "highs"])
def test_json_keys_and_a_feasible_answer(method):
    res = _run("solve", ORLIB / "scpe1.txt", "--method", method, "--json", "--seed", 1)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert list(out) == KEYS
    p = read_orlib(ORLIB / "scpe1.txt")
    assert check_feasible(p, out["selected"]).ok
    assert out["n_selected"] == len(out["selected"]) and (out["n_rows"], out["n_cols"]) == (50, 500)
    assert out["objective"] == pytest.approx(p.costs[out["selected"]].sum())


def test_unit_costs_and_cover():
    res = _run("solve", ORLIB / "scpe1.txt", "--unit-costs", "--cover", 2, "--method",
               "greedy-prune", "--json")
    out = json.loads(res.stdout)
    p, _ = read_orlib(ORLIB / "scpe1.txt", unit_costs=True).with_cover(2)
    assert check_feasible(p, out["selected"]).ok and out["objective"] == out["n_selected"]


def test_builtin_instance_name(tmp_path, monkeypatch):
    """`lpopt solve scp41` solves the copy shipped in lpopt/data/orlib, from any folder."""
    monkeypatch.chdir(tmp_path)
    for name in ("scp41", "scp41.txt"):
        res = _run("solve", name, "--method", "highs", "--json")
        assert res.exit_code == 0, res.output
        out = json.loads(res.stdout)
        assert out["status"] == "OPTIMAL" and out["objective"] == 429
        assert (out["n_rows"], out["n_cols"]) == (200, 1000)
    # an existing file of that name wins over the built-in instance
    (tmp_path / "scp41").write_text((ORLIB / "scpe1.txt").read_text())
    out = json.loads(_run("solve", "scp41", "--method", "greedy", "--json").stdout)
    assert (out["n_rows"], out["n_cols"]) == (50, 500)
    res = _run("solve", "scp42", "--json")
    assert res.exit_code == 2 and "not found" in res.stderr and "built-in: scp41" in res.stderr


def test_npz_input(tmp_path):
    p = CoverageProblem(np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]]), costs=[1, 1, 3])
    path = save_problem(tmp_path / "c.npz", p, meta={"scenario": "toy"})
    out = json.loads(_run("solve", path, "--method", "ilp", "--json").stdout)
    assert out["status"] == "OPTIMAL" and out["objective"] == 2 and out["selected"] == [0, 1]


def test_human_summary():
    res = _run("solve", ORLIB / "scpe1.txt", "--method", "lp-round", "--seed", 0)
    assert res.exit_code == 0 and "status" in res.stdout and "objective" in res.stdout
    with pytest.raises(json.JSONDecodeError):
        json.loads(res.stdout)


def test_infeasible_exits_one_with_json(tmp_path):
    p = CoverageProblem(np.array([[1, 0], [0, 0]]))
    path = save_problem(tmp_path / "inf.npz", p)
    res = _run("solve", path, "--json")
    assert res.exit_code == 1
    out = json.loads(res.stdout)
    assert out["status"] == "INFEASIBLE" and out["selected"] is None


@pytest.mark.parametrize("content, match", [
    ("2 3\n 1 2\n", "file ends early"),
    ("2 3\n 1 2 3\n 2 1 x\n 1 3\n", "line 3, token 3: expected a number"),
    ("2 3\n 1 2 3\n 2 1 9\n 1 3\n", "expected a column index in 1..3"),
    ("2 3\n 1 2 3\n 2 1 2\n 1 3\n 4 4\n", "wrong counts"),
])
def test_malformed_file_is_one_error_line(tmp_path, content, match):
    f = tmp_path / "scpbad.txt"
    f.write_text(content)
    res = _run("solve", f, "--json")
    assert res.exit_code == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lpopt: error: ") and match in lines[0]
    assert "Traceback" not in res.stderr and "scpbad.txt" in lines[0]


@pytest.mark.parametrize("args, match", [
    (["--method", "nope"], "--method: must be one of greedy, greedy-prune"),
    (["--cover", "0"], "--cover: must be an integer >= 1"),
    (["--time-limit", "-2", "--method", "highs"], "'--time-limit': -2.0 is not in the range"),
])
def test_bad_options(args, match):
    res = _run("solve", ORLIB / "scpe1.txt", *args)
    assert res.exit_code == 2 and match in res.stderr


def test_option_reaches_the_method_and_is_recorded():
    # scp41's LP is not integral: with 5 subgradient steps and no LP start the bound
    # stays far from the optimum 429, with the LP start it is the LP value (rounded up).
    base = ["solve", ORLIB / "scp41.txt", "--method", "lagrangian", "--seed", 0, "--json"]
    res = _run(*base, "--option", "lp_init=false", "--option", "max_iterations=5",
               "--option", "weighting_ratio=0")
    assert res.exit_code == 0, res.output
    few = json.loads(res.stdout)
    assert few["options"] == {"lp_init": False, "max_iterations": 5, "weighting_ratio": 0}
    assert check_feasible(read_orlib(ORLIB / "scp41.txt"), few["selected"]).ok
    lp = json.loads(_run(*base, "--option", "lp_init=ipm", "--option",
                         "max_iterations=5").stdout)
    assert lp["options"] == {"lp_init": "ipm", "max_iterations": 5}
    assert few["lower_bound"] < lp["lower_bound"] <= 429
    plain = json.loads(_run(*base[:-1], "--json", "--time-limit", 5).stdout)
    assert plain["options"] == {}
    # floats, and an option of another method
    res = _run("solve", ORLIB / "scpe1.txt", "--method", "highs", "--option",
               "mip_rel_gap=0.5", "--json")
    assert res.exit_code == 0 and json.loads(res.stdout)["options"] == {"mip_rel_gap": 0.5}
    human = _run("solve", ORLIB / "scpe1.txt", "--method", "highs", "--option",
                 "mip_rel_gap=0.5")
    assert "options mip_rel_gap=0.5" in human.stdout


@pytest.mark.parametrize("args, match", [
    (["--method", "lagrangian", "--option", "lp_sahre=0.3"],
     "--option lp_sahre=0.3: method 'lagrangian' has no option 'lp_sahre' (its options: "
     "core, core_per_row, fix_fraction,"),
    (["--method", "lagrangian", "--option", "lp_share=5"],
     "--option lp_share=5: options['lp_share']: must lie in (0, 1), got 5"),
    (["--method", "lagrangian", "--option", "lp_init=fast"], "options['lp_init']: must be"),
    (["--method", "lagrangian", "--option", "max_iterations=1.5"],
     "options['max_iterations']: must be an integer >= 1, got 1.5"),
    (["--method", "lagrangian", "--option", "lp_share"], "--option 'lp_share': must be "
     "KEY=VALUE"),
    (["--method", "greedy", "--option", "x=1"], "method 'greedy' has no option 'x' (its "
     "options: none)"),
    (["--method", "highs", "--option", "mip_rel_gap=0.1", "--option", "mip_rel_gap=0.2"],
     "'mip_rel_gap' is given twice"),
])
def test_bad_option_is_one_line_naming_it_and_the_keys(args, match):
    res = _run("solve", ORLIB / "scpe1.txt", "--json", *args)
    assert res.exit_code == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lpopt: error: --option"), res.stderr
    assert match in lines[0]
    method = args[1]
    from lpopt.solvers import METHODS
    assert ", ".join(sorted(METHODS[method].options)) in lines[0] or "none" in lines[0]


def test_unknown_file_kind(tmp_path):
    f = tmp_path / "problem.csv"
    f.write_text("1,2\n")
    res = _run("solve", f)
    assert res.exit_code == 2 and "must be an lpopt coverage .npz" in res.stderr


def test_real_process_stdout_is_only_json():
    """HiGHS prints a banner on fd 1 in a fresh process: it must not reach stdout."""
    exe = Path(sys.executable).with_name("lpopt")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "lpopt.cli"]
    proc = subprocess.run(cmd + ["solve", str(ORLIB / "scpe1.txt"), "--method", "highs",
                                 "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["status"] == "OPTIMAL" and out["objective"] == 5
