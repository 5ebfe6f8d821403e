"""``lpopt scenarios`` and ``lpopt plot``, including the one-line errors of criterion 5."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _helpers import one_error_line, run_cli

from lpopt.geometry import write_ros_map


def _two_room_map(path: Path, *, door=True):
    """A 12 m x 6 m building: two rooms and (optionally) a 1 m door, plus a laser spike."""
    res, h, w = 0.1, 70, 130
    img = np.full((h, w), 205, dtype=np.uint8)
    img[5:65, 5:125] = 0
    img[10:60, 10:60] = 254
    img[10:60, 62:120] = 254
    if door:
        img[30:40, 60:62] = 254
    else:
        img[10:60, 60:62] = 254  # no wall at all: one big room
    img[60:70, 30] = 254  # a 1-px ray through the bottom wall
    write_ros_map(path, img, resolution_m=res)


def _one_error_line(result, *needles):
    one_error_line(result, *needles)
    assert result.stdout == ""


def test_scenarios_json():
    r = run_cli("scenarios", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    names = {s["name"] for s in data["scenarios"]}
    assert {"corridor", "willow"} <= names
    assert all(set(s) == {"name", "description", "path"} for s in data["scenarios"])
    r = run_cli("scenarios")
    assert r.returncode == 0 and "corridor" in r.stdout and "willow" in r.stdout


def test_plot_corridor_json(tmp_path):
    out = tmp_path / "c.png"
    r = run_cli("plot", "corridor", "--out", str(out), "--trajectories", "10", "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["n_candidates"] == 435 and data["n_trajectories"] == 100
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp left over


def test_plot_unseen_ros_map(tmp_path):
    _two_room_map(tmp_path / "office.yaml")
    (tmp_path / "office.toml").write_text(
        '[floorplan]\nkind = "ros_map"\npath = "office.yaml"\n'
        '[trajectories]\nkind = "rooms"\ncount = 20\nseed = 1\n')
    out = tmp_path / "office.png"
    r = run_cli("plot", str(tmp_path / "office.toml"), "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["n_rooms"] == 2 and data["n_trajectories"] == 20
    assert data["free_area_m2"] == pytest.approx(5.0 * 5.0 + 5.0 * 5.8 + 0.2, rel=0.05)
    assert out.stat().st_size > 1000


def _scenario(tmp_path, floorplan: str, trajectories: str = 'kind = "rooms"\ncount = 5\n'):
    p = tmp_path / "s.toml"
    p.write_text(f"[floorplan]\n{floorplan}\n[trajectories]\n{trajectories}")
    return p


def test_error_corrupt_pgm(tmp_path):
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    (tmp_path / "m.pgm").write_bytes(b"P5\n100 100\n255\n" + bytes(50))
    out = tmp_path / "x.png"
    r = run_cli("plot", str(_scenario(tmp_path, 'kind = "ros_map"\npath = "m.yaml"')), "--out",
                str(out))
    _one_error_line(r, "m.pgm", "truncated")
    assert not out.exists()


def test_error_yaml_missing_image(tmp_path):
    (tmp_path / "m.yaml").write_text("image: gone.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n")
    r = run_cli("plot", str(_scenario(tmp_path, 'kind = "ros_map"\npath = "m.yaml"')), "--out",
                str(tmp_path / "x.png"))
    _one_error_line(r, "gone.pgm", "does not exist")


def test_error_self_intersecting_geojson(tmp_path):
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"kind": "free"},
         "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [4, 4], [4, 0], [0, 4], [0, 0]]]}}]}
    (tmp_path / "p.geojson").write_text(json.dumps(doc))
    r = run_cli("plot", str(_scenario(tmp_path, 'kind = "geojson"\npath = "p.geojson"')), "--out",
                str(tmp_path / "x.png"))
    _one_error_line(r, "p.geojson", "self-intersection")


def test_error_fewer_than_two_rooms(tmp_path):
    _two_room_map(tmp_path / "hall.yaml", door=False)
    r = run_cli("plot", str(_scenario(tmp_path, 'kind = "ros_map"\npath = "hall.yaml"')), "--out",
                str(tmp_path / "x.png"))
    _one_error_line(r, "1 room(s)", "at least two rooms")


def test_error_unknown_key_and_scenario(tmp_path):
    p = tmp_path / "k.toml"
    p.write_text('[placement]\nxi = 0.3\n')
    _one_error_line(run_cli("plot", str(p), "--out", str(tmp_path / "x.png")), "unknown key 'xi'")
    _one_error_line(run_cli("plot", "atlantis", "--out", str(tmp_path / "x.png")), "atlantis")


def test_plot_reports_unreachable_rooms(tmp_path):
    """Three rooms: a 1 m door to B, a 0.7 m door to C; 0.4 m clearance cannot pass 0.7 m."""
    res, h, w = 0.1, 70, 190
    img = np.full((h, w), 205, dtype=np.uint8)
    img[5:65, 5:185] = 0
    for c0 in (10, 70, 130):
        img[10:60, c0:c0 + 50] = 254
    img[30:40, 60:70] = 254  # 1 m door A-B
    img[30:37, 120:130] = 254  # 0.7 m door B-C
    write_ros_map(tmp_path / "three.yaml", img, resolution_m=res)
    (tmp_path / "three.toml").write_text(
        '[floorplan]\nkind = "ros_map"\npath = "three.yaml"\n'
        '[trajectories]\ncount = 10\nclearance_m = 0.4\n')
    r = run_cli("plot", str(tmp_path / "three.toml"), "--out", str(tmp_path / "t.png"), "--json")
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["n_rooms"] == 3 and data["n_rooms_unreachable"] == 1
    assert len(data["unreachable_rooms"]) == 1 and data["n_rooms_with_trajectories"] == 2
    r = run_cli("plot", str(tmp_path / "three.toml"), "--out", str(tmp_path / "t.png"))
    assert r.returncode == 0, r.stderr
    assert f"3 rooms (1 unreachable: {data['unreachable_rooms'][0]})" in r.stdout
