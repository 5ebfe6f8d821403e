"""Reproduction of the seed's Tables III and IV, with exact optima and optimality gaps.

For each sensor configuration (without / with the RGB-D camera) and cover factor n = 1..7:
the paper's count, the greedy of the seed (Sec. III-B: on the raw clause matrix, lowest-index
ties, and the spread of its count over random tie orders), greedy on the reduced problem,
greedy with pruning, LP rounding,
the exact optimum (HiGHS through highspy, with its status), the LP bound, the gap of greedy
to the optimum, the problem sizes and the time of every stage. Writes CSV and LaTeX
(``table3.csv``/``.tex``, ``table4.csv``/``.tex``), a ``.meta.json`` sidecar with the
scenarios, seed, time limits and code version, and the seed's figures (drawn by
:mod:`lpopt.plotting`). :func:`run_table` returns a :class:`TableRun`; the figures' data
(zeta per path, the cover-factor searches) are computed here, and plotting only draws.

Table III is the corridor of the seed; Table IV has one block per building (the Willow Garage
office and the open-rmf clinic, level L1), since the seed's DISI building map is not
available.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ._io import atomic_files, first_line_is, is_sidecar, progress
from .cache import solver_version
from .cluster import dask_client, process_pool, resolve_scheduler, run_pool, run_tasks
from .coverage import CoverageResult
from .errors import InputError
from .placement import (
    CoverFactorSearch,
    coverage_for,
    landmarks_met_along,
    place_on_coverage,
    prepare_cover,
    search_cover_factor,
)
from .plotting import (
    is_figure_file,
    plot_environment,
    plot_placements,
    plot_zeta_boxplot,
    save_figure,
)
from .provenance import meta_dict
from .scenario import (
    Environment,
    Scenario,
    build_environment,
    load_scenario,
    with_sensors,
)
from .zeta import zeta

__all__ = ["TABLES", "TableSpec", "TableRun", "paper_counts", "run_table", "table_cell",
           "write_table",
           "make_figures", "cover_searches", "placements_phrase", "COLUMNS"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TableSpec:
    """One of the seed's tables: which scenario reproduces it and how it is labelled."""

    key: str
    roman: str
    scenarios: tuple[str, ...]
    paper_scenario: str
    caption: str

    @property
    def scenario(self) -> str:
        """The first (for Table III the only) scenario."""
        return self.scenarios[0]


TABLES = {
    "table3": TableSpec(
        "table3", "III", ("corridor",), "corridor_4x70",
        "Landmarks placed in the 4 m x 70 m corridor (seed Table III), 100 straight paths."),
    "table4": TableSpec(
        "table4", "IV", ("willow", "clinic"), "disi_building",
        "Landmarks placed in real buildings (seed Table IV). The seed's DISI building map is "
        "not available: lpopt uses the Willow Garage office (ROS map) and the open-rmf "
        "clinic (vector plan, level L1), 1000 room-to-room trajectories each, so the paper "
        "column is for a different building."),
}

# Table methods: column name -> solver method. ``greedy`` is the seed's (raw clause matrix);
# ``greedy_reduced`` the same rule on the reduced problem.
_HEURISTICS = {"greedy": "seed-greedy", "greedy_reduced": "greedy",
               "greedy_prune": "greedy-prune", "lp_round": "lp-round",
               "lagrangian": "lagrangian"}
#: Random tie orders of the seed's greedy: seeds 0..TIE_SEEDS-1 (columns greedy_ties_*).
TIE_SEEDS = 20
_EXACT = "certified"
#: Method options of the table runs. The Lagrangian method gets a fixed work budget, not a
#: time limit, so every cell is deterministic: 1000 subgradient iterations and 30 weighting
#: search steps per unit of work (the earlier budget, 3000 iterations at the default 100
#: steps, took 1.7-4.6 min per clinic cell; this one takes 13-15 s alone, 19-42 s beside
#: another cell, and finds the same counts but one, clinic n = 5: 86 against 85).
_OPTIONS = {"lagrangian": {"max_iterations": 1000, "weighting_ratio": 30.0},
            # the exact column: the certified pipeline without its Lagrangian stage, HiGHS
            # from greedy: first certify a 1% gap (HiGHS prunes what cannot beat the
            # incumbent by 1%: clinic n = 7, bound 119 against 120 in 55 s, where the plain
            # solve is at 117.9 after 535 s), then prove optimality in the time left
            _EXACT: {"lagrangian": False, "certify_gap": 0.01}}
