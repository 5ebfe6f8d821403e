"""Scenarios: one TOML file fixes the building, the paths, the sensors and the bound.

A scenario is a built-in name (``lpopt scenarios`` lists them; the TOML files live in
``lpopt/scenarios/``) or a path to a TOML file. Top-level keys: ``name`` and ``description``;
sections ``[floorplan]``, ``[trajectories]`` (:class:`FloorplanConfig`,
:class:`TrajectoriesConfig`, defined here) and ``[robot]``, ``[noise]``, ``[camera]``,
``[rgbd]``, ``[placement]`` (:mod:`lpopt.config`). A key left out takes its documented
default; an unknown section or key, or a bad value, is an :class:`~lpopt.errors.InputError`
naming it. Relative paths resolve against the TOML file's folder (built-ins: also against
``lpopt/data``). Lengths are metres, angles degrees.

Without ``[trajectories] kind`` a corridor gets the paper's straight paths and any other
plan (GeoJSON, ROS map, generated, rmf_building) random room-to-room paths; ``kind =
"lanes"`` walks an rmf_building level's lane graph, ``kind = "routes"`` every ordered pair
of rooms; ``sampling = "iid"`` makes the paths independent draws (docs/model.md,
"Sampling"). Every trajectory, generated or
imported, must stay in the free space (samples and the segments between them, 1 mm
tolerance), else the scenario is refused naming the trajectory and its first point outside (:func:`make_trajectories`).

:func:`build_environment` turns a scenario into arrays (plan, candidates, trajectories); it is
deterministic and cached in-process by :meth:`Scenario.to_dict`. Before it allocates the
big arrays it estimates their memory (:func:`environment_memory`) and refuses, naming the
parameters and the estimate, a scenario that would need more than the machine has
available (``MemAvailable``) or than the environment variable ``LPOPT_MAX_MEMORY_GB`` says.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import logging
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
import shapely
import yaml

from .checks import check_memory
from .config import (
    CameraConfig,
    NoiseConfig,
    PlacementConfig,
    RgbdConfig,
    RobotConfig,
    _f,
    _Section,
    section_from_mapping,
)
from .errors import InputError
from .geometry import (
    candidate_grid,
    corridor,
    load_geojson,
    load_ros_map,
    load_trajectories_csv,
    room_trajectories,
    straight_trajectories,
)
from .geometry.candidates import (
    grid_spacing,
    merge_points,
    read_allowed_areas,
    read_points_csv,
)
from .geometry.generate import generate_plan
from .geometry.rmf import WALL_THICKNESS_M, load_rmf_building
from .geometry.trajectories import (
    check_in_free_space,
    lane_trajectories,
    room_reachability,
    route_trajectories,
    waypoint_trajectories,
)

log = logging.getLogger(__name__)

__all__ = ["FloorplanConfig", "TrajectoriesConfig", "Scenario", "Environment", "load_scenario",
           "list_scenarios", "build_environment", "load_floorplan", "make_trajectories",
           "unreachable_rooms", "with_sensors", "scenario_input_files", "CandidatesConfig",
           "ZoneConfig", "make_candidates", "zone_regions", "xi_along"]


#: Largest seed [-]: TOML's largest integer (2^63 - 1).
_SEED_HI = 2**63 - 1
#: Largest number of trajectories (and of walkers): a million paths, 1000 times the seed's
#: building sample; the memory estimate (:func:`environment_memory`) also applies below it.
_COUNT_HI = 10**6


@dataclass(frozen=True)
class FloorplanConfig(_Section):
    """``[floorplan]``: which building and how a ROS map is cleaned.

    ``kind = "generated"`` builds a synthetic building in memory with
    :func:`lpopt.geometry.generate.generate_plan` from ``family``, ``size_m2`` and ``seed``
    (the same plan ``lpopt generate`` writes); those three keys are ignored otherwise.
    ``kind = "rmf_building"`` reads one ``level`` of an open-rmf ``*.building.yaml`` file
    (:func:`lpopt.geometry.rmf.load_rmf_building`) with ``wall_thickness_m``,
    ``door_width_m`` and ``min_room_area_m2``.
    """

    SECTION = "floorplan"
    kind: str = _f("corridor", "corridor, geojson, ros_map, generated or rmf_building",
                   "scenario choice",
                   choices=("corridor", "geojson", "ros_map", "generated", "rmf_building"))
    width_m: float = _f(4.0, "corridor width [m]", "seed Sec. IV (4 m x 70 m); at most 1 km "
                        "(a wider corridor is a field)", lo=0.0, lo_open=True, hi=1000.0)
    length_m: float = _f(70.0, "corridor length [m]", "seed Sec. IV; at most 10 km (a "
                         "corridor longer than any building)", lo=0.0, lo_open=True,
                         hi=10000.0)
    path: str = _f("", "GeoJSON file, ROS map YAML or rmf *.building.yaml (relative to the "
                   "TOML file; built-ins: also to lpopt/data)", "scenario choice")
    level: str = _f("", "rmf_building: level name (e.g. L1); may be empty when the file has "
                    "one level", "scenario choice")
    wall_thickness_m: float = _f(WALL_THICKNESS_M, "rmf_building: wall thickness; free space "
                                 "is the floors minus the walls grown by half of it [m]",
                                 "rmf_building_map_tools Wall.wall_thickness (0.1 m)", lo=0.0,
                                 lo_open=True, hi=1.0)
    walker_width_m: float = _f(0.6, "ROS map: free regions narrower than this are removed [m]",
                               "Trionic Walker 12er: 62 cm wide; at most 5 m (any walker, "
                                "wheelchair or cart; the opening disk grows with its square: "
                                "1 km asked for PiB)", lo=0.0, hi=5.0)
    min_obstacle_area_m2: float = _f(0.1, "ROS map: smaller obstacles (clutter) are filled "
                                     "[m^2]", "chosen: single-pixel laser clutter; at most 10^4 m^2 "
                                     "(a 100 m x 100 m obstacle is a building part, not "
                                     "clutter)", lo=0.0, hi=1e4)
    simplify_tolerance_m: float = _f(0.1, "ROS map: Douglas-Peucker tolerance of the boundary "
                                     "[m]", "chosen: one pixel of the 0.1 m Willow map; at most 10 m "
                                     "(beyond, the boundary loses its rooms)", lo=0.0,
                                     hi=10.0)
    min_wall_length_m: float = _f(0.3, "shortest boundary piece kept as a wall [m]",
                                  "chosen: shorter pieces are clutter, not walls; at most 100 "
                                  "m (the longest wall a 50 m sensor range can see)", lo=0.0,
                                  hi=100.0)
    door_width_m: float = _f(1.0, "ROS map and rmf_building: passages narrower than this "
                             "separate rooms [m]",
                             "chosen: doors are 0.8-1.0 m; at most 20 m (a wider passage "
                             "is a hall, not a door)", lo=0.0, lo_open=True, hi=20.0)
    merge_ratio: float = _f(0.75, "ROS map: basins merge when saddle >= ratio x smaller peak "
                            "clearance", "chosen by looking at the Willow segmentation",
                            lo=0.0, lo_open=True, hi=1.0)
    min_room_area_m2: float = _f(4.0, "ROS map and rmf_building: smallest room [m^2]",
                                 "chosen: a 2 m x 2 m "
                                 "office; at most 10^5 m^2 (a 316 m square hall)", lo=0.0,
                                 hi=1e5)
    family: str = _f("office", "generated: office, mall or terminal", "scenario choice",
                     choices=("office", "mall", "terminal"))
    size_m2: float = _f(2000.0, "generated: target gross floor area [m^2]", "scenario choice",
                        lo=200.0, hi=200000.0)
    seed: int = _f(0, "generated: layout seed", "scenario choice; 0 to 2^63 - 1 (TOML "
                   "integers)", lo=0, hi=_SEED_HI)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.path, str):
            raise InputError(f"[floorplan] path must be a string, got {self.path!r}")
        if not isinstance(self.level, str):
            raise InputError(f"[floorplan] level must be a string, got {self.level!r}")
        if self.kind in ("geojson", "ros_map", "rmf_building") and not self.path:
            raise InputError(f"[floorplan] path is required when kind = {self.kind!r}")


@dataclass(frozen=True)
class TrajectoriesConfig(_Section):
    """``[trajectories]``: the walker's paths (speed and sampling period come from [robot])."""

    SECTION = "trajectories"
    kind: str = _f("auto", "straight (corridor), rooms (random room-to-room), routes (every "
                   "ordered pair of reachable rooms, copies times each), lanes "
                   "(waypoint to waypoint along an rmf_building level's lanes; count = the "
                   "number of routes walks each once), csv (sampled "
                   "states), waypoints (a CSV of trajectory,x_m,y_m[,t_s][,weight]: waypoints "
                   "or logged odometry, smoothed into unicycle paths), or auto: "
                   "straight for a corridor plan, rooms for any other plan",
                   "scenario choice; auto keeps every default path inside the building",
                   choices=("auto", "straight", "rooms", "routes", "lanes", "csv",
                            "waypoints"))
    count: int = _f(100, "number of trajectories (straight: even unless sampling = iid; "
                    "routes: ignored, the number is room pairs x copies; waypoints: ignored, "
                    "paths in the file x copies, unless sampling = iid: the number of draws)", "seed Sec. IV: 100 in the "
                    "corridor, 1000 in the building; at most 10^6 (1000 "
                    "times the building's; the memory estimate applies below it)", lo=0,
                    hi=_COUNT_HI)
    seed: int = _f(0, "seed of the room pairs and start/end points (lanes: of the order of "
                   "the waypoint pairs; routes: of the start/end cells and speeds; straight: "
                   "of the iid draws)", "scenario choice; 0 to 2^63 - 1 (TOML integers)",
                   lo=0, hi=_SEED_HI)
    path: str = _f("", "CSV file (kind = csv or waypoints), relative to the TOML file",
                   "scenario choice")
    weight: float = _f(1.0, "weight of every trajectory of this section (a CSV's weight "
                       "column overrides it per trajectory); the budget mode maximises the "
                       "satisfied clause weight", "chosen: all paths equally important; at "
                       "most 10^6 (a relative weight: sums over 10^6 paths stay exact)",
                       lo=0.0, lo_open=True, hi=1e6)
    jitter_m: float = _f(0.0, "waypoints: standard deviation of a seeded sideways offset of "
                         "each copy of a path (clipped at 2 sigma) [m]",
                         "chosen: 0, paths as drawn; at most 5 m (offsets are clipped "
                         "at 10 m: wider leaves any corridor; 1e308 overflowed)", lo=0.0,
                         hi=5.0)
    copies: int = _f(1, "waypoints: trajectories made from each path of the file (with "
                     "jitter_m: spread across the corridor); routes: trajectories per ordered "
                     "room pair", "chosen; at most 10^4 (the memory estimate "
                     "applies below it)", lo=1, hi=10**4)
    clearance_m: float = _f(0.3, "smallest distance of every sample from every wall [m]",
                            "half the walker width; at most 5 m (the widest walker, "
                            "[floorplan] walker_width_m)", lo=0.0, hi=5.0)
    max_turn_rate_deg_s: float = _f(60.0, "bound on |omega| [deg/s]",
                                    "chosen: 1.05 rad/s, a 0.57 m turning radius at 0.6 m/s; "
                                    "at most 720 deg/s (two turns a second)", lo=0.0,
                                    lo_open=True, hi=720.0)
    grid_resolution_m: float = _f(0.2, "rooms: planning-grid cell [m]", "chosen: speed vs "
                                  "detail; 0.01-2 m (a cell wider than two doors routes "
                                  "through none: 1e3 m left an empty grid)", lo=0.01,
                                  hi=2.0)
    smoothing_m: float = _f(0.4, "rooms: Gaussian smoothing length of the grid path [m]",
                            "chosen; at most 10 m (longer than a room; the kernel is 8 "
                            "lengths wide: 1e9 m asked for TiB)", lo=0.0, hi=10.0)
    starts_per_room: int = _f(8, "rooms: start points drawn per room", "chosen; at most "
                                 "10^4", lo=1, hi=10**4)
    start: str = _f("known", "where a path starts (docs/model.md, \"Where a path starts\"): "
                    "known (the pose is as well known as right after a marker sighting), "
                    "marker (unknown until a marker is seen: every path's first pose must "
                    "see a placed marker), given (known to start_sigma_m and "
                    "start_sigma_theta_deg) or chained (the trips are walked one after "
                    "another by walkers walkers; each trip starts with the uncertainty at "
                    "the end of the previous one)",
                    "chosen: known, the seed's assumption",
                    choices=("known", "marker", "given", "chained"))
    start_sigma_m: float = _f(0.1, "given: standard deviation of the start position, in x "
                              "and in y [m]", "chosen: a pose set by hand to about 10 cm",
                              lo=0.0, lo_open=True, hi=100.0)
    start_sigma_theta_deg: float = _f(2.0, "given: standard deviation of the start heading "
                                      "[deg]", "chosen: a heading set by hand to about 2 "
                                      "degrees", lo=0.0, lo_open=True, hi=180.0)
    walkers: int = _f(1, "chained: the trajectories are split into this many consecutive "
                      "blocks of (nearly) equal size, each walked in order by one walker "
                      "whose first trip starts at a known pose", "chosen: one walker; at "
                      "most 10^6, as count", lo=1, hi=_COUNT_HI)
    sampling: str = _f("default", "default (each generator's own design: evenly spaced "
                       "straight offsets, a shared seeded pool of starts_per_room start cells, "
                       "every lane route once before repeats, routes pair by pair) or iid "
                       "(every path an independent draw from that design's marginal "
                       "distribution: straight: east or west with probability 1/2 and a "
                       "lateral offset uniform on [clearance_m, width - clearance_m]; "
                       "rooms and routes: an ordered pair of distinct reachable rooms, "
                       "uniform, then start and end cells uniform in those rooms; lanes: a "
                       "usable route, uniform, with replacement; waypoints: count draws of a "
                       "path of the file, uniform, with a fresh jitter_m offset; not for csv)",
                       "chosen: default keeps every existing scenario's paths; iid for "
                       "binomial (Clopper-Pearson) bounds, which need independent paths",
                       choices=("default", "iid"))
    speed_jitter: float = _f(0.0, "rooms and routes: each path's speed is speed_mps x (1 + "
                             "u), u uniform on [-speed_jitter, speed_jitter]; the turn-rate "
                             "bound holds at that speed [fraction]",
                             "chosen: 0, every path at [robot] speed_mps", lo=0.0, hi=0.5)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.path, str):
            raise InputError(f"[trajectories] path must be a string, got {self.path!r}")
        if self.kind in ("csv", "waypoints") and not self.path:
            raise InputError(f"[trajectories] path is required when kind = {self.kind!r}")
        if self.kind == "csv" and self.sampling == "iid":
            raise InputError("[trajectories] sampling = 'iid' cannot be used with kind = "
                             "'csv': a CSV holds fixed paths; there is no generator to draw "
                             "from (use sampling = 'default')")
        if self.speed_jitter > 0 and self.kind not in ("rooms", "routes", "auto"):
            raise InputError(f"[trajectories] speed_jitter = {self.speed_jitter!r} applies to "
                             f"kind = 'rooms' or 'routes' only, got kind = {self.kind!r}")
        if self.kind == "straight" and self.sampling == "iid" and self.count < 1:
            raise InputError(f"[trajectories] count must be >= 1 for kind = 'straight' with "
                             f"sampling = 'iid', got {self.count}")
        if self.kind == "straight" and self.sampling == "default" \
                and (self.count < 2 or self.count % 2):
            raise InputError(f"[trajectories] count must be even and >= 2 for kind = "
                             f"'straight', got {self.count}")
        if self.kind in ("rooms", "auto") and self.count < 1:
            # no path means no clause: "0 landmarks, OPTIMAL" would be a false answer
            raise InputError(f"[trajectories] count must be >= 1, got {self.count}")

    @property
    def max_turn_rate_radps(self) -> float:
        return math.radians(self.max_turn_rate_deg_s)

    def chains(self, n_trajectories: int) -> list[tuple[int, int]]:
        """The trajectory ranges ``(lo, hi)`` that one walker walks in order.

        With ``start = "chained"`` the ``n_trajectories`` trajectories are split into
        ``walkers`` consecutive blocks of (nearly) equal size, the first
        ``n_trajectories % walkers`` one longer (empty blocks, when there are more
        walkers than trajectories, are left out); otherwise every trajectory is a chain
        of its own.

        Parameters
        ----------
        n_trajectories : int
            Number of trajectories of the scenario.

        Returns
        -------
        list of (int, int)
            Consecutive, non-empty ranges covering ``0 .. n_trajectories``.
        """
        n = int(n_trajectories)
        if self.start != "chained":
            return [(i, i + 1) for i in range(n)]
        size, extra = divmod(n, self.walkers)
        out, lo = [], 0
        for w in range(self.walkers):
            hi = lo + size + (1 if w < extra else 0)
            if hi > lo:
                out.append((lo, hi))
            lo = hi
        return out


