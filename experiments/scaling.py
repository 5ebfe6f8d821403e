"""Scaling of lpopt on a building family: time, peak memory and certified gap per method.

For every instance of the grid (a generated office of ``--sizes`` m^2, about 1.25-1.45
candidates per m^2, with ``--paths`` room-to-room paths, no RGB-D, n = 1), in one run:

1. the environment is built in this process and its clause matrix generated on the Dask
   cluster (chunks of trajectories as tasks); the peak of the summed RSS of this process
   and all its descendants (the LocalCluster's workers) is sampled every 0.1 s;
2. every method (``greedy``, ``lagrangian``, ``highs`` and ``lp-round``, each with
   ``--time-limit``) solves the instance as one Dask task, side by side on the same
   matrix; each task reports its solve time and the peak RSS of its worker process and
   that process's children (``highs``'s HiGHS child) during the solve (sampled every 0.1 s).

The certified gap of a method is (its objective - the best lower bound any method proved
on the instance) / its objective; the method's own bound is listed beside it.

Writes ``results/scaling.csv`` (+ ``.meta.json``), ``results/scaling.md`` and
``results/scaling.png``. Usage::

    python experiments/scaling.py --quick                     # 2 x 2 grid, a few minutes
    python experiments/scaling.py --sizes 800 2000 6500 25000 --paths 100 1000 10000 \\
        [--time-limit 120] [--workers 2] [--scheduler ADDRESS]

``--scheduler`` (or ``LPOPT_DASK_SCHEDULER``) runs the sweep on an existing cluster instead
of a LocalCluster of ``--workers`` processes. Timings on a shared machine are under load:
the load average is recorded with every instance.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_memory import SCENARIO, Sampler, _rss_pss, _tree  # noqa: E402

METHODS = ("greedy", "lagrangian", "highs", "lp-round")


def _rss_bytes() -> int:
    """RSS of this process and its children (``highs`` runs HiGHS in a child process above
    300k nonzeros with a time limit: its watchdog)."""
    return _rss_pss(_tree(os.getpid()))[0]


def solve_task(cov, method: str, time_limit: float, seed: int) -> dict:
    """One method on one instance, in a Dask worker: time, bound and peak RSS."""
    from lpopt.placement import place_on_coverage

    peak = [_rss_bytes()]
    before = peak[0]
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            peak[0] = max(peak[0], _rss_bytes())
            time.sleep(0.1)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    t0 = time.perf_counter()
    try:
        out = place_on_coverage(cov, method=method, time_limit=time_limit, seed=seed)
    finally:
        stop.set()
        th.join()
    pl = out.placement
    return {"method": method, "status": pl.status.name,
            "objective": None if pl.objective is None else float(pl.objective),
            "bound": None if pl.lower_bound is None else float(pl.lower_bound),
            "solve_s": round(pl.runtime_s, 3), "task_s": round(time.perf_counter() - t0, 3),
            "peak_rss_gb": round(max(peak[0], _rss_bytes()) / 1e9, 3),
            "rss_growth_gb": round((max(peak[0], _rss_bytes()) - before) / 1e9, 3),
            "n_rows_reduced": out.n_rows}


def warm_up() -> None:
    """Every method once on a tiny problem, so that no measured solve pays for imports and
    the compilation of numba kernels (run on every worker before the sweep)."""
    from lpopt.problem import CoverageProblem
    from lpopt.solvers import solve

    tiny = CoverageProblem([[1, 1, 0], [0, 1, 1], [1, 0, 1]])
    for m in METHODS:
        solve(tiny, m, time_limit=5.0, seed=0)


def run_instance(client, size: int, paths: int, seed: int, time_limit: float,
                 workers: int) -> list[dict]:
    from lpopt.cluster import run_tasks
    from lpopt.coverage import build_coverage
    from lpopt.scenario import build_environment, load_scenario

    tmp = ROOT / "results" / f".scaling-{os.getpid()}.toml"
    tmp.write_text(SCENARIO.format(size=size, paths=paths, seed=seed))
    try:
        scen = load_scenario(tmp)
    finally:
        tmp.unlink()
    load0 = os.getloadavg()[0]
    sampler = Sampler(os.getpid())
    sampler.phase = "environment"
    sampler.start()
    t0 = time.perf_counter()
    env = build_environment(scen)
    env_s = time.perf_counter() - t0
    sampler.phase = "coverage"
    t0 = time.perf_counter()
    cov = build_coverage(scen, env=env, workers=workers,
                         scheduler=client.scheduler_info()["address"], show_progress=False)
    cov_s = time.perf_counter() - t0
    sampler.phase = "solve"
    results = {}
    cov_f = client.scatter(cov, broadcast=True, hash=False)
    run_tasks(client, solve_task, [(cov_f, m, time_limit, seed) for m in METHODS],
              lambda i, r: results.__setitem__(r["method"], r),
              window=2 * max(1, sum(client.nthreads().values())))
    client.cancel([cov_f], force=True)
    sampler.stop.set()
    sampler.join()
    bounds = [r["bound"] for r in results.values() if r["bound"] is not None]
    best = max(bounds) if bounds else None
    objs = [r["objective"] for r in results.values() if r["objective"] is not None]
    if best is not None and objs:
        best = min(best, min(objs))  # a bound above a feasible cost is rounding
    rows = []
    for m in METHODS:
        r = results[m]
        obj = r["objective"]
        gap = (None if best is None or not obj else
               round(100.0 * max(0.0, obj - best) / obj, 3))
        rows.append({
            "family": "office", "size_m2": size, "seed": seed,
            "n_candidates": cov.n_candidates, "n_paths": paths,
            "n_steps": int(sum(t.n_steps for t in env.trajectories)),
            "n_clauses": cov.n_clauses, "n_rows_reduced": r["n_rows_reduced"],
            "env_s": round(env_s, 2), "coverage_s": round(cov_s, 2),
            "coverage_peak_rss_gb": round(sampler.peaks.get("coverage", [0, 0])[0] / 1e9, 3),
            "method": m, "status": r["status"], "objective": obj, "own_bound": r["bound"],
            "best_bound": best, "certified_gap_pct": gap, "time_limit_s": time_limit,
            "solve_s": r["solve_s"], "solve_peak_rss_gb": r["peak_rss_gb"],
            "solve_rss_growth_gb": r["rss_growth_gb"],
            "load_avg_start": round(load0, 2), "load_avg_end": round(os.getloadavg()[0], 2)})
    return rows


def write_outputs(df: pd.DataFrame, out: Path, meta: dict) -> None:
    from lpopt._io import atomic_path
    from lpopt.provenance import write_meta

    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out, suffix=".csv") as tmp:
        df.to_csv(tmp, index=False)
    cols = ["n_candidates", "n_paths", "n_clauses", "env_s", "coverage_s",
            "coverage_peak_rss_gb", "method", "status", "objective", "best_bound",
            "certified_gap_pct", "solve_s", "solve_peak_rss_gb"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in df[cols].itertuples(index=False):
        lines.append("| " + " | ".join("-" if pd.isna(v) else str(v) for v in r) + " |")
    md = out.with_suffix(".md")
    with atomic_path(md, suffix=".md") as tmp:
        Path(tmp).write_text(
            f"Scaling on the generated office family (seed {meta['seed']}, no RGB-D, n = 1, "
            f"{meta['workers']} Dask workers, time limit {meta['time_limit_s']} s per "
            f"method; `python experiments/scaling.py {meta['argv']}`). Certified gap = "
            f"(objective - best bound of any method) / objective. Shared machine: load "
            f"averages in scaling.csv.\n\n" + "\n".join(lines) + "\n")
    png = out.with_suffix(".png")
    with atomic_path(png, suffix=".png") as tmp:
        _plot(df, tmp)
    write_meta(out, **meta)


def _plot(df: pd.DataFrame, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    df = df.assign(instance=[f"{c} cand / {p} paths" for c, p in zip(df["n_candidates"],
                                                                    df["n_paths"])])
    order = df.drop_duplicates("instance").sort_values(["n_candidates", "n_paths"])
    labels = list(order["instance"])
    x = range(len(labels))
    width = 0.8 / len(METHODS)
    for j, m in enumerate(METHODS):
        sub = df[df["method"] == m].set_index("instance").reindex(labels)
        xs = [i + (j - 1.5) * width for i in x]
        axes[0].bar(xs, sub["solve_s"], width, label=m)
        axes[1].bar(xs, sub["solve_peak_rss_gb"], width, label=m)
        axes[2].bar(xs, sub["certified_gap_pct"].fillna(0), width, label=m)
    cov = order.set_index("instance")
    axes[0].plot(list(x), cov["coverage_s"], "k^-", label="clause generation")
    axes[0].plot(list(x), cov["env_s"], "kv--", label="environment")
    axes[1].plot(list(x), cov["coverage_peak_rss_gb"], "k^-",
                 label="clause generation (all processes)")
    axes[0].set(yscale="log", ylabel="time [s]", title="Time")
    axes[1].set(ylabel="peak RSS [GB]", title="Peak memory (solver: its worker and children)")
    axes[2].set(ylabel="certified gap [%]", title="Gap to the best bound")
    for ax in axes:
        ax.set_xticks(list(x))
        ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=7)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="sizes 800 1500, paths 50 100")
    ap.add_argument("--sizes", type=int, nargs="*", default=[800, 2000, 6500, 25000])
    ap.add_argument("--paths", type=int, nargs="*", default=[100, 1000, 10000])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--out", default=str(ROOT / "results" / "scaling.csv"))
    args = ap.parse_args(argv)
    if args.quick:
        args.sizes, args.paths, args.time_limit = [800, 1500], [50, 100], min(args.time_limit,
                                                                            20.0)
    from lpopt.cluster import LOCAL, dask_client, resolve_scheduler

    scheduler = resolve_scheduler(args.scheduler) or LOCAL
    rows = []
    meta = {"experiment": "scaling", "family": "office", "seed": args.seed,
            "sizes_m2": args.sizes, "paths": args.paths, "methods": list(METHODS),
            "time_limit_s": args.time_limit, "workers": args.workers,
            "scheduler": scheduler, "rgbd": False, "cover_n": 1,
            "argv": " ".join(sys.argv[1:] if argv is None else argv)}
    with dask_client(scheduler, workers=args.workers) as client:
        client.run(warm_up)
        for size in args.sizes:
            for paths in args.paths:
                t0 = time.perf_counter()
                new = run_instance(client, size, paths, args.seed, args.time_limit,
                                   args.workers)
                rows += new
                print(json.dumps({"size_m2": size, "n_paths": paths,
                                  "wall_s": round(time.perf_counter() - t0, 1),
                                  **{r["method"]: (r["objective"], r["certified_gap_pct"])
                                     for r in new}}), flush=True)
                write_outputs(pd.DataFrame(rows), Path(args.out), meta)  # after every instance
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
