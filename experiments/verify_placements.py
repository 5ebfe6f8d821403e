"""Check exact placements by simulation and measure the slack of the clause model.

For every scenario and sensor configuration: the ``highs`` placement at cover factor 1 is
run through the full EKF (:func:`lpopt.verify.verify_placement`); then each landmark is
removed in turn and the EKF run again. A removal that makes some trajectory exceed xi shows
the landmark is needed by the full EKF too; the other removals are the slack of the clause
model (clauses assume a reset at every start: docs/model.md, "Reset covariance"). Also
reports the mean distance of the placed landmarks from the nearest wall. Writes
``results/verify_placements.csv``.

With ``--table4`` it verifies every exact placement of Table IV instead (every building of
``lpopt.tables.TABLES["table4"]``, both sensor configurations, n = 1..7, the same solves as
``lpopt reproduce table4``: seed 0, its time limit, the solve cache), without the removals,
and writes ``results/verify_table4.csv``.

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


def verify_table4(args) -> int:
    """Every exact placement of Table IV through the full EKF: 0 violating trajectories?"""
    from lpopt.placement import prepare_cover
    from lpopt.tables import TABLES

    out = args.out or str(ROOT / "results" / "verify_table4.csv")
    time_limit = 60.0  # lpopt reproduce's default, so the solves come from its cache
    rows, scenarios = [], {}
    for name in args.scenarios or TABLES["table4"].scenarios:
        base = load_scenario(name)
        scenarios[name] = base.to_dict()
        env = build_environment(base)
        for rgbd in (False, True):
            scen = with_sensors(base, rgbd)
            cov = coverage_for(scen, env=env, workers=2, show_progress=False)
            for n in range(1, 8):
                pl = place_on_coverage(cov, method="highs", prepared=prepare_cover(cov, n),
                                       seed=0, time_limit=time_limit,
                                       use_cache=True).placement
                xy = cov.candidates[pl.selected]
                t0 = time.perf_counter()
                full = verify_placement(scen, xy, env=env, show_progress=False)
                row = dict(scenario=name, sensors="rgbd" if rgbd else "no_rgbd", cover_n=n,
                           n_landmarks=len(xy), status=pl.status.name,
                           xi_m=scen.placement.xi_m,
                           max_uncertainty_m=round(full.max_uncertainty_m, 5),
                           n_violating=full.n_violating,
                           n_trajectories=len(full.trajectories),
                           verify_s=round(time.perf_counter() - t0, 2))
                rows.append(row)
                print(row, file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    with atomic_path(out) as tmp:
        df.to_csv(tmp, index=False)
    write_meta(out, script="experiments/verify_placements.py --table4", args=vars(args),
               method="highs", seed=0, time_limit_s=time_limit, scenarios=scenarios)
    print(df.to_string(index=False))
    return 0 if (df.n_violating == 0).all() else 3


if __name__ == "__main__":
    raise SystemExit(main())