@dataclass(frozen=True)
class CandidatesConfig(_Section):
    """``[candidates]``: where markers may go, and the markers already installed.

    ``kind = "grid"`` is the automatic lattice (docs/model.md, "Candidates"); ``"file"``
    takes the candidates from ``path`` only: a CSV of positions (columns ``x_m, y_m``) or
    a GeoJSON file of allowed-area polygons (the lattice points inside them); ``"grid+file"``
    adds a CSV's positions to the lattice. CSV positions must lie in the free space (the
    wall margin is not imposed on them: the user chose them). ``fixed_path`` (``lpopt place
    --fixed``) is a CSV of installed markers (``x_m, y_m``): each becomes a candidate (the
    same one as a candidate within 1 mm) and is counted as placed.
    """

    SECTION = "candidates"
    kind: str = _f("grid", "grid (automatic lattice), file (only the positions or allowed "
                   "areas of path) or grid+file (lattice plus the CSV positions of path)",
                   "docs/model.md, Candidates", choices=("grid", "file", "grid+file"))
    path: str = _f("", "candidate CSV (x_m,y_m) or allowed-area GeoJSON (.geojson/.json), "
                   "relative to the TOML file", "scenario choice")
    fixed_path: str = _f("", "CSV (x_m,y_m) of markers already installed: cost 0, always "
                         "placed; lpopt place --fixed sets it", "scenario choice")

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("path", "fixed_path"):
            if not isinstance(getattr(self, key), str):
                raise InputError(f"[candidates] {key} must be a string, got "
                                 f"{getattr(self, key)!r}")
        if self.kind != "grid" and not self.path:
            raise InputError(f"[candidates] path is required when kind = {self.kind!r}")
        if self.kind == "grid+file" and _is_geojson(self.path):
            raise InputError(f"[candidates] kind = 'grid+file' adds CSV positions to the grid; "
                             f"allowed-area polygons ({self.path}) restrict it: use kind = "
                             f"'file'")


