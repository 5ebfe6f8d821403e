"""``lpopt verify``: the full EKF with a placement along every trajectory."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import click
import numpy as np

from .._io import atomic_files, first_line_is, guard_output, set_quiet
from ..checks import check_work
from ..errors import InputError
from ..guarantee import clopper_pearson_upper, fresh_scenario
from ..missed import success_probability
from ..placement import read_placement_csv
from ..plotting import FIGURE_SUFFIXES, is_figure_file, plot_violations, save_figure
from ..provenance import meta_dict, meta_path
from ..scenario import (
    build_environment,
    load_scenario,
    scenario_input_files,
    with_sensors,
)
from ..verify import scenario_mismatch, verify_placement
from . import EXIT_VIOLATIONS, emit_json, main
from ._options import cover_option, force_option, seed_option
from ._options import json_option as _JSON
from ._options import rgbd_option as _RGBD


def _scenario(name: str, rgbd):
    return with_sensors(load_scenario(name), rgbd)


def _placement_meta(placement) -> dict | None:
    """The placement's ``.meta.json`` sidecar, None when there is none."""
    meta = Path(str(placement) + ".meta.json")
    if not meta.is_file():
        return None
    try:
        data = json.loads(meta.read_text())
    except (OSError, ValueError, RecursionError) as exc:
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
@seed_option(0, "the Monte Carlo, and with --paths the [trajectories] seed of the fresh "
             "paths")
@click.option("--paths", "n_paths", type=click.IntRange(min=1), default=None,
              help="Verify on N fresh paths of the scenario's own generator ([trajectories] "
                   "count = N, seed = --seed, sampling = 'iid': each path an independent draw) "
                   "instead of its sampled paths, and bound the probability that a random "
                   "path of the generator exceeds xi (one-sided Clopper-Pearson).")
@click.option("--confidence", type=click.FloatRange(0, 1, min_open=True, max_open=True),
              default=0.95, show_default=True,
              help="Confidence of the --paths upper bound.")
@cover_option(None, what="the factor the placement was made for, for 1 - zeta next to the "
              "Monte Carlo (default: from the placement's .meta.json, else 1)")
@click.option("--report", type=click.Path(dir_okay=False), default=None,
              help="Also write a CSV of the violating trajectories: the first step, time and "
                   "pose where f(P) > xi.")
@click.option("--plot", "plot", type=click.Path(dir_okay=False), default=None,
              help="Also draw the plan with the markers and, for each violating trajectory, "
                   "its path up to and the point where f(P) first exceeds xi (.png, .pdf, "
                   ".svg, .jpg).")
@force_option("verify even when the placement's .meta.json names another scenario, "
              "building, sensor configuration or bound")
@_JSON
def verify_cmd(**kw):
    """Run the full EKF with the landmarks of PLACEMENT along every trajectory of SCENARIO.

    Without --paths the trajectories are the scenario's own: for a placement made from them
    this shows that it holds on its sample, not beyond it. --paths N --seed S draws N fresh
    paths of the same generator (same building, sensors and bound: no --force needed) and
    bounds the violation probability of a random path of that generator.

    Exit code 0 when every trajectory stays within xi with every detection made, 3 when some
    trajectory exceeds it (they are listed in --json and --report), 2 on bad input.
    """
    a = SimpleNamespace(**kw)
    set_quiet(a.as_json)
    sample = _scenario(a.scenario, a.rgbd)
    scen = sample if a.n_paths is None else fresh_scenario(sample, a.n_paths, a.seed)
    _guard_outputs(a, scen)
    meta = None if a.force else _placement_meta(a.placement)
    if meta is not None and isinstance(meta.get("scenario"), dict):
        why = scenario_mismatch(meta["scenario"], sample)
        if why:
            raise InputError(f"placement {a.placement}: {why}; verify it on the scenario it "
                             f"was made for, or pass --force")
    env = build_environment(scen)
    if a.runs:  # the Monte Carlo's cost, before it starts (issue 29)
        steps = sum(t.n_steps for t in env.trajectories)
        check_work([(f"--runs {a.runs} Monte Carlo runs x {steps} steps of the "
                     f"{len(env.trajectories)} trajectories", float(a.runs) * steps)], "verify")
    xy, outside = _markers(a, scen, env)
    res = verify_placement(scen, xy, env=env, miss_prob=a.miss_prob, runs=a.runs, seed=a.seed,
                           show_progress=not a.as_json)
    summary, success = _summary(a, res, meta, scen, sample, outside)
    if a.report is not None:
        _write_report(a.report, res, {
            "scenario": scen.to_dict(), "placement": str(a.placement),
            "miss_prob": a.miss_prob, "runs": a.runs, "seed": a.seed,
            "cover_n": summary["cover_n"], "xi_m": res.xi_m, "n_violating": res.n_violating,
            "fresh_paths": summary.get("fresh_paths")})
        summary["report"] = str(a.report)
    if a.plot is not None:
        save_figure(plot_violations(env, xy, res.violations(), xi_m=res.xi_m), a.plot)
        summary["plot"] = str(a.plot)
    if a.as_json:
        summary["trajectories"] = [
            {"max_uncertainty_m": t.max_uncertainty_m, "n_landmarks_met": t.n_landmarks_met,
             "violation_rate": t.violation_rate, "success_zeta": float(p),
             "first_violation": t.first_violation}
            for t, p in zip(res.trajectories, success)]
        emit_json(summary)
    else:
        _echo(a, res, summary, scen, sample, len(xy))
    if res.n_violating:
        raise SystemExit(EXIT_VIOLATIONS)


