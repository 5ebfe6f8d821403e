"""``lpopt coverage`` and ``lpopt place`` (``lpopt verify`` is in :mod:`lpopt.cli.verify`)."""

from __future__ import annotations

import dataclasses
import importlib
import time
from pathlib import Path
from types import SimpleNamespace

import click

from .._io import guard_output, set_quiet
from ..budget import place_budget
from ..coverage import build_coverage
from ..errors import InputError
from ..guarantee import fresh_scenario, place_with_guarantee
from ..placement import (
    coverage_for,
    is_placement_csv,
    place_on_coverage,
    placement_summary,
    search_cover_factor,
    write_placement_csv,
)
from ..problem_io import is_coverage_file
from ..scenario import (
    build_environment,
    load_scenario,
    scenario_input_files,
    with_sensors,
)
from ..solvers import METHODS
from .. import verify as _verify
from ..solvers.budget import BUDGET_METHODS
from . import EXIT_NO_PLACEMENT, EXIT_NO_SAFE_COVER, emit_json, main
from ._options import json_option as _JSON
from ._options import (
    cover_option,
    force_option,
    scheduler_option,
    seed_option,
    time_limit_option,
    workers_option,
)
from ._options import rgbd_option as _RGBD
from ._solver_options import SolverCommand, method_option, solver_options_option, solver_params


def _scenario(name: str, rgbd):

    return with_sensors(load_scenario(name), rgbd)


@main.command("coverage")
@click.argument("scenario")
@_RGBD
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False),
              help="Coverage file to write (.npz).")
@workers_option(1)
@scheduler_option()
@click.option("--reference", is_flag=True, help="Use the slow naive reference generator.")
@force_option()
@_JSON
def coverage_cmd(scenario, rgbd, out, workers, scheduler, reference, force, as_json):
    """Generate the clause (coverage) matrix of SCENARIO and save it as an .npz."""
    set_quiet(as_json)
    scen = _scenario(scenario, rgbd)
    guard_output(out, suffixes=(".npz",), inputs=scenario_input_files(scen),
                 same_kind=is_coverage_file, force=force)
    cov = build_coverage(scen, workers=workers, scheduler=scheduler, reference=reference,
                         show_progress=not as_json)
    cov.save(out)
    summary = cov.summary()
    if cov.n_clauses == 0:
        summary["no_clause_reason"] = _verify.no_clause_reason(scen, build_environment(scen))
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"{scen.name} ({'rgbd' if scen.rgbd.enabled else 'no_rgbd'}): "
                   f"{summary['n_trajectories']} trajectories, {summary['n_candidates']} "
                   f"candidates, {summary['n_clauses_raw']} clauses -> {summary['n_clauses']} "
                   f"distinct ({summary['nnz']} nonzeros) in {summary['runtime_s']:.2f} s; "
                   f"wrote {out}")
        if "no_clause_reason" in summary:
            click.echo(f"  0 clauses: {summary['no_clause_reason']['message']}")
        if cov.empty_clauses:
            t, q, k = cov.empty_clauses[0]
            click.echo(f"warning: {len(cov.empty_clauses)} clause(s) without any candidate "
                       f"(first: trajectory {t}, steps {q}-{k}): no placement meets the bound",
                       err=True)


#: ``place``'s modes exclude each other: (option given, the options it cannot be combined
#: with, the error). Checked with ``--method`` before any work (:func:`_check_modes`).
_EXCLUSIONS = (
    ("miss_prob", ("budget", "pareto_csv"), "--miss-prob searches a cover factor for a full "
     "cover; it cannot be combined with --budget or --pareto"),
    ("guarantee_eps", ("miss_prob", "budget", "pareto_csv"), "--guarantee places a full "
     "cover for the building; it cannot be combined with --miss-prob, --budget or --pareto"),
    ("solver_options", ("budget", "pareto_csv"), "--option: the budget mode (--budget, "
     "--pareto) takes no method options; drop --option or --budget/--pareto"),
)