#: Default time limit of each exact solve of a table [s]. HiGHS proves Table IV's clinic
#: cells n = 1..6 in 30-105 s each alone, 29-154 s two at a time on 2 cores (Table III's
#: cells take under 3 s); clinic n = 7 is certified within 0.83% (119 against 120) by the
#: 1% stage but not proven in 300 s.
TIME_LIMIT_S = 300.0

COLUMNS = [
    "scenario", "sensors", "cover_n", "paper", "greedy", "greedy_prune", "lp_round", "ilp",
    "ilp_status", "lp_bound", "gap_greedy_pct", "ilp_gap_pct", "n_candidates", "n_clauses",
    "n_rows_reduced", "n_capped", "coverage_s", "greedy_s", "greedy_prune_s", "lp_round_s",
    "ilp_s", "seed", "lagrangian", "lagrangian_bound", "lagrangian_s", "best_bound",
    "greedy_reduced", "greedy_reduced_s", "gap_greedy_reduced_pct", "greedy_ties_min",
    "greedy_ties_median", "greedy_ties_max",
]


def paper_counts() -> pd.DataFrame:
    """The seed's landmark counts (Tables III and IV), shipped with the package."""
    return pd.read_csv(Path(__file__).resolve().parent / "data" / "paper_landmark_counts.csv")


def _paper_lookup(spec: TableSpec) -> dict:
    df = paper_counts()
    df = df[df["table"] == spec.roman]
    return {(r.sensors, int(r.cover_n)): (None if pd.isna(r.landmarks) else int(r.landmarks))
            for r in df.itertuples()}


@dataclass(frozen=True, eq=False)
class TableRun:
    """One computed table and what its figures and provenance need.

    Attributes
    ----------
    frame : pandas.DataFrame
        The table, columns :data:`COLUMNS`.
    spec : TableSpec
    base : Scenario
        The table's scenario (sensors as configured).
    env : Environment
    env_s : float
        Time to build the environment [s].
    scenarios, coverages : dict keyed by ``"no_rgbd"`` / ``"rgbd"``
        The scenario with that sensor choice and its coverage matrix.
    placements : dict
        ``(sensors, cover_n, column) -> selected`` candidate indices (None: no placement).
    seed, time_limit_s, use_cache, cache_dir
        The arguments of :func:`run_table`.
    parts : tuple of TableRun
        One run per building of the table (``frame`` is their rows together; the other
        attributes are those of the first building). Empty for a one-building part.
    """

    frame: pd.DataFrame
    spec: TableSpec
    base: Scenario
    env: Environment
    env_s: float
    scenarios: dict[str, Scenario]
    coverages: dict[str, CoverageResult]
    placements: dict = field(repr=False)
    seed: int = 0
    time_limit_s: float = TIME_LIMIT_S
    use_cache: bool = True
    cache_dir: object = None
    parts: tuple = ()

    @property
    def buildings(self) -> tuple["TableRun", ...]:
        """The one-building runs of the table (itself when it has one building)."""
        return self.parts if self.parts else (self,)

    def placement_xy(self, sensors: str, n: int, column: str = "ilp") -> np.ndarray:
        """(L, 2) coordinates [m] of one cell's placement (empty without one)."""
        sel = self.placements.get((sensors, n, column))
        cands = self.coverages[sensors].candidates
        return np.zeros((0, 2)) if sel is None else cands[np.asarray(sel, dtype=int)]


