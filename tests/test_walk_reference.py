"""Every walk kind makes the trajectories it made before the geometry was split (issue 28).

``tests/data/walk_reference.npz`` holds, for a few small cases of every ``[trajectories]
kind`` (straight, rooms, routes, lanes, waypoints, csv; default and iid sampling), the names,
rooms, weights and step counts of the trajectories and their samples every 10th step, made
with the code of fc36712 (before ``lpopt/geometry/trajectories.py`` was split), and the
clauses of a small corridor. The samples are compared to 1e-9 (the last bits of sin, cos and
the smoothing filters may differ between machines); everything else exactly. A changed draw,
planner or smoothing moves samples by centimetres, far beyond that. Rebuild the file only
for an intended change of the paths: ``python tests/test_walk_reference.py --write``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "walk_reference.npz"
EXAMPLE = ROOT / "experiments" / "example_plan.geojson"
PATHS_CSV = ROOT / "experiments" / "own_inputs_paths.csv"
OFFICE_RMF = ROOT / "lpopt" / "data" / "rmf" / "office.building.yaml"
EVERY = 10  # samples kept per trajectory: every 10th step and the last


def _cases() -> dict:
    """Trajectories of every walk kind, by case name."""
    from lpopt.geometry import corridor, load_geojson
    from lpopt.geometry.rmf import load_rmf_building
    from lpopt.geometry.trajectories import (
        lane_trajectories,
        load_trajectories_csv,
        room_trajectories,
        route_trajectories,
        save_trajectories_csv,
        straight_trajectories,
        waypoint_trajectories,
    )

    cor = corridor(4.0, 20.0)
    office = load_geojson(EXAMPLE)
    rmf = load_rmf_building(OFFICE_RMF, "L1")
    walk = dict(speed_mps=0.6, ts_s=0.1, max_turn_rate_radps=1.0, plan=office)
    out = {
        "straight": straight_trajectories(cor, count=6),
        "straight_iid": straight_trajectories(cor, count=5, seed=3, sampling="iid"),
        "rooms": room_trajectories(office, count=12, seed=7),
        "rooms_iid": room_trajectories(office, count=8, seed=5, sampling="iid",
                                       speed_jitter=0.2),
        "routes": route_trajectories(office, seed=2, speed_jitter=0.1),
        "routes_iid": route_trajectories(office, seed=3, sampling="iid"),
        "lanes": lane_trajectories(rmf, rmf.meta["lanes"], count=12, seed=1),
        "lanes_iid": lane_trajectories(rmf, rmf.meta["lanes"], count=6, seed=2,
                                       sampling="iid"),
        "waypoints": waypoint_trajectories(PATHS_CSV, copies=2, jitter_m=0.1, seed=1, **walk),
        "waypoints_iid": waypoint_trajectories(PATHS_CSV, jitter_m=0.1, seed=4,
                                               sampling="iid", count=5, **walk),
    }
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "odometry.csv"
        p.write_text("trajectory,x_m,y_m,t_s\n"
                     + "".join(f"a,{2.0 + 0.3 * k:.3f},3.0,{0.5 * k:.2f}\n" for k in range(9))
                     + "".join(f"b,4.5,{3.0 + 0.075 * k:.4f},{100 + 0.3 * k:.2f}\n"
                               for k in range(30)))
        out["odometry"] = waypoint_trajectories(p, **walk)
        p = Path(tmp) / "states.csv"
        save_trajectories_csv(p, out["straight"][:2])
        out["csv"] = load_trajectories_csv(p, ts_s=0.1, plan=cor, default_weight=2.0)
    return out


def _clauses() -> dict:
    """The clauses of four straight paths in a 4 m x 20 m corridor without RGB-D."""
    from lpopt.coverage import build_coverage
    from lpopt.scenario import scenario_from_mapping

    scen = scenario_from_mapping(
        {"floorplan": {"kind": "corridor", "width_m": 4.0, "length_m": 20.0},
         "trajectories": {"kind": "straight", "count": 4}, "rgbd": {"enabled": False}},
        source="walk_reference", base_dir=ROOT)
    cov = build_coverage(scen, show_progress=False)
    m = cov.problem.matrix.tocsr()
    return {"clauses/indptr": m.indptr.astype(np.int64),
            "clauses/indices": m.indices.astype(np.int64),
            "clauses/rows": np.stack([cov.clause_trajectory, cov.clause_start,
                                      cov.clause_stop, cov.clause_multiplicity])}


def _arrays(cases: dict) -> dict:
    out = {}
    for name, trajs in cases.items():
        out[f"{name}/names"] = np.array([t.name for t in trajs])
        out[f"{name}/ints"] = np.array([[t.n_steps, t.start_room, t.end_room] for t in trajs],
                                       dtype=np.int64).reshape(-1, 3)
        out[f"{name}/floats"] = np.array([[t.ts_s, t.weight] for t in trajs]).reshape(-1, 2)
        out[f"{name}/samples"] = np.concatenate(
            [np.column_stack([t.xy, t.theta, t.v, t.omega])[
                np.unique(np.r_[np.arange(0, t.n_steps, EVERY), t.n_steps - 1])]
             for t in trajs]) if trajs else np.zeros((0, 5))
    return out


@pytest.fixture(scope="module")
def reference():
    with np.load(DATA) as f:
        return dict(f)


@pytest.fixture(scope="module")
def made():
    return _arrays(_cases())


def test_every_case_and_kind_is_covered(reference, made):
    assert sorted(made) == sorted(k for k in reference if not k.startswith("clauses/"))
    kinds = {k.split("/")[0].split("_")[0] for k in made}
    assert kinds == {"straight", "rooms", "routes", "lanes", "waypoints", "odometry", "csv"}


@pytest.mark.parametrize("part", ["names", "ints", "floats", "samples"])
def test_walks_are_the_reference_ones(reference, made, part):
    for key in sorted(k for k in made if k.endswith("/" + part)):
        want, got = reference[key], made[key]
        assert got.shape == want.shape, key
        if part == "samples":
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=key)
        else:
            assert np.array_equal(got, want), key


def test_every_kind_of_the_toml_is_one_registered_walk():
    import dataclasses

    from lpopt.config import TrajectoriesConfig
    from lpopt.geometry.walks import WALKS

    kind = next(f for f in dataclasses.fields(TrajectoriesConfig) if f.name == "kind")
    assert set(kind.metadata["choices"]) == set(WALKS) | {"auto"}
    assert all(name == w.name for name, w in WALKS.items())


def test_corridor_clauses_are_the_reference_ones(reference):
    for key, got in _clauses().items():
        assert np.array_equal(got, reference[key]), key


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    np.savez_compressed(DATA, **_arrays(_cases()), **_clauses())
    print(f"wrote {DATA}")
