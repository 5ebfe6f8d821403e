"""Room-to-room planning time against building size: shortest-path trees, A* with landmarks, portals.

For generated offices of about 2k, 8k and 30k candidates (``lpopt generate office --size S
--seed 0``) it builds ``--paths`` room-to-room trajectories twice in one process, side by
side:

- ``trees``: one Dijkstra per start cell on the full planning grid, its predecessor array
  kept for later paths from the same cell (what ``room_trajectories`` did for every plan, and
  still does for planning graphs of at most ``_TREE_MAX_NODES`` nodes,
  :mod:`lpopt.geometry.planning`);
- ``a*``: A* per path with a 16-landmark heuristic (the fallback above that size when the
  rooms are too few for portals);
- ``portals``: the current planner above that size
  (:mod:`lpopt.geometry.planning.portals`): shortest
  paths that cross between rooms only at portals, about one per metre of shared boundary;
  its time includes building the portal graph, printed apart too.

The runs share one planning grid (its build time is printed apart), draw the same rooms and
cells, and must give trajectories that pass ``check_in_free_space``; the table gives the
planning time of each, the ratios, whether the trees and A* trajectories are identical (they
are on graphs below the threshold, where both are the tree planner), and how much longer the
portal trajectories are in total than the A* ones (shortest paths). Then the whole
environment build (plan, candidates, grid, trajectories, checks) of ``--size 25000`` with
1,000 paths is timed, the criterion of issue 13 (30 s)::

    python experiments/bench_planning.py [--sizes 1600 6500 25000] [--paths 1000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from lpopt.config import CameraConfig
from lpopt.geometry import candidate_grid
from lpopt.geometry import planning
from lpopt.geometry import trajectories as T
from lpopt.geometry.generate import generate_plan
from lpopt.geometry.planning import AStarPlanner, PortalPlanner, TreePlanner
from lpopt.scenario import build_environment, scenario_from_mapping

SIZES = (1600, 6500, 25000)


def _capped_trees(graph, max_trees):
    """The tree planner of the ``trees`` run, capped at 64 trees so that the 30k-candidate
    office (407k nodes, 1.6 MB a tree) stays under 4 GB; trees are rarely reused there."""
    return TreePlanner(graph, 64 if max_trees is None else max_trees)


def _same(a, b) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(x.xy, y.xy) and np.array_equal(x.theta, y.theta) for x, y in zip(a, b))


def _plan_paths(plan, paths, mode):
    grid = T._planning_grid(plan, 0.2, 0.3, 2.0, 1.0)
    limit, stored = planning._TREE_MAX_NODES, planning._PORTAL_MAX_STORED
    try:
        grid.large_planner = None
        if mode == "trees":
            planning._TREE_MAX_NODES = len(grid.xy) + 1
            planning.TreePlanner = _capped_trees
        else:
            planning._TREE_MAX_NODES = min(limit, len(grid.xy) - 1)
            planning._PORTAL_MAX_STORED = -1 if mode == "a*" else stored
            if mode == "a*":  # landmarks: part of the planning time
                planning.planner_for(grid).path(0, 0)
        t0 = time.perf_counter()
        trajs = T.room_trajectories(plan, count=paths, seed=0)
        dt = time.perf_counter() - t0
        if mode == "portals":
            assert isinstance(grid.large_planner, PortalPlanner), \
                "the portal planner was not used"
    finally:
        planning._TREE_MAX_NODES, planning._PORTAL_MAX_STORED = limit, stored
        planning.TreePlanner = TreePlanner
        grid.large_planner = None
    T.check_in_free_space(plan, trajs)
    return trajs, dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="*", default=SIZES)
    ap.add_argument("--paths", type=int, default=1000)
    ap.add_argument("--no-trees", action="store_true",
                    help="skip the tree planner everywhere")
    ap.add_argument("--trees-max-nodes", type=int, default=150_000,
                    help="skip the tree planner on larger graphs (minutes and GBs on the "
                         "31k-candidate office's 407k nodes)")
    args = ap.parse_args()
    print(f"Room-to-room planning, {args.paths} paths, generated offices (seed 0), "
          f"0.2 m grid, clearance 0.3 m\n")
    print("| --size [m^2] | candidates | graph nodes | grid build [s] | landmarks [s] "
          "| portal graph [s] | trees [s] | a* [s] | portals [s] | trees / a* "
          "| a* / portals | trees = a* | length portals / a* |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|")
    for size in args.sizes:
        plan = generate_plan("office", size, 0, min_wall_length_m=0.3)
        n_cand = len(candidate_grid(plan, CameraConfig()))
        t0 = time.perf_counter()
        grid = T._planning_grid(plan, 0.2, 0.3, 2.0, 1.0)
        t_grid = time.perf_counter() - t0
        t0 = time.perf_counter()
        AStarPlanner(grid, planning._N_LANDMARKS).path(0, 0)  # landmarks, A* compiled once
        t_land = time.perf_counter() - t0
        t0 = time.perf_counter()
        PortalPlanner(grid.graph, grid.xy, grid.room)
        t_portal = time.perf_counter() - t0
        star, t_star = _plan_paths(plan, args.paths, "a*")
        port, t_port = _plan_paths(plan, args.paths, "portals")
        if args.no_trees or len(grid.xy) > args.trees_max_nodes:
            old, t_old = None, float("nan")
        else:
            old, t_old = _plan_paths(plan, args.paths, "trees")
        same = "-" if old is None else ("yes" if _same(old, star) else "no")
        ratio = sum(t.length_m for t in port) / sum(t.length_m for t in star)
        print(f"| {size:g} | {n_cand} | {len(grid.xy)} | {t_grid:.2f} | {t_land:.2f} "
              f"| {t_portal:.2f} | {t_old:.1f} | {t_star:.1f} | {t_port:.1f} "
              f"| {t_old / t_star:.1f} | {t_star / t_port:.1f} | {same} | {ratio:.4f} |",
              flush=True)
    scen = scenario_from_mapping(
        {"name": "office-25000", "floorplan": {"kind": "generated", "family": "office",
                                               "size_m2": 25000, "seed": 0},
         "trajectories": {"kind": "rooms", "count": 1000, "seed": 0}},
        source="bench_planning", base_dir=Path("."))
    t0 = time.perf_counter()
    env = build_environment(scen)
    dt = time.perf_counter() - t0
    print(f"\nEnvironment build, generated office --size 25000 --seed 0, 1000 room-to-room "
          f"paths: {dt:.1f} s ({len(env.candidates)} candidates, "
          f"{sum(t.n_steps for t in env.trajectories)} steps; target 30 s)")


if __name__ == "__main__":
    main()
