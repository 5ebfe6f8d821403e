"""``lpopt reproduce {table3,table4,all}``: the seed's tables, gaps and figures."""

from __future__ import annotations

import time

import click

from .._io import check_folder, guard_output, set_quiet
from ..tables import TIME_LIMIT_S, make_figures, output_files, run_table, write_table
from . import emit_json, main
from ._options import force_option, json_option, scheduler_option, seed_option, workers_option


@main.command("reproduce")
@click.argument("what", type=click.Choice(["table3", "table4", "all"]))
@click.option("--out", "out_dir", default="results", show_default=True,
              type=click.Path(file_okay=False), help="Folder for the CSV, LaTeX and PNG files.")
@workers_option(2)
@scheduler_option("Clause generation and the table cells")
@click.option("--time-limit", "time_limit_s", default=TIME_LIMIT_S, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="Time limit of each exact solve [s].")
@seed_option(0, "every solver")
@click.option("--no-cache", is_flag=True, help="Rebuild every coverage matrix.")
@click.option("--no-figures", is_flag=True, help="Tables only.")
@force_option("in --out (a table3.csv of another kind)")
@json_option
def reproduce_cmd(what, out_dir, workers, scheduler, time_limit_s, seed, no_cache, no_figures,
                  force, as_json):
    """Recompute the seed's Table III (corridor) and/or Table IV (Willow, clinic) with exact optima.

    Every file it would write in --out is checked first, like every command's output: a
    file there that lpopt did not write is replaced only with --force.
    """
    set_quiet(as_json)
    tables = ["table3", "table4"] if what == "all" else [what]
    check_folder(out_dir, folder=True)
    for table in tables:
        for path, same_kind in output_files(table, out_dir, figures=not no_figures):
            guard_output(path, option="--out", same_kind=same_kind, force=force,
                         sidecar=False)
    report = {}
    for table in tables:
        t0 = time.perf_counter()
        run = run_table(table, workers=workers, scheduler=scheduler, use_cache=not no_cache,
                        time_limit_s=time_limit_s, seed=seed, show_progress=not as_json)
        df = run.frame
        files = write_table(run, out_dir)
        if not no_figures:
            files += make_figures(run, out_dir)
        elapsed = time.perf_counter() - t0
        report[table] = {"files": [str(f) for f in files], "runtime_s": round(elapsed, 2),
                         "all_optimal": bool((df["ilp_status"] == "OPTIMAL").all())}
        if not as_json:
            cols = ["scenario", "sensors", "cover_n", "paper", "greedy", "greedy_ties_min",
                    "greedy_ties_max", "greedy_reduced", "greedy_prune", "lp_round", "ilp",
                    "ilp_status", "best_bound", "gap_greedy_pct"]
            names = ", ".join(part.base.name for part in run.buildings)
            click.echo(f"{table} ({names}) in {elapsed:.1f} s")
            click.echo(df[cols].to_string(index=False))
            click.echo("wrote " + ", ".join(str(f) for f in files))
    if as_json:
        emit_json(report)