def _is_geojson(path: str) -> bool:
    return Path(path).suffix.lower() in (".geojson", ".json")


@dataclass(frozen=True)
class ZoneConfig(_Section):
    """One ``[[zones]]`` entry: a bound xi for a room or polygon (the seed's xi(p)).

    Exactly one of ``room`` (a room name of the plan) and ``polygon`` (a list of
    ``[x, y]`` vertices) is given, and ``xi_m``. Where zones overlap the smallest xi_m holds;
    outside every zone ``[placement] xi_m`` holds.
    """

    SECTION = "zones"
    room: str = _f("", "[[zones]] (array of tables): room name the bound applies in",
                   "scenario choice")
    polygon: tuple = _f((), "[[zones]]: polygon [[x, y], ...] the bound applies in [m]",
                        "scenario choice")
    xi_m: float = _f(PlacementConfig().xi_m, "[[zones]]: the bound on f(P) in the zone "
                     "(required) [m]", "scenario choice; at most 100 m, as [placement] "
                     "xi_m", lo=0.0, lo_open=True, hi=100.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.room, str):
            raise InputError(f"[[zones]] room must be a string, got {self.room!r}")
        try:
            pts = tuple((float(p[0]), float(p[1])) for p in self.polygon)
            if any(len(p) != 2 for p in self.polygon):
                raise ValueError
        except (TypeError, ValueError, IndexError):
            raise InputError(f"[[zones]] polygon must be a list of [x, y] pairs, got "
                             f"{self.polygon!r}") from None
        if not all(math.isfinite(v) for p in pts for v in p):
            raise InputError(f"[[zones]] polygon vertices must be finite, got {self.polygon!r}")
        object.__setattr__(self, "polygon", pts)
        if bool(self.room) == bool(pts):
            raise InputError("[[zones]] each zone needs exactly one of room and polygon")
        if pts:
            poly = shapely.Polygon(pts) if len(pts) >= 3 else None
            if poly is None or not poly.is_valid or poly.area <= 0:
                raise InputError(f"[[zones]] polygon {list(map(list, pts))} is not a valid "
                                 f"polygon with area (at least 3 vertices, no "
                                 f"self-intersection)")


