"""The Python API's two ways to a placement, side by side on real coverage matrices.

``lpopt.solve(cov.problem, method)`` solves the clause matrix as it is; ``lpopt.place(cov,
method=...)`` (the pipeline of ``lpopt place``) first applies the exact reductions (identical
and dominated clauses merged or dropped, empty columns dropped) and maps the answer back.
Both are timed in one run, alternating, on the same cached coverage, and their objectives
compared (they must agree for the exact methods). Writes ``results/bench_api.csv`` and
prints the table. Usage::

    python experiments/bench_api.py [--scenarios corridor willow] [--methods highs greedy]
        [--repeats 3] [--out results/bench_api.csv]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

import lpopt
from lpopt._io import atomic_path
from lpopt.problem import check_feasible
from lpopt.provenance import write_meta

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> pd.DataFrame:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["corridor", "willow"])
    ap.add_argument("--methods", nargs="+", default=["highs", "greedy"])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "results" / "bench_api.csv"))
    args = ap.parse_args(argv)
    rows = []
    for name in args.scenarios:
        scen = lpopt.load_scenario(name).replace(rgbd={"enabled": False})
        cov = lpopt.coverage_for(scen, show_progress=False)
        for method in args.methods:
            times = {"solve": [], "place": []}
            objs = {}
            for _ in range(args.repeats):
                for way in ("solve", "place"):
                    t0 = time.perf_counter()
                    if way == "solve":
                        pl = lpopt.solve(cov.problem, method, seed=0)
                    else:
                        pl = lpopt.place(cov, cover_n=1, method=method, seed=0).placement
                    times[way].append(time.perf_counter() - t0)
                    assert check_feasible(cov.problem, pl.selected), (name, method, way)
                    objs[way] = pl.objective
            rows.append({"scenario": name, "sensors": "no_rgbd", "method": method,
                         "n_clauses": cov.n_clauses, "n_candidates": cov.n_candidates,
                         "nnz": int(cov.problem.nnz),
                         "solve_s": float(np.median(times["solve"])),
                         "place_s": float(np.median(times["place"])),
                         "ratio": float(np.median(times["solve"]) / np.median(times["place"])),
                         "objective_solve": objs["solve"], "objective_place": objs["place"],
                         "repeats": args.repeats})
    df = pd.DataFrame(rows)
    out = Path(args.out)
    with atomic_path(out) as tmp:
        df.to_csv(tmp, index=False, float_format="%.4g")
    write_meta(out, scenarios=args.scenarios, methods=args.methods, repeats=args.repeats,
               seed=0, note="median wall time of each way, alternating, same process")
    print(df.to_string(index=False))
    return df


if __name__ == "__main__":
    main()