@main.command("place", cls=SolverCommand)
@click.argument("scenario")
@_RGBD
@cover_option(1)
@method_option("highs")
@time_limit_option()
@seed_option(0, "the solver")
@solver_options_option
@click.option("--miss-prob", type=click.FloatRange(0, 1), default=None,
              help="Miss probability gamma_f: search the smallest cover factor instead of --cover.")
@click.option("--confidence", type=click.FloatRange(0, 1, max_open=True), default=0.95,
              show_default=True, help="With --miss-prob: the required success probability "
                                      "nu_d; with --guarantee: the confidence of its statement.")
@click.option("--guarantee", "guarantee_eps", type=click.FloatRange(0, 1, min_open=True,
                                                                    max_open=True),
              default=None,
              help="Place for the building, not only the sample: constraint generation on "
                   "fresh paths of the scenario's generator until a fresh batch shows, with "
                   "--confidence, that at most EPS of its paths exceed xi.")
@click.option("--max-rounds", type=click.IntRange(min=1), default=8, show_default=True,
              help="With --guarantee: rounds of constraint generation before giving up.")
@click.option("--guarantee-strategy", type=click.Choice(["augment", "resolve"]),
              default="augment", show_default=True,
              help="With --guarantee: after the first round keep the markers and add the "
                   "fewest that fix the violating paths (augment: the violation rate never "
                   "rises), or solve all clauses again (resolve: fewer markers per round, "
                   "may move markers and open new holes).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False),
              help="Placement CSV to write (candidate,x_m,y_m).")
@click.option("--fixed", "fixed_csv", type=click.Path(dir_okay=False), default=None,
              help="CSV (x_m,y_m) of markers already installed: counted as placed at no cost, "
                   "only the missing ones are added; the output flags them (column fixed).")
@click.option("--budget", type=click.IntRange(min=0), default=None,
              help="Place at most K markers (besides --fixed ones) that satisfy the most "
                   "clause weight, instead of covering every clause (methods highs, greedy).")
@click.option("--pareto", "pareto_csv", type=click.Path(dir_okay=False), default=None,
              help="Also write the curve of markers against the fraction of trajectories "
                   "within xi for K = 0..--budget (default: up to the minimum cover) as CSV, "
                   "and its figure next to it (.png).")
@workers_option(1)
@scheduler_option()
@click.option("--no-cache", is_flag=True, help="Rebuild the coverage matrix.")
@force_option()
@_JSON
def place_cmd(**kw):
    """Place landmarks for SCENARIO and write them as CSV.

    The placement satisfies every clause of the scenario's sampled paths; --guarantee EPS
    extends it until fresh paths of the same generator show that at most EPS of them exceed
    xi (with --confidence).

    Exit code 0 with a placement, 1 when the solver returns none, 4 when --miss-prob finds
    no safe cover factor (the best placement tried is still written, marked NOT_FOUND) or
    --guarantee is not certified within --max-rounds (written, marked NOT_CERTIFIED).
    """
    a = SimpleNamespace(**kw)
    set_quiet(a.as_json)
    _check_modes(a)
    params = None if a.budget is not None else solver_params(
        a.method, a.solver_options, time_limit=a.time_limit, seed=a.seed)
    run = _read_inputs(a)
    if a.budget is not None:
        _place_budget_cmd(a, run)
        return
    outcome, extra, search_status, message = _solve_cover(a, run, params)
    pl = outcome.placement
    summary = placement_summary(pl, outcome.n_rows, outcome.n_cols)
    summary["options"] = params.options()
    summary.update(n_candidates=run.cov.n_candidates, n_clauses=run.cov.n_clauses,
                   cover_n=outcome.cover_n, n_capped=outcome.n_capped, **extra)
    if "stages" in pl.info:  # a composition (method certified): its stages and times
        summary["stages"] = pl.info["stages"]
    if run.fixed is not None:
        run.fixed_info["n_added"] = None if pl.selected is None else \
            int(len(pl.selected) - outcome.n_fixed)
        summary.update(run.fixed_info)
    if search_status not in (None, "FOUND"):
        # the search failed: every output says so, whatever the last solve's status
        summary["solve_status"] = summary["status"]
        summary["status"] = search_status
    if run.cov.n_clauses == 0:
        summary["no_clause_reason"] = _verify.no_clause_reason(run.scen, run.env)
    if pl.selected is not None and search_status != "SOLVER_FAILED":
        _write_cover_csv(a, run, outcome, summary, params, extra)
    if run.pareto is not None and pl.selected is not None:
        k_max = int(len(pl.selected) - outcome.n_fixed)
        _write_pareto(a, run, k_max, outcome.cover_n, min_cover=len(pl.selected))
        summary["pareto"] = str(a.pareto_csv)
    if a.as_json:
        emit_json(summary)
    else:
        _echo_cover(a, run, outcome, summary, params.METHOD, search_status, message)
    if pl.selected is None or search_status == "SOLVER_FAILED":
        raise SystemExit(EXIT_NO_PLACEMENT)
    if search_status in ("NOT_FOUND", "NOT_CERTIFIED"):
        raise SystemExit(EXIT_NO_SAFE_COVER)


