"""Peak memory of clause generation (all processes) and coverage time against the number of paths.

Each configuration runs in a fresh driver process (``--driver``): it builds the environment
of a generated building with room-to-room paths, then generates its clause matrix with
``--workers`` processes (lpopt's pool, or a Dask LocalCluster with ``--scheduler local``).
This process samples, every 0.1 s, the resident memory of the driver and of all its
descendants (the workers) from ``/proc`` and records the peak of their sum, per phase
(environment, coverage); the sum of PSS (shared pages split between the processes that
map them) is recorded beside it. RSS sums count a page shared by two processes twice, so
they are the pessimistic figure the criteria are judged on.

Writes ``results/memory_vs_paths.csv`` (+ ``.meta.json``) and ``results/memory_vs_paths.png``.
Usage::

    python experiments/bench_memory.py --size 6500 --paths 1000 3000 10000 \\
        [--extra 25000:1000] [--workers 2] [--out results/memory_vs_paths.csv]

The machine's load average is recorded with every row: timings on a shared machine are
under load. ``--append`` adds rows to an existing CSV (runs done one at a time).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = """\
name = "office-{size}-{paths}"
description = "generated office, --size {size} --seed {seed}, {paths} room-to-room paths"
[floorplan]
kind = "generated"
family = "office"
size_m2 = {size}
seed = {seed}
[trajectories]
kind = "rooms"
count = {paths}
seed = {seed}
[rgbd]
enabled = false
"""


def _tree(pid: int) -> list[int]:
    """pid and all its descendants (from /proc)."""
    parent_of = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                text = (entry / "stat").read_text()
            except OSError:
                continue
            parent_of[int(entry.name)] = int(text[text.rindex(")") + 2:].split()[1])
    out, frontier = [pid], [pid]
    while frontier:
        frontier = [c for c, p in parent_of.items() if p in frontier]
        out += frontier
    return out


def _rss_pss(pids) -> tuple[int, int]:
    rss = pss = 0
    for pid in pids:
        try:
            for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                if line.startswith("Rss:"):
                    rss += int(line.split()[1]) * 1024
                elif line.startswith("Pss:"):
                    pss += int(line.split()[1]) * 1024
        except OSError:
            continue
    return rss, pss


class Sampler(threading.Thread):
    """Peak sum of RSS and of PSS over a process tree, per phase named by the driver."""

    def __init__(self, pid: int, period_s: float = 0.1):
        super().__init__(daemon=True)
        self.pid, self.period_s = pid, period_s
        self.phase = "start"
        self.peaks: dict[str, list[int]] = {}
        self.n_procs: dict[str, int] = {}
        self.stop = threading.Event()

    def run(self):
        while not self.stop.is_set():
            pids = _tree(self.pid)
            rss, pss = _rss_pss(pids)
            peak = self.peaks.setdefault(self.phase, [0, 0])
            peak[0], peak[1] = max(peak[0], rss), max(peak[1], pss)
            self.n_procs[self.phase] = max(self.n_procs.get(self.phase, 0), len(pids))
            time.sleep(self.period_s)


def _cpu_s() -> float:
    """CPU seconds of this process and of its finished children (the pool's workers)."""
    import resource

    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime


def driver(scenario: str, workers: int, scheduler: str | None) -> None:
    """Build the environment, then the coverage; phases and figures as JSON lines."""
    from lpopt.checks import release_free_memory
    from lpopt.coverage import build_coverage
    from lpopt.scenario import build_environment, load_scenario

    scen = load_scenario(scenario)
    print(json.dumps({"phase": "environment"}), flush=True)
    t0 = time.perf_counter()
    env = build_environment(scen)
    env_s = time.perf_counter() - t0
    env_cpu_s = _cpu_s()
    # build_coverage hands the heap the environment freed back to the OS before it starts
    # its workers; do it before the phase switch so that the coverage peak is not a sample
    # taken while a multi-GB heap is being released
    release_free_memory()
    print(json.dumps({"phase": "coverage"}), flush=True)
    t0 = time.perf_counter()
    cpu0 = _cpu_s()
    cov = build_coverage(scen, env=env, workers=workers, scheduler=scheduler,
                         show_progress=False)
    cov_s = time.perf_counter() - t0
    cov_cpu_s = _cpu_s() - cpu0
    print(json.dumps({"phase": "done", "env_s": env_s, "coverage_s": cov_s,
                      "env_cpu_s": env_cpu_s, "coverage_cpu_s": cov_cpu_s,
                      "n_candidates": cov.n_candidates, "n_trajectories": cov.n_trajectories,
                      "n_steps": int(sum(t.n_steps for t in env.trajectories)),
                      "n_clauses_raw": cov.n_clauses_raw, "n_clauses": cov.n_clauses,
                      "nnz": int(cov.problem.nnz),
                      "merged_mb": (cov.problem.matrix.indices.nbytes
                                    + cov.problem.matrix.indptr.nbytes) / 1e6}), flush=True)


def measure(size: int, paths: int, seed: int, workers: int, scheduler: str | None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        toml = Path(tmp) / "office.toml"
        toml.write_text(SCENARIO.format(size=size, paths=paths, seed=seed))
        cmd = [sys.executable, __file__, "--driver", str(toml), "--workers", str(workers)]
        if scheduler:
            cmd += ["--scheduler", scheduler]
        env = dict(os.environ, LPOPT_CACHE_DIR=str(Path(tmp) / "cache"))
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
        sampler = Sampler(proc.pid)
        sampler.start()
        out = {}
        for line in proc.stdout:
            msg = json.loads(line)
            sampler.phase = msg["phase"]
            out.update(msg)
        proc.wait()
        sampler.stop.set()
        sampler.join()
        if proc.returncode != 0:
            raise SystemExit(f"driver failed for size {size}, {paths} paths")
    peaks = sampler.peaks
    return {
        "family": "office", "size_m2": size, "seed": seed, "n_candidates": out["n_candidates"],
        "n_paths": paths, "n_steps": out["n_steps"], "workers": workers,
        "engine": scheduler or "pool", "env_s": round(out["env_s"], 2),
        "coverage_s": round(out["coverage_s"], 2),
        "env_cpu_s": round(out["env_cpu_s"], 1), "coverage_cpu_s": round(out["coverage_cpu_s"], 1),
        "wall_s": round(time.perf_counter() - t0, 2),
        "peak_rss_env_gb": round(peaks.get("environment", [0, 0])[0] / 1e9, 3),
        "peak_rss_coverage_gb": round(peaks.get("coverage", [0, 0])[0] / 1e9, 3),
        "peak_pss_coverage_gb": round(peaks.get("coverage", [0, 0])[1] / 1e9, 3),
        "n_processes": sampler.n_procs.get("coverage", 0),
        "n_clauses_raw": out["n_clauses_raw"], "n_clauses": out["n_clauses"],
        "nnz": out["nnz"], "merged_matrix_mb": round(out["merged_mb"], 1),
        "load_avg_start": round(load0, 2), "load_avg_end": round(os.getloadavg()[0], 2),
    }


def plot(df: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    for cands, sub in df.groupby("n_candidates"):
        sub = sub.sort_values("n_paths")
        ax1.plot(sub["n_paths"], sub["peak_rss_coverage_gb"], "o-",
                 label=f"{cands} candidates, RSS sum")
        ax1.plot(sub["n_paths"], sub["peak_pss_coverage_gb"], "s--",
                 label=f"{cands} candidates, PSS sum")
        if "snapshot_rss_gb" in sub:  # a reading taken by hand while both workers ran
            snap = sub.dropna(subset=["snapshot_rss_gb"])
            ax1.plot(snap["n_paths"], snap["snapshot_rss_gb"], "kx", ms=9,
                     label="mid-run snapshot, RSS sum")
            ax1.plot(snap["n_paths"], snap["snapshot_pss_gb"], "k+", ms=9,
                     label="mid-run snapshot, PSS sum")
        ax2.plot(sub["n_paths"], sub["coverage_s"], "o-", label=f"{cands}: coverage")
        ax2.plot(sub["n_paths"], sub["env_s"], "s--", label=f"{cands}: environment")
    ax1.axhline(1.5, color="grey", lw=0.8, ls=":", label="1.5 GB criterion")
    ax1.set(xscale="log", xlabel="room-to-room paths", ylabel="peak memory, all processes [GB]",
            title="Clause generation: peak memory")
    ax2.set(xscale="log", yscale="log", xlabel="room-to-room paths", ylabel="time [s]",
            title=f"Time ({int(df['workers'].iloc[0])} workers, shared machine)")
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--driver", help=argparse.SUPPRESS)
    ap.add_argument("--size", type=int, default=6500, help="office --size [m^2]")
    ap.add_argument("--paths", type=int, nargs="*", default=[1000, 3000, 10000])
    ap.add_argument("--extra", nargs="*", default=[],
                    help="more SIZE:PATHS configurations (e.g. 25000:1000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", default=None, help="Dask scheduler (default: lpopt's pool)")
    ap.add_argument("--append", action="store_true", help="add rows to an existing --out")
    ap.add_argument("--out", default=str(ROOT / "results" / "memory_vs_paths.csv"))
    args = ap.parse_args(argv)
    if args.driver:
        driver(args.driver, args.workers, args.scheduler)
        return
    from lpopt._io import atomic_path
    from lpopt.provenance import write_meta

    configs = [(args.size, p) for p in args.paths]
    configs += [tuple(int(v) for v in e.split(":")) for e in args.extra]
    out = Path(args.out)
    rows = pd.read_csv(out).to_dict("records") if args.append and out.exists() else []
    for size, paths in configs:
        row = measure(size, paths, args.seed, args.workers, args.scheduler)
        print(json.dumps(row), flush=True)
        rows = [r for r in rows if not (r["size_m2"] == size and r["n_paths"] == paths
                                        and r["engine"] == row["engine"])] + [row]
        df = pd.DataFrame(rows).sort_values(["size_m2", "n_paths"])
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out, suffix=".csv") as tmp:
            df.to_csv(tmp, index=False)
        png = out.with_suffix(".png")
        with atomic_path(png, suffix=".png") as tmp:
            plot(df, tmp)
        write_meta(out, experiment="bench_memory", family="office", seed=args.seed,
                   workers=args.workers, scheduler=args.scheduler or "lpopt process pool",
                   configurations=[f"size {r['size_m2']}, {r['n_paths']} paths" for r in rows],
                   rgbd=False, measured="peak sum of RSS and of PSS over the driver and all "
                                        "its descendants, sampled every 0.1 s from /proc",
                   machine_cores=os.cpu_count())
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
