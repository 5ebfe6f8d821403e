"""The table harness on a small corridor, its files, and the solver-comparison notebook."""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pytest

from lpopt.problem import check_feasible
from lpopt.scenario import load_scenario, with_sensors
from lpopt.tables import COLUMNS, make_figures, paper_counts, run_table, write_table

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def small_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    scen = load_scenario("corridor").replace(floorplan={"length_m": 25.0},
                                             trajectories={"count": 10},
                                             placement={"xi_m": 0.2}, rgbd={"far_m": 3.5})
    run = run_table("table3", scenario=scen, cover_factors=(1, 2, 5), workers=1,
                    cache_dir=out / "cache", time_limit_s=30, show_progress=False)
    files = write_table(run, out) + make_figures(run, out)
    return run.frame, run, files, out


def test_table_columns_and_ordering(small_table):
    df, ctx, files, out = small_table
    assert list(df.columns) == COLUMNS
    assert len(df) == 6
    assert (df.ilp_status == "OPTIMAL").all()
    for m in ("greedy", "greedy_prune", "lp_round", "lagrangian"):
        assert (df[m] >= df.ilp).all()
    assert (df.lp_bound <= df.ilp + 1e-6).all()
    assert (df.lagrangian_bound <= df.ilp + 1e-6).all()
    # the reported gap is the best certified one
    assert (df.best_bound >= df[["lp_bound", "lagrangian_bound"]].max(axis=1) - 1e-6).all()
    np.testing.assert_allclose(df.ilp_gap_pct, (100 * (df.ilp - df.best_bound) / df.ilp)
                               .clip(lower=0).round(3), atol=1e-9)
    expect = 100 * (df.greedy - df.ilp) / df.ilp
    np.testing.assert_allclose(df.gap_greedy_pct, expect.round(2))
    # the paper column is the seed's Table III
    paper = paper_counts()
    p1 = paper[(paper.table == "III") & (paper.sensors == "no_rgbd") & (paper.cover_n == 1)]
    assert df[(df.sensors == "no_rgbd") & (df.cover_n == 1)].paper.iloc[0] == p1.landmarks.iloc[0]


def test_every_placement_in_the_table_is_feasible(small_table):
    df, ctx, files, out = small_table
    for (sensors, n, col), sel in ctx.placements.items():
        prob, _ = ctx.coverages[sensors].problem.with_cover(n)
        assert check_feasible(prob, sel).ok, (sensors, n, col)
        row = df[(df.sensors == sensors) & (df.cover_n == n)].iloc[0]
        assert row[col] == len(sel)


def test_files_written(small_table):
    df, ctx, files, out = small_table
    names = {p.name for p in files}
    assert {"table3.csv", "table3.tex", "table3.meta.json", "fig3_corridor_n1.png",
            "fig3_corridor_n5.png", "fig4_zeta_boxplot.png"} <= names
    back = pd.read_csv(out / "table3.csv")
    assert back.ilp.tolist() == df.ilp.tolist()
    tex = (out / "table3.tex").read_text()
    assert r"\begin{tabular}" in tex and "optimum" in tex
    import json

    meta = json.loads((out / "table3.meta.json").read_text())
    assert meta["seed"] == 0 and set(meta["scenarios"]) == {"no_rgbd", "rgbd"}
    assert meta["scenarios"]["rgbd"]["rgbd"]["enabled"] is True
    from lpopt.cache import solver_version

    assert meta["solver_version"] == solver_version()  # the key of the cached answers


def test_latex_marks_missing_cells(small_table):
    from lpopt.tables import TABLES, _latex

    df = small_table[0].copy()
    df.loc[0, "paper"] = pd.NA  # the seed's Table IV has an unreadable cell
    tex = _latex(df, TABLES["table4"])
    assert "--" in tex and tex.count(r"\\") >= 14


def test_second_run_reads_the_cache(small_table):
    df, ctx, files, out = small_table
    scen = ctx.base
    ctx2 = run_table("table3", scenario=scen, cover_factors=(1,), workers=1,
                     cache_dir=out / "cache", time_limit_s=30, show_progress=False)
    df2 = ctx2.frame
    assert len(list((out / "cache").glob("*.npz"))) == 2
    first = df[df.cover_n == 1].reset_index(drop=True)
    assert df2.ilp.tolist() == first.ilp.tolist()
    # solves are re-used too: same placements, same recorded solve times
    assert len(list((out / "cache" / "solves").glob("*.json"))) >= 8
    for key, sel in ctx2.placements.items():
        np.testing.assert_array_equal(sel, ctx.placements[key])
    for col in ("greedy_s", "lp_round_s", "ilp_s"):
        assert df2[col].tolist() == first[col].tolist()