def _check_modes(a) -> None:
    """``--method`` and the modes' exclusions (:data:`_EXCLUSIONS`), before any work."""
    if a.method not in METHODS:
        raise InputError(f"--method: must be one of {', '.join(METHODS)}; got {a.method!r}")
    if (a.budget is not None or a.pareto_csv is not None) and a.method not in BUDGET_METHODS:
        raise InputError(f"--method: the budget mode (--budget, --pareto) supports "
                         f"{', '.join(BUDGET_METHODS)}; got {a.method!r}")
    for given, excluded, message in _EXCLUSIONS:
        value = getattr(a, given)
        if (value is not None and value != ()) and any(getattr(a, e) is not None
                                                        for e in excluded):
            raise InputError(message)


@dataclasses.dataclass
class _Inputs:
    """What ``place`` has read before it solves."""

    scen: object
    env: object
    cov: object
    fixed: object
    fixed_info: dict
    pareto: object  #: the module lpopt.cli.pareto with --pareto, else None
    t0: float


def _read_inputs(a) -> _Inputs:
    """The scenario (with --fixed markers), the output files checked, the coverage."""
    t0 = time.perf_counter()
    scen = _scenario(a.scenario, a.rgbd)
    if a.fixed_csv is not None:
        if not Path(a.fixed_csv).is_file():
            raise InputError(f"--fixed {a.fixed_csv}: no such file")
        scen = dataclasses.replace(scen, candidates=dataclasses.replace(
            scen.candidates, fixed_path=str(Path(a.fixed_csv).resolve())))
    inputs = scenario_input_files(scen)
    guard_output(a.out, suffixes=(".csv",), inputs=inputs, same_kind=is_placement_csv,
                 force=a.force)
    pareto = None
    if a.pareto_csv is not None:
        # loaded only here: the Pareto figure needs matplotlib, a plain place does not
        pareto = importlib.import_module(".pareto", __package__)
        guard_output(a.pareto_csv, option="--pareto", suffixes=(".csv",), inputs=inputs,
                     same_kind=pareto.is_pareto_csv, force=a.force)
        guard_output(pareto.figure_path(a.pareto_csv), option="--pareto (figure)",
                     suffixes=(".png",), inputs=inputs, same_kind=pareto.is_figure_file,
                     force=a.force)
        if Path(a.pareto_csv).resolve() == Path(a.out).resolve():
            raise InputError(f"--pareto {a.pareto_csv}: is the --out file; choose another "
                             f"path")
    env = build_environment(scen)
    fixed = env.fixed_candidates if a.fixed_csv is not None else None
    cov = coverage_for(scen, env=env, workers=a.workers, scheduler=a.scheduler,
                       use_cache=not a.no_cache, show_progress=not a.as_json)
    fixed_info = {}
    if fixed is not None:
        fixed_info = {"fixed_csv": str(a.fixed_csv), "n_fixed_given": int(len(fixed)),
                      "n_fixed_new_candidates": int(env.n_fixed_new)}
    return _Inputs(scen, env, cov, fixed, fixed_info, pareto, t0)


