"""Geometry of the environment: floor plans, candidate locations, trajectories.

Floor plans (:mod:`.floorplan`, :mod:`.rosmap`, :mod:`.rmf`, :mod:`.generate`), candidate
locations (:mod:`.candidates`), the trajectory type and its checks (:mod:`.paths`), the walk
kinds (:mod:`.walks`) and the planning of room-to-room walks (:mod:`.planning`).

Imports go one way: this package depends on :mod:`lpopt.config` and :mod:`lpopt.errors` only.
"""

from .candidates import (
                         candidate_grid,
                         grid_spacing,
                         sda_inscribed_radius,
                         sda_polygon,
                         sda_polygons,
)
from .floorplan import (
                         FloorPlan,
                         Room,
                         boundary_segments,
                         corridor,
                         load_geojson,
                         save_geojson,
)
from .rosmap import load_ros_map, read_pgm, read_ros_map, write_pgm, write_ros_map
from .paths import Trajectory, kinematic_residual
from .walks import (
                         CSV_COLUMNS,
                         load_trajectories_csv,
                         room_trajectories,
                         save_trajectories_csv,
                         straight_trajectories,
)

__all__ = [
    "FloorPlan", "Room", "boundary_segments", "corridor", "load_geojson", "save_geojson",
    "load_ros_map", "read_pgm", "read_ros_map", "write_pgm", "write_ros_map",
    "candidate_grid", "grid_spacing", "sda_inscribed_radius", "sda_polygon", "sda_polygons",
    "Trajectory", "kinematic_residual", "straight_trajectories", "room_trajectories",
    "save_trajectories_csv", "load_trajectories_csv", "CSV_COLUMNS",
]
