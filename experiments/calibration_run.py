"""How Table III's no-RGB-D cells (n = 1..7) move across the calibrated run of xi_m.

The calibration (experiments/calibrate.py) fixes xi_m on the n = 1 cell only: every xi_m of
the run on which the seed's greedy gives the paper's 12 is equally good there. This script
shows what the other cells do across that run and just beyond it (the seed's greedy and the
optimum), so the reader sees how much of the n >= 2 agreement the choice inside the run
decides; calibrate.py takes the middle of the widest stretch with one seed-greedy row.
Writes ``results/calibration_run.csv`` (+ ``.meta.json``).

Usage::

    python experiments/calibration_run.py [--xi 0.392 0.393 ... 0.416]
        (default: every mm from 0.392 to 0.416 m and the calibrated xi_m)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from lpopt._io import atomic_path
from lpopt.config import PlacementConfig
from lpopt.placement import coverage_for, place_on_coverage, prepare_cover
from lpopt.provenance import write_meta
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.tables import paper_counts

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--xi", nargs="+", type=float,
                    default=None,
                    help="the xi_m values (default 0.392 to 0.416 m, every 0.001 m, and the "
                         "calibrated value)")
    ap.add_argument("--out", default=str(ROOT / "results" / "calibration_run.csv"))
    args = ap.parse_args(argv)
    if args.xi is None:
        args.xi = sorted({round(0.392 + 0.001 * i, 3) for i in range(25)}
                         | {PlacementConfig().xi_m})
    p = paper_counts()
    paper = p[(p.table == "III") & (p.sensors == "no_rgbd")].set_index("cover_n").landmarks
    base = with_sensors(load_scenario("corridor"), False)
    env = build_environment(base)
    rows = []
    for xi in args.xi:
        scen = base.replace(placement={"xi_m": xi})
        cov = coverage_for(scen, env=env, workers=2, show_progress=False)
        for n in range(1, 8):
            pr = prepare_cover(cov, n)
            g = len(place_on_coverage(cov, method="seed-greedy", prepared=pr).placement.selected)
            ex = place_on_coverage(cov, method="highs", prepared=pr, use_cache=True).placement
            rows.append(dict(xi_m=xi, cover_n=n, paper=int(paper[n]), seed_greedy=g,
                             deviation_pct=round(100 * (g - paper[n]) / paper[n], 1),
                             optimum=len(ex.selected), optimum_status=ex.status.name))
            print(rows[-1], file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    with atomic_path(args.out) as tmp:
        df.to_csv(tmp, index=False)
    write_meta(args.out, script="experiments/calibration_run.py", args=vars(args), seed=0,
               scenario=base.to_dict(), methods={"seed_greedy": "seed-greedy",
                                                 "optimum": "highs"})
    print(df.pivot(index="xi_m", columns="cover_n", values="seed_greedy").to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
