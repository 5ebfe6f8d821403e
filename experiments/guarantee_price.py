"""The price of a placement that holds for the building, measured on fresh paths.

For every building, cover factor and sensor set, four placements are made:

- ``sample``: the exact placement (``highs``) on the scenario's own sampled paths;
- ``guarantee 0.01`` and ``guarantee 0.001``: ``lpopt place --guarantee EPS`` (confidence
  0.95; :func:`lpopt.guarantee.place_with_guarantee`);
- ``routes``: the exact placement on the route-covering paths (``[trajectories] kind =
  "routes"``: every ordered pair of reachable rooms once, start and end cells drawn in the
  rooms); not for the corridor, which has one room (its straight paths already walk every
  lateral offset band both ways);
- ``routes+g0.001``: ``--guarantee 0.001`` with the route-covering paths as the sample (the
  scenario with ``kind = "routes"``; its fresh paths are the rooms generator's, i.i.d.).

Each placement is then verified with the full EKF on the same ``--eval-seeds`` fresh batches
of ``--eval-paths`` paths (``sampling = "iid"``, trajectory seeds 9001, 9002, ...), which none
of the four methods ever saw: the guarantee's own batches take SeedSequence seeds
(:func:`lpopt.guarantee.fresh_seed`), checked here to differ from the evaluation seeds.
Reported per placement: markers, status, the paths it was built on, rounds, the violating
paths of each evaluation batch, their total and the one-sided 95% Clopper-Pearson bound on
the pooled evaluation paths.

The rows are written after every placement (atomically, with the sidecar), so an interrupted
run keeps what it finished; ``--resume`` skips the rows already in ``--out``.

Usage::

    python experiments/guarantee_price.py [--buildings corridor willow clinic clinic_L2]
        [--cover 1 5] [--sensors no_rgbd rgbd] [--variants sample g0.01 g0.001 routes]
        [--eval-seeds 5] [--eval-paths 1000] [--time-limit 300] [--out results/guarantee_price.csv]

``python experiments/guarantee_price.py --table results/guarantee_price_*.csv`` prints the
README's table of those files. ``clinic_L2`` is ``experiments/clinic_L2.toml`` (the open-rmf clinic's level L2, shipped in
``lpopt/data/rmf``); the other buildings are built-in scenarios.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from lpopt._io import atomic_path
from lpopt.guarantee import clopper_pearson_upper, fresh_scenario, place_with_guarantee
from lpopt.placement import coverage_for, place_on_coverage
from lpopt.provenance import write_meta
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.verify import verify_placement

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
#: Building name -> scenario (built-in name or TOML path).
BUILDINGS = {"corridor": "corridor", "willow": "willow", "clinic": "clinic",
             "clinic_L2": str(HERE / "clinic_L2.toml")}
EVAL_SEED0 = 9001
VARIANTS = ("sample", "g0.01", "g0.001", "routes", "routes+g0.001")


def _key(xy: np.ndarray) -> tuple:
    return tuple(sorted(map(tuple, np.round(np.asarray(xy, float), 6).tolist())))


def markdown_table(files) -> str:
    """The README's table from result CSVs: one row per building, sensors and n; one column
    per variant, "markers (violating of evaluation paths)", certified or not."""
    df = pd.concat([pd.read_csv(f) for f in files], ignore_index=True)
    order = {v: i for i, v in enumerate(VARIANTS)}
    heads = {"sample": "sample optimum", "g0.01": "--guarantee 0.01",
             "g0.001": "--guarantee 0.001", "routes": "routes optimum",
             "routes+g0.001": "routes + --guarantee 0.001"}
    variants = sorted(df["variant"].unique(), key=order.get)
    lines = ["| building | sensors | n | " + " | ".join(heads[v] for v in variants) + " |",
             "|---|---|---|" + "---|" * len(variants)]
    border = {b: i for i, b in enumerate(BUILDINGS)}
    df = df.assign(_b=df["building"].map(border)).sort_values(["_b", "sensors", "cover_n"],
                                                               kind="stable")
    for (b, sens, n), g in df.groupby(["building", "sensors", "cover_n"], sort=False):
        cells = []
        for v in variants:
            r = g[g["variant"] == v]
            if r.empty:
                cells.append("-")
                continue
            r = r.iloc[0]
            cell = f"{int(r.n_markers)} ({int(r.eval_violating_total)}/{int(r.eval_paths)})"
            if v.startswith("g") or "+g" in v:
                cell += f", {int(r.rounds)} rd" + ("" if r.certified else ", NOT_CERTIFIED")
            elif r.status != "OPTIMAL":
                cell += f", {r.status} (bound {r.lower_bound:g})"
            cells.append(cell)
        lines.append(f"| {b} | {sens.replace('_', '-')} | {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["--table"]:
        print(markdown_table(argv[1:]))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--buildings", nargs="+", default=list(BUILDINGS), choices=list(BUILDINGS))
    ap.add_argument("--cover", nargs="+", type=int, default=[1, 5])
    ap.add_argument("--sensors", nargs="+", default=["no_rgbd", "rgbd"],
                    choices=["no_rgbd", "rgbd"])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--eval-seeds", type=int, default=5)
    ap.add_argument("--eval-paths", type=int, default=1000)
    ap.add_argument("--confidence", type=float, default=0.95)
    ap.add_argument("--time-limit", type=float, default=300.0,
                    help="per exact solve (per round with --guarantee) [s]")
    ap.add_argument("--strategy", default="augment", choices=["augment", "resolve"],
                    help="place_with_guarantee's strategy for rounds after the first")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "results" / "guarantee_price.csv"))
    ap.add_argument("--resume", action="store_true",
                    help="keep the rows of --out and skip the cells they hold")
    args = ap.parse_args(argv)
    eval_seeds = [EVAL_SEED0 + i for i in range(args.eval_seeds)]
    rows: list[dict] = []
    if args.resume and Path(args.out).is_file():
        rows = pd.read_csv(args.out).to_dict("records")
    done = {(r["building"], r["sensors"], int(r["cover_n"]), r["variant"]) for r in rows}
    scenarios = {}

    def flush():
        df = pd.DataFrame(rows)
        with atomic_path(args.out) as tmp:
            df.to_csv(tmp, index=False)
        write_meta(args.out, script="experiments/guarantee_price.py", args=vars(args),
                   method="highs", eval_seeds=eval_seeds, scenarios=scenarios)

    for building in args.buildings:
        base = load_scenario(BUILDINGS[building])
        scenarios[building] = base.to_dict()
        env = build_environment(base)
        evals = {}  # eval seed -> Environment, built once per building
        for sensors in args.sensors:
            scen = with_sensors(base, sensors == "rgbd")
            cov = coverage_for(scen, env=env, workers=args.workers, show_progress=False)
            checked: dict = {}  # placement -> per-seed (violating, max f)
            for n in args.cover:
                for variant in args.variants:
                    if (building, sensors, n, variant) in done:
                        continue
                    if variant.startswith("routes") and base.floorplan.kind == "corridor":
                        continue
                    t0 = time.perf_counter()
                    info = {"rounds": 0, "added_paths": 0, "certified": None,
                            "guarantee_seeds": ""}
                    if variant == "sample":
                        out = place_on_coverage(cov, cover_n=n, method="highs",
                                                time_limit=args.time_limit)
                        build_paths = cov.n_trajectories
                        c_used = cov
                    elif variant == "routes":
                        rscen = scen.replace(trajectories={"kind": "routes"})
                        renv = build_environment(rscen)
                        c_used = coverage_for(rscen, env=renv, workers=args.workers,
                                              show_progress=False)
                        out = place_on_coverage(c_used, cover_n=n, method="highs",
                                                time_limit=args.time_limit)
                        build_paths = c_used.n_trajectories
                    else:
                        gscen, gcov = scen, cov
                        if variant.startswith("routes+"):
                            gscen = scen.replace(trajectories={"kind": "routes"})
                            gcov = coverage_for(gscen, env=build_environment(gscen),
                                                workers=args.workers, show_progress=False)
                        eps = float(variant.rpartition("+")[2][1:])
                        g = place_with_guarantee(gscen, gcov, eps=eps,
                                                 confidence=args.confidence, cover_n=n,
                                                 method="highs", time_limit=args.time_limit,
                                                 seed=0, workers=args.workers,
                                                 strategy=args.strategy)
                        out = g.outcome
                        c_used = g.coverage
                        build_paths = g.coverage.n_trajectories
                        seeds = [r.check_seed for r in g.rounds]
                        clash = set(seeds) & set(eval_seeds)
                        if clash:
                            raise SystemExit(f"guarantee check seeds {clash} are evaluation "
                                             f"seeds; choose other --eval seeds")
                        info = {"rounds": len(g.rounds), "added_paths": g.added_paths,
                                "certified": g.certified,
                                "guarantee_seeds": ";".join(map(str, seeds)),
                                "check_paths": ";".join(str(r.check_paths) for r in g.rounds),
                                "markers_per_round": ";".join(str(r.n_markers)
                                                              for r in g.rounds),
                                "violating_per_round": ";".join(str(r.n_violating)
                                                                for r in g.rounds)}
                    place_s = time.perf_counter() - t0
                    pl = out.placement
                    xy = np.asarray(c_used.candidates)[pl.selected] if pl.selected is not None \
                        else np.zeros((0, 2))
                    key = _key(xy)
                    if key not in checked:
                        per = []
                        for s in eval_seeds:
                            if s not in evals:
                                f = fresh_scenario(base, args.eval_paths, s)
                                evals[s] = (f, build_environment(f))
                            f, fenv = evals[s]
                            res = verify_placement(with_sensors(f, sensors == "rgbd"), xy,
                                                   env=fenv, show_progress=False)
                            per.append((res.n_violating, res.max_uncertainty_m))
                        checked[key] = per
                    per = checked[key]
                    k = sum(v for v, _ in per)
                    n_eval = args.eval_paths * len(eval_seeds)
                    row = dict(building=building, sensors=sensors, cover_n=n, variant=variant,
                               n_markers=0 if pl.selected is None else len(pl.selected),
                               status=pl.status.name, lower_bound=pl.lower_bound,
                               build_paths=build_paths, n_clauses=c_used.n_clauses,
                               **{k2: v for k2, v in info.items()},
                               eval_violating="; ".join(str(v) for v, _ in per),
                               eval_violating_total=k, eval_paths=n_eval,
                               eval_upper_bound=round(clopper_pearson_upper(
                                   k, n_eval, args.confidence), 6),
                               eval_max_uncertainty_m=round(max(m for _, m in per), 4),
                               place_s=round(place_s, 1))
                    rows.append(row)
                    print(row, file=sys.stderr, flush=True)
                    flush()
    if rows:
        flush()
        print(pd.DataFrame(rows).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
