"""Nothing lost, nothing false: outputs, caches and limits under faults and bad input.

One test (or a few) per class of issue 11: inputs never overwritten, failures reported as
failures, caches checked before use, OS failures as one line and results that appear with
their sidecars or not at all, time limits that still return a placement, verify's input
rules, and the small ones.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _helpers import ORLIB, corridor_toml, one_error_line, run_cli

from lpopt._io import TMP_TAG, atomic_files, clean_stale_temps
from lpopt.orlib import read_orlib
from lpopt.problem import check_feasible
from lpopt.solvers import METHODS, Status, solve

DATA = ORLIB


@pytest.fixture()
def work(tmp_path):
    (tmp_path / "mini.toml").write_text(corridor_toml())
    env = {**os.environ, "LPOPT_CACHE_DIR": str(tmp_path / "cache")}
    return tmp_path, env


# ------------------------------------------------------------------ 1. inputs never destroyed

def test_place_refuses_to_write_over_its_scenario(work):
    d, env = work
    before = (d / "mini.toml").read_text()
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", d / "mini.toml", env=env)
    one_error_line(r, "--out")
    assert (d / "mini.toml").read_text() == before


def test_place_out_must_be_a_csv_and_other_kinds_need_force(work):
    d, env = work
    plan = d / "plan.geojson"
    plan.write_text('{"type": "FeatureCollection", "features": []}')
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", plan, env=env)
    one_error_line(r, ".csv")
    other = d / "table.csv"
    other.write_text("scenario,sensors\nx,y\n")
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", other, env=env)
    one_error_line(r, "--force")
    assert other.read_text() == "scenario,sensors\nx,y\n"
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", other, "--force", env=env)
    assert r.returncode == 0, r.stderr
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", other, env=env)  # now ours
    assert r.returncode == 0, r.stderr


def test_plot_refuses_to_write_over_the_map_image(tmp_path):
    from lpopt.geometry import write_ros_map

    img = np.zeros((60, 100), dtype=np.uint8)
    img[5:55, 5:95] = 254
    image = write_ros_map(tmp_path / "map.yaml", img, resolution_m=0.1)
    (tmp_path / "s.toml").write_text('name = "m"\n[floorplan]\nkind = "ros_map"\n'
                                     'path = "map.yaml"\n')
    before = image.read_bytes()
    r = run_cli("plot", tmp_path / "s.toml", "--out", image, "--force")
    one_error_line(r, "reads that file")
    assert image.read_bytes() == before


def test_unknown_figure_suffix_and_empty_out_are_one_line(work):
    d, env = work
    one_error_line(run_cli("plot", d / "mini.toml", "--out", d / "x.pgm"), ".png")
    one_error_line(run_cli("plot", d / "mini.toml", "--out", ""), "--out")


# ------------------------------------------------------------------ 2. failures are failures

def test_cover_search_that_finds_no_safe_n_exits_4_and_says_so_everywhere(work):
    d, env = work
    out = d / "p.csv"
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--miss-prob", "1.0", "--out", out,
                "--json", env=env)
    assert r.returncode == 4, r.stderr
    summary = json.loads(r.stdout)
    assert summary["status"] == "NOT_FOUND" and summary["cover_search_status"] == "NOT_FOUND"
    meta = json.loads((d / "p.csv.meta.json").read_text())
    assert meta["status"] == "NOT_FOUND"
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--miss-prob", "1.0", "--out", out, env=env)
    assert r.returncode == 4 and "no safe cover factor" in r.stdout and "OPTIMAL" not in r.stdout


# ------------------------------------------------------------------ 3. caches checked

def _cached_scenario(d, env):
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", d / "p.csv", "--json", env=env)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_coverage_of_another_configuration_under_this_key_is_rebuilt(work):
    d, env = work
    want = _cached_scenario(d, env)["n_selected"]
    cache = Path(env["LPOPT_CACHE_DIR"])
    no_rgbd = next(cache.glob("coverage-*-no_rgbd-*.npz"))
    r = run_cli("place", d / "mini.toml", "--rgbd", "--out", d / "q.csv", env=env)
    assert r.returncode == 0, r.stderr
    rgbd = next(cache.glob("coverage-*-rgbd-*.npz"))
    no_rgbd.write_bytes(rgbd.read_bytes())  # a valid file, stored under the wrong key
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", d / "p.csv", "--json", env=env)
    assert r.returncode == 0
    assert json.loads(r.stdout)["n_selected"] == want
    assert "ignoring coverage cache file" in r.stderr


def test_coverage_file_with_wrong_array_shape_is_rebuilt(work):
    d, env = work
    want = _cached_scenario(d, env)["n_selected"]
    path = next(Path(env["LPOPT_CACHE_DIR"]).glob("coverage-*.npz"))
    with np.load(path, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files}
    data["extra__candidates_xy"] = data["extra__candidates_xy"][:5]
    np.savez_compressed(path, **data)
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", d / "p.csv", "--json", env=env)
    assert r.returncode == 0, r.stderr
    # caught by its content digest (issue 29) before its shapes are looked at
    assert json.loads(r.stdout)["n_selected"] == want and "digest" in r.stderr


def test_cached_placement_missing_a_landmark_is_not_trusted(work, caplog):
    from lpopt.placement import coverage_for, place_on_coverage
    from lpopt.scenario import load_scenario, with_sensors

    d, env = work
    cache = d / "solve-cache"
    scen = with_sensors(load_scenario(d / "mini.toml"), False)
    cov = coverage_for(scen, cache_dir=cache, show_progress=False)
    first = place_on_coverage(cov, method="highs", use_cache=True, cache_dir=cache).placement
    assert first.status is Status.OPTIMAL and first.n_selected > 0
    (entry_path,) = (cache / "solves").glob("highs-*.json")
    entry = json.loads(entry_path.read_text())
    entry["selected"], entry["objective"] = entry["selected"][:-1], entry["objective"] - 1
    entry_path.write_text(json.dumps(entry))
    again = place_on_coverage(cov, method="highs", use_cache=True, cache_dir=cache).placement
    assert again.n_selected == first.n_selected and again.status is Status.OPTIMAL
    assert "ignoring solve cache entry" in caplog.text
    prob, _ = cov.problem.with_cover(1)
    assert check_feasible(prob, again.selected)
    # and an entry stored under another key (copied from elsewhere) is not used either
    entry["key"] = "somewhere-else"
    entry_path.write_text(json.dumps(entry))
    caplog.clear()
    place_on_coverage(cov, method="highs", use_cache=True, cache_dir=cache)
    assert "stored under key" in caplog.text


# ------------------------------------------------------------------ 4. OS failures, pairs

def test_read_only_output_folder_is_one_line(work):
    d, env = work
    ro = d / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user that can write into read-only folders")
        r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", ro / "p.csv", env=env)
        one_error_line(r, str(ro))
    finally:
        ro.chmod(0o700)


def test_out_under_proc_is_one_line(work):
    d, env = work
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", "/proc/lpopt-test/p.csv",
                env=env)
    one_error_line(r, "/proc")


def test_full_disk_leaves_no_half_pair(tmp_path, monkeypatch):
    from lpopt import placement

    real = Path.write_text

    def full(self, *a, **k):
        if self.name.endswith(TMP_TAG + ".json"):
            raise OSError(28, "No space left on device", str(self))
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", full)
    out = tmp_path / "p.csv"
    with pytest.raises(OSError):
        placement.write_placement_csv(out, np.zeros((3, 2)), [0, 2], {"scenario": "x"})
    assert list(tmp_path.iterdir()) == []


def test_full_disk_table_leaves_no_partial_table(tmp_path, monkeypatch):
    import pandas as pd

    from lpopt import tables

    def full(self, *a, **k):
        raise OSError(28, "No space left on device", "x")

    monkeypatch.setattr(Path, "write_text", full)
    run = tables.TableRun(frame=pd.DataFrame(columns=tables.COLUMNS), spec=tables.TABLES["table3"],
                          base=None, env=None, env_s=0.0, scenarios={}, coverages={},
                          placements={})
    with pytest.raises(OSError):
        tables.write_table(run, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_temp_files_of_a_killed_run_are_removed_by_the_next(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    stale = tmp_path / f".p.csv.{dead}.abc123{TMP_TAG}.csv"
    stale.write_text("half")
    mine = tmp_path / f".q.csv.{os.getpid()}.xyz{TMP_TAG}.csv"
    mine.write_text("in use")
    with atomic_files(tmp_path / "p.csv") as (tmp,):
        tmp.write_text("ok")
    assert not stale.exists() and mine.exists() and (tmp_path / "p.csv").read_text() == "ok"
    assert clean_stale_temps(tmp_path) == []


# ------------------------------------------------------------------ 7. time limits

@pytest.mark.parametrize("method", [m for m in METHODS if METHODS[m].exact] + ["lp-round"])
def test_every_method_returns_a_placement_when_the_limit_strikes(method):
    p = read_orlib(DATA / "scp41.txt")
    res = solve(p, method, time_limit=1e-9, seed=0)
    assert res.status in (Status.LIMIT_REACHED, Status.OPTIMAL, Status.FEASIBLE)
    assert res.selected is not None and check_feasible(p, res.selected)


# ------------------------------------------------------------------ 8. verify's input rules

def _placed(d, env):
    r = run_cli("place", d / "mini.toml", "--no-rgbd", "--out", d / "p.csv", env=env)
    assert r.returncode == 0, r.stderr
    return (d / "p.csv").read_text().splitlines()


@pytest.mark.parametrize("edit, words", [
    (lambda rows: rows[:2] + [rows[1]] + rows[2:], ["same marker"]),
    (lambda rows: [rows[0], "99999," + rows[1].split(",", 1)[1]] + rows[2:],
     ["candidate 99999"]),
    (lambda rows: [rows[0], "-1," + rows[1].split(",", 1)[1]] + rows[2:], ["candidate -1"]),
    (lambda rows: [rows[0], "3," + rows[1].split(",", 1)[1]] + rows[2:], ["lies at"]),
])
def test_verify_rejects_bad_placement_rows(work, edit, words):
    d, env = work
    rows = _placed(d, env)
    bad = d / "bad.csv"
    bad.write_text("\n".join(edit(rows)) + "\n")
    one_error_line(run_cli("verify", d / "mini.toml", bad, "--no-rgbd", env=env), *words)


def test_verify_warns_of_markers_outside_the_building(work):
    d, env = work
    outside = d / "out.csv"
    outside.write_text("x_m,y_m\n5.0,2.0\n-30.0,2.0\n")
    r = run_cli("verify", d / "mini.toml", outside, "--no-rgbd", "--json", env=env)
    assert r.returncode in (0, 3)
    assert json.loads(r.stdout)["n_markers_outside"] == 1
    assert "outside the free space" in r.stderr


# ------------------------------------------------------------------ 9. small ones

def test_usage_error_is_one_line():
    one_error_line(run_cli("place"), "Missing argument")
    one_error_line(run_cli("solve", "scp41", "--bogus"), "--bogus")


def test_rail_file_named_scp_is_read_as_rail(tmp_path):
    f = tmp_path / "scp_not.txt"
    f.write_text((DATA / "rail516.txt").read_text())
    assert read_orlib(f).n_cols == read_orlib(DATA / "rail516.txt").n_cols == 47311


def test_zero_trajectories_is_an_error_not_an_optimum(work):
    d, env = work
    (d / "zero.toml").write_text('name = "z"\n[floorplan]\nkind = "corridor"\n'
                                 'length_m = 10.0\n[trajectories]\nkind = "rooms"\ncount = 0\n')
    one_error_line(run_cli("place", d / "zero.toml", "--out", d / "z.csv", env=env), "count")