def _solve_cover(a, run: _Inputs, params):
    """The cover modes: --miss-prob's search, --guarantee's rounds, or one solve. Returns
    the outcome, the summary's extra keys, the search's status (None: one solve) and the
    search's message."""
    if a.miss_prob is not None:
        res = search_cover_factor(run.scen, run.cov, miss_prob=a.miss_prob,
                                  confidence=a.confidence, method=params,
                                  time_limit=a.time_limit, seed=a.seed)
        return res.outcome, res.summary(), res.result.status, res.result.message
    if a.guarantee_eps is not None:
        if run.scen.trajectories.kind == "csv":
            fresh_scenario(run.scen, 1, 0)  # the clear error, before any solve
        gres = place_with_guarantee(run.scen, run.cov, eps=a.guarantee_eps,
                                    confidence=a.confidence, cover_n=a.cover_n, method=params,
                                    time_limit=a.time_limit, seed=a.seed, fixed=run.fixed,
                                    env=run.env,
                                    max_rounds=a.max_rounds, workers=a.workers,
                                    show_progress=not a.as_json,
                                    strategy=a.guarantee_strategy)
        return (gres.outcome, {"guarantee": gres.summary()},
                "FOUND" if gres.certified else "NOT_CERTIFIED", "")
    outcome = place_on_coverage(run.cov, cover_n=a.cover_n, method=params,
                                time_limit=a.time_limit, seed=a.seed, fixed=run.fixed)
    return outcome, {}, None, ""


def _write_cover_csv(a, run: _Inputs, outcome, summary: dict, params, extra: dict) -> None:
    pl = outcome.placement
    with_confidence = a.miss_prob is not None or a.guarantee_eps is not None
    write_placement_csv(a.out, run.cov.candidates, pl.selected, {
        "scenario": run.scen.to_dict(), "method": params.METHOD, "options": params.options(),
        "cover_n": outcome.cover_n, "time_limit_s": a.time_limit, "seed": a.seed,
        "miss_prob": a.miss_prob, "confidence": a.confidence if with_confidence else None,
        **({"guarantee": extra["guarantee"]} if a.guarantee_eps is not None else {}),
        **({"no_clause_reason": summary["no_clause_reason"]}
           if "no_clause_reason" in summary else {}),
        "status": summary["status"], "objective": pl.objective,
        "lower_bound": pl.lower_bound, "reduction": outcome.reduction,
        "runtime_s": time.perf_counter() - run.t0, **run.fixed_info,
    }, fixed=run.fixed)


def _echo_cover(a, run: _Inputs, outcome, summary: dict, method: str, search_status,
                message: str) -> None:
    """The human lines of a cover mode."""
    pl, name, out = outcome.placement, run.scen.name, a.out
    n = "no" if pl.selected is None else len(pl.selected)
    if search_status == "NOT_FOUND":
        click.echo(f"{name}: no safe cover factor: {message}; wrote the best placement tried "
                   f"({n} landmarks, n = {outcome.cover_n}) to {out}, marked NOT_FOUND")
    elif search_status == "SOLVER_FAILED":
        click.echo(f"{name}: nothing written: {message}")
    elif a.guarantee_eps is not None:
        _echo_guarantee(summary, name, n, method, outcome.cover_n,
                        f"wrote {out}" if pl.selected is not None else "nothing written")
    else:
        click.echo(f"{name}: {n} landmarks ({summary['status']}, method {method}, n = "
                   f"{outcome.cover_n}); " + (f"wrote {out}" if pl.selected is not None
                                              else f"nothing written: {pl.message}"))
    if "no_clause_reason" in summary:
        click.echo(f"  0 clauses: {summary['no_clause_reason']['message']}")


