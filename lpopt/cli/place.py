"""``lpopt coverage`` and ``lpopt place`` (``lpopt verify`` is in :mod:`lpopt.cli.verify`)."""

from __future__ import annotations

import time

import click

from .._io import guard_output, set_quiet
from ..coverage import build_coverage
from ..errors import InputError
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
    load_scenario,
    scenario_input_files,
    with_sensors,
)
from ..solvers import METHODS
from . import EXIT_NO_PLACEMENT, EXIT_NO_SAFE_COVER, emit_json, main
from ._options import method_option, scheduler_option, time_limit_option, workers_option

_RGBD = click.option("--rgbd/--no-rgbd", default=None,
                     help="Use the RGB-D wall measurements (default: as the scenario says).")
_JSON = click.option("--json", "as_json", is_flag=True,
                     help="Print exactly one JSON object on stdout.")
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
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"{scen.name} ({'rgbd' if scen.rgbd.enabled else 'no_rgbd'}): "
                   f"{summary['n_trajectories']} trajectories, {summary['n_candidates']} "
                   f"candidates, {summary['n_clauses_raw']} clauses -> {summary['n_clauses']} "
                   f"distinct ({summary['nnz']} nonzeros) in {summary['runtime_s']:.2f} s; "
                   f"wrote {out}")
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
@click.option("--miss-prob", type=click.FloatRange(0, 1), default=None,
              help="Miss probability gamma_f: search the smallest cover factor instead of --cover.")
@click.option("--confidence", type=click.FloatRange(0, 1, max_open=True), default=0.95,
              show_default=True, help="Required success probability nu_d (with --miss-prob).")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False),
              help="Placement CSV to write (candidate,x_m,y_m).")
@workers_option(1)
@scheduler_option()
@click.option("--no-cache", is_flag=True, help="Rebuild the coverage matrix.")
@_FORCE
@_JSON
def place_cmd(scenario, rgbd, cover_n, method, time_limit, seed, miss_prob, confidence, out,
              workers, scheduler, no_cache, force, as_json):
    """Place landmarks for SCENARIO and write them as CSV.

    Exit code 0 with a placement, 1 when the solver returns none, 4 when --miss-prob finds
    no safe cover factor (the best placement tried is still written, marked NOT_FOUND).
    """
    set_quiet(as_json)
    if method not in METHODS:  # before the (possibly long) clause generation
        raise InputError(f"--method: must be one of {', '.join(METHODS)}; got {method!r}")
    t0 = time.perf_counter()
    scen = _scenario(scenario, rgbd)
    guard_output(out, suffixes=(".csv",), inputs=scenario_input_files(scen),
                 same_kind=is_placement_csv, force=force)
    cov = coverage_for(scen, workers=workers, scheduler=scheduler, use_cache=not no_cache,
                       show_progress=not as_json)
    extra = {}
    search_status = None
    if miss_prob is not None:
        res = search_cover_factor(scen, cov, miss_prob=miss_prob, confidence=confidence,
                                  method=method, time_limit=time_limit, seed=seed)
        outcome = res.outcome
        extra = res.summary()
        search_status = res.result.status
    else:
        outcome = place_on_coverage(cov, cover_n=cover_n, method=method, time_limit=time_limit,
                                    seed=seed)
    pl = outcome.placement
    summary = placement_summary(pl, outcome.n_rows, outcome.n_cols)
    summary.update(n_candidates=cov.n_candidates, n_clauses=cov.n_clauses,
                   cover_n=outcome.cover_n, n_capped=outcome.n_capped, **extra)
    if search_status not in (None, "FOUND"):
        # the search failed: every output says so, whatever the last solve's status
        summary["solve_status"] = summary["status"]
        summary["status"] = search_status
    if pl.selected is not None and search_status != "SOLVER_FAILED":
        write_placement_csv(out, cov.candidates, pl.selected, {
            "scenario": scen.to_dict(), "method": method, "cover_n": outcome.cover_n,
            "time_limit_s": time_limit, "seed": seed, "miss_prob": miss_prob,
            "confidence": confidence if miss_prob is not None else None,
            "status": summary["status"], "objective": pl.objective,
            "lower_bound": pl.lower_bound, "reduction": outcome.reduction,
            "runtime_s": time.perf_counter() - t0,
        })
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
        else:
            click.echo(f"{scen.name}: {n} landmarks ({summary['status']}, method {method}, "
                       f"n = {outcome.cover_n}); " + (f"wrote {out}" if pl.selected is not None
                                                      else f"nothing written: {pl.message}"))
    if pl.selected is None or search_status == "SOLVER_FAILED":
        raise SystemExit(EXIT_NO_PLACEMENT)
    if search_status == "NOT_FOUND":
        raise SystemExit(EXIT_NO_SAFE_COVER)
