"""Typed solver parameters (lpopt.solvers.params) and the certified pipeline's stages.

Every method's knobs are one frozen dataclass, declared once: the CLI help for ``--option``
is written from the declarations (compared here field by field), values are checked at
the boundary (never by running a solve), and the certified pipeline that ``highs`` used to
run behind options is method ``certified`` with the same answers.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import lpopt
from lpopt.cli import main
from lpopt.errors import InputError
from lpopt.orlib import read_orlib
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.solvers import METHODS, Status, configure, solve
from lpopt.solvers.certified import STAGES
from lpopt.solvers.params import (
    CertifiedParams,
    HighsParams,
    LagrangianParams,
    LpRoundParams,
    _cli_text,
)

ORLIB = Path(__file__).resolve().parent / "data" / "orlib"
SOLVERS = Path(__file__).resolve().parents[1] / "lpopt" / "solvers"


def _help(command: str) -> str:
    res = CliRunner().invoke(main, [command, "--help"], max_content_width=10_000,
                             terminal_width=10_000)
    assert res.exit_code == 0, res.output
    return res.output


def _help_sections(text: str) -> dict[str, list[tuple[str, str]]]:
    """``{method: [(key=default, range: doc), ...]}`` from the "Options of --method" sections."""
    out, current = {}, None
    for line in text.splitlines():
        m = re.fullmatch(r"Options of --method (\S+):", line.strip())
        if m:
            current = out.setdefault(m.group(1), [])
        elif current is not None and line.strip() and line.startswith("  "):
            if line.strip() != "(none)":
                first, _, rest = line.strip().partition("  ")
                current.append((first, rest.strip()))
        elif not line.strip():
            current = None
    return out


@pytest.mark.parametrize("command", ["solve", "place"])
def test_option_help_lists_every_field_with_its_default_and_range(command):
    """The help for --option of every method is its dataclass: each options field with its
    default and range, in declaration order, and nothing else."""
    sections = _help_sections(_help(command))
    assert list(sections) == list(METHODS)
    for name, method in METHODS.items():
        cls = method.params
        fields = [f for f in dataclasses.fields(cls)
                  if f.name not in ("time_limit", "seed")
                  and (f.name not in ("mip_rel_gap", "max_iterations")
                       or f.name in cls.OPTION_LIMITS)]
        rows = sections[name]
        assert [r[0] for r in rows] == [f"{f.name}={_cli_text(f.default)}" for f in fields], name
        for (_, text), f in zip(rows, fields):
            md = f.metadata
            assert text.endswith(md["doc"]), (name, f.name)
            if md["kind"] == "choice":
                assert all(_cli_text(c) in text.split(":")[0] for c in md["choices"])
            if md["kind"] in ("int", "float") and md["lo"] is not None:
                assert text.startswith("(" if md["lo_open"] else "["), (name, f.name)
                assert f"{md['lo']:g}," in text.split(":")[0], (name, f.name)
            if md["none"]:
                assert "none" in text.split(":")[0], (name, f.name)


def test_the_31_keys_of_before_are_still_options():
    keys = {name: set(m.params.option_help()) for name, m in METHODS.items()}
    assert keys["highs"] | keys["certified"] >= {
        "write_model", "warm_start", "lagrangian_share", "lagrangian_iterations", "mip_rel_gap",
        "warm_columns", "certify_gap", "lp_algorithm", "watchdog", "probe",
        "probe_block_mass", "probe_share"}
    assert len(keys["lagrangian"]) == 15 and keys["ilp"] == {"mip_rel_gap", "verbose"}
    assert keys["lp-round"] == {"rounds", "lp_algorithm"} and keys["seed-greedy"] == {"ties"}
    assert keys["greedy"] == keys["greedy-prune"] == set()
    # five keys moved from highs to certified, which has every highs key too
    assert keys["certified"] - keys["highs"] == {
        "lagrangian", "lagrangian_share", "lagrangian_iterations", "probe", "probe_block_mass",
        "probe_share", "certify_gap"}


@pytest.mark.parametrize("cls, options, match", [
    (LagrangianParams, {"step_factor": 0},
     r"options\['step_factor'\]: must lie in \(0, 2\], got 0"),
    (LagrangianParams, {"lp_share": 1.0}, r"options\['lp_share'\]: must lie in \(0, 1\), got 1.0"),
    (LagrangianParams, {"core": 1}, r"options\['core'\]: must be 'auto', True or False, got 1"),
    (LagrangianParams, {"max_iterations": 2.5}, r"options\['max_iterations'\]: must be an integer"),
    (LagrangianParams, {"bogus": 1}, "method 'lagrangian' has no option 'bogus'"),
    (LagrangianParams, {"time_limit": 5}, "give time_limit as its own argument"),
    (HighsParams, {"write_model": "m.txt"}, "must end in .mps or .lp"),
    (HighsParams, {"warm_columns": [1, -2]}, "must be a list of column indices"),
    (HighsParams, {"watchdog": 0.5}, r"options\['watchdog'\]"),
    (HighsParams, {"max_iterations": 3}, "method 'highs' has no option 'max_iterations'"),
    (LpRoundParams, {"lp_algorithm": None}, r"options\['lp_algorithm'\]"),
    (CertifiedParams, {"certify_gap": 0.01, "mip_rel_gap": 0.05}, r"\(mip_rel_gap, 1\)"),
])
def test_a_bad_value_names_the_key_and_the_problem(cls, options, match):
    with pytest.raises(InputError, match=match):
        cls.from_options(options)


def test_limits_are_checked_once_for_every_method():
    with pytest.raises(InputError, match="time_limit: must be a positive number"):
        HighsParams(time_limit=0)
    with pytest.raises(InputError, match="seed: must be None, an integer >= 0"):
        LagrangianParams(seed=-1)
    with pytest.raises(InputError, match="method 'greedy' has no option 'mip_rel_gap'"):
        METHODS["greedy"].params(mip_rel_gap=0.1)
    p = HighsParams(time_limit=10, seed=np.random.default_rng(0))
    assert p.time_limit == 10.0 and isinstance(p.seed, np.random.Generator)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mip_rel_gap = 0.5


def test_from_cli_reads_values_by_the_declarations_and_never_solves():
    # the declarations know no solver: nothing to run a solve with
    tree = ast.parse((SOLVERS / "params.py").read_text())
    assert {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
            and n.level} == {"config", "errors"}
    import lpopt.cli._solver_options as cli_options
    assert not hasattr(cli_options, "solve")
    p = LagrangianParams.from_cli(["lp_init=false", "weighting_ratio=0", "core=auto",
                                   "max_stall_restarts=none"], time_limit=5)
    assert (p.lp_init, p.weighting_ratio, p.core, p.max_stall_restarts) == (False, 0.0, "auto",
                                                                            None)
    assert p.options() == {"lp_init": False, "weighting_ratio": 0.0, "core": "auto",
                           "max_stall_restarts": None}
    assert HighsParams.from_cli(["warm_columns=1,5,9"]).warm_columns == (1, 5, 9)
    with pytest.raises(InputError, match=r"^--option lp_share=5: options\['lp_share'\]: must "
                                         r"lie in \(0, 1\), got 5 \(method 'lagrangian' takes: "):
        LagrangianParams.from_cli(["lp_share=5"])
    with pytest.raises(InputError, match="use --time-limit"):
        HighsParams.from_cli(["time_limit=3"])


def test_options_record_what_was_set():
    assert HighsParams().options() == {}
    assert HighsParams(mip_rel_gap=0.1).options() == {"mip_rel_gap": 0.1}
    # a key given at its default is still recorded, in the order given
    p = LagrangianParams.from_options({"mip_rel_gap": 0.0, "max_iterations": 5})
    assert list(p.options().items()) == [("mip_rel_gap", 0.0), ("max_iterations", 5)]
    assert p.replace(step_factor=0.5).options() == {"mip_rel_gap": 0.0, "max_iterations": 5,
                                                    "step_factor": 0.5}
    with pytest.raises(InputError, match="no option 'stepfactor'"):
        p.replace(stepfactor=0.5)


def test_solve_takes_a_name_or_a_configured_object():
    p = read_orlib(ORLIB / "scpe1.txt")
    by_object = solve(p, HighsParams(time_limit=30, seed=0))
    by_name = solve(p, "highs", time_limit=30, seed=0)
    by_knob = solve(p, "highs", time_limit=30, seed=0, mip_rel_gap=0.0)
    assert by_object.method == by_name.method == by_knob.method == "highs"
    assert by_object.objective == by_name.objective == by_knob.objective == 5
    assert by_object.selected.tolist() == by_name.selected.tolist()
    assert lpopt.solve(p, lpopt.LagrangianParams(max_iterations=50, seed=0)).method == \
        "lagrangian"
    assert configure(HighsParams(), time_limit=5).time_limit == 5.0
    with pytest.raises(InputError, match="given twice"):
        solve(p, "highs", options={"mip_rel_gap": 0.1}, mip_rel_gap=0.2)
    with pytest.raises(InputError, match="method: must be one of"):
        solve(p, 3)


def test_highs_is_the_mip_alone():
    tree = ast.parse((SOLVERS / "highs.py").read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert not imported & {"lagrangian", "probe", "certified"}


def _weighted(seed: int) -> CoverageProblem:
    """60 x 40, weighted: the Lagrangian bound does not prove the placement, HiGHS runs."""
    rng = np.random.default_rng(2000 + seed)
    dense = (rng.random((60, 40)) < 0.12).astype(int)
    dense[np.arange(60), rng.integers(0, 40, 60)] = 1
    return CoverageProblem(dense, None, rng.integers(1, 30, 40), name=f"cert{seed}")


def test_certified_reports_its_stages_and_their_shares():
    p = _weighted(2)
    r = solve(p, "certified", seed=0, certify_gap=0.3)
    assert r.status is Status.OPTIMAL and check_feasible(p, r.selected).ok
    stages = r.info["stages"]
    names = [s["name"] for s in stages]
    assert names[0] == "lagrangian" and set(names) <= {"lagrangian", "probe", "highs", "prove"}
    assert names == [s.name for s in STAGES if s.name in names]
    for s in stages:
        assert set(s) == {"name", "seconds", "share", "objective", "bound", "status"}
        assert 0.0 <= s["share"] <= 1.0
    assert sum(s["seconds"] for s in stages) <= r.runtime_s + 1e-6
    # without its Lagrangian stage: HiGHS to the gap, then the proof (the tables' column)
    r = solve(p, "certified", seed=0, lagrangian=False, certify_gap=0.3)
    assert [s["name"] for s in r.info["stages"]][0] == "highs"


def test_highs_with_the_pipeline_options_runs_certified_with_a_warning():
    p = _weighted(1)
    with pytest.warns(DeprecationWarning, match="runs method 'certified'"):
        old = solve(p, "highs", seed=0, options={"warm_start": "lagrangian"})
    new = solve(p, "certified", seed=0, certify_gap=None)
    assert old.method == new.method == "certified"
    assert (old.objective, old.status, old.lower_bound) == (new.objective, new.status,
                                                            new.lower_bound)
    assert old.selected.tolist() == new.selected.tolist()
    assert old.info["warm_start"] == "lagrangian" and "stages" in old.info
    # the options recorded (JSON, sidecars) are those given, in the older spelling
    with pytest.warns(DeprecationWarning):
        given = HighsParams.from_cli(["warm_start=lagrangian", "probe=true"])
    assert isinstance(given, CertifiedParams) and given.options() == {
        "warm_start": "lagrangian", "probe": True}
    assert (given.lagrangian, given.certify_gap, given.probe) == (True, None, True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        HighsParams.from_options({"warm_start": False})  # the MIP's own options: no warning


# The same runs before and after the pipeline became method "certified": what lpopt at
# fc36712 answered with the options highs took then (objective, status; the first solve's
# objective and bound where the prove stage ran, the two bounds where HiGHS ran after the
# Lagrangian stage).
_SPELLINGS = {"lagrangian": {"warm_start": "lagrangian"}, "certify": {"certify_gap": 0.01},
              "lagrangian+certify": {"warm_start": "lagrangian", "certify_gap": 0.3},
              "certify0.3": {"certify_gap": 0.3}}
_BEFORE = [
    ("scp41", "lagrangian", (429, "OPTIMAL"), {}),
    ("scp41", "certify", (429, "OPTIMAL"), {}),
    ("scpe1", "lagrangian", (5, "OPTIMAL"), {}),
    ("scpe1", "certify", (5, "OPTIMAL"), {}),
    ("cert1-1", "lagrangian", (93, "OPTIMAL"), {"lagrangian_bound": 91, "highs_bound": 93}),
    ("cert2-1", "lagrangian+certify", (90, "OPTIMAL"),
     {"certified": {"objective": 96, "lower_bound": 84, "status": "FEASIBLE"}}),
    ("cert2-1u", "certify0.3", (10, "OPTIMAL"),
     {"certified": {"objective": 10, "lower_bound": 9, "status": "FEASIBLE"}}),
]


def _instance(name: str) -> CoverageProblem:
    if name.startswith("scp"):
        return read_orlib(ORLIB / f"{name}.txt")
    seed, n = int(name[4]), int(name[6])
    p = _weighted(seed)
    if name.endswith("u"):
        p = p.unit_costs()
    return p.with_cover(n)[0]


@pytest.mark.parametrize("instance, run, answer, info", _BEFORE)
def test_the_pipeline_runs_give_the_answers_of_before(instance, run, answer, info):
    p = _instance(instance)
    with pytest.warns(DeprecationWarning):
        r = solve(p, "highs", seed=0, options=_SPELLINGS[run])
    assert (r.objective, r.status.value) == answer and check_feasible(p, r.selected).ok
    for key, want in info.items():
        got = r.info[key]
        assert ({k: got[k] for k in want} if isinstance(want, dict) else got) == want, key


def test_the_pipeline_on_a_corridor_gives_the_counts_of_before():
    """40 m of the corridor, 10 paths: 3 markers at n = 1 and 6 at n = 2, OPTIMAL, for
    highs alone, with the Lagrangian warm start and with the 1% gap stage (as at fc36712),
    and for certified with the same stages."""
    from lpopt.coverage import build_coverage
    from lpopt.placement import place_on_coverage
    from lpopt.scenario import load_scenario

    scen = load_scenario("corridor").replace(floorplan={"length_m": 40.0},
                                             trajectories={"count": 10},
                                             rgbd={"enabled": False})
    cov = build_coverage(scen, show_progress=False)
    for n, count in ((1, 3), (2, 6)):
        runs = [("highs", {}), ("certified", {}), ("certified", {"lagrangian": False})]
        runs += [("highs", o) for o in _SPELLINGS.values()]
        for method, options in runs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                pl = place_on_coverage(cov, cover_n=n, method=method, seed=0,
                                       options=options).placement
            assert (pl.objective, pl.status) == (count, Status.OPTIMAL), (n, method, options)


def test_cli_json_keys_with_the_certified_stages():
    res = CliRunner().invoke(main, ["solve", str(ORLIB / "scpe1.txt"), "--method", "certified",
                                    "--seed", 0, "--json", "--option", "lagrangian_iterations=50"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert list(out) == ["method", "status", "objective", "lower_bound", "gap", "n_selected",
                         "selected", "runtime_s", "n_rows", "n_cols", "options", "stages"]
    assert out["options"] == {"lagrangian_iterations": 50} and out["objective"] == 5
    assert out["stages"][0]["name"] == "lagrangian"
