"""Check exact placements by simulation and measure the slack of the clause model.

For every scenario and sensor configuration: the ``highs`` placement at cover factor 1 is
run through the full EKF (:func:`lpopt.verify.verify_placement`); then each landmark is
removed in turn and the EKF run again. A removal that makes some trajectory exceed xi shows
the landmark is needed by the full EKF too; the other removals are the slack of the clause
model (clauses assume a reset at every start: docs/model.md, "Reset covariance"). Also
reports the mean distance of the placed landmarks from the nearest wall. Writes
``results/verify_placements.csv``.

With ``--table4`` it verifies every exact placement behind the committed
``results/table4.csv`` instead (every building of ``lpopt.tables.TABLES["table4"]``, both
sensor configurations, n = 1..7), without the removals, and writes
``results/verify_table4.csv``. The placements are the answers ``lpopt reproduce table4``
left in the solve cache (same reduced problem, method, seed and time limit, read from
``table4.meta.json``); HiGHS's answer at a time limit depends on the machine's speed, so a
re-solve of a LIMIT_REACHED cell is not guaranteed to give the table's placement. Each
cell's count and status are checked against the table: a difference fails the run (exit 4).

Usage::

    python experiments/verify_placements.py [--scenarios corridor willow] [--out ...]
    python experiments/verify_placements.py --table4 [--scenarios clinic --out ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from lpopt._io import atomic_path
from lpopt.placement import coverage_for, place_on_coverage
from lpopt.provenance import write_meta
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.verify import verify_placement

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=None,
                    help="default corridor willow, or with --table4 every Table IV building")
    ap.add_argument("--cover", type=int, default=1)
    ap.add_argument("--out", default=None,
                    help="CSV to write (default results/verify_placements.csv, or "
                         "results/verify_table4.csv with --table4)")
    ap.add_argument("--table4", action="store_true",
                    help="verify every exact Table IV placement (n = 1..7), no removals")
    ap.add_argument("--table", default=str(ROOT / "results" / "table4.csv"),
                    help="with --table4: the Table IV CSV (and its .meta.json) whose "
                         "placements are verified")
    ap.add_argument("--solver-version", default=None,
                    help="with --table4: read the solve cache under this solver code hash "
                         "(lpopt.cache.solver_version of the run that made the table; "
                         "default the table's meta, else today's code)")
    ap.add_argument("--cache-dir", default=None,
                    help="with --table4: the cache of the lpopt reproduce run that made the "
                         "table (default lpopt's, $LPOPT_CACHE_DIR)")
    args = ap.parse_args(argv)
    if args.table4:
        return verify_table4(args)
    if args.scenarios is None:
        args.scenarios = ["corridor", "willow"]
    if args.out is None:
        args.out = str(ROOT / "results" / "verify_placements.csv")
    rows, scenarios = [], {}
    for name in args.scenarios:
        base = load_scenario(name)
        scenarios[name] = base.to_dict()
        env = build_environment(base)
        for rgbd in (False, True):
            scen = with_sensors(base, rgbd)
            cov = coverage_for(scen, env=env, workers=2, show_progress=False)
            sel = place_on_coverage(cov, cover_n=args.cover, method="highs").placement.selected
            xy = cov.candidates[sel]
            t0 = time.perf_counter()
            full = verify_placement(scen, xy, env=env, show_progress=False)
            needed = 0
            for i in range(len(xy)):
                res = verify_placement(scen, np.delete(xy, i, axis=0), env=env,
                                       show_progress=False)
                needed += res.n_violating > 0
            wall_d = env.plan.clearance(xy) if len(xy) else np.zeros(0)
            row = dict(scenario=name, sensors="rgbd" if rgbd else "no_rgbd",
                       cover_n=args.cover, n_landmarks=len(xy), xi_m=scen.placement.xi_m,
                       max_uncertainty_m=round(full.max_uncertainty_m, 5),
                       n_violating=full.n_violating,
                       removals_violating=int(needed),
                       removals_slack=int(len(xy) - needed),
                       mean_wall_distance_m=round(float(np.mean(wall_d)), 3) if len(xy) else None,
                       n_trajectories=len(full.trajectories),
                       verify_s=round(time.perf_counter() - t0, 2))
            rows.append(row)
            print(row, file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    with atomic_path(args.out) as tmp:
        df.to_csv(tmp, index=False)
    write_meta(args.out, script="experiments/verify_placements.py", args=vars(args),
               method="highs", seed=0, scenarios=scenarios)
    print(df.to_string(index=False))
    return 0


def _table4_expected(table: Path) -> tuple[pd.DataFrame, dict]:
    """The committed Table IV (``table``) and its ``.meta.json``: what to verify against."""
    import json

    meta_file = table.with_suffix(".meta.json")
    try:
        frame = pd.read_csv(table)
        meta = json.loads(meta_file.read_text())
    except (OSError, ValueError) as exc:
        raise SystemExit(f"{table}: cannot read the table or its {meta_file.name}: {exc}")
    return frame.set_index(["scenario", "sensors", "cover_n"]), meta


def _comparable(d):
    """A scenario dict with file paths cut to their names (repositories differ in place)."""
    if isinstance(d, dict):
        return {k: (Path(v).name if k.endswith("path") and isinstance(v, str) else _comparable(v))
                for k, v in d.items()}
    return d


def _table_answer(cov, prepared, *, method, seed, time_limit, cache_dir, key_version,
                  options=None):
    """The exact answer of one table cell: (placement in candidate indices, its source).

    Under the current solver code (``key_version`` None or equal to
    :func:`lpopt.cache.solver_version`) the solve cache is read and a miss is solved again
    (source ``solved (N s)``). Under another code's ``key_version`` (the table's, when the
    solvers have changed since) the entry stored under that hash is read and a miss is
    not solved (placement None): an answer of today's code under the old key would be a
    different placement.
    """
    import dataclasses

    from lpopt import cache

    target = prepared.problem_for(method)
    own = key_version in (None, cache.solver_version())
    current = cache.solver_version
    if not own:
        cache.solver_version = lambda: key_version
    try:
        path = cache.solve_path(target, method, seed=seed, time_limit=time_limit,
                                options=options, cache_dir=cache_dir)
    finally:
        cache.solver_version = current
    if not own:
        pl = cache.load_placement(path, target) if path.exists() else None
        if pl is None or pl.selected is None:
            return None, f"not in the solve cache under solver version {key_version}"
        return dataclasses.replace(pl, selected=prepared.candidates_of(method, pl.selected)), \
            "solve cache"
    hit = path.exists()
    t0 = time.perf_counter()
    pl = place_on_coverage(cov, method=method, prepared=prepared, seed=seed,
                           time_limit=time_limit, options=options, use_cache=True,
                           cache_dir=cache_dir).placement
    return pl, "solve cache" if hit else f"solved ({time.perf_counter() - t0:.0f} s)"


def verify_table4(args) -> int:
    """Every exact placement behind the committed Table IV through the full EKF.

    The placements are those of ``lpopt reproduce table4``: the same exact method, its
    options, seed and time limit (read from ``table4.meta.json``), on the same reduced problems, from the solve
    cache that run filled (``--cache-dir``; a cell whose HiGHS answer is not cached is solved
    again, and a cell stopped by its time limit need not come out the same; the key holds
    a hash of the solver code, so any change under ``lpopt/solvers`` since the table
    misses). Every cell's problem sizes (candidates, clauses, reduced rows), count and
    status are compared with ``table4.csv``; any difference, or a scenario whose
    parameters differ from the table's, fails the run (exit 4) after the CSV is written.
    A placement equal to an earlier cell's (the empty RGB-D ones) is simulated once; its
    later rows say ``simulated = False`` and repeat that result.
    """
    from lpopt import cache
    from lpopt.placement import prepare_cover
    from lpopt.tables import TABLES

    table = Path(args.table)
    expected, meta = _table4_expected(table)
    method = meta["methods"]["ilp"]
    seed = int(meta["seed"])
    time_limit = float(meta["time_limit_s_per_exact_solve"])
    # the exact method's options of the table's run (part of the solve cache key)
    options = (meta.get("method_options") or {}).get(method)
    # the solver code hash of the table's run (its solve cache keys): recorded by
    # lpopt.tables.write_table, else --solver-version, else today's
    key_version = args.solver_version or meta.get("solver_version")
    out = args.out or str(ROOT / "results" / "verify_table4.csv")
    rows, scenarios, problems = [], {}, []
    for name in args.scenarios or TABLES["table4"].scenarios:
        base = load_scenario(name)
        scenarios[name] = base.to_dict()
        env = build_environment(base)
        for rgbd in (False, True):
            sensors = "rgbd" if rgbd else "no_rgbd"
            scen = with_sensors(base, rgbd)
            recorded = meta["scenarios"].get(f"{name}/{sensors}")
            if recorded is None or _comparable(recorded) != _comparable(scen.to_dict()):
                problems.append(f"{name}/{sensors}: scenario differs from {table.name}'s")
            cov = coverage_for(scen, env=env, workers=2, cache_dir=args.cache_dir,
                               show_progress=False)
            verified = {}  # placement -> result: equal placements are simulated once
            for n in range(1, 8):
                prepared = prepare_cover(cov, n)
                pl, source = _table_answer(cov, prepared, method=method, seed=seed,
                                           time_limit=time_limit, cache_dir=args.cache_dir,
                                           key_version=key_version, options=options)
                if pl is None:
                    problems.append(f"{name}/{sensors} n = {n}: {source}")
                    rows.append(dict(scenario=name, sensors=sensors, cover_n=n,
                                     source=source))
                    continue
                sel = tuple(int(i) for i in pl.selected)
                t0 = time.perf_counter()
                simulated = sel not in verified
                if simulated:
                    verified[sel] = verify_placement(scen, cov.candidates[list(sel)],
                                                     env=env, show_progress=False)
                full = verified[sel]
                # the problem's sizes (same clauses?) and the answer's count and status
                mine = {"n_candidates": cov.n_candidates, "n_clauses": cov.n_clauses,
                        "n_rows_reduced": prepared.problem_for(method).n_rows,
                        "ilp": len(sel), "ilp_status": pl.status.name}
                try:
                    want = expected.loc[(name, sensors, n)]
                    theirs = {k: (str(want[k]) if k == "ilp_status" else int(want[k]))
                              for k in mine}
                except KeyError:
                    theirs = dict.fromkeys(mine)
                want_n, want_status = theirs["ilp"], theirs["ilp_status"]
                match = mine == theirs
                if not match:
                    problems.append(f"{name}/{sensors} n = {n}: verified " + ", ".join(
                        f"{k} {mine[k]} ({table.name}: {theirs[k]})" for k in mine
                        if mine[k] != theirs[k]))
                row = dict(scenario=name, sensors=sensors, cover_n=n,
                           n_landmarks=len(sel), status=pl.status.name,
                           table4_ilp=want_n, table4_status=want_status, matches_table4=match,
                           source=source,
                           xi_m=scen.placement.xi_m,
                           max_uncertainty_m=round(full.max_uncertainty_m, 5),
                           n_violating=full.n_violating,
                           n_trajectories=len(full.trajectories),
                           simulated=simulated,
                           verify_s=round(time.perf_counter() - t0, 2))
                rows.append(row)
                print(row, file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    with atomic_path(out) as tmp:
        df.to_csv(tmp, index=False)
    write_meta(out, script="experiments/verify_placements.py --table4", args=vars(args),
               method=method, seed=seed, time_limit_s=time_limit, scenarios=scenarios,
               table=str(table.resolve().relative_to(ROOT)) if table.resolve().is_relative_to(ROOT)
               else str(table), table_code_version=meta.get("code_version"),
               solver_version=key_version or cache.solver_version())
    print(df.to_string(index=False))
    for p in problems:
        print(f"error: {p}", file=sys.stderr)
    if problems:
        print(f"error: {len(problems)} cell(s) do not match {table}: these are not the "
              f"table's placements", file=sys.stderr)
        return 4
    return 0 if (df.n_violating == 0).all() else 3


if __name__ == "__main__":
    raise SystemExit(main())
