"""Scenarios: one TOML file fixes the building, the paths, the sensors and the bound.

A scenario is a built-in name (``lpopt scenarios`` lists them; the TOML files live in
``lpopt/scenarios/``) or a path to a TOML file. Top-level keys: ``name`` and ``description``;
sections ``[floorplan]``, ``[trajectories]``, ``[robot]``, ``[noise]``, ``[camera]``,
``[rgbd]``, ``[placement]``, ``[candidates]`` and ``[[zones]]``, each declared in
:mod:`lpopt.config` (:data:`lpopt.config.SECTIONS`). A key left out takes its documented
default; an unknown section or key, or a bad value, is an :class:`~lpopt.errors.InputError`
naming it. Relative paths resolve against the TOML file's folder (built-ins: also against
``lpopt/data``). Lengths are metres, angles degrees.

Without ``[trajectories] kind`` a corridor gets the paper's straight paths and any other
plan (GeoJSON, ROS map, generated, rmf_building) random room-to-room paths; ``kind =
"lanes"`` walks an rmf_building level's lane graph, ``kind = "routes"`` every ordered pair
of rooms; ``sampling = "iid"`` makes the paths independent draws (docs/model.md,
"Sampling"); each kind is one entry of :data:`lpopt.geometry.walks.WALKS`. Every
trajectory, generated or imported, must stay in the free space (samples and the segments
between them, 1 mm tolerance), else the scenario is refused naming the trajectory and its
first point outside (:func:`make_trajectories`).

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
    SECTIONS,
    CameraConfig,
    CandidatesConfig,
    FloorplanConfig,
    NoiseConfig,
    PlacementConfig,
    RgbdConfig,
    RobotConfig,
    TrajectoriesConfig,
    ZoneConfig,
    is_geojson,
    section_from_mapping,
)
from .errors import InputError
from .geometry import candidate_grid, corridor, load_geojson, load_ros_map
from .geometry.candidates import (
    grid_spacing,
    merge_points,
    read_allowed_areas,
    read_points_csv,
)
from .geometry.generate import generate_plan
from .geometry.rmf import load_rmf_building
from .geometry.walks import WALKS, make_trajectories, resolve_kind, unreachable_rooms

log = logging.getLogger(__name__)

__all__ = ["FloorplanConfig", "TrajectoriesConfig", "Scenario", "Environment", "load_scenario",
           "list_scenarios", "build_environment", "load_floorplan", "make_trajectories",
           "unreachable_rooms", "with_sensors", "scenario_input_files", "CandidatesConfig",
           "ZoneConfig", "make_candidates", "zone_regions", "xi_along"]


_ZONES = "zones"
#: The sections of one table each, by their TOML name (:data:`lpopt.config.SECTIONS` but
#: ``[[zones]]``).
_SECTION_TYPES: dict[str, type] = {k: v for k, v in SECTIONS.items() if k != _ZONES}
_TOP_KEYS = ("name", "description")
#: Every scenario section by its TOML name, ``[[zones]]`` last (read-only view for
#: ``lpopt scenarios --defaults``).
SECTION_TYPES = MappingProxyType(SECTIONS)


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
            kind = resolve_kind("auto", self.floorplan.kind == "corridor")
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


_CACHE: dict[str, tuple] = {}
_CACHE_SIZE = 8


#: Bytes per lattice point of the candidate grid's bounding box (meshgrid, points, mask).
_GRID_BYTES_PER_POINT = 56


def environment_memory(scenario: Scenario, plan) -> list[tuple[str, float]]:
    """Estimated bytes of the environment's big arrays, each described by its parameters.

    Estimated from the plan's bounding box before anything large is allocated: the
    candidate lattice (box area / spacing^2), then what the walk kind estimates for its
    trajectories (:attr:`lpopt.geometry.walks.WalkKind.memory`): the trajectory steps (count
    x path length / (speed_mps x ts_s); a room-to-room path is taken as long as the box's
    half perimeter; ``kind = "routes"`` makes rooms x (rooms - 1) x copies paths, every room
    counted reachable; with speed_jitter the slowest speed, speed_mps x (1 - speed_jitter))
    and the room-to-room planning grid (box area / grid_resolution_m^2). Trajectories read
    from a file are already bounded by it and are not estimated here.
    """
    x0, y0, x1, y1 = (float(v) for v in plan.bounds)
    w, h = max(x1 - x0, 0.0), max(y1 - y0, 0.0)
    fp = scenario.floorplan
    dims = (f"[floorplan] width_m = {fp.width_m:g}, length_m = {fp.length_m:g}"
            if fp.kind == "corridor" else f"a {w:g} m x {h:g} m floor plan")
    spacing = grid_spacing(scenario.camera, scenario.placement.grid)
    n_grid = (w / spacing + 2) * (h / spacing + 2)
    parts = [(f"{n_grid:.3g} candidate lattice points ({dims}, grid spacing {spacing:.3g} m "
              f"from [camera])", n_grid * _GRID_BYTES_PER_POINT)]
    walk = WALKS[scenario.trajectories.kind]
    return parts + walk.memory(plan, scenario.trajectories, scenario.robot, dims)


def make_candidates(plan, scenario: Scenario) -> tuple[np.ndarray, np.ndarray, int]:
    """Candidate positions (C, 2) [m], the candidate index of every installed marker and
    how many installed markers were appended as new candidates.

    ``[candidates] kind`` chooses the lattice, the file's positions or allowed areas, or
    both (:class:`CandidatesConfig`); the markers of ``fixed_path`` are then added, each one
    identified with a candidate within 1 mm where there is one (appended otherwise).
    """
    cfg, pl = scenario.candidates, scenario.placement
    allowed = None
    if cfg.kind == "file" and is_geojson(cfg.path):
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