def table_cell(cov: CoverageResult, n: int, *, sensors: str, scenario_name: str, paper=None,
               coverage_s: float, seed: int, time_limit_s: float, use_cache: bool,
               cache_dir) -> tuple[dict, dict]:
    """One cell of a table: every method on the coverage ``cov`` at cover factor ``n``.

    A plain function of picklable arguments, so that a sweep can run its cells as tasks on
    a Dask cluster (:func:`run_table` with ``scheduler``).

    Returns
    -------
    row : dict
        The cell's row (:data:`COLUMNS`).
    placements : dict
        ``column -> selected`` candidate indices (None: no placement).
    """
    placements = {}
    row = {"scenario": scenario_name, "sensors": sensors, "cover_n": int(n), "paper": paper,
           "n_candidates": cov.n_candidates, "n_clauses": cov.n_clauses,
           "coverage_s": round(coverage_s, 3), "seed": seed}
    prepared = prepare_cover(cov, int(n))
    cached = {"use_cache": use_cache, "cache_dir": cache_dir, "prepared": prepared}
    for col, method in _HEURISTICS.items():
        out = place_on_coverage(cov, method=method, seed=seed,
                                options=_OPTIONS.get(method), **cached)
        row[col] = None if out.placement.selected is None else len(out.placement.selected)
        row[f"{col}_s"] = round(out.placement.runtime_s, 4)
        placements[col] = out.placement.selected
        if col == "lp_round":
            row["lp_bound"] = out.placement.lower_bound
        if col == "lagrangian":
            row["lagrangian_bound"] = out.placement.lower_bound
    ties = []
    for s in range(TIE_SEEDS):
        out = place_on_coverage(cov, method="seed-greedy", seed=s, options={"ties": "random"},
                                **cached)
        ties.append(len(out.placement.selected))
    row["greedy_ties_min"] = int(min(ties))
    row["greedy_ties_median"] = float(np.median(ties))
    row["greedy_ties_max"] = int(max(ties))
    ex = place_on_coverage(cov, method=_EXACT, seed=seed, time_limit=time_limit_s,
                           options=_OPTIONS.get(_EXACT), **cached)
    pl = ex.placement
    row["ilp"] = None if pl.selected is None else len(pl.selected)
    row["ilp_status"] = pl.status.name
    row["ilp_s"] = round(pl.runtime_s, 4)
    # the best certified bound of the cell: HiGHS's, the LP's or the Lagrangian's
    bounds = [b for b in (pl.lower_bound, row["lp_bound"], row["lagrangian_bound"])
              if b is not None]
    best = max(bounds) if bounds else None
    if best is not None and row["ilp"] is not None:
        best = min(best, float(row["ilp"]))  # a bound above a feasible cost is rounding
    row["best_bound"] = None if best is None else round(float(best), 4)
    row["ilp_gap_pct"] = (None if best is None or not row["ilp"] else
                          round(100.0 * max(0.0, row["ilp"] - best) / row["ilp"], 3))
    row["n_rows_reduced"] = ex.n_rows
    row["n_capped"] = ex.n_capped
    placements["ilp"] = pl.selected
    for col in ("greedy", "greedy_reduced"):
        row[f"gap_{col}_pct"] = (round(100.0 * (row[col] - row["ilp"]) / row["ilp"], 2)
                                 if row["ilp"] and row[col] is not None else None)
    for key in ("lp_bound", "lagrangian_bound"):
        if row[key] is not None:
            row[key] = round(float(row[key]), 4)
    return row, placements