def test_cached_placement_round_trip(tmp_path):
    import scipy.sparse as sp

    from lpopt.cache import load_placement, solve_path, store_placement
    from lpopt.problem import CoverageProblem
    from lpopt.solvers import solve

    prob = CoverageProblem(sp.csr_matrix(np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]], bool)))
    pl = solve(prob, "highs", seed=0)
    path = solve_path(prob, "highs", seed=0, time_limit=None, options=None, cache_dir=tmp_path)
    assert path != solve_path(prob, "highs", seed=1, time_limit=None, options=None,
                              cache_dir=tmp_path)
    assert path != solve_path(prob.with_cover(2)[0], "highs", seed=0, time_limit=None,
                              options=None, cache_dir=tmp_path)
    store_placement(path, pl)
    back = load_placement(path)
    np.testing.assert_array_equal(back.selected, pl.selected)
    assert (back.status, back.objective, back.lower_bound) == (pl.status, pl.objective,
                                                               pl.lower_bound)
    path.write_text("{not json")
    assert load_placement(path) is None


def _execute_notebook(path, results_dir):
    """Run a notebook headless on ``results_dir``.

    Returns the executed notebook and, as records, the object the cell under "## Run times"
    displayed (read back from the kernel's ``Out`` history, whatever the cell calls it).
    """
    import json

    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    heading = [i for i, c in enumerate(nb.cells)
               if c.cell_type == "markdown" and c.source.startswith("## Run times")]
    assert len(heading) == 1 and nb.cells[heading[0] + 1].cell_type == "code"
    times_cell = nb.cells[heading[0] + 1]
    client = nbclient.NotebookClient(nb, timeout=300, kernel_name="python3", allow_errors=True,
                                     resources={"metadata": {"path": str(results_dir)}})
    os.environ["LPOPT_RESULTS_DIR"] = str(results_dir)
    try:
        with client.setup_kernel():
            for i, cell in enumerate(nb.cells):
                client.execute_cell(cell, i)
            probe = nbformat.v4.new_code_cell(
                "import json as _json\n"
                f"print(_json.dumps(Out[{times_cell.execution_count}].reset_index()"
                ".to_dict('records')))")
            nb.cells.append(probe)
            client.execute_cell(probe, len(nb.cells) - 1)
    finally:
        os.environ.pop("LPOPT_RESULTS_DIR", None)
    text = "".join(o.get("text", "") for o in probe.outputs if o.get("name") == "stdout")
    assert text, probe.outputs
    return nb, json.loads(text)