def _echo_guarantee(summary: dict, name: str, n, method: str, cover_n: int, wrote: str) -> None:
    g = summary["guarantee"]
    click.echo(f"{name}: {n} landmarks ({g['status']}, method {method}, n = {cover_n}, last "
               f"solve {summary.get('solve_status', summary['status'])}); {wrote}")
    click.echo(f"  {g['statement']}")
    click.echo(f"  sample: {g['sample_paths']} paths (seed {g['sample_seed']}); "
               f"{g['added_paths']} violating fresh paths added ({g['strategy']}); "
               f"total {g['runtime_s']:.1f} s"
               + ("" if g["union_lower_bound"] is None else
                  f"; the exact problem over the same clauses needs >= "
                  f"{g['union_lower_bound']:g} markers (its optimum found: "
                  f"{g['union_objective']:g})"))
    for r in g["rounds"]:
        click.echo(f"  round {r['round']}: {r['n_markers']} markers "
                   f"({r['markers_added']:+d}, {r['status']}, solve {r['solve_s']:.1f} s) "
                   f"on {r['n_build_paths']} paths; check {r['check_paths']} fresh "
                   f"paths (seed {r['check_seed']}, level {r['alpha']:.3g}): "
                   f"{r['n_violating']} violating ({r['check_s']:.1f} s)")


def _write_pareto(a, run: _Inputs, k_max: int, cover_n: int, *, min_cover) -> None:
    run.pareto.write_pareto(a.pareto_csv, run.cov, k_max, cover_n=cover_n, method=a.method,
                            time_limit=a.time_limit, seed=a.seed, fixed=run.fixed,
                            meta=_pareto_meta(run.scen, cover_n, a.method, a.time_limit,
                                              a.seed, run.fixed_info, k_max),
                            title=_pareto_title(run.scen, cover_n), min_cover=min_cover,
                            show_progress=not a.as_json)


def _pareto_meta(scen, cover_n, method, time_limit, seed, fixed_info, k_max) -> dict:
    return {"scenario": scen.to_dict(), "mode": "pareto", "cover_n": cover_n,
            "method": method, "time_limit_s": time_limit, "seed": seed, "k_max": k_max,
            **fixed_info}


def _pareto_title(scen, cover_n) -> str:
    sensors = "RGB-D" if scen.rgbd.enabled else "no RGB-D"
    return (f"{scen.name} ({sensors}, n = {cover_n}): markers against trajectories within "
            f"xi = {scen.placement.xi_m:g} m")


def _place_budget_cmd(a, run: _Inputs) -> None:
    """``lpopt place --budget K``: K markers maximising the satisfied clause weight."""
    scen, cov, fixed, budget = run.scen, run.cov, run.fixed, a.budget
    res = place_budget(cov, budget, cover_n=a.cover_n, method=a.method,
                       time_limit=a.time_limit, seed=a.seed, fixed=fixed)
    summary = res.summary()
    summary.update(n_candidates=cov.n_candidates, n_clauses=cov.n_clauses, **run.fixed_info)
    pl = res.placement
    write_placement_csv(a.out, cov.candidates, pl.selected, {
        "scenario": scen.to_dict(), "mode": "budget", "budget": budget, "method": a.method,
        "cover_n": a.cover_n, "time_limit_s": a.time_limit, "seed": a.seed,
        "status": pl.status.value, "objective": pl.value, "upper_bound": pl.upper_bound,
        "gap": pl.gap, "total_weight": pl.total_weight,
        "fraction_within_xi": summary["fraction_within_xi"],
        "runtime_s": time.perf_counter() - run.t0, **run.fixed_info,
        **({"n_added": res.n_added} if fixed is not None else {}),
    }, fixed=fixed)
    if fixed is not None:
        summary["n_added"] = res.n_added
    if run.pareto is not None:
        _write_pareto(a, run, budget, a.cover_n, min_cover=None)
        summary["pareto"] = str(a.pareto_csv)
    if a.as_json:
        emit_json(summary)
    else:
        click.echo(f"{scen.name}: {pl.n_selected} markers ({res.n_added} added, budget "
                   f"{budget}; {pl.status.value}, method {a.method}, n = {a.cover_n}) satisfy "
                   f"{summary['weight_fraction']:.1%} of the clause weight (bound "
                   f"{pl.upper_bound / pl.total_weight if pl.total_weight else 1:.1%}); "
                   f"{summary['n_within_xi']} of {summary['n_trajectories']} trajectories stay "
                   f"within xi; wrote {a.out}" + (f" and {a.pareto_csv}" if run.pareto else ""))