def run_table(table: str, *, scenario: Scenario | None = None, cover_factors=range(1, 8),
              workers: int = 2, scheduler: str | None = None, use_cache: bool = True,
              cache_dir=None, time_limit_s: float = TIME_LIMIT_S, seed: int = 0,
              show_progress: bool = True) -> TableRun:
    """Compute one table.

    Parameters
    ----------
    table : {"table3", "table4"}
    scenario : Scenario or sequence of Scenario, optional
        Override the table's built-in scenarios (tests use small ones); one block of rows
        per scenario.
    cover_factors : iterable of int
    workers : int
        Processes for clause generation and for the cells (the size of lpopt's pool, or of
        a Dask LocalCluster); 1 runs the cells in this process.
    scheduler : str, optional
        Run clause generation and the cells (sensors x n, every method of a cell in one
        task) on Dask (:func:`lpopt.cluster.resolve_scheduler`; default
        ``$LPOPT_DASK_SCHEDULER``, else both on lpopt's process pool). The table does not
        depend on it, save the timing columns (and cells that reach the time limit).
    use_cache, cache_dir
        Coverage and solve caches (:func:`lpopt.placement.coverage_for`,
        :func:`lpopt.cache.solve_path`).
    time_limit_s : float
        Time limit of each exact solve [s]; a cell that hits it reports its gap.
    seed : int
        Seed of every solver.

    Returns
    -------
    TableRun
    """
    if table not in TABLES:
        raise InputError(f"table must be one of {sorted(TABLES)}, got {table!r}")
    spec = TABLES[table]
    if scenario is None:
        bases = [load_scenario(name) for name in spec.scenarios]
    elif isinstance(scenario, Scenario):
        bases = [scenario]
    else:
        bases = list(scenario)
    scheduler = resolve_scheduler(scheduler)
    cover_factors = list(cover_factors)
    with contextlib.ExitStack() as stack:
        client = (stack.enter_context(dask_client(scheduler, workers=workers))
                  if scheduler is not None else None)
        # without Dask the cells run on lpopt's pool, started once for the whole table
        pool = (stack.enter_context(process_pool(workers))
                if client is None and workers > 1 and len(cover_factors) > 1 else None)
        parts = [_run_table(spec, base, cover_factors, workers=workers, client=client,
                            pool=pool,
                            use_cache=use_cache, cache_dir=cache_dir,
                            time_limit_s=time_limit_s, seed=seed,
                            show_progress=show_progress) for base in bases]
    if len(parts) == 1:
        return parts[0]
    frame = pd.concat([p.frame for p in parts], ignore_index=True)
    return dataclasses.replace(parts[0], frame=frame, parts=tuple(parts),
                               env_s=sum(p.env_s for p in parts))


