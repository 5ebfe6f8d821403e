"""``lpopt coverage``, ``lpopt place`` and ``lpopt verify``."""

from __future__ import annotations

import json
import time
from pathlib import Path

import click
import numpy as np

from .._io import atomic_files, first_line_is, guard_output, set_quiet
from ..coverage import build_coverage
from ..errors import InputError
from ..missed import success_probability
from ..placement import (
    coverage_for,
    is_placement_csv,
    place_on_coverage,
    placement_summary,
    read_placement_csv,
    search_cover_factor,
    write_placement_csv,
)
from ..problem_io import is_coverage_file
from ..provenance import meta_dict, meta_path
from ..scenario import (
    build_environment,
    load_scenario,
    scenario_input_files,
    with_sensors,
)
from ..solvers import METHODS
from ..verify import scenario_mismatch, verify_placement
from . import EXIT_NO_PLACEMENT, EXIT_NO_SAFE_COVER, EXIT_VIOLATIONS, emit_json, main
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


def _placement_meta(placement) -> dict | None:
    """The placement's ``.meta.json`` sidecar, None when there is none."""
    meta = Path(str(placement) + ".meta.json")
    if not meta.is_file():
        return None
    try:
        data = json.loads(meta.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"placement sidecar {meta}: not readable JSON ({exc}); "
                         f"remove it or pass --force") from None
    if not isinstance(data, dict):
        raise InputError(f"placement sidecar {meta}: must hold a JSON object; remove it or "
                         f"pass --force")
    return data


def _placement_cover_n(meta: dict | None) -> int:
    """The cover factor recorded in a placement's sidecar (1 if none)."""
    n = (meta or {}).get("cover_n", 1)
    return int(n) if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else 1


_REPORT_COLUMNS = ("trajectory", "step", "t_s", "x_m", "y_m", "theta_deg", "uncertainty_m")


def _write_report(path, res, meta: dict) -> None:
    """CSV of the violating trajectories (first pose above xi) and its sidecar, together."""
    path = Path(path)
    record = json.dumps(meta_dict(**meta), indent=2, sort_keys=True, default=str)
    with atomic_files(path, meta_path(path)) as (tmp_csv, tmp_meta):
        with open(tmp_csv, "w", newline="") as fh:
            fh.write(",".join(_REPORT_COLUMNS) + "\n")
            for v in res.violations():
                fh.write(f"{v['trajectory']},{v['step']},{v['t_s']:.3f},{v['x_m']:.4f},"
                         f"{v['y_m']:.4f},{v['theta_deg']:.2f},{v['uncertainty_m']:.6f}\n")
        tmp_meta.write_text(record)


def _is_report(path) -> bool:
    return first_line_is(path, ",".join(_REPORT_COLUMNS))


@main.command("verify")
@click.argument("scenario")
@click.argument("placement", type=click.Path(dir_okay=False))
@_RGBD
@click.option("--miss-prob", type=click.FloatRange(0, 1), default=0.0, show_default=True,
              help="Probability that a landmark encounter is missed (Monte Carlo).")
@click.option("--runs", type=click.IntRange(min=0), default=0, show_default=True,
              help="Monte Carlo runs per trajectory.")
@click.option("--seed", type=int, default=0, show_default=True, help="Monte Carlo seed.")
@click.option("--cover", "cover_n", type=click.IntRange(min=1), default=None,
              help="Cover factor the placement was made for, for 1 - zeta next to the Monte "
                   "Carlo (default: from the placement's .meta.json, else 1).")
@click.option("--report", type=click.Path(dir_okay=False), default=None,
              help="Also write a CSV of the violating trajectories: the first step, time and "
                   "pose where f(P) > xi.")
@click.option("--force", is_flag=True,
              help="Verify even when the placement's .meta.json names another scenario, "
                   "building, sensor configuration or bound.")
