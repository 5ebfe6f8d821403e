"""Configuration dataclasses: one per section of the scenario TOML, all declared here.

The sections are ``[floorplan]``, ``[trajectories]``, ``[robot]``, ``[noise]``, ``[camera]``,
``[rgbd]``, ``[placement]``, ``[candidates]`` and the array of tables ``[[zones]]``
(:data:`SECTIONS`); :mod:`lpopt.scenario` reads a TOML file into them.

Every field has a documented default and a source (``field(metadata=...)``); every value is
validated at construction, so a bad value is an :class:`~lpopt.errors.InputError` naming the
section, key, requirement and value. Every numeric key has a range (``lo``/``hi`` of its
field, :func:`value_range`; ``lpopt scenarios --defaults`` prints it) chosen so that a value
inside it is physically sensible and cannot overflow, hang or exhaust memory, and a value
outside it is refused before any work; the field's ``source`` says why. Lengths are metres,
angles in the TOML are degrees, times seconds. :func:`section_from_mapping` builds a section
from a TOML table and rejects unknown keys by name.

The defaults describe the FriWalk (a Trionic Walker 12er with encoders on the rear wheels, a
floor-looking camera reading Aruco codes, and a front Orbbec Astra RGB-D camera); see the
``source`` of each field. ``lpopt scenarios --defaults`` prints them.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from . import _lazy
from .errors import InputError

# polygons of [[zones]] are checked with shapely, imported when a zone has one
shapely = _lazy.module("shapely")

__all__ = [
    "FloorplanConfig",
    "TrajectoriesConfig",
    "RobotConfig",
    "NoiseConfig",
    "CameraConfig",
    "RgbdConfig",
    "PlacementConfig",
    "CandidatesConfig",
    "ZoneConfig",
    "SECTIONS",
    "section_from_mapping",
    "describe_defaults",
    "value_range",
    "CALIBRATION_FILE",
]

#: The calibrated values (``[placement] xi_m``, ``[rgbd] far_m``) and their provenance, in the
#: package's data folder; ``experiments/calibrate.py --write`` rewrites it.
CALIBRATION_FILE = "calibration.toml"


def _load_calibration() -> dict:
    text = resources.files("lpopt").joinpath("data", CALIBRATION_FILE).read_text()
    return tomllib.loads(text)


_CAL = _load_calibration()


#: Wall thickness of rmf_building_map_tools (``Wall.wall_thickness``, the Gazebo walls it
#: generates) [m]; :data:`lpopt.geometry.rmf.WALL_THICKNESS_M`.
RMF_WALL_THICKNESS_M = 0.1

#: Range of every noise and sensor standard deviation, in the field's own unit (m, rad,
#: m/s^2, rad/s^2; degrees up to a half turn). Outside it the covariances under- or overflow
#: in float64 (variances of 1e-600 or 1e600) and the EKF fails inside scipy instead of here.
_SIGMA_LO = 1e-9
_SIGMA_HI = 1e3
_SIGMA_DEG_HI = 180.0

#: Range of a wheel diameter [m]: from a 1 cm caster to a 5 m drum. Outside it the encoder
#: model's Jacobian (wheel radius over interaxle) under- or overflows and the EKF's matrices
#: become singular (numpy LinAlgError at 1e-300 or 1e308).
_WHEEL_LO, _WHEEL_HI = 0.01, 5.0
#: Range of the distance between the encoder wheels [m]: 5 cm (a toy robot) to 10 m (a
#: vehicle); 1e-300 or 1e308 make the heading rate from the encoders 1e300 or 1e-300.
_AXLE_LO, _AXLE_HI = 0.05, 10.0
#: Largest sensing distance of a camera [m]: no floor camera reads a marker, and no depth
#: camera fits a wall line, beyond 50 m; the detection area is clipped against the plan and
#: the candidates in it are enumerated per step, so 1e6 m took minutes and 1e308 m broke the
#: geometry (SVD did not converge).
_RANGE_HI = 50.0
#: Largest offset of a sensor from the rear-axle midpoint [m]: a sensor on the platform.
_MOUNT_HI = 5.0


def _f(default, doc: str, source: str, *, lo=None, hi=None, lo_open=False, choices=None):
    return field(
        default=default,
        metadata={"doc": doc, "source": source, "lo": lo, "hi": hi, "lo_open": lo_open,
                  "choices": choices},
    )


class _Section:
    """Mixin: validate every field from its metadata after construction."""

    SECTION = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            md = f.metadata
            where = f"[{self.SECTION}] {f.name}"
            if md.get("choices") is not None:
                if value not in md["choices"]:
                    raise InputError(f"{where} must be one of {list(md['choices'])}, got {value!r}")
                continue
            if isinstance(f.default, bool):
                if not isinstance(value, bool):
                    raise InputError(f"{where} must be true or false, got {value!r}")
                continue
            if isinstance(f.default, (int, float)) and not isinstance(f.default, bool):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise InputError(f"{where} must be a number, got {value!r}")
                if isinstance(f.default, int) and not isinstance(value, int):
                    raise InputError(f"{where} must be an integer, got {value!r}")
                if not math.isfinite(value):
                    raise InputError(f"{where} must be finite, got {value!r}")
                lo, hi = md.get("lo"), md.get("hi")
                if lo is not None and (value <= lo if md.get("lo_open") else value < lo):
                    op = ">" if md.get("lo_open") else ">="
                    raise InputError(f"{where} must be {op} {lo}, got {value!r}")
                if hi is not None and value > hi:
                    raise InputError(f"{where} must be <= {hi}, got {value!r}")


@dataclass(frozen=True)
class RobotConfig(_Section):
    """Platform geometry and motion (the seed's eq. 1 and the encoder model)."""

    SECTION = "robot"
    ts_s: float = _f(0.1, "sampling period of encoders, cameras and the EKF [s]",
                     "chosen: 10 Hz, the Orbbec Astra's and a typical floor camera's frame rate "
                     "(Table II value lost)", lo=0.0, lo_open=True, hi=5.0)
    speed_mps: float = _f(0.6, "nominal forward speed along every trajectory [m/s]",
                          "chosen: comfortable walking speed of walker users (0.5-0.8 m/s)",
                          lo=0.0, lo_open=True, hi=5.0)
    wheel_diameter_right_m: float = _f(0.30, "right rear wheel diameter d_r [m]",
                                       "seed Table II (0.30 m; the 12er's 12-inch wheels); range "
                                       "0.01-5 m (a caster to a drum; beyond, the encoder "
                                       "Jacobian is singular)",
                                       lo=_WHEEL_LO, hi=_WHEEL_HI)
    wheel_diameter_left_m: float = _f(0.30, "left rear wheel diameter d_l [m]",
                                      "seed Table II (0.30 m); range 0.01-5 m, as the right "
                                      "wheel", lo=_WHEEL_LO, hi=_WHEEL_HI)
    interaxle_m: float = _f(0.56, "distance b between the rear wheels [m]",
                            "Trionic Walker 12er: 62 cm overall width minus one tyre width; "
                            "range 0.05-10 m (a toy robot to a vehicle; beyond, the heading "
                            "from the encoders is singular)", lo=_AXLE_LO, hi=_AXLE_HI)


@dataclass(frozen=True)
class NoiseConfig(_Section):
    """Process and encoder noise."""

    SECTION = "noise"
    sigma_a: float = _f(0.5, "std of the forward acceleration noise [m/s^2]",
                        "chosen: human-pushed walker, accelerations of a few tenths of g",
                        lo=_SIGMA_LO, hi=_SIGMA_HI)
    sigma_alpha: float = _f(0.5, "std of the angular acceleration noise [rad/s^2]",
                            "chosen, same reasoning as sigma_a", lo=_SIGMA_LO, hi=_SIGMA_HI)
    encoder_sigma_right_rad: float = _f(1e-4, "std of the right encoder angle increment [rad]",
                                        "seed Table II (0.1 mrad)", lo=_SIGMA_LO, hi=_SIGMA_HI)
    encoder_sigma_left_rad: float = _f(1e-4, "std of the left encoder angle increment [rad]",
                                       "seed Table II (0.1 mrad)", lo=_SIGMA_LO, hi=_SIGMA_HI)
    odometry: str = _f("seed", "odometry motion model: 'seed' (process noise on the "
                       "accelerations, encoders measure v and omega) or 'proportional' "
                       "(plus pose noise that grows with the distance and angle of each step, "
                       "Thrun's odometry motion model, alphas below)",
                       "docs/model.md, \"Odometry motion model\"; off by default (the seed's)",
                       choices=("seed", "proportional"))
    odometry_alpha1: float = _f(0.01, "rotation variance per squared rotation, odometry = "
                                "'proportional' [rad^2/rad^2]",
                                "chosen (Thrun et al., Probabilistic Robotics, Table 5.6)",
                                lo=0.0, hi=10.0)
    odometry_alpha2: float = _f(0.001, "rotation variance per squared translation [rad^2/m^2]",
                                "chosen: heading std 0.11 rad after 100 m straight at the "
                                "default speed and period", lo=0.0, hi=10.0)
    odometry_alpha3: float = _f(0.01, "translation variance per squared translation [m^2/m^2]",
                                "chosen: along-track std 0.25 m after 100 m at the default "
                                "speed and period (sqrt(alpha3 D v ts))", lo=0.0, hi=10.0)
    odometry_alpha4: float = _f(0.001, "translation variance per squared rotation [m^2/rad^2]",
                                "chosen (Thrun et al., Table 5.6)", lo=0.0, hi=10.0)


@dataclass(frozen=True)
class CameraConfig(_Section):
    """Floor camera: detection area (truncated cone, robot frame) and pose-measurement noise."""

    SECTION = "camera"
    near_m: float = _f(0.3, "near distance r of the detection area [m]",
                       "docs/model.md, Candidates (gives the paper's ~430 corridor candidates); "
                       "at most 50 m, as far_m", lo=0.0, hi=_RANGE_HI)
    far_m: float = _f(1.7, "far distance R of the detection area [m]",
                      "docs/model.md, Floor camera (with r and beta: a 0.8 m grid, as the seed's); "
                      "at most 50 m: no floor camera reads a marker farther away, and the "
                      "detection area's candidates are enumerated per step",
                      lo=0.0, lo_open=True, hi=_RANGE_HI)
    half_angle_deg: float = _f(30.0, "half-aperture beta of the detection area [deg]",
                               "docs/model.md, Floor camera", lo=0.0, lo_open=True, hi=89.0)
    mount_x_m: float = _f(0.0, "forward offset of the camera (detection-area apex) from the "
                          "rear-axle midpoint [m]", "chosen: apex at the reference point; range -5..5 m (on "
                          "the platform)", lo=-_MOUNT_HI, hi=_MOUNT_HI)
    sigma_x_m: float = _f(0.01, "std of the measured landmark x in the camera frame [m]",
                          "chosen: Aruco pose error ~1 cm at 1-2 m", lo=_SIGMA_LO, hi=_SIGMA_HI)
    sigma_y_m: float = _f(0.01, "std of the measured landmark y in the camera frame [m]",
                          "chosen: as sigma_x_m", lo=_SIGMA_LO, hi=_SIGMA_HI)
    sigma_theta_deg: float = _f(1.0, "std of the measured relative heading [deg]",
                                "chosen: Aruco marker orientation error ~1 deg",
                                lo=_SIGMA_LO, hi=_SIGMA_DEG_HI)


@dataclass(frozen=True)
class RgbdConfig(_Section):
    """Front RGB-D camera (Orbbec Astra) measuring walls: distance and relative angle."""

    SECTION = "rgbd"
    enabled: bool = _f(True, "use wall measurements in the EKF", "scenario choice")
    near_m: float = _f(0.6, "near distance of the depth detection area [m]",
                       "Orbbec Astra datasheet: depth range 0.6-8 m; at most 50 m, as far_m",
                       lo=0.0, hi=_RANGE_HI)
    far_m: float = _f(float(_CAL["rgbd"]["far_m"]),
                      "far distance up to which walls are measured [m]",
                      _CAL["rgbd"]["far_m_source"] + "; the Orbbec Astra's datasheet range is "
                      "0.6-8 m, but a wall line fit needs dense depth points; at most 50 m: no "
                      "depth camera fits a wall line farther away", lo=0.0, lo_open=True,
                      hi=_RANGE_HI)
    half_angle_deg: float = _f(30.0, "half horizontal field of view [deg]",
                               "Orbbec Astra datasheet: 60 deg horizontal FOV",
                               lo=0.0, lo_open=True, hi=89.0)
    mount_x_m: float = _f(0.0, "forward offset of the RGB-D camera from the rear-axle "
                          "midpoint [m]", "chosen: measured from the reference point, as the "
                          "seed's (x_r, y_r) are not given; range -5..5 m (on the platform)",
                          lo=-_MOUNT_HI, hi=_MOUNT_HI)
    sigma_rho_m: float = _f(0.02, "std of the measured wall distance [m]",
                            "chosen: Astra per-pixel depth noise is ~1-2 cm at 2 m and grows "
                            "with range; a line fit over hundreds of wall points brings the "
                            "fitted distance to ~2 cm", lo=_SIGMA_LO, hi=_SIGMA_HI)
    sigma_angle_deg: float = _f(2.0, "std of the measured wall angle [deg]",
                                "chosen: line fit on the depth profile",
                                lo=_SIGMA_LO, hi=_SIGMA_DEG_HI)
    min_wall_length_m: float = _f(0.5, "shortest visible wall length that yields a "
                                  "measurement [m]", "chosen: enough points for a line fit; at most "
                                  "100 m, the longest chord of a 50 m sensing range",
                                  lo=0.0, hi=2 * _RANGE_HI)


@dataclass(frozen=True)
class PlacementConfig(_Section):
    """The bound and the candidate grid."""

    SECTION = "placement"
    xi_m: float = _f(float(_CAL["placement"]["xi_m"]), "uncertainty bound xi on f(P) [m]",
                     _CAL["placement"]["xi_m_source"] + "; at most 100 m: a bound wider than a "
                     "building floor asks for nothing", lo=0.0, lo_open=True, hi=100.0)
    grid: str = _f("square", "candidate grid: square or hex",
                   "docs/model.md, Candidates",
                   choices=("square", "hex"))
    wall_margin_m: float = _f(0.2, "no candidate closer than this to a wall [m]",
                              "chosen: markers stay off skirting and furniture feet; at most 10 m "
                              "(a wider margin leaves no candidate in any room)", lo=0.0,
                              hi=10.0)


#: Largest seed [-]: TOML's largest integer (2^63 - 1).
_SEED_HI = 2**63 - 1
#: Largest number of trajectories (and of walkers): a million paths, 1000 times the seed's
#: building sample; the memory estimate (:func:`lpopt.scenario.environment_memory`) also
#: applies below it.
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
    wall_thickness_m: float = _f(RMF_WALL_THICKNESS_M, "rmf_building: wall thickness; free space "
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
        if self.kind == "grid+file" and is_geojson(self.path):
            raise InputError(f"[candidates] kind = 'grid+file' adds CSV positions to the grid; "
                             f"allowed-area polygons ({self.path}) restrict it: use kind = "
                             f"'file'")


def is_geojson(path: str) -> bool:
    """Whether ``path`` names a GeoJSON file (``.geojson`` or ``.json``)."""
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


#: Every section of the scenario TOML by its name, in the order ``lpopt scenarios
#: --defaults`` lists them; ``[[zones]]`` (an array of tables) last.
SECTIONS: dict[str, type] = {
    c.SECTION: c for c in (FloorplanConfig, TrajectoriesConfig, RobotConfig, NoiseConfig,
                           CameraConfig, RgbdConfig, PlacementConfig, CandidatesConfig,
                           ZoneConfig)
}


def section_from_mapping(cls: type, mapping: Mapping[str, Any] | None):
    """Build section ``cls`` from a TOML table; unknown keys are errors naming the key."""
    mapping = dict(mapping or {})
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - names)
    if unknown:
        raise InputError(
            f"[{cls.SECTION}] unknown key {unknown[0]!r}; allowed keys: {sorted(names)}"
        )
    for f in dataclasses.fields(cls):
        if f.name in mapping and isinstance(f.default, float) and isinstance(mapping[f.name], int) \
                and not isinstance(mapping[f.name], bool):
            mapping[f.name] = float(mapping[f.name])
    return cls(**mapping)


def value_range(metadata: Mapping[str, Any]) -> str:
    """The range a numeric key is checked against, as interval text (``"(0, 50]"``); empty
    for keys without bounds.

    >>> value_range({"lo": 0.0, "lo_open": True, "hi": 50.0})
    '(0, 50]'
    >>> value_range({"lo": 1, "hi": None})
    '[1, inf)'
    >>> value_range({"lo": 0.0, "lo_open": True, "hi": 1.0, "hi_open": True})
    '(0, 1)'
    """
    lo, hi = metadata.get("lo"), metadata.get("hi")
    if lo is None and hi is None:
        return ""
    left = "(" if lo is None or metadata.get("lo_open") else "["
    right = ")" if hi is None or metadata.get("hi_open") else "]"
    return (f"{left}{'-inf' if lo is None else f'{lo:g}'}, "
            f"{'inf' if hi is None else f'{hi:g}'}{right}")


def default_rows(sections: Mapping[str, type] | None = None) -> list[dict]:
    """One dict per key of every section: section, key, default, unit, doc, source, range.

    ``unit`` is taken from the bracketed unit at the end of the key's description (``[m]``),
    empty for unit-less keys; ``range`` is :func:`value_range` (empty for keys that are not
    numbers).
    """
    rows = []
    for name, cls in (sections or SECTIONS).items():
        for f in dataclasses.fields(cls):
            doc = f.metadata["doc"]
            m = re.search(r"\s*\[([^\]]+)\]\s*$", doc)
            rows.append({"section": name, "key": f.name, "default": f.default,
                         "unit": m.group(1) if m else "", "doc": doc[:m.start()] if m else doc,
                         "source": f.metadata["source"], "range": value_range(f.metadata)})
    return rows


def describe_defaults(sections: Mapping[str, type] | None = None) -> str:
    """A plain-text table of every section, key, default, unit, description and source.

    >>> print(describe_defaults().splitlines()[0])
    [floorplan]
    """
    lines, current = [], None
    for row in default_rows(sections):
        if row["section"] != current:
            current = row["section"]
            lines.append(f"[{current}]")
        unit = f" [{row['unit']}]" if row["unit"] else ""
        rng = f"; range: {row['range']}" if row["range"] else ""
        lines.append(f"  {row['key']} = {row['default']!r}{unit}  # {row['doc']}; "
                     f"source: {row['source']}{rng}")
    return "\n".join(lines)