def _run_table(spec: TableSpec, base: Scenario, cover_factors: list, *, workers: int, client,
               pool, use_cache: bool, cache_dir, time_limit_s: float, seed: int,
               show_progress: bool) -> TableRun:
    paper = _paper_lookup(spec)
    t0 = time.perf_counter()
    env = build_environment(base)
    env_s = time.perf_counter() - t0
    # clause generation joins the run's cluster by its address (a LocalCluster started
    # for the run is shared, not started again)
    address = client.scheduler_info()["address"] if client is not None else None
    rows, placements, scenarios, coverages = [], {}, {}, {}
    for sensors, rgbd in (("no_rgbd", False), ("rgbd", True)):
        scen = with_sensors(base, rgbd)
        scenarios[sensors] = scen
        t0 = time.perf_counter()
        cov = coverage_for(scen, env=env, workers=workers, scheduler=address,
                           use_cache=use_cache, cache_dir=cache_dir,
                           show_progress=show_progress)
        coverage_s = time.perf_counter() - t0
        coverages[sensors] = cov
        kwargs = {"sensors": sensors, "scenario_name": base.name, "coverage_s": coverage_s,
                  "seed": seed, "time_limit_s": time_limit_s, "use_cache": use_cache,
                  "cache_dir": cache_dir}
        bar = progress(total=len(cover_factors), desc=f"{spec.key} {base.name} {sensors}", unit="n",
                       enabled=show_progress)

        def collect(i, result, sensors=sensors, bar=bar):
            row, cell = result
            rows.append(row)
            for col, sel in cell.items():
                placements[(sensors, row["cover_n"], col)] = sel
            bar.update(1)

        try:
            # a coverage without clauses (every cell 0 markers) is not worth tasks
            if client is None and (pool is None or cov.n_clauses == 0):
                for i, n in enumerate(cover_factors):
                    collect(i, table_cell(cov, n, **kwargs))
            elif client is None:
                # the largest n first: the slowest cells start first and the pool stays busy
                order = sorted(cover_factors, reverse=True)
                run_pool(pool, functools.partial(table_cell, **kwargs),
                         [(cov, n) for n in order], collect, window=len(order))
            else:
                cov_f = client.scatter(cov, broadcast=True, hash=False)
                run_tasks(client, functools.partial(table_cell, **kwargs),
                          [(cov_f, n) for n in cover_factors], collect,
                          window=2 * max(1, sum(client.nthreads().values())), ordered=True)
                client.cancel([cov_f], force=True)
            # paper counts are looked up here, not shipped with the task
            for row in rows:
                if row["sensors"] == sensors:
                    row["paper"] = paper.get((sensors, row["cover_n"]))
        finally:
            bar.close()
    # one row order however the cells ran: sensors as above, then n
    rows.sort(key=lambda r: (r["sensors"] != "no_rgbd", r["cover_n"]))
    df = pd.DataFrame(rows, columns=COLUMNS)
    for col in ("paper", "greedy", "greedy_reduced", "greedy_prune", "lp_round", "lagrangian",
                "ilp", "greedy_ties_min", "greedy_ties_max"):
        df[col] = df[col].astype("Int64")  # counts stay integers next to missing cells
    return TableRun(frame=df, spec=spec, base=base, env=env, env_s=env_s, scenarios=scenarios,
                    coverages=coverages, placements=placements, seed=seed,
                    time_limit_s=time_limit_s, use_cache=use_cache, cache_dir=cache_dir)


def _latex(df: pd.DataFrame, spec: TableSpec) -> str:
    """A booktabs table: one block per building and sensor configuration, one column per n."""
    ns = sorted(df["cover_n"].unique())
    lines = [
        r"\begin{table}[t]", r"\centering",
        rf"\caption{{{spec.caption} Greedy = the seed's greedy on the raw clause matrix (lowest-index ties; ties = min/median/max over {TIE_SEEDS} random tie orders); greedy (reduced) = the same rule on the reduced problem. Exact optimum by HiGHS; best bound = the largest certified lower bound of HiGHS, the LP relaxation and the Lagrangian dual; gap = (greedy - optimum) / optimum.}}",
        rf"\label{{tab:{spec.key}}}",
        r"\begin{tabular}{ll" + "r" * len(ns) + "}", r"\toprule",
        r" & & \multicolumn{" + str(len(ns)) + r"}{c}{cover factor $n$} \\",
        " & & " + " & ".join(str(n) for n in ns) + r" \\", r"\midrule",
    ]
    labels = [("paper", "paper (greedy)"), ("greedy", "greedy (seed)"),
              ("ties", "ties min/med/max"), ("greedy_reduced", "greedy (reduced)"),
              ("greedy_prune", "greedy + prune"), ("lp_round", "LP rounding"),
              ("lagrangian", "Lagrangian"), ("ilp", "optimum"), ("best_bound", "best bound"),
              ("gap_greedy_pct", r"gap greedy [\%]")]
    names = list(dict.fromkeys(df["scenario"]))
    blocks = [(name, sensors) for name in names for sensors in ("no_rgbd", "rgbd")]
    for b, (name, sensors) in enumerate(blocks):
        title = {"no_rgbd": "no RGB-D", "rgbd": "RGB-D"}[sensors]
        if len(names) > 1:
            title = f"{name}, {title}"
        sub = df[(df["sensors"] == sensors) & (df["scenario"] == name)].set_index("cover_n")
        for i, (col, label) in enumerate(labels):
            cells = []
            for n in ns:
                if n not in sub.index:
                    cells.append("--")
                    continue
                if col == "ties":
                    lo, med, hi = (sub.at[n, f"greedy_ties_{k}"] for k in ("min", "median", "max"))
                    cells.append("--" if pd.isna(lo) else f"{int(lo)}/{float(med):g}/{int(hi)}")
                    continue
                v = sub.at[n, col]
                if v is None or pd.isna(v):
                    cells.append("--")
                elif col == "ilp" and sub.at[n, "ilp_status"] != "OPTIMAL":
                    cells.append(f"{int(v)}$^*$")
                elif col in ("lp_bound", "best_bound", "gap_greedy_pct"):
                    cells.append(f"{float(v):.1f}")
                else:
                    cells.append(str(int(v)))
            lines.append((title if i == 0 else "") + f" & {label} & " + " & ".join(cells) + r" \\")
        lines.append(r"\midrule" if b < len(blocks) - 1 else r"\bottomrule")
    lines += [r"\end{tabular}", r"\end{table}", ""]
    if (df["ilp_status"] != "OPTIMAL").any():
        lines.insert(-3, r"\multicolumn{" + str(len(ns) + 2) +
                     r"}{l}{$^*$ best found within the time limit, not proven optimal} \\")
    return "\n".join(lines)


