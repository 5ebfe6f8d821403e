"""``lpopt coverage`` and ``lpopt place`` (``lpopt verify`` is in :mod:`lpopt.cli.verify`)."""

from __future__ import annotations

import dataclasses
import importlib
import time
from pathlib import Path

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
    method_option,
    parse_solver_options,
    scheduler_option,
    solver_options_option,
    time_limit_option,
    workers_option,
)
from ._options import rgbd_option as _RGBD

_FORCE = click.option("--force", is_flag=True,
                      help="Replace an existing --out file of another kind (never an input).")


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
@_FORCE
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


@main.command("place")
@click.argument("scenario")
@_RGBD
@click.option("--cover", "cover_n", default=1, show_default=True, type=click.IntRange(min=1),
              help="Cover factor n: every clause covered min(n, |S|) times.")
@method_option("highs")
@time_limit_option()
@click.option("--seed", default=0, show_default=True, type=int, help="Solver seed.")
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
@_FORCE
@_JSON
def place_cmd(scenario, rgbd, cover_n, method, time_limit, seed, solver_options, miss_prob,
              confidence, guarantee_eps, max_rounds, guarantee_strategy, out, fixed_csv,
              budget, pareto_csv,
              workers, scheduler, no_cache, force, as_json):
    """Place landmarks for SCENARIO and write them as CSV.

    The placement satisfies every clause of the scenario's sampled paths; --guarantee EPS
    extends it until fresh paths of the same generator show that at most EPS of them exceed
    xi (with --confidence).

    Exit code 0 with a placement, 1 when the solver returns none, 4 when --miss-prob finds
    no safe cover factor (the best placement tried is still written, marked NOT_FOUND) or
    --guarantee is not certified within --max-rounds (written, marked NOT_CERTIFIED).
    """
    set_quiet(as_json)
    if method not in METHODS:  # before the (possibly long) clause generation
        raise InputError(f"--method: must be one of {', '.join(METHODS)}; got {method!r}")
    if (budget is not None or pareto_csv is not None) and method not in BUDGET_METHODS:
        raise InputError(f"--method: the budget mode (--budget, --pareto) supports "
                         f"{', '.join(BUDGET_METHODS)}; got {method!r}")
    if miss_prob is not None and (budget is not None or pareto_csv is not None):
        raise InputError("--miss-prob searches a cover factor for a full cover; it cannot be "
                         "combined with --budget or --pareto")
    if guarantee_eps is not None and (miss_prob is not None or budget is not None
                                      or pareto_csv is not None):
        raise InputError("--guarantee places a full cover for the building; it cannot be "
                         "combined with --miss-prob, --budget or --pareto")
    if solver_options and (budget is not None or pareto_csv is not None):
        raise InputError("--option: the budget mode (--budget, --pareto) takes no method "
                         "options; drop --option or --budget/--pareto")
    options = parse_solver_options(method, solver_options, time_limit=time_limit)
    t0 = time.perf_counter()
    scen = _scenario(scenario, rgbd)
    if fixed_csv is not None:
        if not Path(fixed_csv).is_file():
            raise InputError(f"--fixed {fixed_csv}: no such file")
        scen = dataclasses.replace(scen, candidates=dataclasses.replace(
            scen.candidates, fixed_path=str(Path(fixed_csv).resolve())))
    inputs = scenario_input_files(scen)
    guard_output(out, suffixes=(".csv",), inputs=inputs, same_kind=is_placement_csv,
                 force=force)
    pareto = None
    if pareto_csv is not None:
        # loaded only here: the Pareto figure needs matplotlib, a plain place does not
        pareto = importlib.import_module(".pareto", __package__)
        guard_output(pareto_csv, option="--pareto", suffixes=(".csv",), inputs=inputs,
                     same_kind=pareto.is_pareto_csv, force=force)
        guard_output(pareto.figure_path(pareto_csv), option="--pareto (figure)",
                     suffixes=(".png",), inputs=inputs, same_kind=pareto.is_figure_file,
                     force=force)
        if Path(pareto_csv).resolve() == Path(out).resolve():
            raise InputError(f"--pareto {pareto_csv}: is the --out file; choose another path")
    env = build_environment(scen)
    fixed = env.fixed_candidates if fixed_csv is not None else None
    cov = coverage_for(scen, env=env, workers=workers, scheduler=scheduler,
                       use_cache=not no_cache, show_progress=not as_json)
    fixed_info = {}
    if fixed is not None:
        fixed_info = {"fixed_csv": str(fixed_csv), "n_fixed_given": int(len(fixed)),
                      "n_fixed_new_candidates": int(env.n_fixed_new)}
    if budget is not None:
        _place_budget_cmd(scen, cov, env, budget=budget, cover_n=cover_n, method=method,
                          time_limit=time_limit, seed=seed, out=out, fixed=fixed,
                          fixed_info=fixed_info, pareto=pareto, pareto_csv=pareto_csv,
                          as_json=as_json, t0=t0)
        return
    extra = {}
    search_status = None
    if miss_prob is not None:
        res = search_cover_factor(scen, cov, miss_prob=miss_prob, confidence=confidence,
                                  method=method, time_limit=time_limit, seed=seed,
                                  options=options or None)
        outcome = res.outcome
        extra = res.summary()
        search_status = res.result.status
    elif guarantee_eps is not None:
        if scen.trajectories.kind == "csv":
            fresh_scenario(scen, 1, 0)  # the clear error, before any solve
        gres = place_with_guarantee(scen, cov, eps=guarantee_eps, confidence=confidence,
                                    cover_n=cover_n, method=method, time_limit=time_limit,
                                    seed=seed, options=options or None, fixed=fixed, env=env,
                                    max_rounds=max_rounds, workers=workers,
                                    show_progress=not as_json, strategy=guarantee_strategy)
        outcome = gres.outcome
        extra = {"guarantee": gres.summary()}
        search_status = "FOUND" if gres.certified else "NOT_CERTIFIED"
    else:
        outcome = place_on_coverage(cov, cover_n=cover_n, method=method, time_limit=time_limit,
                                    seed=seed, fixed=fixed, options=options or None)
    pl = outcome.placement
    summary = placement_summary(pl, outcome.n_rows, outcome.n_cols)
    summary["options"] = options
    summary.update(n_candidates=cov.n_candidates, n_clauses=cov.n_clauses,
                   cover_n=outcome.cover_n, n_capped=outcome.n_capped, **extra)
    if fixed is not None:
        n_added = None if pl.selected is None else int(len(pl.selected) - outcome.n_fixed)
        fixed_info["n_added"] = n_added
        summary.update(fixed_info)
    if search_status not in (None, "FOUND"):
        # the search failed: every output says so, whatever the last solve's status
        summary["solve_status"] = summary["status"]
        summary["status"] = search_status
    if cov.n_clauses == 0:
        summary["no_clause_reason"] = _verify.no_clause_reason(scen, env)
    if pl.selected is not None and search_status != "SOLVER_FAILED":
        write_placement_csv(out, cov.candidates, pl.selected, {
            "scenario": scen.to_dict(), "method": method, "options": options,
            "cover_n": outcome.cover_n, "time_limit_s": time_limit, "seed": seed,
            "miss_prob": miss_prob,
            "confidence": confidence if (miss_prob is not None or guarantee_eps is not None)
            else None,
            **({"guarantee": extra["guarantee"]} if guarantee_eps is not None else {}),
            **({"no_clause_reason": summary["no_clause_reason"]}
               if "no_clause_reason" in summary else {}),
            "status": summary["status"], "objective": pl.objective,
            "lower_bound": pl.lower_bound, "reduction": outcome.reduction,
            "runtime_s": time.perf_counter() - t0, **fixed_info,
        }, fixed=fixed)
    if pareto is not None and pl.selected is not None:
        k_max = int(len(pl.selected) - outcome.n_fixed)
        pareto.write_pareto(pareto_csv, cov, k_max, cover_n=outcome.cover_n, method=method,
                            time_limit=time_limit, seed=seed, fixed=fixed,
                            meta=_pareto_meta(scen, outcome.cover_n, method, time_limit, seed,
                                              fixed_info, k_max),
                            title=_pareto_title(scen, outcome.cover_n),
                            min_cover=len(pl.selected), show_progress=not as_json)
        summary["pareto"] = str(pareto_csv)
    if as_json:
        emit_json(summary)
    else:
        n = "no" if pl.selected is None else len(pl.selected)
        if search_status == "NOT_FOUND":
            click.echo(f"{scen.name}: no safe cover factor: {res.result.message}; wrote the "
                       f"best placement tried ({n} landmarks, n = {outcome.cover_n}) to {out}, "
                       f"marked NOT_FOUND")
        elif search_status == "SOLVER_FAILED":
            click.echo(f"{scen.name}: nothing written: {res.result.message}")
        elif guarantee_eps is not None:
            g = extra["guarantee"]
            click.echo(f"{scen.name}: {n} landmarks ({g['status']}, method {method}, n = "
                       f"{outcome.cover_n}, last solve {summary.get('solve_status', summary['status'])}); "
                       + (f"wrote {out}" if pl.selected is not None else "nothing written"))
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
        else:
            click.echo(f"{scen.name}: {n} landmarks ({summary['status']}, method {method}, "
                       f"n = {outcome.cover_n}); " + (f"wrote {out}" if pl.selected is not None
                                                      else f"nothing written: {pl.message}"))
    if "no_clause_reason" in summary and not as_json:
        click.echo(f"  0 clauses: {summary['no_clause_reason']['message']}")
    if pl.selected is None or search_status == "SOLVER_FAILED":
        raise SystemExit(EXIT_NO_PLACEMENT)
    if search_status in ("NOT_FOUND", "NOT_CERTIFIED"):
        raise SystemExit(EXIT_NO_SAFE_COVER)


