"""``lpopt plot``: draw a scenario, a placement on it, f(P) along a path, or clause counts."""

from __future__ import annotations

import time

import click
import numpy as np

from .._io import guard_output, set_quiet
from ..errors import InputError
from ..markers import marker_table
from ..placement import coverage_for
from ..plotting import (
    FIGURE_SUFFIXES,
    is_figure_file,
    plot_environment,
    plot_heatmap,
    plot_markers,
    plot_trace,
    save_figure,
)
from ..provenance import meta_path
from ..scenario import (
    build_environment,
    load_scenario,
    scenario_input_files,
    with_sensors,
)
from ..verify import trace_trajectory
from . import emit_json, main
from ._options import force_option, json_option
from ._markers import placement_markers, placement_scenario

__all__ = ["plot_cmd"]


@main.command("plot")
@click.argument("scenario")
@click.option("--out", "out", required=True, type=click.Path(dir_okay=False),
              help="Output image; the format follows the suffix: .png, .pdf, .svg, .jpg.")
@click.option("--placement", "placement", type=click.Path(dir_okay=False), default=None,
              help="Draw the markers of this placement CSV over the plan.")
@click.option("--ids", is_flag=True,
              help="With --placement: write each marker's ID (its row, 0-based) and, within "
                   "--near-wall of a wall, its distance from the wall.")
@click.option("--rooms", is_flag=True,
              help="With --placement: fill and label the rooms.")
@click.option("--near-wall", "near_wall", type=click.FloatRange(min=0), default=1.0,
              show_default=True,
              help="With --placement: markers this close to a wall [m] get a dotted line to "
                   "it (and with --ids the distance).")
@click.option("--trace", "trace", type=click.Path(dir_okay=False), default=None,
              help="Plot f(P) along --trajectory against xi with the markers of this "
                   "placement CSV (the full EKF of `verify`), detections marked.")
@click.option("--trajectory", "trajectory", type=click.IntRange(min=0), default=None,
              help="With --trace: the trajectory's index (0-based, as `verify` reports it).")
@click.option("--heatmap", is_flag=True,
              help="Colour each candidate by how many clauses it covers (the cached coverage "
                   "of `place`).")
@click.option("--rgbd/--no-rgbd", default=None,
              help="Sensors for --trace and --heatmap (default: as the placement was made, "
                   "else as the scenario says).")
@click.option("--trajectories", "n_traj", type=click.IntRange(min=0), default=50,
              show_default=True, help="How many trajectories to draw (the plain plot).")
@click.option("--dpi", type=click.IntRange(min=10, max=1200), default=150, show_default=True,
              help="Resolution of a raster image (PNG) [dots per inch]; vector formats "
                   "ignore it.")
@click.option("--no-cache", is_flag=True, help="With --heatmap: rebuild the coverage matrix.")
@force_option()
@json_option
def plot_cmd(scenario: str, out: str, placement, ids, rooms, near_wall, trace, trajectory,
             heatmap, rgbd, n_traj: int, dpi: int, no_cache, force: bool,
             as_json: bool) -> None:
    """Draw SCENARIO (built-in name or TOML path): map, walls, rooms, candidates, trajectories.

    Rooms the room-to-room planner cannot reach are drawn cross-hatched in red and listed in
    the summary (``n_rooms_unreachable``, ``unreachable_rooms``). With --placement, the
    markers instead; with --trace and --trajectory, f(P) along one trajectory; with
    --heatmap, the clauses each candidate covers.
    """
    if as_json:
        set_quiet(True)
    modes = [m for m, on in (("--placement", placement is not None),
                             ("--trace", trace is not None), ("--heatmap", heatmap)) if on]
    if len(modes) > 1:
        raise InputError(f"{' and '.join(modes)}: choose one kind of plot")
    if (trace is None) != (trajectory is None):
        raise InputError("--trace and --trajectory: give both (the placement and the index "
                         "of the trajectory to follow)")
    for flag, on in (("--ids", ids), ("--rooms", rooms)):
        if on and placement is None:
            raise InputError(f"{flag}: only with --placement")
    source = placement if placement is not None else trace
    if source is not None:
        scen, _ = placement_scenario(scenario, source, rgbd)
        inputs = [*scenario_input_files(scen), source, meta_path(source)]
    else:
        scen = with_sensors(load_scenario(scenario), rgbd)
        inputs = scenario_input_files(scen)
    guard_output(out, suffixes=FIGURE_SUFFIXES, inputs=inputs, same_kind=is_figure_file,
                 force=force)
    t0 = time.perf_counter()
    env = build_environment(scen)
    build_s = time.perf_counter() - t0
    summary = {**env.summary(), "out": str(out), "build_runtime_s": round(build_s, 3)}
    if placement is not None:
        xy, cand = placement_markers(placement, env)
        table = marker_table(env.plan, xy, candidates=cand)
        fig = plot_markers(env, table, ids=ids, rooms=rooms, near_wall_m=near_wall)
        summary.update(kind="placement", n_markers=len(table),
                       n_near_wall=int((table["wall_distance_m"] <= near_wall).sum()))
        line = f"{len(table)} markers ({summary['n_near_wall']} within {near_wall:g} m of a wall)"
    elif trace is not None:
        xy, _ = placement_markers(trace, env)
        tr = trace_trajectory(scen, xy, trajectory, env=env)
        fig = plot_trace(env, tr, xy)
        seen = np.unique(tr.detection_landmarks)
        summary.update(kind="trace", trajectory=trajectory, n_markers=len(xy),
                       n_steps=int(tr.uncertainty_m.size),
                       max_uncertainty_m=float(np.max(tr.uncertainty_m)), xi_m=tr.xi_m,
                       n_detection_steps=int(np.unique(tr.detection_steps).size),
                       markers_seen=[int(i) for i in seen],
                       first_violation=tr.first_violation)
        line = (f"trajectory {trajectory}: max f(P) = {summary['max_uncertainty_m']:.4f} m "
                f"(xi = {tr.xi_m:g} m), {seen.size} marker{'' if seen.size == 1 else 's'} seen")
    elif heatmap:
        cov = coverage_for(scen, env=env, use_cache=not no_cache, show_progress=not as_json)
        counts = cov.problem.col_sizes
        fig = plot_heatmap(env, counts)
        summary.update(kind="heatmap", n_clauses=cov.n_clauses,
                       max_clauses_per_candidate=int(counts.max()) if counts.size else 0,
                       n_candidates_covering_none=int((counts == 0).sum()))
        line = (f"{cov.n_clauses} clauses, up to {summary['max_clauses_per_candidate']} per "
                f"candidate, {summary['n_candidates_covering_none']} candidates cover none")
    else:
        fig = plot_environment(env, n_trajectories=n_traj)
        summary["kind"] = "environment"
        unreachable = summary["unreachable_rooms"]
        line = (f"{summary['free_area_m2']:.1f} m^2 free, {summary['n_rooms']} "
                f"rooms ({len(unreachable)} unreachable"
                f"{': ' + ', '.join(unreachable) if unreachable else ''}), "
                f"{summary['n_walls']} walls, {summary['n_candidates']} candidates, "
                f"{summary['n_trajectories']} trajectories (mean {summary['mean_steps']:.0f} "
                f"steps), built in {build_s:.1f} s")
    save_figure(fig, out, dpi=dpi)
    if as_json:
        emit_json(summary)
    else:
        click.echo(f"wrote {out}: {line}")