def output_files(table: str, out_dir, *, figures: bool = True) -> list[tuple[Path, Callable]]:
    """Every file ``lpopt reproduce TABLE --out OUT_DIR`` writes, each with a test of whether
    an existing file there is one lpopt wrote (safe to replace), for checks before any work.

    ``<table>.csv`` (its header), ``<table>.tex`` (a booktabs table), ``<table>.meta.json``
    (an lpopt sidecar) and, with ``figures``, the PNGs of :func:`make_figures`.
    """
    spec = TABLES[table]
    out = Path(out_dir)

    def is_table_csv(p) -> bool:
        return _header_starts(p, COLUMNS[:3])

    def is_table_tex(p) -> bool:
        return first_line_is(p, r"\begin{table}[t]")

    files = [(out / f"{spec.key}.csv", is_table_csv), (out / f"{spec.key}.tex", is_table_tex),
             (out / f"{spec.key}.meta.json", is_sidecar)]
    if figures:
        if spec.key == "table3":
            names = ["fig3_corridor_n1.png", "fig3_corridor_n5.png", "fig4_zeta_boxplot.png"]
        else:
            names = [f"fig5_{load_scenario(s).name}_{part}.png" for s in spec.scenarios
                     for part in ("trajectories", "n1", "n5")]
        files += [(out / n, is_figure_file) for n in names]
    return files


def _header_starts(path, columns) -> bool:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.readline().strip().split(",")[:len(columns)] == list(columns)
    except OSError:
        return False


def write_table(run: TableRun, out_dir) -> list[Path]:
    """Write ``<table>.csv``, ``<table>.tex`` and ``<table>.meta.json`` atomically."""
    spec, df = run.spec, run.frame
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, tex_path, meta_path = (out / f"{spec.key}.csv", out / f"{spec.key}.tex",
                                     out / f"{spec.key}.meta.json")
    tex = _latex(df, spec)
    meta = meta_dict(**{
        "table": spec.key, "paper_table": spec.roman, "caption": spec.caption,
        "seed": run.seed, "time_limit_s_per_exact_solve": run.time_limit_s,
        "methods": {**_HEURISTICS, "ilp": _EXACT}, "method_options": _OPTIONS,
        "tie_break_seeds": list(range(TIE_SEEDS)),
        # the solver code hash in the solve cache keys of this run's answers, so that
        # experiments/verify_placements.py --table4 finds them after the solvers change
        "solver_version": solver_version(),
        "scenarios": ({k: s.to_dict() for k, s in run.scenarios.items()} if not run.parts else
                      {f"{part.base.name}/{k}": s.to_dict() for part in run.parts
                       for k, s in part.scenarios.items()}),
    })
    # the three files appear together or not at all (a full disk fails before any rename)
    with atomic_files(csv_path, tex_path, meta_path) as (tmp_csv, tmp_tex, tmp_meta):
        df.to_csv(tmp_csv, index=False)
        tmp_tex.write_text(tex)
        tmp_meta.write_text(json.dumps(meta, indent=2, sort_keys=True, default=str))
    return [csv_path, tex_path, meta_path]


