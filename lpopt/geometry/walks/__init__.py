"""The walk kinds of ``[trajectories] kind``, behind one registry.

Every kind is one :class:`WalkKind` of :data:`WALKS`: how its trajectories are made from a
``[trajectories]`` section and ``[robot]`` (``build``), and what they will hold before they
are made (``memory``, the estimate :func:`lpopt.scenario.environment_memory` checks before
any big array is allocated), with the few facts the scenario needs about it. A new kind is
one module here and one entry in :data:`WALKS` (and its name in
:class:`lpopt.config.TrajectoriesConfig`'s ``kind`` choices, which a test compares).

========== ==================================================================================
straight   the paper's corridor paths (:mod:`.straight`)
rooms      random room-to-room walks (:mod:`.rooms`)
routes     every ordered pair of reachable rooms, ``copies`` times (:mod:`.routes`)
lanes      waypoint to waypoint along an rmf_building level's lanes (:mod:`.lanes`)
waypoints  waypoints or logged odometry from a CSV, smoothed into unicycle paths
           (:mod:`.waypoints`)
csv        sampled states from a CSV (:mod:`.csvfile`)
========== ==================================================================================
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

from ...config import RobotConfig, TrajectoriesConfig
from ...errors import InputError
from ..floorplan import FloorPlan
from ..paths import Trajectory, check_in_free_space
from .csvfile import CSV_COLUMNS, load_trajectories_csv, save_trajectories_csv
from .lanes import lane_trajectories
from .rooms import room_reachability, room_trajectories, walker_kwargs
from .routes import route_trajectories
from .sampling import BYTES_PER_STEP, SAMPLING_MODES, check_sampling
from .straight import straight_trajectories
from .waypoints import WAYPOINT_COLUMNS, waypoint_trajectories

__all__ = ["WalkKind", "WALKS", "resolve_kind", "make_trajectories", "unreachable_rooms",
           "straight_trajectories", "room_trajectories", "route_trajectories",
           "lane_trajectories", "waypoint_trajectories", "load_trajectories_csv",
           "save_trajectories_csv", "room_reachability", "check_sampling", "SAMPLING_MODES",
           "CSV_COLUMNS", "WAYPOINT_COLUMNS"]

#: Bytes per cell of the room-to-room planning grid (masks, distance transform, search).
_PLAN_BYTES_PER_CELL = 48

Memory = list[tuple[str, float]]


@dataclass(frozen=True)
class WalkKind:
    """One ``[trajectories] kind``.

    Attributes
    ----------
    name : str
    build : callable (plan, cfg, robot) -> tuple of Trajectory
        The trajectories of a ``[trajectories]`` section ``cfg`` on ``plan``.
    memory : callable (plan, cfg, robot, dims) -> list of (str, float)
        Bytes the trajectories (and their planning) will hold, each part described by the
        parameters it grows with (``dims`` describes the plan's size); empty when the input
        file bounds them (the walk then checks once it has read the file).
    reads_file : bool
        The paths come from ``[trajectories] path``, whose ``weight`` column overrides the
        section's ``weight`` per trajectory.
    speed_jitter : bool
        Whether ``speed_jitter`` applies.
    unreachable : callable (plan, cfg) -> tuple of str, optional
        Names of the rooms the walk cannot reach.
    """

    name: str
    build: Callable[[FloorPlan, TrajectoriesConfig, RobotConfig], tuple[Trajectory, ...]]
    memory: Callable[[FloorPlan, TrajectoriesConfig, RobotConfig, str], Memory]
    reads_file: bool = False
    speed_jitter: bool = False
    unreachable: Callable[[FloorPlan, TrajectoriesConfig], tuple] | None = None


def _box(plan: FloorPlan) -> tuple[float, float]:
    x0, y0, x1, y1 = (float(v) for v in plan.bounds)
    return max(x1 - x0, 0.0), max(y1 - y0, 0.0)


def _steps(steps: float, what: str, dims: str, cfg: TrajectoriesConfig,
           robot: RobotConfig) -> Memory:
    """The trajectory steps part of an estimate (none for no steps)."""
    if not steps:
        return []
    jit = f", speed_jitter = {cfg.speed_jitter:g}" if cfg.speed_jitter else ""
    return [(f"{steps:.3g} trajectory steps ({what}, {dims}, [robot] speed_mps = "
             f"{robot.speed_mps:g}, ts_s = {robot.ts_s:g}{jit})", steps * BYTES_PER_STEP)]


def _step_m(cfg: TrajectoriesConfig, robot: RobotConfig) -> float:
    """The shortest step [m]: at the slowest speed, speed_mps x (1 - speed_jitter)."""
    return robot.speed_mps * (1 - cfg.speed_jitter) * robot.ts_s


def _grid(plan: FloorPlan, cfg: TrajectoriesConfig, dims: str) -> Memory:
    """The room-to-room planning grid part of an estimate (the plan's box over cells)."""
    w, h = _box(plan)
    res = cfg.grid_resolution_m
    cells = (w / res + 2) * (h / res + 2)
    return [(f"{cells:.3g} planning-grid cells ([trajectories] grid_resolution_m = {res:g}, "
             f"{dims})", cells * _PLAN_BYTES_PER_CELL)]


def _straight_memory(plan, cfg, robot, dims) -> Memory:
    w, _ = _box(plan)
    steps = cfg.count * (max(w - 2 * cfg.clearance_m, 0.0) / _step_m(cfg, robot) + 1)
    return _steps(steps, f"[trajectories] count = {cfg.count}", dims, cfg, robot)


def _rooms_memory(plan, cfg, robot, dims) -> Memory:
    # a room-to-room path is taken as long as the box's half perimeter
    w, h = _box(plan)
    steps = cfg.count * ((w + h) / _step_m(cfg, robot) + 1)
    parts = _steps(steps, f"[trajectories] count = {cfg.count}", dims, cfg, robot)
    return parts + (_grid(plan, cfg, dims) if cfg.count > 0 else [])


def _routes_memory(plan, cfg, robot, dims) -> Memory:
    # rooms x (rooms - 1) x copies paths, every room counted reachable
    w, h = _box(plan)
    n = plan.n_rooms
    count = n * (n - 1) * cfg.copies
    what = (f"[trajectories] kind = 'routes': {n * (n - 1)} ordered pairs of {n} rooms x "
            f"copies = {cfg.copies}")
    steps = count * ((w + h) / _step_m(cfg, robot) + 1)
    return _steps(steps, what, dims, cfg, robot) + _grid(plan, cfg, dims)


def _bounded_by_input(plan, cfg, robot, dims) -> Memory:
    return []


def _straight(plan, cfg, robot):
    # the default design ignores the seed (deterministic offsets); iid draws from it
    return straight_trajectories(plan, count=cfg.count, speed_mps=robot.speed_mps,
                                 ts_s=robot.ts_s, margin_m=cfg.clearance_m, seed=cfg.seed,
                                 sampling=cfg.sampling)


def _rooms(plan, cfg, robot):
    return room_trajectories(plan, count=cfg.count, seed=cfg.seed,
                             starts_per_room=cfg.starts_per_room, sampling=cfg.sampling,
                             **walker_kwargs(cfg, robot))


def _routes(plan, cfg, robot):
    return route_trajectories(plan, copies=cfg.copies, seed=cfg.seed, sampling=cfg.sampling,
                              **walker_kwargs(cfg, robot))


def _lanes(plan, cfg, robot):
    return lane_trajectories(plan, plan.meta.get("lanes"), count=cfg.count, seed=cfg.seed,
                             speed_mps=robot.speed_mps, ts_s=robot.ts_s,
                             clearance_m=cfg.clearance_m,
                             max_turn_rate_radps=cfg.max_turn_rate_radps,
                             sampling=cfg.sampling)


def _waypoints(plan, cfg, robot):
    return waypoint_trajectories(cfg.path, speed_mps=robot.speed_mps, ts_s=robot.ts_s,
                                 max_turn_rate_radps=cfg.max_turn_rate_radps,
                                 jitter_m=cfg.jitter_m, copies=cfg.copies, seed=cfg.seed,
                                 default_weight=cfg.weight, plan=plan, sampling=cfg.sampling,
                                 count=cfg.count if cfg.sampling == "iid" else None)


def _csv(plan, cfg, robot):
    return load_trajectories_csv(cfg.path, ts_s=robot.ts_s, plan=plan,
                                 default_weight=cfg.weight)


def _unreachable(plan: FloorPlan, cfg: TrajectoriesConfig) -> tuple:
    if plan.n_rooms < 2 or (cfg.kind == "rooms" and cfg.count == 0):
        return ()
    return tuple(room_reachability(plan, clearance_m=cfg.clearance_m,
                                   grid_resolution_m=cfg.grid_resolution_m)["unreachable"])


#: Every walk kind by its ``[trajectories] kind``.
WALKS: dict[str, WalkKind] = {w.name: w for w in (
    WalkKind("straight", _straight, _straight_memory),
    WalkKind("rooms", _rooms, _rooms_memory, speed_jitter=True, unreachable=_unreachable),
    WalkKind("routes", _routes, _routes_memory, speed_jitter=True, unreachable=_unreachable),
    WalkKind("lanes", _lanes, _bounded_by_input),
    WalkKind("csv", _csv, _bounded_by_input, reads_file=True),
    WalkKind("waypoints", _waypoints, _bounded_by_input, reads_file=True),
)}


def resolve_kind(kind: str, corridor: bool) -> str:
    """``kind`` with ``"auto"`` resolved: straight paths in a corridor, rooms elsewhere."""
    if kind == "auto":
        return "straight" if corridor else "rooms"
    return kind


def make_trajectories(plan: FloorPlan, cfg: TrajectoriesConfig,
                      robot: RobotConfig) -> tuple[Trajectory, ...]:
    """The trajectories described by a ``[trajectories]`` section on ``plan``.

    Every trajectory, generated or read from CSV, must stay in the plan's free space: each
    sample and each segment between consecutive samples within 1 mm of it
    (:func:`lpopt.geometry.paths.check_in_free_space`); otherwise an InputError names the
    trajectory (index and name), the step and the first point outside.
    """
    kind = resolve_kind(cfg.kind, plan.meta.get("kind") == "corridor")
    walk = WALKS[kind]
    if cfg.speed_jitter > 0 and not walk.speed_jitter:
        kinds = " or ".join(repr(k) for k, w in WALKS.items() if w.speed_jitter)
        raise InputError(f"[trajectories] speed_jitter = {cfg.speed_jitter!r} applies to "
                         f"kind = {kinds} only; kind = 'auto' is {kind!r} here")
    trajs = walk.build(plan, cfg, robot)
    if not walk.reads_file and cfg.weight != 1.0:
        trajs = tuple(dataclasses.replace(t, weight=cfg.weight) for t in trajs)
    check_in_free_space(plan, trajs, where=f"[trajectories] kind = {kind!r}")
    return trajs


def unreachable_rooms(plan: FloorPlan, cfg: TrajectoriesConfig) -> tuple:
    """Names of the rooms room-to-room planning cannot reach (empty unless kind = rooms or
    routes)."""
    walk = WALKS.get(cfg.kind)
    return () if walk is None or walk.unreachable is None else walk.unreachable(plan, cfg)
