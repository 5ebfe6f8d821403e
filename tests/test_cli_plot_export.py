"""Issue 15, items 1, 2 and 5: `plot --placement/--trace/--heatmap`, `verify --plot`,
`export` (CSV, GeoJSON, ROS YAML, install sheet) and the README's Python API, end to end."""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from _helpers import ROOT, run_cli
from PIL import Image

from lpopt import Status, check_feasible
from lpopt.coverage import CoverageResult
from lpopt.scenario import build_environment, load_scenario


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """A folder with a cache, an exact n = 1 corridor placement (9 markers) and a thin one."""
    d = tmp_path_factory.mktemp("see")
    env = {**os.environ, "LPOPT_CACHE_DIR": str(d / "cache")}

    def run(*args, check=None):
        r = run_cli(*args, cwd=d, env=env)
        if check is not None:
            assert r.returncode == check, (args, r.stdout, r.stderr)
        return r

    run("place", "corridor", "--no-rgbd", "--method", "highs", "--out", "p1.csv", check=0)
    p1 = pd.read_csv(d / "p1.csv")
    p1.iloc[::3].to_csv(d / "thin.csv", index=False)  # too few markers: violations
    return d, run, p1


def _png(path: Path, size_in: tuple[float, float], dpi: int):
    """The PNG exists, has the size of the figure, and is not one flat colour."""
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = Image.open(path)
    w, h = img.size
    assert (w, h) == (round(size_in[0] * dpi), round(size_in[1] * dpi)), img.size
    arr = np.asarray(img.convert("RGB"), dtype=float)
    assert arr.std() > 10  # not blank
    return arr


def _red(arr):
    """Pixels of matplotlib's tab:red (214, 39, 40), give or take antialiasing."""
    return int(((abs(arr[..., 0] - 214) < 25) & (abs(arr[..., 1] - 39) < 25)
                & (abs(arr[..., 2] - 40) < 25)).sum())


def test_plot_placement_png_pdf_svg(work):
    d, run, p1 = work
    r = run("plot", "corridor", "--placement", "p1.csv", "--ids", "--rooms", "--dpi", "100",
            "--out", "m.png", "--json", check=0)
    data = json.loads(r.stdout)
    assert data["kind"] == "placement" and data["n_markers"] == len(p1) == 9
    env = build_environment(load_scenario("corridor"))
    near = env.plan.clearance(p1[["x_m", "y_m"]].to_numpy()) <= 1.0
    assert data["n_near_wall"] == int(near.sum()) > 0
    # 12 in wide; height = clip(12 * 4 / 70, 1.5, 14) + 1 = 2.5 in
    arr = _png(d / "m.png", (12.0, 2.5), 100)
    assert _red(arr) > 40  # the nine red marker discs (and the legend's) are drawn
    blank = run("plot", "corridor", "--placement", "p1.csv", "--dpi", "100", "--out",
                "m0.png", check=0)
    assert blank.returncode == 0
    for suffix, head in ((".pdf", b"%PDF"), (".svg", b"<?xml")):
        out = d / f"m{suffix}"
        run("plot", "corridor", "--placement", "p1.csv", "--ids", "--out", out.name, check=0)
        raw = out.read_bytes()
        assert raw.startswith(head) and len(raw) > 5000
        if suffix == ".svg":
            assert b"<svg" in raw[:2000] and b'width="864pt" height="180pt"' in raw[:2000]


def test_plot_trace_agrees_with_verify(work):
    d, run, p1 = work
    r = run("plot", "corridor", "--trace", "p1.csv", "--trajectory", "3", "--dpi", "60",
            "--out", "t.png", "--json", check=0)
    tr = json.loads(r.stdout)
    v = json.loads(run("verify", "corridor", "p1.csv", "--no-rgbd", "--json", check=0).stdout)
    # the same EKF as verify: its maximum along trajectory 3
    assert tr["max_uncertainty_m"] == pytest.approx(v["trajectories"][3]["max_uncertainty_m"],
                                                    rel=1e-9)
    assert tr["n_detection_steps"] > 0 and tr["markers_seen"]
    assert len(tr["markers_seen"]) == v["trajectories"][3]["n_landmarks_met"]
    assert tr["first_violation"] is None and tr["max_uncertainty_m"] <= tr["xi_m"]
    # 10 in wide; 3.6 + clip(10 * 4 / 70, 2, 8) + 0.8 = 6.4 in high
    _png(d / "t.png", (10.0, 6.4), 60)
    # a thin placement: the trace reports the same first violation as verify
    v = json.loads(run("verify", "corridor", "thin.csv", "--no-rgbd", "--force", "--json",
                       check=3).stdout)
    k = v["violating"][0]["trajectory"]
    r = run("plot", "corridor", "--trace", "thin.csv", "--trajectory", str(k), "--no-rgbd",
            "--out", "t2.svg", "--json", check=0)
    tr = json.loads(r.stdout)
    fv = v["trajectories"][k]["first_violation"]
    assert fv is not None and tr["first_violation"] == pytest.approx(fv)
    assert (d / "t2.svg").read_bytes().startswith(b"<?xml")