def placements_phrase(cells) -> str:
    """How a figure names its exact placements: "optimal" only when every one is proven so.

    ``cells`` holds one ``(status, gap_pct)`` per placement drawn (status a
    :class:`~lpopt.solvers.Status` name; gap_pct the certified gap [%] or None). Returns
    ``"optimal placements"`` when every status is OPTIMAL, otherwise ``"best found
    placements, certified gap X%"`` with the largest gap of the unproven ones (``"gap
    unknown"`` when one of them has none).
    """
    cells = list(cells)
    open_ = [gap for status, gap in cells if status != "OPTIMAL"]
    if not open_:
        return "optimal placements"
    if any(gap is None or pd.isna(gap) for gap in open_):
        return "best found placements, gap unknown"
    return f"best found placements, certified gap {float(max(open_)):.3g}%"


def _cell_quality(run: TableRun, sensors: str, n: int, placement=None) -> tuple[str, object]:
    """(status, certified gap %) of the exact placement of one cell.

    From the table's row when it has the cell (its gap uses the best bound of HiGHS, the LP
    and the Lagrangian method), else from ``placement`` (HiGHS's own bound).
    """
    df = run.frame
    row = df[(df["scenario"] == run.base.name) & (df["sensors"] == sensors)
             & (df["cover_n"] == n)]
    if len(row):
        status, gap = row["ilp_status"].iloc[0], row["ilp_gap_pct"].iloc[0]
        return str(status), (None if pd.isna(gap) else float(gap))
    if placement is None:
        return "UNKNOWN", None
    gap = placement.gap
    return placement.status.name, (None if gap is None else 100.0 * float(gap))


_COLOURS = {"no_rgbd": "tab:green", "rgbd": "tab:red"}
_LABELS = {"no_rgbd": "without RGB-D", "rgbd": "with RGB-D"}
FIG4_MISS_PROB = 0.4
FIG4_CONFIDENCE = 0.95


def cover_searches(run: TableRun, *, n_max: int = 10) -> dict[str, CoverFactorSearch]:
    """The smallest safe cover factor for each sensor configuration (seed Fig. 5c).

    Miss probability :data:`FIG4_MISS_PROB`, success :data:`FIG4_CONFIDENCE`, the table's
    exact method and its options, seed, time limit and caches (so the cells the table solved
    are read from the solve cache).
    """
    return {s: search_cover_factor(run.scenarios[s], run.coverages[s],
                                   miss_prob=FIG4_MISS_PROB, confidence=FIG4_CONFIDENCE,
                                   method=_EXACT, options=_OPTIONS.get(_EXACT),
                                   time_limit=run.time_limit_s, seed=run.seed, env=run.env,
                                   n_max=n_max, use_cache=run.use_cache,
                                   cache_dir=run.cache_dir)
            for s in ("no_rgbd", "rgbd")}


def zeta_panels(run: TableRun) -> list[tuple[str, dict]]:
    """zeta(m_i, n) over the paths for every solved n, per sensor configuration (Fig. 4)."""
    done = sorted({k[1] for k in run.placements})
    panels = []
    for s in ("rgbd", "no_rgbd"):
        by_n = {}
        for n in done:
            m = landmarks_met_along(run.scenarios[s], run.placement_xy(s, n), env=run.env)
            by_n[n] = zeta(m, n, FIG4_MISS_PROB)
        panels.append((f"({'a' if s == 'rgbd' else 'b'}) {_LABELS[s]}", by_n))
    return panels