def _check_executed_notebook(nb, shown_times, df):
    """Every chart cell shows a PNG; the run-time table shows the harness's times; no errors."""
    code = [c for c in nb.cells if c.cell_type == "code"]
    charts = [c for c in code if "plt.subplots(" in c.source]
    assert len(charts) == 2
    for c in charts:
        assert any("image/png" in o.get("data", {}) for o in c.outputs), \
            f"no image in the chart cell {c.source[:50]!r}"
    rows = {(r.get("table", r.get("level_0")), r["sensors"]): r for r in shown_times}
    assert set(rows) == {("table3", s) for s in df.sensors.unique()}
    solver_cols = ["greedy_s", "greedy_prune_s", "lp_round_s", "ilp_s"]
    for sensors, sub in df.groupby("sensors"):
        r = rows[("table3", sensors)]
        # clause generation ran once per sensor configuration (the CSV repeats it per n)
        assert r["coverage_s"] == pytest.approx(sub.coverage_s.iloc[0], rel=1e-9), sensors
        for col in solver_cols:
            assert r[col] == pytest.approx(sub[col].sum(), rel=1e-9, abs=1e-12), (sensors, col)
        assert r["total_s"] == pytest.approx(sub.coverage_s.iloc[0] + sub[solver_cols].sum().sum())
    errors = [o for c in code for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors, [f"{o['ename']}: {o['evalue']}" for o in errors]


def test_notebook_runs_headless_with_charts_and_measured_times(small_table):
    df, ctx, files, out = small_table
    assert df.cover_n.nunique() > 1  # else a per-row repeat of coverage_s would go unnoticed
    nb, shown_times = _execute_notebook(os.path.join(ROOT, "experiments", "notebooks",
                                                     "solver_comparison.ipynb"), out)
    _check_executed_notebook(nb, shown_times, df)


def test_cache_key_follows_parameters_and_map_content(tmp_path):
    import shutil

    from lpopt.cache import coverage_path
    from lpopt.scenario import _data_dir

    a = load_scenario("corridor")
    assert coverage_path(a, tmp_path) == coverage_path(load_scenario("corridor"), tmp_path)
    assert coverage_path(a, tmp_path) != coverage_path(a.replace(placement={"xi_m": 0.5}),
                                                       tmp_path)
    assert coverage_path(a, tmp_path) != coverage_path(with_sensors(a, not a.rgbd.enabled),
                                                       tmp_path)
    # a ROS map scenario: editing the image changes the key
    for f in ("willow-2010-02-18-0.10.yaml", "willow-2010-02-18-0.10.pgm"):
        shutil.copy(_data_dir() / f, tmp_path / f)
    toml = tmp_path / "w.toml"
    toml.write_text('name = "w"\n[floorplan]\nkind = "ros_map"\n'
                    'path = "willow-2010-02-18-0.10.yaml"\n')
    before = coverage_path(load_scenario(toml), tmp_path)
    pgm = tmp_path / "willow-2010-02-18-0.10.pgm"
    data = bytearray(pgm.read_bytes())
    data[-1] ^= 0xFF
    pgm.write_bytes(bytes(data))
    assert coverage_path(load_scenario(toml), tmp_path) != before


# slow: a table's cells on 2 workers (30 s of CPU for both engines); the fast lane checks
# that 2 workers give the same coverage npz on each engine (test_chunked_coverage.py)
@pytest.mark.slow
@pytest.mark.parametrize("engine", ["dask", "pool"])
def test_table_on_parallel_workers_is_the_same_table(small_table, tmp_path, engine):
    """The cells on a Dask LocalCluster or on lpopt's process pool (2 workers, largest n
    first) give the table of the in-process run, row order included."""
    if engine == "dask":
        pytest.importorskip("distributed")
    df, run, _, _ = small_table
    dask_run = run_table("table3", scenario=run.base, cover_factors=(1, 2, 5), workers=2,
                         scheduler="local" if engine == "dask" else None,
                         cache_dir=tmp_path / "cache", time_limit_s=30, show_progress=False)
    timing = [c for c in COLUMNS if c.endswith("_s")]
    pd.testing.assert_frame_equal(dask_run.frame.drop(columns=timing),
                                  df.drop(columns=timing))
    for key, sel in run.placements.items():
        got = dask_run.placements[key]
        assert (sel is None) == (got is None)
        if sel is not None:
            np.testing.assert_array_equal(np.sort(got), np.sort(sel))
    for sensors, cov in run.coverages.items():
        other = dask_run.coverages[sensors]
        assert (cov.problem.matrix != other.problem.matrix).nnz == 0
        np.testing.assert_array_equal(cov.clause_multiplicity, other.clause_multiplicity)


def test_placements_phrase_says_optimal_only_when_proven():
    from lpopt.tables import placements_phrase

    assert placements_phrase([("OPTIMAL", 0.0), ("OPTIMAL", None)]) == "optimal placements"
    said = placements_phrase([("OPTIMAL", 0.0), ("LIMIT_REACHED", 5.263),
                              ("LIMIT_REACHED", 0.98)])
    assert said == "best found placements, certified gap 5.26%"
    assert "optimal" not in said
    assert placements_phrase([("LIMIT_REACHED", None)]) == "best found placements, gap unknown"
    assert placements_phrase([("LIMIT_REACHED", float("nan"))]).endswith("gap unknown")


def test_figure_titles_follow_the_cells_status(small_table, monkeypatch):
    """A cell stopped at its time limit is drawn as best found, with its certified gap."""
    import dataclasses

    import lpopt.tables as tables

    df, run, files, out = small_table
    titles = []

    def fake_plot(*args, title="", **kwargs):
        titles.append(title)
        return None

    monkeypatch.setattr(tables, "plot_placements", fake_plot)
    monkeypatch.setattr(tables, "plot_zeta_boxplot", fake_plot)
    monkeypatch.setattr(tables, "save_figure", lambda fig, path: path)
    tables.make_figures(run, out)
    assert len(titles) == 3 and all("optimal placements" in t for t in titles)
    assert not any("best found" in t for t in titles)

    frame = df.copy()
    cell = (frame.sensors == "no_rgbd") & (frame.cover_n == 1)
    frame.loc[cell, "ilp_status"] = "LIMIT_REACHED"
    frame.loc[cell, "ilp_gap_pct"] = 4.5
    titles.clear()
    tables.make_figures(dataclasses.replace(run, frame=frame), out)
    n1, n5, zeta = titles
    assert "best found placements, certified gap 4.5%" in n1 and "optimal" not in n1
    assert "optimal placements" in n5
    assert "best found placements, certified gap 4.5%" in zeta