def test_plot_heatmap_counts_clauses(work):
    d, run, _ = work
    r = run("plot", "corridor", "--no-rgbd", "--heatmap", "--dpi", "50", "--out", "h.png",
            "--json", check=0)
    data = json.loads(r.stdout)
    run("coverage", "corridor", "--no-rgbd", "--out", "c.npz", check=0)
    cov = CoverageResult.load(d / "c.npz")
    cols = np.bincount(cov.problem.matrix.indices, minlength=cov.n_candidates)
    assert data["n_clauses"] == cov.n_clauses
    assert data["max_clauses_per_candidate"] == int(cols.max()) > 0
    assert data["n_candidates_covering_none"] == int((cols == 0).sum())
    _png(d / "h.png", (12.0, 1.5 + 1.8), 50)


def test_plot_option_errors(work):
    _, run, _ = work
    for args, needle in ((("--ids",), "--ids"),
                         (("--placement", "p1.csv", "--heatmap"), "choose one"),
                         (("--trace", "p1.csv"), "--trajectory"),
                         (("--trace", "p1.csv", "--trajectory", "100"), "trajectory"),
                         (("--placement", "p1.csv"), "this run reads that file")):
        out = "p1.csv.png" if needle != "this run reads that file" else "p1.csv"
        r = run("plot", "corridor", *args, "--out", out)
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("lpopt: error:") and needle in lines[0]


def test_verify_plot_marks_violations(work):
    d, run, _ = work
    r = run("verify", "corridor", "thin.csv", "--no-rgbd", "--force", "--plot", "v.png",
            "--json", check=3)
    data = json.loads(r.stdout)
    assert data["n_violating"] > 0 and data["plot"] == "v.png"
    arr = _png(d / "v.png", (12.0, 2.5), 150)
    assert _red(arr) > 100  # the red crosses are drawn
    r = run("verify", "corridor", "p1.csv", "--no-rgbd", "--plot", "v.pdf", check=0)
    assert (d / "v.pdf").read_bytes().startswith(b"%PDF")
    r = run("verify", "corridor", "p1.csv", "--no-rgbd", "--plot", "v.txt")
    assert r.returncode == 2 and "--plot" in r.stderr


def test_export_round_trips(work):
    d, run, p1 = work
    env = build_environment(load_scenario("corridor"))
    xy = p1[["x_m", "y_m"]].to_numpy()
    names = [r.name for r in env.plan.rooms]
    rooms = [names[i] for i in env.plan.room_of(xy)]
    clearance = env.plan.clearance(xy)
    for fmt, out in (("csv", "e.csv"), ("geojson", "e.geojson"), ("yaml", "e.yaml")):
        r = run("export", "corridor", "p1.csv", "--format", fmt, "--aruco-dict", "DICT_4X4_50",
                "--out", out, "--json", check=0)
        assert json.loads(r.stdout)["n_markers"] == 9
        meta = json.loads((d / f"{out}.meta.json").read_text())
        assert meta["placement"] == "p1.csv" and meta["scenario"]["name"] == "corridor"
        assert meta["aruco_dict"] == "DICT_4X4_50" and meta["format"] == fmt
    e = pd.read_csv(d / "e.csv", keep_default_na=False)
    assert list(e["marker_id"]) == list(range(9)) == list(e["aruco_id"])
    assert list(e["candidate"]) == list(p1["candidate"])
    np.testing.assert_allclose(e[["x_m", "y_m"]].to_numpy(), xy, atol=1e-6)
    assert list(e["room"]) == rooms
    np.testing.assert_allclose(e["wall_distance_m"], clearance, atol=1e-6)
    walls = env.plan.walls[e["nearest_wall"].to_numpy()]
    foot = e[["wall_x_m", "wall_y_m"]].to_numpy()
    # the wall point lies on the named wall, at the stated distance
    u, w = walls[:, 1] - walls[:, 0], foot - walls[:, 0]
    cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    assert np.allclose(cross, 0, atol=1e-6)
    np.testing.assert_allclose(np.hypot(*(foot - xy).T), e["wall_distance_m"], atol=1e-6)
    g = json.loads((d / "e.geojson").read_text())
    assert g["type"] == "FeatureCollection" and g["lpopt"]["kind"] == "markers"
    np.testing.assert_allclose([f["geometry"]["coordinates"] for f in g["features"]], xy,
                               atol=1e-6)
    assert [f["properties"]["room"] for f in g["features"]] == rooms
    assert [f["properties"]["aruco_id"] for f in g["features"]] == list(range(9))
    poses = yaml.safe_load((d / "e.yaml").read_text())
    assert isinstance(poses, list) and len(poses) == 9
    for i, pose in enumerate(poses):
        assert pose["id"] == i and pose["frame_id"] == "map"
        assert pose["position"]["x"] == pytest.approx(xy[i, 0], abs=1e-6)
        assert pose["position"]["y"] == pytest.approx(xy[i, 1], abs=1e-6)
        assert pose["position"]["z"] == 0.0
        q = pose["orientation"]
        assert math.isclose(math.hypot(q["x"], q["y"], q["z"], q["w"]), 1.0)
    # the format follows the suffix; the same kind is replaced, another kind is not
    run("export", "corridor", "p1.csv", "--out", "e.yaml", check=0)
    (d / "other.yaml").write_text("not: lpopt\n")
    r = run("export", "corridor", "p1.csv", "--out", "other.yaml")
    assert r.returncode == 2 and "--force" in r.stderr
    assert (d / "other.yaml").read_text() == "not: lpopt\n"