_SECTION_TYPES: dict[str, type] = {
    "floorplan": FloorplanConfig, "trajectories": TrajectoriesConfig, "robot": RobotConfig,
    "noise": NoiseConfig, "camera": CameraConfig, "rgbd": RgbdConfig, "placement": PlacementConfig,
    "candidates": CandidatesConfig,
}
_TOP_KEYS = ("name", "description")
_ZONES = "zones"
#: Every scenario section by its TOML name, ``[[zones]]`` last (read-only view for
#: ``lpopt scenarios --defaults``).
SECTION_TYPES = MappingProxyType({**_SECTION_TYPES, _ZONES: ZoneConfig})


@dataclass(frozen=True)
class Scenario:
    """A fully resolved scenario (every parameter explicit, every path absolute).

    Attributes
    ----------
    name, description : str
    source : str
        Built-in name or the TOML path it was loaded from.
    floorplan, trajectories, robot, noise, camera, rgbd, placement
        Section dataclasses; ``floorplan.path`` and ``trajectories.path`` are absolute.
    """

    name: str
    source: str
    floorplan: FloorplanConfig = field(default_factory=FloorplanConfig)
    trajectories: TrajectoriesConfig = field(default_factory=TrajectoriesConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    rgbd: RgbdConfig = field(default_factory=RgbdConfig)
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    description: str = ""
    candidates: CandidatesConfig = field(default_factory=CandidatesConfig)
    zones: tuple = ()

    def __post_init__(self) -> None:
        for sec, cls in _SECTION_TYPES.items():
            if not isinstance(getattr(self, sec), cls):
                raise InputError(f"scenario section {sec!r} must be a {cls.__name__}, got "
                                 f"{type(getattr(self, sec)).__name__}")
        zones = tuple(self.zones)
        if not all(isinstance(z, ZoneConfig) for z in zones):
            raise InputError("scenario zones must be ZoneConfig entries")
        object.__setattr__(self, "zones", zones)
        if self.trajectories.kind == "auto":  # resolved here, so to_dict() is explicit
            kind = "straight" if self.floorplan.kind == "corridor" else "rooms"
            object.__setattr__(self, "trajectories",
                               dataclasses.replace(self.trajectories, kind=kind))

    def to_dict(self) -> dict:
        """Plain JSON-able dict of every resolved parameter (provenance and cache key)."""
        out: dict[str, Any] = {"name": self.name, "description": self.description,
                               "source": self.source}
        for sec in _SECTION_TYPES:
            out[sec] = dataclasses.asdict(getattr(self, sec))
        out[_ZONES] = [{k: (list(map(list, v)) if k == "polygon" else v)
                        for k, v in dataclasses.asdict(z).items()} for z in self.zones]
        return out

    def replace(self, **overrides) -> "Scenario":
        """A copy with sections replaced.

        Each keyword is a section name with either a section dataclass or a mapping of keys
        to change in the current section, e.g. ``s.replace(rgbd={"enabled": False})``; or
        ``name`` / ``description`` strings.
        """
        changes: dict[str, Any] = {}
        for key, value in overrides.items():
            if key in ("name", "description"):
                changes[key] = str(value)
            elif key == _ZONES:
                changes[key] = tuple(z if isinstance(z, ZoneConfig)
                                     else section_from_mapping(ZoneConfig, z) for z in value)
            elif key in _SECTION_TYPES:
                cls = _SECTION_TYPES[key]
                if isinstance(value, cls):
                    changes[key] = value
                elif isinstance(value, Mapping):
                    merged = {**dataclasses.asdict(getattr(self, key)), **dict(value)}
                    changes[key] = section_from_mapping(cls, merged)
                else:
                    raise InputError(f"Scenario.replace: {key} must be a {cls.__name__} or a "
                                     f"mapping, got {type(value).__name__}")
            else:
                raise InputError(f"Scenario.replace: unknown section {key!r}; allowed: "
                                 f"{sorted(_SECTION_TYPES) + [_ZONES] + list(_TOP_KEYS)}")
        return dataclasses.replace(self, **changes)


def _builtin_dir() -> Path:
    # next to this module: works for editable installs, where importlib.resources may not
    return Path(__file__).resolve().parent / "scenarios"


def _data_dir() -> Path:
    return Path(__file__).resolve().parent / "data"


def list_scenarios() -> list[dict]:
    """Built-in scenarios: ``[{"name", "description", "path"}]`` sorted by name."""
    out = []
    for p in sorted(_builtin_dir().glob("*.toml")):
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError:
            data = {}
        out.append({"name": p.stem, "description": str(data.get("description", "")),
                    "path": str(p)})
    return out


def _resolve(path: str, base: Path, builtin: bool) -> str:
    if not path:
        return ""
    p = Path(path).expanduser()
    if not p.is_absolute():
        cand = base / p
        if builtin and not cand.exists():
            cand = _data_dir() / p
        p = cand
    return str(p.resolve())


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """Load a built-in scenario by name or a scenario TOML file.

    Parameters
    ----------
    name_or_path : str, Path or Scenario
        A name from :func:`list_scenarios`, a path to a ``.toml`` file, or a Scenario
        (returned unchanged).

    Raises
    ------
    InputError
        Unknown name, missing file, malformed TOML, unknown section or key, bad value.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    text = str(name_or_path)
    builtin = _builtin_dir() / f"{text}.toml"
    if "/" not in text and "\\" not in text and not text.endswith(".toml") and builtin.exists():
        path, is_builtin, source = builtin, True, text
    else:
        path = Path(text).expanduser()
        if not path.exists():
            names = [s["name"] for s in list_scenarios()]
            raise InputError(f"scenario {text!r} is neither a built-in ({', '.join(names)}) nor "
                             f"an existing TOML file")
        is_builtin, source = False, str(path.resolve())
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"scenario file {str(path)!r} is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"scenario file {str(path)!r} cannot be read: {exc}") from None
    except RecursionError:
        raise InputError(f"scenario file {str(path)!r} is not valid TOML: it nests its "
                         f"arrays or tables too deeply") from None
    return scenario_from_mapping(data, source=source, base_dir=path.parent, builtin=is_builtin,
                                 default_name=path.stem)


def scenario_from_mapping(data: Mapping[str, Any], *, source: str, base_dir: Path,
                          builtin: bool = False, default_name: str = "scenario") -> Scenario:
    """Build a Scenario from a parsed TOML mapping (see :func:`load_scenario`)."""
    data = copy.deepcopy(dict(data))
    where = f"scenario {source!r}"
    for key, value in data.items():
        if key in _SECTION_TYPES:
            if not isinstance(value, Mapping):
                raise InputError(f"{where}: [{key}] must be a table, got {value!r}")
        elif key in _TOP_KEYS:
            if not isinstance(value, str):
                raise InputError(f"{where}: {key} must be a string, got {value!r}")
        elif key == _ZONES:
            if not isinstance(value, list) or not all(isinstance(z, Mapping) for z in value):
                raise InputError(f"{where}: zones must be an array of tables ([[zones]]), got "
                                 f"{value!r}")
        else:
            raise InputError(f"{where}: unknown key or section {key!r}; allowed: "
                             f"{list(_TOP_KEYS) + list(_SECTION_TYPES) + [_ZONES]}")
    sections = {}
    for sec, cls in _SECTION_TYPES.items():
        table = dict(data.get(sec, {}))
        for key in ("path", "fixed_path"):
            if isinstance(table.get(key), str):
                table[key] = _resolve(table[key], base_dir, builtin)
        try:
            sections[sec] = section_from_mapping(cls, table)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
        except TypeError as exc:  # wrong types that the dataclass itself rejects
            raise InputError(f"{where}: [{sec}] {exc}") from None
    zones = []
    for i, table in enumerate(data.get(_ZONES, [])):
        if "xi_m" not in table:
            raise InputError(f"{where}: [[zones]] entry {i + 1}: xi_m is required")
        try:
            zones.append(section_from_mapping(ZoneConfig, table))
        except InputError as exc:
            raise InputError(f"{where}: [[zones]] entry {i + 1}: {exc}") from None
        except TypeError as exc:
            raise InputError(f"{where}: [[zones]] entry {i + 1}: {exc}") from None
    return Scenario(name=data.get("name", default_name), source=source,
                    description=data.get("description", ""), zones=tuple(zones), **sections)


@dataclass(frozen=True, eq=False)
class Environment:
    """Arrays of one scenario: the building, the candidate locations and the paths.

    Attributes
    ----------
    scenario : Scenario
    plan : FloorPlan
    candidates : np.ndarray, shape (C, 2)
        Candidate landmark locations [m] (read-only).
    trajectories : tuple of Trajectory
    unreachable_rooms : tuple of str
    fixed_candidates : np.ndarray of int64, shape (F,)
        Candidate indices of the installed markers (``[candidates] fixed_path``), in file
        order (read-only).
    n_fixed_new : int
        How many of them lie on no other candidate and were appended as candidates (the
        last ``n_fixed_new`` rows of ``candidates``).
    """

    scenario: Scenario
    plan: Any
    candidates: np.ndarray
    trajectories: tuple
    unreachable_rooms: tuple = ()
    fixed_candidates: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    n_fixed_new: int = 0

    @property
    def n_candidates(self) -> int:
        return int(len(self.candidates))

    def summary(self) -> dict:
        """Headline figures (JSON-able).

        Besides the plan's figures: ``n_candidates``, ``n_trajectories``, ``mean_steps``,
        ``n_rooms_with_trajectories`` (rooms where a trajectory starts or ends),
        ``n_rooms_unreachable`` and ``unreachable_rooms`` (names of the rooms that room-to-room
        planning cannot reach with the scenario's clearance; empty for other kinds).
        """
        steps = np.array([t.n_steps for t in self.trajectories]) if self.trajectories \
            else np.zeros(0)
        ends = {r for t in self.trajectories for r in (t.start_room, t.end_room) if r >= 0}
        return {**self.plan.summary(), "scenario": self.scenario.name,
                "n_candidates": self.n_candidates, "n_trajectories": len(self.trajectories),
                "mean_steps": float(steps.mean()) if len(steps) else 0.0,
                "n_rooms_with_trajectories": len(ends),
                "n_rooms_unreachable": len(self.unreachable_rooms),
                "unreachable_rooms": list(self.unreachable_rooms)}


def load_floorplan(cfg: FloorplanConfig):
    """The FloorPlan described by a ``[floorplan]`` section."""

    if cfg.kind == "corridor":
        return corridor(cfg.width_m, cfg.length_m)
    if cfg.kind == "geojson":
        return load_geojson(cfg.path, min_wall_length_m=cfg.min_wall_length_m)
    if cfg.kind == "generated":

        return generate_plan(cfg.family, cfg.size_m2, cfg.seed,
                             min_wall_length_m=cfg.min_wall_length_m)
    if cfg.kind == "rmf_building":
        return load_rmf_building(cfg.path, cfg.level, wall_thickness_m=cfg.wall_thickness_m,
                                 door_width_m=cfg.door_width_m,
                                 min_room_area_m2=cfg.min_room_area_m2)
    return load_ros_map(cfg.path, walker_width_m=cfg.walker_width_m,
                        min_obstacle_area_m2=cfg.min_obstacle_area_m2,
                        simplify_tolerance_m=cfg.simplify_tolerance_m,
                        min_wall_length_m=cfg.min_wall_length_m, door_width_m=cfg.door_width_m,
                        merge_ratio=cfg.merge_ratio, min_room_area_m2=cfg.min_room_area_m2)


def make_trajectories(plan, cfg: TrajectoriesConfig, robot: RobotConfig) -> tuple:
    """The trajectories described by a ``[trajectories]`` section on ``plan``.

    Every trajectory, generated or read from CSV, must stay in the plan's free space: each
    sample and each segment between consecutive samples within 1 mm of it
    (:func:`lpopt.geometry.trajectories.check_in_free_space`); otherwise an InputError names
    the trajectory (index and name), the step and the first point outside.
    """

    kind = cfg.kind
    if kind == "auto":
        kind = "straight" if plan.meta.get("kind") == "corridor" else "rooms"
    if cfg.speed_jitter > 0 and kind not in ("rooms", "routes"):
        raise InputError(f"[trajectories] speed_jitter = {cfg.speed_jitter!r} applies to "
                         f"kind = 'rooms' or 'routes' only; kind = 'auto' is {kind!r} here")
    if kind == "straight":
        # the default design ignores the seed (deterministic offsets); iid draws from it
        trajs = straight_trajectories(plan, count=cfg.count, speed_mps=robot.speed_mps,
                                      ts_s=robot.ts_s, margin_m=cfg.clearance_m,
                                      seed=cfg.seed, sampling=cfg.sampling)
    elif kind == "rooms":
        trajs = room_trajectories(plan, count=cfg.count, seed=cfg.seed, speed_mps=robot.speed_mps,
                                  ts_s=robot.ts_s, clearance_m=cfg.clearance_m,
                                  max_turn_rate_radps=cfg.max_turn_rate_radps,
                                  grid_resolution_m=cfg.grid_resolution_m,
                                  smoothing_m=cfg.smoothing_m,
                                  starts_per_room=cfg.starts_per_room,
                                  sampling=cfg.sampling, speed_jitter=cfg.speed_jitter)
    elif kind == "routes":
        trajs = route_trajectories(plan, copies=cfg.copies, seed=cfg.seed,
                                   speed_mps=robot.speed_mps, ts_s=robot.ts_s,
                                   clearance_m=cfg.clearance_m,
                                   max_turn_rate_radps=cfg.max_turn_rate_radps,
                                   grid_resolution_m=cfg.grid_resolution_m,
                                   smoothing_m=cfg.smoothing_m,
                                   speed_jitter=cfg.speed_jitter, sampling=cfg.sampling)
    elif kind == "lanes":
        trajs = lane_trajectories(plan, plan.meta.get("lanes"), count=cfg.count, seed=cfg.seed,
                                  speed_mps=robot.speed_mps, ts_s=robot.ts_s,
                                  clearance_m=cfg.clearance_m,
                                  max_turn_rate_radps=cfg.max_turn_rate_radps,
                                  sampling=cfg.sampling)
    elif kind == "waypoints":
        trajs = waypoint_trajectories(cfg.path, speed_mps=robot.speed_mps, ts_s=robot.ts_s,
                                      max_turn_rate_radps=cfg.max_turn_rate_radps,
                                      jitter_m=cfg.jitter_m, copies=cfg.copies, seed=cfg.seed,
                                      default_weight=cfg.weight, plan=plan,
                                      sampling=cfg.sampling,
                                      count=cfg.count if cfg.sampling == "iid" else None)
    else:
        trajs = load_trajectories_csv(cfg.path, ts_s=robot.ts_s, plan=plan,
                                      default_weight=cfg.weight)
    if kind not in ("csv", "waypoints") and cfg.weight != 1.0:
        trajs = tuple(dataclasses.replace(t, weight=cfg.weight) for t in trajs)
    check_in_free_space(plan, trajs, where=f"[trajectories] kind = {kind!r}")
    return trajs


def unreachable_rooms(plan, cfg: TrajectoriesConfig) -> tuple:
    """Names of the rooms room-to-room planning cannot reach (empty unless kind = rooms or
    routes)."""

    if cfg.kind not in ("rooms", "routes") or plan.n_rooms < 2 \
            or (cfg.kind == "rooms" and cfg.count == 0):
        return ()
    return tuple(room_reachability(plan, clearance_m=cfg.clearance_m,
                                   grid_resolution_m=cfg.grid_resolution_m)["unreachable"])


_CACHE: dict[str, tuple] = {}
_CACHE_SIZE = 8


#: Bytes per trajectory step while the paths are built and held (x, y, theta, v, omega and
#: the generators' temporaries; measured: about 50 B).
_TRAJ_BYTES_PER_STEP = 64
#: Bytes per lattice point of the candidate grid's bounding box (meshgrid, points, mask).
_GRID_BYTES_PER_POINT = 56
#: Bytes per cell of the room-to-room planning grid (masks, distance transform, search).
_PLAN_BYTES_PER_CELL = 48


def environment_memory(scenario: Scenario, plan) -> list[tuple[str, float]]:
    """Estimated bytes of the environment's big arrays, each described by its parameters.

    Estimated from the plan's bounding box before anything large is allocated: the
    candidate lattice (box area / spacing^2), the trajectory steps (count x path length /
    (speed_mps x ts_s); a room-to-room path is taken as long as the box's half perimeter;
    ``kind = "routes"`` makes rooms x (rooms - 1) x copies paths, every room counted
    reachable; with speed_jitter the slowest speed, speed_mps x (1 - speed_jitter)) and the
    room-to-room planning grid (box area / grid_resolution_m^2). CSV trajectories are
    already bounded by their file and are not estimated.
    """
    x0, y0, x1, y1 = (float(v) for v in plan.bounds)
    w, h = max(x1 - x0, 0.0), max(y1 - y0, 0.0)
    tr, rb, fp = scenario.trajectories, scenario.robot, scenario.floorplan
    dims = (f"[floorplan] width_m = {fp.width_m:g}, length_m = {fp.length_m:g}"
            if fp.kind == "corridor" else f"a {w:g} m x {h:g} m floor plan")
    spacing = grid_spacing(scenario.camera, scenario.placement.grid)
    n_grid = (w / spacing + 2) * (h / spacing + 2)
    parts = [(f"{n_grid:.3g} candidate lattice points ({dims}, grid spacing {spacing:.3g} m "
              f"from [camera])", n_grid * _GRID_BYTES_PER_POINT)]
    step = rb.speed_mps * (1 - tr.speed_jitter) * rb.ts_s
    count, what = tr.count, f"[trajectories] count = {tr.count}"
    if tr.kind == "routes":
        n = plan.n_rooms
        count = n * (n - 1) * tr.copies
        what = (f"[trajectories] kind = 'routes': {n * (n - 1)} ordered pairs of {n} rooms x "
                f"copies = {tr.copies}")
    jit = f", speed_jitter = {tr.speed_jitter:g}" if tr.speed_jitter else ""
    if tr.kind == "straight":
        steps = tr.count * (max(w - 2 * tr.clearance_m, 0.0) / step + 1)
    elif tr.kind in ("rooms", "routes"):
        steps = count * ((w + h) / step + 1)
    else:
        steps = 0.0
    if steps:
        parts.append((f"{steps:.3g} trajectory steps ({what}, "
                      f"{dims}, [robot] speed_mps = {rb.speed_mps:g}, ts_s = {rb.ts_s:g}{jit})",
                      steps * _TRAJ_BYTES_PER_STEP))
    if (tr.kind == "rooms" and tr.count > 0) or tr.kind == "routes":
        res = tr.grid_resolution_m
        cells = (w / res + 2) * (h / res + 2)
        parts.append((f"{cells:.3g} planning-grid cells ([trajectories] grid_resolution_m = "
                      f"{res:g}, {dims})", cells * _PLAN_BYTES_PER_CELL))
    return parts


def make_candidates(plan, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, int]:
    """Candidate positions (C, 2) [m], the candidate index of every installed marker and
    how many installed markers were appended as new candidates.

    ``[candidates] kind`` chooses the lattice, the file's positions or allowed areas, or
    both (:class:`CandidatesConfig`); the markers of ``fixed_path`` are then added, each one
    identified with a candidate within 1 mm where there is one (appended otherwise).
    """
    cfg, pl = scenario.candidates, scenario.placement
    allowed = None
    if cfg.kind == "file" and _is_geojson(cfg.path):
        allowed = read_allowed_areas(cfg.path)
    if cfg.kind == "grid" or allowed is not None or cfg.kind == "grid+file":
        cands = candidate_grid(plan, scenario.camera, grid=pl.grid,
                               wall_margin_m=pl.wall_margin_m, allowed=allowed)
    else:
        cands = np.zeros((0, 2))
    if cfg.kind != "grid" and allowed is None:
        cands, _ = merge_points(cands, read_points_csv(cfg.path, plan))
    fixed = np.zeros(0, np.int64)
    n_new = 0
    if cfg.fixed_path:
        marks = read_points_csv(cfg.fixed_path, plan, what="fixed-marker CSV",
                                allow_empty=True)
        n_before = len(cands)
        cands, fixed = merge_points(cands, marks)
        n_new = len(cands) - n_before
        log.info("%d installed marker(s): %d on candidates, %d added as candidates",
                 len(fixed), int(np.count_nonzero(fixed < n_before)), len(cands) - n_before)
    if allowed is not None and not len(cands):
        raise InputError(f"[candidates] path {cfg.path!r}: no candidate lattice point lies in "
                         f"its allowed areas and the placeable area")
    cands = np.ascontiguousarray(cands, dtype=np.float64)
    cands.setflags(write=False)
    fixed.setflags(write=False)
    return cands, fixed, n_new


def _build_arrays(scenario: Scenario) -> tuple:

    plan = load_floorplan(scenario.floorplan)
    check_memory(environment_memory(scenario, plan), f"scenario {scenario.name!r}")
    cands, fixed, n_new = make_candidates(plan, scenario)
    trajs = tuple(make_trajectories(plan, scenario.trajectories, scenario.robot))
    return plan, cands, trajs, unreachable_rooms(plan, scenario.trajectories), (fixed, n_new)


def build_environment(scenario: Scenario | str | Path) -> Environment:
    """Plan, candidates and trajectories of a scenario (deterministic; cached in-process).

    Parameters
    ----------
    scenario : Scenario, built-in name or TOML path

    Returns
    -------
    Environment
        Same scenario, same arrays; arrays are read-only because the cache shares them.
    """
    scenario = load_scenario(scenario)
    key = json.dumps(_env_key(scenario), sort_keys=True)
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = _build_arrays(scenario)
    plan, cands, trajs, unreachable, (fixed, n_new) = _CACHE[key]
    return Environment(scenario=scenario, plan=plan, candidates=cands, trajectories=trajs,
                       unreachable_rooms=unreachable, fixed_candidates=fixed, n_fixed_new=n_new)


def _env_key(scenario: Scenario) -> dict:
    """The parameters the environment depends on (sensor noise and xi do not matter)."""
    d = scenario.to_dict()
    return {k: d[k] for k in ("floorplan", "trajectories", "robot", "camera", "candidates")} | \
        {"placement": {k: d["placement"][k] for k in ("grid", "wall_margin_m")}}


def with_sensors(scenario: Scenario, rgbd: bool | None) -> Scenario:
    """The scenario with the RGB-D camera switched on or off (``None``: as configured)."""
    if rgbd is None:
        return scenario
    return dataclasses.replace(scenario, rgbd=dataclasses.replace(scenario.rgbd,
                                                                  enabled=bool(rgbd)))


def scenario_input_files(scenario: Scenario) -> list[Path]:
    """Every file the scenario reads: its scenario file, floor plan, a ROS map's image,
    trajectories, candidates.

    Known by what the run reads, not by suffix: the scenario file whatever its name, and
    the image a ROS map's YAML names whatever the YAML's suffix. For output checks (a
    command never writes over its inputs) and the coverage cache key (the content of every
    file but the scenario file, whose content is its parameters).
    """
    params = scenario.to_dict()
    files = []
    source = Path(str(params.get("source") or ""))
    if str(params.get("source") or "") and source.is_file():
        files.append(source)
    floorplan = params.get("floorplan") or {}
    for sec, key in (("floorplan", "path"), ("trajectories", "path"), ("candidates", "path"),
                     ("candidates", "fixed_path")):
        path = (params.get(sec) or {}).get(key)
        if path:
            files.append(Path(path))
    ros_yaml = Path(floorplan["path"]) if floorplan.get("kind") == "ros_map" and \
        floorplan.get("path") else None
    for f in list(files):
        if f == source:
            continue
        if (f == ros_yaml or f.suffix.lower() in (".yaml", ".yml")) and f.is_file():
            try:
                doc = yaml.load(f.read_bytes(),  # libyaml: deep nesting fails at once
                                Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
            except (OSError, ValueError, yaml.YAMLError, RecursionError):  # the loader
                # names the fault
                doc = None
            image = doc.get("image") if isinstance(doc, dict) else None
            if isinstance(image, str) and image:
                files.append(f.parent / image)
    return files


def zone_regions(scenario: Scenario, plan) -> tuple:
    """The ``[[zones]]`` of ``scenario`` on ``plan``: ``((region, xi_m), ...)``.

    A zone named by ``room`` takes that room's polygon; an unknown room name is an
    InputError listing the plan's rooms.
    """
    out = []
    names = {r.name: r for r in plan.rooms}
    for i, z in enumerate(scenario.zones):
        if z.room:
            if z.room not in names:
                known = ", ".join(sorted(names)[:20]) or "none"
                raise InputError(f"[[zones]] entry {i + 1}: room {z.room!r} is not a room of "
                                 f"{plan.name!r} (rooms: {known})")
            region = names[z.room].polygon
        else:
            region = shapely.Polygon(z.polygon)
        shapely.prepare(region)
        out.append((region, float(z.xi_m)))
    return tuple(out)


def xi_along(regions, xi_m: float, xy) -> np.ndarray:
    """The bound at every point: the smallest xi_m of the zones containing it, else ``xi_m``.

    Parameters
    ----------
    regions : tuple of (shapely geometry, float)
        From :func:`zone_regions` (empty: ``xi_m`` everywhere).
    xi_m : float
        ``[placement] xi_m`` [m].
    xy : array_like, shape (K, 2)
        Positions [m] (a zone's boundary counts as inside).

    Returns
    -------
    np.ndarray, shape (K,)
        Bound per point [m].
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    xi = np.full(xy.shape[0], float(xi_m))
    for region, z in regions:
        inside = shapely.intersects_xy(region, xy[:, 0], xy[:, 1])
        xi[inside] = np.minimum(xi[inside], z)
    return xi
