"""Certified answers at scale: the long corridor and the 30k-candidate office (issue 12).

Builds (once, cached as ``.npz`` under ``--cache``, default ``/tmp/lpopt-big``; never in
git) the coverage matrices of

- ``experiments/certified_corridor.toml``: the 4 m corridor stretched to 1120 m, 100
  straight paths, about 7k candidates (coverage ~6 min and ~4.8 GB RSS on 2 cores);
- ``experiments/certified_office.toml``: ``lpopt generate office --size 25000 --seed 1``
  with 1000 room-to-room paths, about 30k candidates (about 6 GB RSS);

each with and without RGB-D, then for every cover factor solves the reduced problem
(:func:`lpopt.reduce.reduce_problem`, counted in the time) with

- ``lagrangian``: the Lagrangian method at ``--time-limit`` (LP-dual start by IPM);
- ``highs+lag``: method ``certified`` at ``--time-limit`` without its gap stage (the
  exact path: Lagrangian bound and placement, then HiGHS with the MIP's LP by IPM; before
  the pipeline had a name, ``highs`` with ``warm_start='lagrangian'``),

side by side in one run, and with ``--prove SECONDS`` also ``highs+probe`` on the long
corridor, n = 1, no RGB-D, at that limit (the "proven optimum within 10 minutes" target):
``highs`` after a Lagrangian stage of 10 % of the limit, with block-sum probing
(:mod:`lpopt.solvers.probe`) given 90 % of the rest.
Prints a table (instance, n, sensors, method, count, bound, certified gap, time) and
writes ``results/certified.csv`` with a ``.meta.json``. A run keeps the CSV's rows that it
does not redo; the sidecar describes every row the CSV holds (instances, cover factors,
methods, limits) and lists, in ``runs``, each run whose rows are still there with its
arguments and code version (each row's ``code`` column names it too). The kernels are
compiled before any clock starts (:func:`lpopt.solvers.lagrangian.warm_up`). Every
placement is mapped back to the original problem and re-checked by
:func:`lpopt.problem.check_feasible`.

Usage::

    python experiments/bench_certified.py [--instances corridor office] [--cover 1 5]
        [--sensors no-rgbd rgbd] [--time-limit 120] [--prove 600] [--seed 0]
        [--cache /tmp/lpopt-big] [--out results/certified.csv]

Timings are wall-clock on whatever machine runs this, under whatever else it runs.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import time
from pathlib import Path

from lpopt._io import atomic_open
from lpopt.problem import check_feasible
from lpopt.problem_io import load_problem
from lpopt.provenance import code_version, meta_path, write_meta
from lpopt.reduce import reduce_problem
from lpopt.solvers import solve
from lpopt.solvers.lagrangian import warm_up

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE.parent / "results" / "certified.csv"
SCENARIOS = {"corridor": HERE / "certified_corridor.toml",
             "office": HERE / "certified_office.toml"}
METHODS = {
    "lagrangian": ("lagrangian", {}),
    "highs+lag": ("certified", {"lagrangian_share": 0.5, "certify_gap": None}),
    # the proof run: a short Lagrangian stage (its 144 / 143 comes in seconds), then
    # block-sum probing with most of the time, HiGHS with the rest
    "highs+probe": ("certified", {"lagrangian_share": 0.1, "probe": True, "probe_share": 0.9,
                                  "certify_gap": None}),
}
COLUMNS = ["instance", "cover_n", "sensors", "method", "status", "count", "bound",
           "certified_gap_pct", "time_s", "reduce_s", "time_limit_s", "n_candidates",
           "n_rows_reduced", "n_cols_reduced", "lp_init_s", "probe_s", "seed", "code"]


def coverage_file(name: str, sensors: str, cache: Path) -> Path:
    """The cached coverage ``.npz`` of a scenario, built with ``lpopt coverage`` if absent."""
    out = cache / f"{name}_{sensors}.npz"
    if not out.exists():
        cache.mkdir(parents=True, exist_ok=True)
        print(f"building {out} (once) ...", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "lpopt", "coverage", str(SCENARIOS[name]),
                        f"--{sensors}", "--out", str(out)], check=True)
    return out


def solve_one(problem, method: str, n: int, time_limit: float, seed: int) -> dict:
    base, options = METHODS[method]
    t0 = time.perf_counter()
    prob_n = problem.with_cover(n)[0]
    red = reduce_problem(prob_n, columns=True)
    reduce_s = time.perf_counter() - t0
    left = max(1.0, time_limit - reduce_s)
    r = solve(red.problem, base, time_limit=left, seed=seed, options=dict(options))
    total = time.perf_counter() - t0
    count = bound = gap = None
    if r.selected is not None:
        sel = red.to_original(r.selected)
        if not check_feasible(prob_n, sel).ok:
            raise AssertionError(f"{method}: the placement fails the checker")
        count = int(prob_n.costs[sel].sum())
    if r.lower_bound is not None:
        bound = float(r.lower_bound)
    if count is not None and bound is not None and count > 0:
        gap = 100.0 * (count - bound) / count
    lp_s = r.info.get("lp_init_s")
    probe_s = (r.info.get("probe") or {}).get("seconds")
    return {"method": method, "status": r.status.value, "count": count, "bound": bound,
            "certified_gap_pct": gap, "time_s": total, "reduce_s": reduce_s,
            "time_limit_s": time_limit, "n_rows_reduced": red.problem.n_rows,
            "n_cols_reduced": red.problem.n_cols, "lp_init_s": lp_s, "probe_s": probe_s,
            "seed": seed}


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.4g}" if not v.is_integer() or abs(v) > 1e6 else str(int(v))
    return str(v)


def write_csv(rows, out: Path) -> None:
    with atomic_open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        for row in rows:
            w.writerow({k: _fmt(row.get(k)) for k in COLUMNS})


def _parse(old: dict) -> dict:
    out = dict(old)
    for k in ("cover_n", "count", "n_candidates", "n_rows_reduced", "n_cols_reduced", "seed"):
        out[k] = int(float(old[k])) if old.get(k) else None
    for k in ("bound", "certified_gap_pct", "time_s", "reduce_s", "time_limit_s", "lp_init_s",
              "probe_s"):
        out[k] = float(old[k]) if old.get(k) else None
    return out


def table(rows) -> str:
    head = (f"{'instance':9} {'n':>2} {'sensors':8} {'method':11} {'count':>6} {'bound':>8} "
            f"{'gap%':>6} {'time_s':>7} {'limit':>5}  status")
    lines = [head, "-" * len(head)]
    for r in rows:
        gap = r["certified_gap_pct"]
        lines.append(f"{r['instance']:9} {r['cover_n']:>2} {r['sensors']:8} {r['method']:11} "
                     f"{_fmt(r['count']):>6} {_fmt(r['bound']):>8} "
                     f"{'' if gap is None else f'{gap:.2f}':>6} {r['time_s']:7.1f} "
                     f"{r['time_limit_s']:5.0f}  {r['status']}")
    ok = [r for r in rows if r["time_limit_s"] <= 120 + 1e-9]
    # a proven optimum is certified whatever its count (0 markers has no relative gap)
    met = [r for r in ok if r["status"] == "OPTIMAL" or (r["certified_gap_pct"] is not None
                                                         and r["certified_gap_pct"] <= 1.0 + 1e-9)]
    lines.append(f"certified gap <= 1% within 120 s: {len(met)}/{len(ok)} solves")
    # per cell (instance, n, sensors) the best certified answer of any method, as the
    # tables report it
    cells = {(r["instance"], r["cover_n"], r["sensors"]) for r in ok}
    good = {(r["instance"], r["cover_n"], r["sensors"]) for r in met}
    lines.append(f"best certified gap <= 1% within 120 s: {len(good)}/{len(cells)} cells")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--instances", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    ap.add_argument("--cover", nargs="+", type=int, default=[1, 5])
    ap.add_argument("--sensors", nargs="+", default=["no-rgbd", "rgbd"],
                    choices=["no-rgbd", "rgbd"])
    ap.add_argument("--methods", nargs="+", default=["lagrangian", "highs+lag"],
                    choices=list(METHODS))
    ap.add_argument("--time-limit", type=float, default=120.0, help="seconds per solve")
    ap.add_argument("--prove", type=float, default=None, metavar="SECONDS",
                    help="also run highs+probe on corridor n=1 no-rgbd at this limit")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/lpopt-big"))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    runs = [(name, sensors, n, m, args.time_limit) for name in args.instances
            for sensors in args.sensors for n in args.cover for m in args.methods]
    if args.prove is not None:
        runs.append(("corridor", "no-rgbd", 1, "highs+probe", args.prove))
    rows = []
    if args.out.exists():
        # keep every row this run does not redo (the big instances are slow to build)
        redo = {(name, sensors, n, m, float(limit)) for name, sensors, n, m, limit in runs}
        with open(args.out, newline="") as fh:
            for old in csv.DictReader(fh):
                row = _parse(old)
                if (row["instance"], row["sensors"], row["cover_n"], row["method"],
                        row["time_limit_s"]) not in redo:
                    rows.append(row)
    # numba compiles the Lagrangian kernels at their first call in an environment (about
    # 33 s from an empty cache, inside the time limit): compile them before any clock runs
    t0 = time.perf_counter()
    warm_up()
    print(f"kernels compiled or loaded in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    loaded = {}
    for name, sensors, n, method, limit in runs:
        key = (name, sensors)
        if key not in loaded:
            loaded.clear()   # one big matrix in memory at a time
            loaded[key] = load_problem(coverage_file(name, sensors, args.cache)).problem
        problem = loaded[key]
        row = {"instance": name, "sensors": sensors, "cover_n": n,
               "n_candidates": problem.n_cols, **solve_one(problem, method, n, limit,
                                                           args.seed),
               "code": code_version()}
        rows.append(row)
        print(f"{name} {sensors} n={n} {method}: count={row['count']} bound={row['bound']} "
              f"gap={row['certified_gap_pct']} t={row['time_s']:.1f}s {row['status']}",
              file=sys.stderr, flush=True)
        write_csv(rows, args.out)   # partial results survive an interrupted run
    write_csv(rows, args.out)
    # The CSV keeps the rows of earlier runs, so the sidecar describes every row it holds
    # (each row's `code` column names the code that produced it) and lists the runs whose
    # rows are still in it, each with its arguments.
    held = {(r["instance"], r["sensors"], r["cover_n"], r["method"], r["time_limit_s"])
            for r in rows}
    history = []
    if meta_path(args.out).exists():
        try:
            history = json.loads(meta_path(args.out).read_text()).get("runs", [])
        except (OSError, ValueError):
            history = []
    mine = [[name, sensors, n, m, float(limit)] for name, sensors, n, m, limit in runs]
    history = [{**run, "rows": [k for k in run["rows"] if tuple(k) in held and k not in mine]}
               for run in history]
    history = [run for run in history if run["rows"]]
    history.append({"argv": " ".join(sys.argv[1:] if argv is None else argv),
                    "code_version": code_version(), "rows": mine})
    write_meta(args.out, scenarios={k: str(v.relative_to(HERE.parent))
                                    for k, v in SCENARIOS.items()
                                    if k in {r["instance"] for r in rows}},
               cover=sorted({r["cover_n"] for r in rows}),
               sensors=sorted({r["sensors"] for r in rows}),
               methods=sorted({r["method"] for r in rows}),
               method_options={k: v[1] for k, v in METHODS.items()},
               time_limit_s=sorted({r["time_limit_s"] for r in rows}), seed=args.seed,
               runs=history, note="wall-clock times on a shared 2-core machine")
    print(table(rows))
    return 0 if all(not math.isnan(r["time_s"]) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