def test_export_install_sheet(work):
    d, run, _ = work
    r = run("export", "corridor", "p1.csv", "--format", "sheet", "--rows-per-page", "5",
            "--aruco-dict", "DICT_4X4_50", "--out", "sheet.pdf", "--json", check=0)
    data = json.loads(r.stdout)
    assert data["n_pages"] == 1 + math.ceil(9 / 5)
    raw = (d / "sheet.pdf").read_bytes()
    assert raw.startswith(b"%PDF") and len(raw) > 10000
    assert len(re.findall(rb"/Type\s*/Page\b", raw)) == data["n_pages"]


def test_export_refusals(work):
    d, run, _ = work
    run("place", "corridor", "--no-rgbd", "--cover", "4", "--method", "greedy", "--out",
        "p4.csv", check=0)
    n = len(pd.read_csv(d / "p4.csv"))
    assert n > 30
    cases = [(("p4.csv", "--aruco-dict", "DICT_APRILTAG_16h5", "--out", "a.csv"),
              f"holds 30 markers (IDs 0..29) but the placement has {n}"),
             (("p1.csv", "--aruco-dict", "DICT_9X9_1", "--out", "a.csv"), "unknown dictionary"),
             (("p1.csv", "--out", "p1.csv", "--force"), "destroy an input"),
             (("p1.csv", "--out", "p1.csv.meta.json", "--format", "geojson"),
              "this run reads that file"),
             (("p1.csv", "--out", "a.txt"), "--format"),
             (("nothere.csv", "--out", "a.csv"), "no such file")]
    for args, needle in cases:
        r = run("export", "corridor", *args)
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], (args, lines)
    assert not (d / "a.csv").exists()
    run("export", "corridor", "p4.csv", "--aruco-dict", "DICT_4X4_50", "--out", "a.csv",
        check=0)


def _readme_python_block() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1
    return blocks[0]


def test_readme_python_api_runs(work, monkeypatch, capsys):
    d, _, _ = work
    code = _readme_python_block()
    assert len(code.strip().splitlines()) <= 10
    monkeypatch.setenv("LPOPT_CACHE_DIR", str(d / "cache"))
    ns: dict = {}
    exec(compile(code, "README.md:Python API", "exec"), ns)
    exact, greedy, cov, df = ns["exact"], ns["greedy"], ns["cov"], ns["df"]
    assert exact.status is Status.OPTIMAL and exact.objective == 9
    assert check_feasible(cov.problem, exact.selected)
    assert check_feasible(cov.problem, greedy.selected)
    assert greedy.objective >= exact.objective
    assert ns["gap"] == pytest.approx((greedy.objective - exact.objective) / greedy.objective)
    assert isinstance(df, pd.DataFrame) and len(df) == exact.n_selected
    assert list(df.columns) == ["candidate", "x_m", "y_m", "room", "wall_distance_m"]
    np.testing.assert_allclose(df[["x_m", "y_m"]], cov.candidates[exact.selected])
    assert f"{ns['gap']:.0%}" in capsys.readouterr().out
