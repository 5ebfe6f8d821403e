"""HiGHS's LP relaxation of one coverage problem with simplex, IPM and PDLP, side by side.

For a coverage ``.npz`` (:func:`lpopt.problem_io.load_problem`) or an OR-Library file
(:func:`lpopt.orlib.read_orlib`), reduced first (:func:`lpopt.reduce.reduce_problem`), solves
the LP relaxation ``min c.x, A x >= need, 0 <= x <= 1`` once per algorithm in the same run
and prints, per algorithm, HiGHS's model status, the LP value (only when HiGHS reports the
LP optimal), a certified bound (the Lagrangian value of its clipped row duals, valid
whatever the algorithm's tolerances), iterations and wall-clock seconds. Every solve is
:func:`lpopt.solvers.lp.lp_relaxation`, the one the Lagrangian method's LP start uses.
Nothing is written to disk unless ``--csv`` is given.

Usage::

    .venv/bin/python experiments/bench_lp_algorithms.py PATH [--unit-costs] [--cover N]
        [--time-limit 60] [--algorithms simplex ipm ipm-nox pdlp hipo] [--threads 1]
        [--csv results/lp_algorithms.csv]

HiGHS is warmed up on a tiny problem first so that no start-up cost is measured.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from lpopt._io import atomic_open
from lpopt.orlib import read_orlib
from lpopt.problem import CoverageProblem
from lpopt.problem_io import load_problem
from lpopt.provenance import write_meta
from lpopt.reduce import reduce_problem
from lpopt.solvers.lp import lp_relaxation, new_highs

#: Benchmark variants: name -> (``lp_relaxation`` algorithm, crossover). ``ipm-nox`` is what
#: the Lagrangian method's LP start uses (its duals certify through L(u) without a vertex).
LP_ALGORITHMS = {"simplex": ("simplex", False), "ipm": ("ipm", True),
                 "ipm-nox": ("ipm", False), "pdlp": ("pdlp", False), "hipo": ("hipo", False)}


def _load(path: Path, unit_costs: bool, cover: int | None) -> CoverageProblem:
    problem = load_problem(path).problem if path.suffix == ".npz" else read_orlib(path)
    if unit_costs:
        problem = problem.unit_costs()
    if cover is not None:
        problem = problem.with_cover(cover)[0]
    return problem


def solve_lp(problem: CoverageProblem, algorithm: str, *, time_limit: float | None,
             threads: int | None) -> dict:
    """One LP solve by :func:`lpopt.solvers.lp.lp_relaxation` with ``algorithm``'s settings."""
    name, crossover = LP_ALGORITHMS[algorithm]
    lp = lp_relaxation(problem, name, time_limit=time_limit, crossover=crossover,
                       threads=threads)
    return {"algorithm": algorithm, "status": lp.status, "value": lp.value,
            "certified_bound": lp.bound,
            **{f"{k}_iterations": lp.iterations[k]
               for k in ("simplex", "ipm", "pdlp", "crossover")},
            "seconds": lp.seconds}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("path", type=Path, help="coverage .npz or OR-Library scp*/rail* file")
    ap.add_argument("--unit-costs", action="store_true", help="set every cost to 1")
    ap.add_argument("--cover", type=int, default=None, help="cover factor n (need min(n, |row|))")
    ap.add_argument("--time-limit", type=float, default=None, help="seconds per LP")
    ap.add_argument("--threads", type=int, default=None, help="HiGHS threads")
    ap.add_argument("--csv", type=Path, default=None, help="also write the rows to this CSV")
    ap.add_argument("--algorithms", nargs="+", default=list(LP_ALGORITHMS),
                    choices=list(LP_ALGORITHMS))
    args = ap.parse_args(argv)

    problem = _load(args.path, args.unit_costs, args.cover)
    red = reduce_problem(problem)
    p = red.problem
    print(f"{args.path.name}{' (unit costs)' if args.unit_costs else ''}: "
          f"{red.n_rows_before} x {red.n_cols_before} -> reduced {p.n_rows} x {p.n_cols}, "
          f"nnz {p.csc.nnz}; HiGHS {new_highs().version()}")
    for algorithm in args.algorithms:  # warm-up, not measured
        solve_lp(CoverageProblem([[1, 1, 0], [0, 1, 1]]), algorithm, time_limit=None,
                 threads=args.threads)
    rows = [solve_lp(p, a, time_limit=args.time_limit, threads=args.threads)
            for a in args.algorithms]
    head = (f"{'algorithm':<9} {'status':<12} {'LP value':>14} {'certified':>14} "
            f"{'iterations':>22} {'seconds':>9}")
    print(head)
    print("-" * len(head))
    for r in rows:
        its = (f"spx {r['simplex_iterations']} ipm {r['ipm_iterations']} "
               f"pdlp {r['pdlp_iterations']} x {r['crossover_iterations']}")
        cert = "-" if r["certified_bound"] is None else f"{r['certified_bound']:.6f}"
        value = "-" if r["value"] is None else f"{r['value']:.6f}"
        print(f"{r['algorithm']:<9} {r['status']:<12} {value:>14} {cert:>14} "
              f"{its:>22} {r['seconds']:>9.3f}")
    if args.csv is not None:
        with atomic_open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=["problem", "n_rows", "n_cols", "nnz",
                                               *rows[0].keys()])
            w.writeheader()
            for r in rows:
                w.writerow({"problem": args.path.name, "n_rows": p.n_rows, "n_cols": p.n_cols,
                            "nnz": p.csc.nnz, **r})
        write_meta(args.csv, problem=str(args.path), unit_costs=args.unit_costs,
                   cover=args.cover, time_limit_s=args.time_limit, threads=args.threads,
                   note="wall-clock on a shared 2-core machine")
    return 0


if __name__ == "__main__":
    sys.exit(main())