def _pareto_meta(scen, cover_n, method, time_limit, seed, fixed_info, k_max) -> dict:
    return {"scenario": scen.to_dict(), "mode": "pareto", "cover_n": cover_n,
            "method": method, "time_limit_s": time_limit, "seed": seed, "k_max": k_max,
            **fixed_info}


def _pareto_title(scen, cover_n) -> str:
    sensors = "RGB-D" if scen.rgbd.enabled else "no RGB-D"
    return (f"{scen.name} ({sensors}, n = {cover_n}): markers against trajectories within "
            f"xi = {scen.placement.xi_m:g} m")


def _place_budget_cmd(scen, cov, env, *, budget, cover_n, method, time_limit, seed, out, fixed,
                      fixed_info, pareto, pareto_csv, as_json, t0) -> None:
    """``lpopt place --budget K``: K markers maximising the satisfied clause weight."""
    res = place_budget(cov, budget, cover_n=cover_n, method=method, time_limit=time_limit,
                       seed=seed, fixed=fixed)
    summary = res.summary()
    summary.update(n_candidates=cov.n_candidates, n_clauses=cov.n_clauses, **fixed_info)
    pl = res.placement
    write_placement_csv(out, cov.candidates, pl.selected, {
        "scenario": scen.to_dict(), "mode": "budget", "budget": budget, "method": method,
        "cover_n": cover_n, "time_limit_s": time_limit, "seed": seed,
        "status": pl.status.value, "objective": pl.value, "upper_bound": pl.upper_bound,
        "gap": pl.gap, "total_weight": pl.total_weight,
        "fraction_within_xi": summary["fraction_within_xi"],
        "runtime_s": time.perf_counter() - t0, **fixed_info,
        **({"n_added": res.n_added} if fixed is not None else {}),
    }, fixed=fixed)
    if fixed is not None:
        summary["n_added"] = res.n_added
    if pareto is not None:
        pareto.write_pareto(pareto_csv, cov, budget, cover_n=cover_n, method=method,
                            time_limit=time_limit, seed=seed, fixed=fixed,
                            meta=_pareto_meta(scen, cover_n, method, time_limit, seed,
                                              fixed_info, budget),
                            title=_pareto_title(scen, cover_n), min_cover=None,
                            show_progress=not as_json)
        summary["pareto"] = str(pareto_csv)
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"{scen.name}: {pl.n_selected} markers ({res.n_added} added, budget "
                   f"{budget}; {pl.status.value}, method {method}, n = {cover_n}) satisfy "
                   f"{summary['weight_fraction']:.1%} of the clause weight (bound "
                   f"{pl.upper_bound / pl.total_weight if pl.total_weight else 1:.1%}); "
                   f"{summary['n_within_xi']} of {summary['n_trajectories']} trajectories stay "
                   f"within xi; wrote {out}" + (f" and {pareto_csv}" if pareto else ""))
