"""Shortest paths on the planning graph of room-to-room walks: one protocol, three planners.

The graph is :class:`~lpopt.geometry.planning.grid.PlanningGrid`. A :class:`Planner` answers
``path(source, target)`` with the nodes of a shortest path (or None). Which one plans a walk
depends on the size of the graph (:func:`planner_for`; docs/model.md, "Room-to-room planning
at scale"):

- :class:`~lpopt.geometry.planning.trees.TreePlanner` on graphs of at most
  :data:`_TREE_MAX_NODES` nodes: one Dijkstra tree per start cell, kept for the run;
- :class:`~lpopt.geometry.planning.portals.PortalPlanner` on larger ones: shortest paths
  that cross between rooms only at portals, about one per metre of a room's boundary;
- :class:`~lpopt.geometry.planning.astar.AStarPlanner` where the portals would store more
  than :data:`_PORTAL_MAX_STORED` distances per node (a vast hall, a plan without rooms):
  A* with a landmark heuristic.
"""

from __future__ import annotations

import logging
from typing import Protocol

import numpy as np

from .astar import AStarPlanner
from .grid import PlanningGrid, planning_grid, reachable
from .portals import PortalPlanner
from .trees import TreePlanner

__all__ = ["Planner", "planner_for", "PlanningGrid", "planning_grid", "reachable",
           "TreePlanner", "AStarPlanner", "PortalPlanner"]

log = logging.getLogger(__name__)

#: Landmarks of the A* heuristic on large planning graphs (one Dijkstra each, N floats each;
#: on the 30k-candidate office 16 expand about half as many nodes per path as 4).
_N_LANDMARKS = 16
#: Planning graphs up to this many nodes keep one shortest-path tree per start cell (the
#: trajectories of the built-in scenarios, unchanged); larger ones run A* per path. About where
#: the two cost the same for 1,000 paths (32.6k nodes, the 2,000 m^2 office: 445 trees vs 16
#: landmark trees and 1,000 A* runs, measured in experiments/bench_planning.py).
_TREE_MAX_NODES = 50_000
#: Larger graphs plan through portals between rooms (:mod:`lpopt.geometry.planning.portals`)
#: unless its region distances would exceed this many per node (then A* with landmarks).
_PORTAL_MAX_STORED = 64


class Planner(Protocol):
    """Shortest paths between two nodes of a planning graph."""

    def path(self, source: int, target: int) -> np.ndarray | None:
        """Nodes (int64) of a path ``source -> target``, both included; None if none."""

    def counts(self) -> dict[str, int]:
        """What the planner has done so far (searches, trees), by name, for the log."""


def planner_for(grid: PlanningGrid, *, max_trees: int | None = None) -> Planner:
    """The planner of a walk on ``grid`` (module docstring).

    Small graphs: a fresh :class:`TreePlanner` keeping at most ``max_trees`` trees (None:
    all), so its trees live as long as the walk. Large graphs: the portal or A* planner of
    the grid, made on the first call and kept with the grid (its portal distances or
    landmarks serve every later walk).
    """
    n = len(grid.xy)
    if n <= _TREE_MAX_NODES:
        return TreePlanner(grid.graph, max_trees)
    if grid.large_planner is None:
        portals = PortalPlanner(grid.graph, grid.xy, grid.room)
        # a region with many portals and many nodes (a vast hall, a plan without rooms)
        # would store portals x nodes distances: A* then
        use = portals.n_stored <= _PORTAL_MAX_STORED * n
        grid.large_planner = portals if use else AStarPlanner(grid, _N_LANDMARKS)
        log.info("large planning graph (%d nodes): %s (%d regions, %d portals, %d distances "
                 "stored)", n, "portal planner" if use else "A* (too many portals)",
                 portals.n_regions, portals.n_portals, portals.n_stored)
    return grid.large_planner
