"""OR-Library benchmark of the ``lagrangian`` method against Google OR-Tools' set-cover solver.

Every instance of the OR-Library folder (sets 4, 5, 6, A, E, cyc, rail516), with the costs of
the file and with unit costs, is solved at the same wall-clock budget by

- ``lagrangian``: :func:`lpopt.solvers.solve` with ``time_limit``;
- ``ortools-greedy``: OR-Tools' ``GreedySolutionGenerator`` (runs in milliseconds);
- ``ortools-gls``: OR-Tools' greedy, then its ``GuidedLocalSearch`` for the rest of the budget.

OR-Tools' GLS has no time limit in its Python API, only an iteration count, and calling
``next_solution`` again on the same object can return a placement that leaves elements
uncovered (OR-Tools 9.15), so it runs as one call whose iteration count comes from a short
calibration run on the same instance (iterations per second times the budget left after
the greedy). Its actual runtime is in the CSV: the iteration rate drifts after the short
calibration, so GLS runs somewhat shorter or longer than the budget (on the committed
10 s run: 7-15 s with unit costs, 9-29 s with file costs, which favours OR-Tools; given
24-40 s it did not improve on scp61, scp64, scpa1 with unit costs). Every placement is
re-checked with :func:`lpopt.problem.check_feasible`; model building and file reading are
not timed.

Writes a CSV (one row per instance, cost variant and method) and prints the mean gap to
the best known value per set, side by side. OR-Tools is optional (``pip install
'lpopt[bench]'``): without it its columns are skipped with a message.

Usage::

    python experiments/bench_lagrangian.py --data DIR [--time-limit 10]
        [--out results/bench_lagrangian.csv] [--costs file unit] [--instances scp41 ...]
        [--seed 0]

``DIR`` holds J. E. Beasley's OR-Library files ``scp*.txt``/``rail516.txt`` and
``optima.csv`` (columns instance, costs, best_known).
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import re
import sys
import time
from pathlib import Path

import numpy as np
from _orlib_common import (  # this folder: what the OR-Library benchmarks share
    fmt,
    load_best_known,
    ortools_model,
    ortools_module,
    run_ortools,
    set_of,
)

from lpopt._io import atomic_open
from lpopt.orlib import read_orlib
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.solvers import solve

HERE = Path(__file__).resolve()
DEFAULT_OUT = HERE.parents[1] / "results" / "bench_lagrangian.csv"
COLUMNS = ["instance", "set", "costs", "best_known", "method", "status", "objective",
           "lower_bound", "gap_to_best_pct", "runtime_s", "time_to_best_s", "time_limit_s",
           "seed", "n_rows", "n_cols", "note"]
METHODS = ["lagrangian", "ortools-gls", "ortools-greedy"]
SETS = ["4", "5", "6", "a", "e", "cyc", "rail"]
WHERE = ("The files are J. E. Beasley's OR-Library set-covering instances "
         "(http://people.brunel.ac.uk/~mastjjb/jeb/orlib/scpinfo.html; a copy is in the "
         "GitHub repository pinam45/USCP_instances, folder OR-Library/), with an optima.csv "
         "of best known values (columns instance,costs,best_known; from "
         "fontanf/setcoveringsolver, data/data.csv).")

logger = logging.getLogger("bench_lagrangian")


def _natural_key(path: Path):
    name = path.stem
    digits = re.findall(r"\d+", name)
    s = set_of(name)
    tail = int(digits[-1]) if digits else 0
    if s.isdigit():
        tail = int(name[len("scp") + 1:] or 0)
    return (SETS.index(s) if s in SETS else len(SETS), tail, name)


def best_known_for(best: dict, problem_file: CoverageProblem, name: str, kind: str):
    bk = best.get((name, kind))
    if bk is None and kind == "file" and problem_file.has_unit_costs:
        bk = best.get((name, "unit"))   # the file's costs are all 1 (set cyc)
    return bk


# ------------------------------------------------------------------ runs

def warm_up() -> None:
    """Load the compiled numba kernels outside every timing."""
    p = CoverageProblem(np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]]), costs=[1.0, 2.0, 1.5])
    solve(p, "lagrangian", seed=0, options={"max_iterations": 200})
    solve(p.with_cover(2)[0], "lagrangian", seed=0, options={"max_iterations": 200,
                                                              "core": True})


def run(data: Path, instances, cost_kinds, time_limit: float, seed: int, sc) -> list[dict]:
    best = load_best_known(data)
    files = sorted(list(data.glob("scp*.txt")) + list(data.glob("rail*.txt")),
                   key=_natural_key)
    if instances:
        wanted = set(instances)
        files = [f for f in files if f.stem in wanted]
        missing = wanted - {f.stem for f in files}
        if missing:
            raise SystemExit(f"bench_lagrangian: no such instance in {data}: {sorted(missing)}")
    rows = []
    for kind in cost_kinds:
        for f in files:
            problem = read_orlib(f, unit_costs=(kind == "unit"))
            bk = best_known_for(best, read_orlib(f) if kind == "unit" else problem, f.stem,
                                kind)
            results = []
            r = solve(problem, "lagrangian", time_limit=time_limit, seed=seed)
            results.append({"method": "lagrangian", "selected": r.selected,
                            "status": r.status.value, "lower_bound": r.lower_bound,
                            "runtime_s": r.runtime_s,
                            "time_to_best_s": r.info.get("time_to_best_s"), "note": ""})
            if sc is not None:
                model = ortools_model(sc, problem)
                results += run_ortools(sc, model, problem, time_limit)
            for res in results:
                sel = res["selected"]
                ok = sel is not None and check_feasible(problem, sel).ok
                obj = float(problem.costs[sel].sum()) if ok else None
                note = res["note"] if ok or sel is None else "INFEASIBLE placement dropped"
                gap = None if (bk is None or obj is None) else 100.0 * (obj - bk) / bk
                rows.append({
                    "instance": f.stem, "set": set_of(f.stem), "costs": kind,
                    "best_known": bk, "method": res["method"],
                    "status": res.get("status", "FEASIBLE" if ok else "ERROR"),
                    "objective": obj, "lower_bound": res.get("lower_bound"),
                    "gap_to_best_pct": gap, "runtime_s": res["runtime_s"],
                    "time_to_best_s": res["time_to_best_s"], "time_limit_s": time_limit,
                    "seed": seed, "n_rows": problem.n_rows, "n_cols": problem.n_cols,
                    "note": note,
                })
            line = " ".join(f"{row['method']}={fmt(row['objective'])}"
                            for row in rows[-len(results):])
            print(f"{f.stem:>9} {kind:4} best={fmt(bk):>5} {line}", file=sys.stderr, flush=True)
    return rows


def write_csv(rows: list[dict], out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for row in rows:
            w.writerow({k: fmt(row[k]) for k in COLUMNS})


def summarise(rows: list[dict], have_ortools: bool) -> str:
    methods = [m for m in METHODS if have_ortools or not m.startswith("ortools")]
    lines = []
    for kind in dict.fromkeys(r["costs"] for r in rows):
        lines.append(f"costs={kind}: mean gap to best known, % (instances)")
        lines.append(f"  {'set':>5} {'n':>3} " + " ".join(f"{m:>15}" for m in methods)
                     + f" {'lagr. ahead':>11}")
        sets = [s for s in SETS if any(r["set"] == s and r["costs"] == kind for r in rows)]
        for s in sets + ["all"]:
            cells = []
            means = {}
            n = 0
            for m in methods:
                gaps = [r["gap_to_best_pct"] for r in rows if r["costs"] == kind
                        and r["method"] == m and (s == "all" or r["set"] == s)
                        and r["gap_to_best_pct"] is not None]
                n = max(n, len(gaps))
                means[m] = float(np.mean(gaps)) if gaps else math.nan
                cells.append(f"{means[m]:15.2f}")
            ahead = ""
            if have_ortools and not math.isnan(means.get("ortools-gls", math.nan)):
                ahead = "yes" if means["lagrangian"] < means["ortools-gls"] else \
                    ("tie" if means["lagrangian"] == means["ortools-gls"] else "NO")
            lines.append(f"  {s:>5} {n:3d} " + " ".join(cells) + f" {ahead:>11}")
    if not have_ortools:
        lines.append("OR-Tools is not installed (pip install 'lpopt[bench]'): its columns "
                     "are skipped")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, required=True,
                    help="folder with the OR-Library files scp*.txt, rail516.txt and "
                         "optima.csv")
    ap.add_argument("--time-limit", type=float, default=10.0,
                    help="seconds per instance and method (default 10)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT,
                    help=f"CSV to write (default {DEFAULT_OUT.relative_to(HERE.parents[1])})")
    ap.add_argument("--costs", nargs="+", default=["file", "unit"], choices=["file", "unit"])
    ap.add_argument("--instances", nargs="+", default=None, help="instance names, e.g. scp41")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    data = args.data
    if not data.is_dir() or not (list(data.glob("scp*.txt")) or list(data.glob("rail*.txt"))):
        raise SystemExit(f"bench_lagrangian: no OR-Library files (scp*.txt, rail*.txt) in "
                         f"{data}. {WHERE} Pass the folder with --data DIR.")
    if args.time_limit <= 0:
        raise SystemExit(f"bench_lagrangian: --time-limit must be > 0, got {args.time_limit}")
    sc = ortools_module()
    if sc is None:
        print("bench_lagrangian: OR-Tools is not installed (pip install 'lpopt[bench]'); "
              "running the lagrangian method only", file=sys.stderr)
    t0 = time.perf_counter()
    warm_up()
    rows = run(data, args.instances, args.costs, args.time_limit, args.seed, sc)
    write_csv(rows, args.out)
    print(summarise(rows, sc is not None))
    print(f"wrote {args.out} ({len(rows)} rows) in {time.perf_counter() - t0:.0f} s",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
