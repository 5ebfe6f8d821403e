"""Issue 29, cause 4: inputs known by what the run reads, not by their suffix.

- a scenario file not named ``*.toml`` is an input: ``place scen.csv --out scen.csv --force``
  is refused and the file is left as it was;
- the image of a ROS map whose YAML is not named ``.yaml``/``.yml`` is an input (refused with
  ``--force`` too), and its content is part of the coverage cache key;
- a result's ``.meta.json`` sidecar is guarded like the result: never an input (a floor plan
  named ``side.csv.meta.json``), and a foreign file there is replaced only with ``--force``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from lpopt._io import guard_output
from lpopt.cache import scenario_key
from lpopt.cli import main
from lpopt.errors import InputError
from lpopt.scenario import load_scenario, scenario_input_files

SCEN = ('name = "mini"\n[floorplan]\nkind = "corridor"\nwidth_m = 4.0\nlength_m = 20.0\n'
        '[trajectories]\nkind = "straight"\ncount = 6\n')


@pytest.fixture()
def run(tmp_path, monkeypatch):
    monkeypatch.setenv("LPOPT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.chdir(tmp_path)

    def invoke(*args):
        return CliRunner().invoke(main, [str(a) for a in args])
    return invoke


def _refused(r, *words):
    assert r.exit_code == 2, (r.exit_code, r.output)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.output, r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_scenario_not_named_toml_is_an_input(tmp_path, run):
    scen = tmp_path / "scen.csv"
    scen.write_text(SCEN)
    assert scen in scenario_input_files(load_scenario(scen))
    _refused(run("place", scen, "--no-rgbd", "--out", scen, "--force"), "reads that file")
    assert scen.read_text() == SCEN


def _ros_map(tmp_path, yaml_name="map.cfg"):
    from lpopt.geometry import write_ros_map

    img = np.zeros((60, 100), dtype=np.uint8)
    img[5:55, 5:95] = 254
    image = write_ros_map(tmp_path / yaml_name, img, resolution_m=0.1)
    (tmp_path / "s.toml").write_text('name = "m"\n[floorplan]\nkind = "ros_map"\n'
                                     f'path = "{yaml_name}"\n')
    return image, tmp_path / "s.toml"


def test_ros_map_image_behind_a_non_yaml_name_is_an_input(tmp_path, run):
    image, scen = _ros_map(tmp_path)
    assert image.resolve() in [f.resolve() for f in scenario_input_files(load_scenario(scen))]
    before = image.read_bytes()
    _refused(run("plot", scen, "--out", image, "--force"), "reads that file")
    assert image.read_bytes() == before


def test_ros_map_image_content_is_in_the_cache_key(tmp_path):
    image, scen = _ros_map(tmp_path)
    key = scenario_key(load_scenario(scen))
    assert scenario_key(load_scenario(scen)) == key
    data = bytearray(image.read_bytes())
    data[-1] ^= 0xFF  # one pixel edited
    image.write_bytes(bytes(data))
    assert scenario_key(load_scenario(scen)) != key


def test_a_broken_map_yaml_does_not_break_the_input_list(tmp_path):
    _, scen = _ros_map(tmp_path)
    for text in (b"- a list\n- not a map\n", bytes(range(256)) * 4, b"image: [1, 2]\n"):
        (tmp_path / "map.cfg").write_bytes(text)
        files = scenario_input_files(load_scenario(scen))
        assert (tmp_path / "map.cfg") in files


def test_sidecar_named_like_an_input_is_refused_even_with_force(tmp_path):
    plan = tmp_path / "side.csv.meta.json"
    plan.write_text('{"type": "FeatureCollection", "features": []}')
    for force in (False, True):
        with pytest.raises(InputError, match="sidecar .*reads"):
            guard_output(tmp_path / "side.csv", suffixes=(".csv",), inputs=[plan], force=force)
    assert plan.read_text().startswith('{"type"')


def test_foreign_sidecar_needs_force_and_ours_does_not(tmp_path, run):
    scen = tmp_path / "s.toml"
    scen.write_text(SCEN)
    side = tmp_path / "p.csv.meta.json"
    side.write_text('{"mine": "not lpopt"}')
    _refused(run("place", scen, "--no-rgbd", "--out", tmp_path / "p.csv"),
             "sidecar", "--force")
    assert side.read_text() == '{"mine": "not lpopt"}' and not (tmp_path / "p.csv").exists()
    r = run("place", scen, "--no-rgbd", "--out", tmp_path / "p.csv", "--force")
    assert r.exit_code == 0, r.output
    assert "lpopt_version" in json.loads(side.read_text())
    r = run("place", scen, "--no-rgbd", "--out", tmp_path / "p.csv")  # now ours
    assert r.exit_code == 0, r.output
