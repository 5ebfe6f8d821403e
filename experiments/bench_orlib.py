"""OR-Library benchmark: every instance, both cost variants, every solver method.

Writes ``results/orlib.csv`` and its ``.meta.json`` (atomically, at the end; ``--out`` for
another name) with the columns instance, costs, best_known, method, status, objective,
lower_bound, gap_to_best_pct, runtime_s, seed, time_limit_s, n_rows, n_cols, and prints a
summary per method (mean and max gap to the best known value, total time) plus the checks
of issue 2 (criteria 3, 5, 6).

Usage::

    .venv/bin/python experiments/bench_orlib.py --data DIR [--time-limit 60] [--methods ...]
        [--instances ...] [--costs file unit] [--out results/orlib.csv]

DIR holds the OR-Library set-covering files (``scp*.txt``, ``rail*.txt``) and optionally an
``optima.csv`` of best known values (format of ``tests/data/orlib/optima.csv``); they are not
shipped (``tests/data/orlib`` has six of them, see its README) -- see :data:`SOURCE`.

Besides lpopt's methods it runs Google OR-Tools' set-cover solver side by side
(``ortools-greedy`` and ``ortools-gls``, its guided local search for the same time limit;
the optional ``bench`` extra, ``pip install 'lpopt[bench]'``; without it those methods are
skipped with a message). The exact methods, ``lp-round``, ``lagrangian`` and OR-Tools' GLS
all get ``--time-limit`` per instance; the summary compares ``lagrangian`` with
``ortools-gls`` set by set and says "tie" where both are at the best known value.

Runtimes are wall-clock on whatever machine runs this; the compiled kernels (numba) and
HiGHS are warmed up on a tiny problem first so that no compile time is measured.
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import os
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
from lpopt.provenance import write_meta
from lpopt.solvers import METHODS, solve

ORTOOLS_METHODS = ["ortools-greedy", "ortools-gls"]
ALL_METHODS = list(METHODS) + ORTOOLS_METHODS

HERE = Path(__file__).resolve()
SOURCE = ("J. E. Beasley's OR-Library, http://people.brunel.ac.uk/~mastjjb/jeb/orlib/scpinfo.html"
          " (public backup: https://github.com/pinam45/USCP_instances, folder OR-Library/)")
DEFAULT_OUT = HERE.parents[1] / "results" / "orlib.csv"
COLUMNS = ["instance", "costs", "best_known", "method", "status", "objective", "lower_bound",
           "gap_to_best_pct", "runtime_s", "seed", "time_limit_s", "n_rows", "n_cols"]

logger = logging.getLogger("bench_orlib")


def _natural_key(name: str):
    # scp41 < scp42 < ... < scp410, then set 5, 6, a, ..., rail last.
    m = re.match(r"(scp|rail)([a-z]*?)(cyc)?(\d+)$", name)
    if not m:
        return (2, name, 0)
    kind, letters, cyc, digits = m.groups()
    if kind == "rail":
        return (1, "", int(digits))
    if letters or cyc:
        return (0, (letters or "") + (cyc or ""), int(digits))
    return (0, digits[0], int(digits[1:]))


def warm_up() -> None:
    """Compile/load the numba kernels and start HiGHS once, outside every timing."""
    p = CoverageProblem(np.array([[1, 1, 0], [0, 1, 1]]), costs=[1.0, 2.0, 1.0])
    for method in METHODS:
        solve(p, method, seed=0)


def run(data: Path, instances: list[str] | None, methods: list[str], cost_kinds: list[str],
        time_limit: float, seed: int) -> list[dict]:
    best = load_best_known(data)
    files = sorted(data.glob("*.txt"), key=lambda p: _natural_key(p.stem))
    if instances:
        wanted = set(instances)
        files = [f for f in files if f.stem in wanted]
        missing = wanted - {f.stem for f in files}
        if missing:
            raise SystemExit(f"bench_orlib: no such instance in {data}: {sorted(missing)}")
    sc = None
    if any(m in ORTOOLS_METHODS for m in methods):
        sc = ortools_module()
        if sc is None:
            print("bench_orlib: OR-Tools is not installed (pip install 'lpopt[bench]'); "
                  "skipping its methods", file=sys.stderr)
            methods = [m for m in methods if m not in ORTOOLS_METHODS]
    rows = []
    for kind in cost_kinds:
        for f in files:
            problem = read_orlib(f, unit_costs=(kind == "unit"))
            bk = best.get((f.stem, kind))
            results = []
            for method in [m for m in methods if m in METHODS]:
                tl = time_limit if (METHODS[method].exact or method in ("lp-round",
                                                                        "lagrangian")) else None
                r = solve(problem, method, time_limit=tl, seed=seed)
                results.append((method, r.selected, r.status.value, r.lower_bound,
                                r.runtime_s, tl))
            if sc is not None:
                model = ortools_model(sc, problem)
                for res in run_ortools(sc, model, problem, time_limit):
                    if res["method"] in methods:
                        results.append((res["method"], res["selected"], "FEASIBLE", None,
                                        res["runtime_s"], time_limit))
            for method, selected, status, lower, runtime, tl in results:
                obj = None
                if selected is not None:
                    if not check_feasible(problem, selected).ok:
                        raise AssertionError(f"{f.stem}/{kind}/{method}: infeasible placement")
                    obj = float(problem.costs[selected].sum())
                gap = None if (bk is None or obj is None) else 100.0 * (obj - bk) / bk
                row = {
                    "instance": f.stem, "costs": kind, "best_known": bk, "method": method,
                    "status": status, "objective": obj,
                    "lower_bound": lower, "gap_to_best_pct": gap,
                    "runtime_s": runtime, "seed": seed, "time_limit_s": tl,
                    "n_rows": problem.n_rows, "n_cols": problem.n_cols,
                }
                rows.append(row)
                print(f"{f.stem:>9} {kind:4} {method:14} {status:13} "
                      f"obj={fmt(obj):>6} lb={fmt(lower):>8} "
                      f"best={fmt(bk):>5} t={runtime:8.3f}s", file=sys.stderr, flush=True)
    return rows


def write_csv(rows: list[dict], out: Path) -> None:
    with atomic_open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for row in rows:
            w.writerow({k: fmt(row[k]) if isinstance(row[k], float) or row[k] is None
                        else row[k] for k in COLUMNS})


def summarise(rows: list[dict]) -> str:
    lines = []
    for kind in sorted({r["costs"] for r in rows}):
        lines.append(f"costs={kind}: n runs per method; gaps to best known over the runs "
                     f"that have one")
        lines.append(f"  {'method':14} {'n':>3} {'mean_gap%':>9} {'max_gap%':>8} "
                     f"{'at_best':>7} {'optimal':>7} {'total_s':>8} {'max_s':>8}")
        for method in dict.fromkeys(r["method"] for r in rows):
            sel = [r for r in rows if r["costs"] == kind and r["method"] == method]
            gaps = [r["gap_to_best_pct"] for r in sel if r["gap_to_best_pct"] is not None]
            at_best = sum(1 for g in gaps if abs(g) < 1e-9)
            n_opt = sum(1 for r in sel if r["status"] == "OPTIMAL")
            total = sum(r["runtime_s"] for r in sel)
            mx = max((r["runtime_s"] for r in sel), default=math.nan)
            lines.append(f"  {method:14} {len(sel):3d} "
                         f"{np.mean(gaps) if gaps else math.nan:9.2f} "
                         f"{max(gaps) if gaps else math.nan:8.2f} {at_best:7d} {n_opt:7d} "
                         f"{total:8.2f} {mx:8.3f}")
    lines += criteria(rows)
    lines += versus(rows)
    return "\n".join(lines)


def versus(rows: list[dict], a: str = "lagrangian", b: str = "ortools-gls") -> list[str]:
    """Mean gap to best known of ``a`` and ``b`` per set and cost variant, at equal time."""
    have = {r["method"] for r in rows}
    if a not in have or b not in have:
        return []
    out = ["", f"{a} vs {b} at equal time: mean gap to best known per set (%)"]
    for kind in sorted({r["costs"] for r in rows}):
        for st in sorted({set_of(r["instance"]) for r in rows}):
            means = {}
            for m in (a, b):
                g = [r["gap_to_best_pct"] for r in rows if r["method"] == m
                     and r["costs"] == kind and set_of(r["instance"]) == st
                     and r["gap_to_best_pct"] is not None]
                means[m] = float(np.mean(g)) if g else math.nan
            if math.isnan(means[a]) or math.isnan(means[b]):
                continue
            if abs(means[a] - means[b]) < 1e-9:
                verdict = "tie at 0%" if abs(means[a]) < 1e-9 else "tie"
            else:
                verdict = "ahead" if means[a] < means[b] else "BEHIND"
            out.append(f"  costs={kind:4} set {st:5} {a} {means[a]:6.2f}  {b} {means[b]:6.2f}  "
                       f"{verdict}")
    return out


def criteria(rows: list[dict]) -> list[str]:
    out = ["", "issue 2 checks"]
    exact_sets = {"4", "5", "6", "a", "e", "rail"}
    for method in [m for m in METHODS if METHODS[m].exact]:
        sel = [r for r in rows if r["method"] == method and r["costs"] == "file"
               and set_of(r["instance"]) in exact_sets and r["best_known"] is not None]
        bad = [r["instance"] for r in sel
               if not (r["status"] == "OPTIMAL" and r["objective"] == r["best_known"])]
        if sel:
            out.append(f"  criterion 3 {method}: {len(sel) - len(bad)}/{len(sel)} costs=file "
                       f"instances of sets 4,5,6,A,E,rail516 OPTIMAL at best known"
                       + (f"; not: {', '.join(bad)}" if bad else ""))
    g = [r for r in rows if r["method"] == "greedy" and set_of(r["instance"]) in
         {"4", "5", "6", "a", "e"}]
    if g:
        worst = max(g, key=lambda r: r["runtime_s"])
        out.append(f"  criterion 5 greedy: max runtime {worst['runtime_s'] * 1e3:.2f} ms "
                   f"({worst['instance']}, costs={worst['costs']}) over {len(g)} runs of sets "
                   f"4-6, A, E; {'< 0.1 s' if worst['runtime_s'] < 0.1 else 'NOT < 0.1 s'}")
    for kind in ("file", "unit"):
        parts = []
        for method in [m for m in METHODS if not METHODS[m].exact]:
            gaps = [r["gap_to_best_pct"] for r in rows if r["method"] == method
                    and r["costs"] == kind and set_of(r["instance"]) in {"4", "5", "6", "a"}
                    and r["gap_to_best_pct"] is not None]
            if gaps:
                parts.append(f"{method} mean {np.mean(gaps):.2f}% max {max(gaps):.2f}%")
        if parts:
            out.append(f"  criterion 6 costs={kind}, sets 4,5,6,A: " + "; ".join(parts))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--time-limit", type=float, default=60.0,
                    help="seconds per solve for ilp, highs, lp-round, lagrangian and "
                         "OR-Tools GLS (default 60)")
    ap.add_argument("--methods", nargs="+", default=ALL_METHODS, choices=ALL_METHODS)
    ap.add_argument("--instances", nargs="+", default=None, help="instance names, e.g. scp41")
    ap.add_argument("--costs", nargs="+", default=["file", "unit"], choices=["file", "unit"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data", type=Path, default=None, metavar="DIR",
                    help="folder of OR-Library scp*.txt / rail*.txt files (required)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    found = (sorted(args.data.glob("scp*.txt")) + sorted(args.data.glob("rail*.txt"))
             if args.data is not None and args.data.is_dir() else [])
    if not found:
        where = ("no --data DIR given" if args.data is None
                 else f"no scp*.txt/rail*.txt in {args.data}")
        raise SystemExit(f"bench_orlib: {where}; the instances come from {SOURCE}")
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    t0 = time.perf_counter()
    warm_up()
    rows = run(args.data, args.instances, args.methods, args.costs, args.time_limit, args.seed)
    write_csv(rows, args.out)
    write_meta(args.out, data=str(args.data), source=SOURCE,
               instances=sorted({r["instance"] for r in rows}), methods=args.methods,
               costs=args.costs, time_limit_s=args.time_limit, seed=args.seed,
               load_average=list(os.getloadavg()),
               note="wall-clock times on a shared machine; load_average at the end of the run")
    print(summarise(rows))
    print(f"\nwrote {args.out} ({len(rows)} rows) in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