@_JSON
def verify_cmd(scenario, placement, rgbd, miss_prob, runs, seed, cover_n, report, force,
               as_json):
    """Run the full EKF with the landmarks of PLACEMENT along every trajectory of SCENARIO.

    Exit code 0 when every trajectory stays within xi with every detection made, 3 when some
    trajectory exceeds it (they are listed in --json and --report), 2 on bad input.
    """
    set_quiet(as_json)
    scen = _scenario(scenario, rgbd)
    if report is not None:
        guard_output(report, option="--report", suffixes=(".csv",),
                     inputs=[*scenario_input_files(scen), placement, meta_path(placement)],
                     same_kind=_is_report, force=force)
    meta = None if force else _placement_meta(placement)
    if meta is not None and isinstance(meta.get("scenario"), dict):
        why = scenario_mismatch(meta["scenario"], scen)
        if why:
            raise InputError(f"placement {placement}: {why}; verify it on the scenario it was "
                             f"made for, or pass --force")
    env = build_environment(scen)
    # candidate indices are checked against this scenario's candidates unless --force
    # verifies the markers' coordinates on another scenario
    xy = read_placement_csv(placement, candidates_xy=None if force else env.candidates)
    outside = ~env.plan.contains(xy) if len(xy) else np.zeros(0, bool)
    if outside.any():
        i = int(np.argmax(outside))
        click.echo(f"warning: {int(outside.sum())} marker(s) of {placement} lie outside the "
                   f"free space of {scen.name} (first: row {i + 2}, ({xy[i, 0]:.2f}, "
                   f"{xy[i, 1]:.2f}) m); they are kept but a walker may never see them",
                   err=True)
    res = verify_placement(scen, xy, env=env, miss_prob=miss_prob, runs=runs, seed=seed,
                           show_progress=not as_json)
    summary = res.summary()
    if cover_n is None:
        cover_n = _placement_cover_n(meta if meta is not None else
                                     _placement_meta_quiet(placement))
    m = np.array([t.n_landmarks_met for t in res.trajectories], dtype=np.int64)
    success = success_probability(m, cover_n, miss_prob) if m.size else np.zeros(0)
    summary["cover_n"] = cover_n
    summary["min_success_zeta"] = float(success.min()) if success.size else 1.0
    summary["violating"] = res.violations()
    summary["n_markers_outside"] = int(outside.sum())
    if report is not None:
        _write_report(report, res, {
            "scenario": scen.to_dict(), "placement": str(placement), "miss_prob": miss_prob,
            "runs": runs, "seed": seed, "cover_n": cover_n, "xi_m": res.xi_m,
            "n_violating": res.n_violating})
        summary["report"] = str(report)
    if as_json:
        summary["trajectories"] = [
            {"max_uncertainty_m": t.max_uncertainty_m, "n_landmarks_met": t.n_landmarks_met,
             "violation_rate": t.violation_rate, "success_zeta": float(p),
             "first_violation": t.first_violation}
            for t, p in zip(res.trajectories, success)]
        emit_json(summary)
    else:
        click.echo(f"{scen.name}: {len(xy)} landmarks, {summary['n_trajectories']} trajectories, "
                   f"max f(P) = {summary['max_uncertainty_m']:.4f} m (xi = {res.xi_m} m), "
                   f"{summary['n_violating']} trajectories above xi"
                   + ("" if res.violation_rate is None else
                      f"; Monte Carlo violation rate {res.violation_rate:.4f} "
                      f"(miss prob {miss_prob}, {runs} runs) against 1 - zeta >= "
                      f"{summary['min_success_zeta']:.4f} for n = {cover_n}"))
        for v in res.violations()[:10]:
            click.echo(f"  trajectory {v['trajectory']}: f(P) = {v['uncertainty_m']:.4f} m > xi "
                       f"first at step {v['step']} (t = {v['t_s']:.1f} s, x = {v['x_m']:.2f} m, "
                       f"y = {v['y_m']:.2f} m)")
        if res.n_violating > 10:
            click.echo(f"  ... and {res.n_violating - 10} more"
                       + (f" (all in {report})" if report else " (--report FILE lists all)"))
    if res.n_violating:
        raise SystemExit(EXIT_VIOLATIONS)


def _placement_meta_quiet(placement) -> dict | None:
    """The sidecar for the cover factor only (with --force): unreadable means none."""
    try:
        return _placement_meta(placement)
    except InputError:
        return None
