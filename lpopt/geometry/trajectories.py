"""Nominal walker trajectories, under the names they have always been imported by.

The code lives where what it holds is said by its name; this module re-exports it:

- :mod:`lpopt.geometry.paths`: the :class:`Trajectory` type, the discrete unicycle it
  follows and the checks every path passes (:func:`kinematic_residual`,
  :func:`check_in_free_space`);
- :mod:`lpopt.geometry.walks`: every ``[trajectories] kind`` behind one registry (straight,
  rooms, routes, lanes, waypoints, csv), the walks themselves in its modules;
- :mod:`lpopt.geometry.planning`: the planning grid of room-to-room walks and its three
  planners (shortest-path trees, portals, A* with landmarks) behind one protocol;
- :mod:`lpopt.geometry.curves`: curves the unicycle can follow (resampling, smoothing,
  corner arcs);
- :mod:`lpopt.geometry.lanegraph`: the robot navigation graph of ``kind = "lanes"``;
- :mod:`lpopt.geometry.csvrows`: the one reader of every CSV input.
"""

from __future__ import annotations

from .lanegraph import LaneGraph
from .paths import (
    FREE_SPACE_TOL_M,
    Trajectory,
    check_in_free_space,
    kinematic_residual,
    unicycle_displacement,
)
# the planning internals tests and experiments/bench_planning.py read
from .planning import _N_LANDMARKS, _PORTAL_MAX_STORED, _TREE_MAX_NODES  # noqa: F401
from .planning.grid import PlanningGrid as _PlanningGrid  # noqa: F401
from .planning.grid import planning_grid as _planning_grid  # noqa: F401
from .walks import (
    CSV_COLUMNS,
    SAMPLING_MODES,
    WAYPOINT_COLUMNS,
    check_sampling,
    lane_trajectories,
    load_trajectories_csv,
    room_reachability,
    room_trajectories,
    route_trajectories,
    save_trajectories_csv,
    straight_trajectories,
    waypoint_trajectories,
)

__all__ = ["Trajectory", "unicycle_displacement", "kinematic_residual", "straight_trajectories",
           "room_trajectories", "route_trajectories", "check_sampling", "SAMPLING_MODES",
           "room_reachability", "check_in_free_space", "LaneGraph", "lane_trajectories",
           "save_trajectories_csv", "load_trajectories_csv", "CSV_COLUMNS",
           "waypoint_trajectories", "WAYPOINT_COLUMNS", "FREE_SPACE_TOL_M"]