def _guard_outputs(a, scen) -> None:
    """--report and --plot checked before any work (never an input, never another kind)."""
    inputs = [*scenario_input_files(scen), a.placement, meta_path(a.placement)]
    if a.report is not None:
        guard_output(a.report, option="--report", suffixes=(".csv",), inputs=inputs,
                     same_kind=_is_report, force=a.force)
    if a.plot is not None:
        guard_output(a.plot, option="--plot", suffixes=FIGURE_SUFFIXES,
                     inputs=[*inputs, a.report], same_kind=is_figure_file, force=a.force)


def _markers(a, scen, env):
    """The placement's marker coordinates, and which lie outside the free space (a
    warning). Candidate indices are checked against this scenario's candidates unless
    --force verifies the markers' coordinates on another scenario."""
    xy = read_placement_csv(a.placement, candidates_xy=None if a.force else env.candidates)
    outside = ~env.plan.contains(xy) if len(xy) else np.zeros(0, bool)
    if outside.any():
        i = int(np.argmax(outside))
        click.echo(f"warning: {int(outside.sum())} marker(s) of {a.placement} lie outside the "
                   f"free space of {scen.name} (first: row {i + 2}, ({xy[i, 0]:.2f}, "
                   f"{xy[i, 1]:.2f}) m); they are kept but a walker may never see them",
                   err=True)
    return xy, outside


def _summary(a, res, meta, scen, sample, outside):
    """The JSON summary (without the per-trajectory list) and 1 - zeta per trajectory."""
    summary = res.summary()
    cover_n = a.cover_n
    if cover_n is None:
        cover_n = _placement_cover_n(meta if meta is not None else
                                     _placement_meta_quiet(a.placement))
    m = np.array([t.n_landmarks_met for t in res.trajectories], dtype=np.int64)
    success = success_probability(m, cover_n, a.miss_prob) if m.size else np.zeros(0)
    summary["cover_n"] = cover_n
    summary["min_success_zeta"] = float(success.min()) if success.size else 1.0
    summary["violating"] = res.violations()
    summary["n_markers_outside"] = int(outside.sum())
    summary["paths"] = "fresh" if a.n_paths is not None else "scenario"
    summary["made_from_these_paths"] = _made_from_these_paths(meta, scen)
    if a.n_paths is not None:
        k, n = res.n_violating, len(res.trajectories)
        summary["fresh_paths"] = {
            "n_paths": n, "seed": a.seed, "n_violating": k, "confidence": a.confidence,
            "upper_bound": clopper_pearson_upper(k, n, a.confidence),
            "distribution": (f"paths of [trajectories] kind = {scen.trajectories.kind!r}, "
                             f"sampling = 'iid' (each an independent draw of {sample.name}'s "
                             f"generator; every detection made)")}
    return summary, success


def _echo(a, res, summary: dict, scen, sample, n_markers: int) -> None:
    """The human lines."""
    click.echo(f"{scen.name}: {n_markers} landmarks, {summary['n_trajectories']} trajectories, "
               f"max f(P) = {summary['max_uncertainty_m']:.4f} m (xi = {res.xi_m} m), "
               f"{summary['n_violating']} trajectories above xi"
               + ("" if res.violation_rate is None else
                  f"; Monte Carlo violation rate {res.violation_rate:.4f} "
                  f"(miss prob {a.miss_prob}, {a.runs} runs) against 1 - zeta >= "
                  f"{summary['min_success_zeta']:.4f} for n = {summary['cover_n']}"))
    for v in res.violations()[:10]:
        click.echo(f"  trajectory {v['trajectory']}: f(P) = {v['uncertainty_m']:.4f} m > xi "
                   f"first at step {v['step']} (t = {v['t_s']:.1f} s, x = {v['x_m']:.2f} m, "
                   f"y = {v['y_m']:.2f} m)")
    if res.n_violating > 10:
        click.echo(f"  ... and {res.n_violating - 10} more"
                   + (f" (all in {a.report})" if a.report else " (--report FILE lists all)"))
    fresh = summary.get("fresh_paths")
    if fresh is not None:
        click.echo(f"fresh paths: {fresh['n_violating']} of {fresh['n_paths']} (seed "
                   f"{a.seed}) above xi; with confidence {a.confidence:g}, at most "
                   f"{fresh['upper_bound']:.4g} of {sample.name}'s generator's paths exceed "
                   f"xi (one-sided Clopper-Pearson; the paths are i.i.d. draws of "
                   f"[trajectories] kind = {scen.trajectories.kind!r})")
    elif summary["made_from_these_paths"]:
        click.echo(f"note: these are the {len(res.trajectories)} paths the placement was "
                   f"made from, so this shows it holds on its sample only; "
                   f"--paths N --seed S checks it on fresh paths of the same generator",
                   err=True)


def _made_from_these_paths(meta: dict | None, scen) -> bool:
    """Did the placement's sidecar record exactly these trajectories (its sample)?"""
    made = (meta or {}).get("scenario")
    if not isinstance(made, dict):
        return False
    here = scen.to_dict()["trajectories"]
    there = dict(made.get("trajectories") or {})
    if there.get("path"):
        there["path"] = Path(str(there["path"])).name
    if here.get("path"):
        here = {**here, "path": Path(str(here["path"])).name}
    return there == here


def _placement_meta_quiet(placement) -> dict | None:
    """The sidecar for the cover factor only (with --force): unreadable means none."""
    try:
        return _placement_meta(placement)
    except InputError:
        return None