def make_figures(run: TableRun, out_dir) -> list[Path]:
    """The seed's figures for a computed table (exact placements; see module docstring).

    Table III: ``fig3_corridor_n1.png``, ``fig3_corridor_n5.png`` (placements with and
    without RGB-D) and ``fig4_zeta_boxplot.png`` (zeta(m_i, n) over the paths, gamma_f = 0.4).
    Table IV, for each building ``<name>``: ``fig5_<name>_trajectories.png``,
    ``fig5_<name>_n1.png`` (gamma_f = 0) and ``fig5_<name>_n5.png`` (the cover factor found
    for gamma_f = 0.4, nu_d = 0.95).
    """
    out = Path(out_dir)
    spec, env = run.spec, run.env
    name = run.base.name
    written = []
    placements_done = {k[1] for k in run.placements}

    def both(n):
        return [(f"{_LABELS[s]}, n = {n}", run.placement_xy(s, n), _COLOURS[s])
                for s in ("no_rgbd", "rgbd")]

    if spec.key == "table3":
        for n in (1, 5):
            if n not in placements_done:
                continue
            what = placements_phrase(_cell_quality(run, s, n) for s in ("no_rgbd", "rgbd"))
            fig = plot_placements(env, both(n), n_trajectories=0,
                                  title=f"{name}: {what} for cover factor "
                                        f"n = {n} (seed Fig. 3)")
            written.append(save_figure(fig, out / f"fig3_corridor_n{n}.png"))
        what = placements_phrase(_cell_quality(run, s, n) for s in ("no_rgbd", "rgbd")
                                 for n in sorted(placements_done))
        fig = plot_zeta_boxplot(zeta_panels(run), miss_prob=FIG4_MISS_PROB,
                                confidence=FIG4_CONFIDENCE,
                                title="Probability of n consecutive missed landmarks over the "
                                      f"corridor paths (seed Fig. 4), {what}")
        written.append(save_figure(fig, out / "fig4_zeta_boxplot.png"))
    else:
        for part in run.buildings:
            written += _building_figures(part, out)
    return written


def _building_figures(run: TableRun, out: Path) -> list[Path]:
    """Seed Fig. 5 for one building: ``fig5_<name>_trajectories.png``, ``_n1.png``, ``_n5.png``."""
    env, name = run.env, run.base.name
    written = []
    fig = plot_environment(env, n_trajectories=None,
                           title=f"{name}: {len(env.trajectories)} room-to-room "
                                 f"trajectories (seed Fig. 5a)")
    written.append(save_figure(fig, out / f"fig5_{name}_trajectories.png"))
    if 1 in {k[1] for k in run.placements}:
        what = placements_phrase(_cell_quality(run, s, 1) for s in ("no_rgbd", "rgbd"))
        fig = plot_placements(env, [(f"{_LABELS[s]}, n = 1", run.placement_xy(s, 1), _COLOURS[s])
                                    for s in ("no_rgbd", "rgbd")], n_trajectories=0,
                              title=f"{name}: {what}, n = 1, no missed "
                                    f"detections (seed Fig. 5b)")
        written.append(save_figure(fig, out / f"fig5_{name}_n1.png"))
    found, quality = [], []
    for s, res in cover_searches(run).items():
        pl = res.outcome.placement
        xy = run.coverages[s].candidates[np.asarray(pl.selected, dtype=int)]
        n_txt = res.result.n if res.result.n is not None else f">{10}"
        found.append((f"{_LABELS[s]}, n = {n_txt}", xy, _COLOURS[s]))
        quality.append(_cell_quality(run, s, res.outcome.cover_n, pl))
    fig = plot_placements(env, found, n_trajectories=0,
                          title=f"{name}: {placements_phrase(quality)} for miss probability "
                                f"{FIG4_MISS_PROB} and success {FIG4_CONFIDENCE} "
                                f"(seed Fig. 5c; n from the search)")
    written.append(save_figure(fig, out / f"fig5_{name}_n5.png"))
    return written
