"""Room-to-room walks: shortest paths with clearance on the planning grid, smoothed, followed.

:func:`room_trajectories` draws room pairs and cells at random, :func:`route_trajectories`
(:mod:`lpopt.geometry.walks.routes`) walks every ordered pair; both make each path with
:class:`RoomWalker` (plan on the grid, smooth, follow with the unicycle, push off the walls,
check) from the parameters of one :class:`WalkerSettings`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import shapely

from ...errors import InputError
from ..curves import follow, resample, smooth
from ..floorplan import FloorPlan
from ..paths import Trajectory, check_positive
from ..planning import planner_for, planning_grid, reachable
from ..planning.grid import PlanningGrid
from .sampling import check_sampling

__all__ = ["WalkerSettings", "RoomWalker", "room_trajectories", "room_reachability",
           "walker_kwargs"]

log = logging.getLogger(__name__)

#: Shortest-path trees kept per walk while ``sampling = "iid"`` room paths or route paths
#: are made: each path starts from a fresh uniformly drawn cell, so trees are rarely reused;
#: least recently used ones are dropped beyond this many (4 B a node each: 64 trees of a
#: 50k-node grid are 13 MB).
_IID_MAX_TREES = 64
#: Rejected draws above this fraction of all draws are a warning (room paths).
_REJECT_WARN_FRACTION = 0.1


def _check_speed_jitter(speed_jitter) -> float:
    if isinstance(speed_jitter, bool) or not isinstance(speed_jitter, (int, float)) \
            or not math.isfinite(speed_jitter) or not 0 <= speed_jitter <= 0.5:
        raise InputError(f"speed_jitter must be a number in [0, 0.5], got {speed_jitter!r}")
    return float(speed_jitter)


@dataclass(frozen=True)
class WalkerSettings:
    """How the walker moves and plans, shared by room and route walks; checked on
    construction (the arguments of :func:`room_trajectories` of the same names)."""

    speed_mps: float = 0.6
    ts_s: float = 0.1
    clearance_m: float = 0.3
    max_turn_rate_radps: float = 1.0
    grid_resolution_m: float = 0.2
    smoothing_m: float = 0.4
    center_weight: float = 2.0
    preferred_clearance_m: float = 1.0
    speed_jitter: float = 0.0

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "speed_jitter", _check_speed_jitter(self.speed_jitter))
        for name, zero in (("speed_mps", False), ("ts_s", False), ("clearance_m", True),
                           ("max_turn_rate_radps", False), ("grid_resolution_m", False),
                           ("smoothing_m", True)):
            put(self, name, check_positive(name, getattr(self, name), allow_zero=zero))

    @classmethod
    def of(cls, arguments: dict) -> "WalkerSettings":
        """The settings among a walk function's arguments (its ``locals()``)."""
        return cls(**{f.name: arguments[f.name] for f in dataclasses.fields(cls)})

    def grid(self, plan: FloorPlan) -> PlanningGrid:
        """The planning grid of ``plan`` for these settings (cached per plan)."""
        return planning_grid(plan, self.grid_resolution_m, self.clearance_m,
                             self.center_weight, self.preferred_clearance_m)

    def jittered_speed(self, rng: np.random.Generator) -> float:
        """``speed_mps * (1 + u)``, u uniform on [-speed_jitter, speed_jitter]; no draw at 0."""
        if self.speed_jitter == 0:
            return self.speed_mps
        return float(self.speed_mps * (1.0 + rng.uniform(-self.speed_jitter,
                                                         self.speed_jitter)))


def walker_kwargs(cfg, robot) -> dict:
    """The :class:`WalkerSettings` arguments of a ``[trajectories]`` section and ``[robot]``
    (planning-cost keys at their defaults)."""
    return {"speed_mps": robot.speed_mps, "ts_s": robot.ts_s, "clearance_m": cfg.clearance_m,
            "max_turn_rate_radps": cfg.max_turn_rate_radps,
            "grid_resolution_m": cfg.grid_resolution_m, "smoothing_m": cfg.smoothing_m,
            "speed_jitter": cfg.speed_jitter}


def _check_rooms(plan: FloorPlan, what: str) -> None:
    if plan.n_rooms < 2:
        raise InputError(f"floor plan {plan.name!r} has {plan.n_rooms} room(s); {what} "
                         f"trajectories need at least two rooms")


def room_reachability(plan: FloorPlan, *, clearance_m: float = 0.3,
                      grid_resolution_m: float = 0.2, center_weight: float = 2.0,
                      preferred_clearance_m: float = 1.0) -> dict:
    """Which rooms :func:`room_trajectories` can walk between with these parameters.

    Parameters
    ----------
    plan : FloorPlan
    clearance_m, grid_resolution_m, center_weight, preferred_clearance_m : float
        As for :func:`room_trajectories` (same values: the planning grid is shared) [m].

    Returns
    -------
    dict
        ``reachable`` and ``unreachable``: lists of room names. A room is unreachable when no
        point of it keeps ``clearance_m`` from the walls or no passage with that clearance
        joins it to the part of the building that reaches the most rooms.

    Raises
    ------
    InputError
        Fewer than two rooms with space for the walker, or no two rooms connected.
    """
    clearance_m = check_positive("clearance_m", clearance_m, allow_zero=True)
    grid_resolution_m = check_positive("grid_resolution_m", grid_resolution_m)
    _check_rooms(plan, "room-to-room")
    grid = planning_grid(plan, grid_resolution_m, clearance_m, center_weight,
                         preferred_clearance_m)
    _, _, reach, unreachable = reachable(plan, grid, clearance_m)
    return {"reachable": [plan.rooms[r].name for r in reach],
            "unreachable": [plan.rooms[r].name for r in unreachable]}


def _push_off_walls(plan: FloorPlan, curve: np.ndarray, xy: np.ndarray, bad: np.ndarray, *,
                    clearance_m: float, speed: float, ts: float, width_m: float,
                    margin_m: float, gain: float) -> np.ndarray:
    """``curve`` moved away from the nearest wall point of every sample ``bad`` of ``xy`` by
    its missing clearance plus ``margin_m``, spread along the curve as Gaussian bumps of
    width ``width_m``."""
    pts = shapely.points(xy[bad])
    near = shapely.get_coordinates(shapely.shortest_line(pts, plan.free.boundary))[1::2]
    away = xy[bad] - near
    dist = np.linalg.norm(away, axis=1)
    inside = plan.contains(xy[bad])
    unit = np.zeros_like(away)
    ok = dist > 1e-9
    unit[ok] = away[ok] / dist[ok, None]
    unit[~inside] *= -1.0
    push = gain * (clearance_m + margin_m - np.where(inside, dist, -dist))[:, None] * unit
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    s_curve = np.concatenate([[0.0], np.cumsum(seg)])
    s_bad = bad * speed * ts  # samples sit speed * ts apart along the curve
    w = np.exp(-0.5 * ((s_curve[:, None] - s_bad[None, :]) / width_m) ** 2)
    return curve + (w @ push) / np.maximum(w.sum(axis=1), 1.0)[:, None]


def _repair(plan: FloorPlan, grid: PlanningGrid, curve: np.ndarray, result, *,
            clearance_m: float, speed: float, ts: float, ds: float, width_m: float,
            bound: float, max_rounds: int = 2, margin_m: float = 0.05, gain: float = 1.0):
    """Push a smoothed curve off the walls where its samples lack clearance.

    Smoothing cuts the corners of the grid path, most of all through doors barely wider than
    twice the clearance. Each round checks the followed samples exactly; samples too close to
    a wall move the curve away from their nearest wall point by the missing clearance plus
    ``margin_m``, spread along the curve as a Gaussian bump of width ``width_m``; a curve that
    breaks the turn-rate bound is smoothed once more (width ``width_m / 2``). The curve is
    followed again after each change.

    Returns
    -------
    (result, why)
        ``(samples, "ok")`` or ``(samples, "repaired")`` when the trajectory keeps the
        clearance and the turn-rate bound, ``(None, "clearance" | "turn_rate")`` otherwise.
    """
    prior = None
    for round_ in range(max_rounds + 1):
        xy = result[0]
        bad, lower = grid.violations(plan, xy, clearance_m, prior)
        prior = (xy, lower)
        turn_ok = np.abs(result[3]).max() <= bound
        if not len(bad) and turn_ok:
            return result, "ok" if round_ == 0 else "repaired"
        if round_ == max_rounds:
            return None, "clearance" if len(bad) else "turn_rate"
        if len(bad):
            curve = _push_off_walls(plan, curve, xy, bad, clearance_m=clearance_m,
                                    speed=speed, ts=ts, width_m=width_m, margin_m=margin_m,
                                    gain=gain)
        else:
            curve = smooth(curve, width_m / 2, ds)
        result = follow(curve, speed, ts)
        if result is None:
            return None, "clearance"
    return None, "clearance"


class RoomWalker:
    """Shared set-up of room-to-room paths: planning grid, usable rooms and their cells.

    ``cells_of[r]`` are the planning-grid nodes of room ``r`` in the main component (the
    part of the graph that reaches the most rooms), ``usable`` the rooms with such cells.
    :meth:`walk` makes one path between two given cells; the shortest paths come from the
    grid's planner (:func:`lpopt.geometry.planning.planner_for`, keeping at most
    ``max_trees`` shortest-path trees on small graphs).
    """

    def __init__(self, plan: FloorPlan, settings: WalkerSettings,
                 max_trees: int | None = None):
        self.plan, self.settings = plan, settings
        self.bound = settings.max_turn_rate_radps * (1 - 1e-9)
        self.grid = settings.grid(plan)
        clearance_m = settings.clearance_m
        cells_of, self.main, self.usable, self.unreachable = reachable(plan, self.grid,
                                                                       clearance_m)
        if self.unreachable:
            log.warning("floor plan %s: %d room(s) unreachable with clearance %.2f m are "
                        "skipped: %s", plan.name, len(self.unreachable), clearance_m,
                        ", ".join(plan.rooms[r].name for r in self.unreachable))
        self.cells_of = {r: c[self.grid.component[c] == self.main]
                         for r, c in cells_of.items() if r in self.usable}
        self.repaired = 0
        self.planner = planner_for(self.grid, max_trees=max_trees)
        self._counts0 = self.planner.counts()

    def _smoothed(self, cells: np.ndarray, speed: float, ds: float):
        """(curve, samples, smoothing length) of a cell path: smoothed with ``smoothing_m``,
        doubled (at least to a grid cell) up to two times while the turn-rate bound fails."""
        dense = resample(cells, ds)
        result = None
        sigma_m = self.settings.smoothing_m
        for _ in range(3):
            # a kernel below a thousandth of a sample smooths nothing (and 1e-300 divided
            # by zero inside scipy)
            curve = dense if sigma_m < 1e-3 * ds else smooth(dense, sigma_m, ds)
            result = follow(curve, speed, self.settings.ts_s)
            if result is not None and np.abs(result[3]).max() <= self.bound:
                break
            sigma_m = max(2 * sigma_m, self.settings.grid_resolution_m)
        return curve, result, sigma_m

    def walk(self, a: int, b: int, src: int, dst: int, speed: float):
        """Unicycle samples from cell ``src`` of room ``a`` to cell ``dst`` of room ``b``.

        Returns
        -------
        (samples, why)
            ``samples`` = (xy, theta, v, omega), or None with ``why`` one of
            ``"unreachable"``, ``"clearance"``, ``"turn_rate"``, ``"rooms"`` (the smoothed
            path does not start in ``a`` or end in ``b``).
        """
        grid, s = self.grid, self.settings
        if grid.component[src] != grid.component[dst]:
            return None, "unreachable"
        nodes = self.planner.path(src, dst)
        if nodes is None or len(nodes) < 2:
            return None, "unreachable"
        dense_ds = min(0.05, speed * s.ts_s / 2)
        curve, result, sigma_m = self._smoothed(grid.xy[nodes], speed, dense_ds)
        if result is None:
            return None, "unreachable"
        if np.abs(result[3]).max() > self.bound:
            return None, "turn_rate"
        result, why = _repair(self.plan, grid, curve, result, clearance_m=s.clearance_m,
                              speed=speed, ts=s.ts_s, ds=dense_ds,
                              width_m=2 * max(sigma_m, s.grid_resolution_m), bound=self.bound)
        if result is None:
            return None, why
        self.repaired += why == "repaired"
        ends = self.plan.room_of(result[0][[0, -1]])
        if ends[0] != a or ends[1] != b:
            return None, "rooms"
        return result, why

    def done(self, what: str, n_made: int, draws: int, rejected: dict) -> None:
        """Log the statistics of a run."""
        work = ", ".join(f"{n - self._counts0.get(k, 0)} {k}"
                         for k, n in self.planner.counts().items())
        log.info("%s on %s: %d made (%d pushed off a wall), %d draws, rejections %s, %s",
                 what, self.plan.name, n_made, self.repaired, draws, rejected, work)

    def warn_rejections(self, what: str, draws: int, rejected: dict) -> None:
        """Warn when more than :data:`_REJECT_WARN_FRACTION` of the draws were rejected."""
        n_rej = sum(rejected.values())
        if draws and n_rej > _REJECT_WARN_FRACTION * draws:
            log.warning("%s on %s: %d of %d draws rejected (%.0f%%: %s); the paths made are "
                        "biased towards the pairs that are easy to walk", what, self.plan.name,
                        n_rej, draws, 100 * n_rej / draws, reasons(rejected))

    def warn_unvisited(self, trajs: Sequence[Trajectory], what: str) -> None:
        """Warn when some usable room is neither the start nor the end of any path."""
        seen = {t.start_room for t in trajs} | {t.end_room for t in trajs}
        missed = [r for r in self.usable if r not in seen]
        if trajs and missed:
            names = [self.plan.rooms[r].name for r in missed]
            log.warning("%s on %s: %d of %d reachable rooms are never visited (no path starts "
                        "or ends there): %s", what, self.plan.name, len(missed),
                        len(self.usable), ", ".join(names[:5]) + (" ..." if len(names) > 5
                                                                  else ""))


#: Reasons a room path is rejected, as the warnings word them.
_WHY = {"unreachable": "unreachable", "clearance": "clearance", "turn_rate": "turn rate",
        "rooms": "ending outside the rooms"}


def reasons(counts: dict) -> str:
    """Rejection counts as the warnings word them (``"3 clearance, 1 turn rate"``)."""
    return ", ".join(f"{n} {_WHY.get(k, k)}" for k, n in counts.items() if n)


def room_trajectories(plan: FloorPlan, *, count: int = 1000, seed=0, speed_mps: float = 0.6,
                      ts_s: float = 0.1, clearance_m: float = 0.3,
                      max_turn_rate_radps: float = 1.0, grid_resolution_m: float = 0.2,
                      smoothing_m: float = 0.4, starts_per_room: int = 8,
                      center_weight: float = 2.0, preferred_clearance_m: float = 1.0,
                      max_attempts_factor: int = 20, sampling: str = "default",
                      speed_jitter: float = 0.0) -> tuple[Trajectory, ...]:
    """Random room-to-room walks: shortest paths with clearance, smoothed, unicycle-sampled.

    Parameters
    ----------
    plan : FloorPlan
        Needs at least two rooms that the walker can reach with ``clearance_m``.
    count : int
        Number of trajectories (>= 0).
    seed : int, np.random.Generator or None
        Drives the room pairs and the start/end points; same seed, same trajectories.
    speed_mps, ts_s : float
        Nominal speed [m/s] and sampling period [s]; samples are ``speed * ts`` apart.
    clearance_m : float
        Every sample is at least this far from every wall [m].
    max_turn_rate_radps : float
        Bound on |omega| [rad/s]; the smallest turning radius is ``speed / bound``.
    grid_resolution_m : float
        Cell size of the planning grid [m].
    smoothing_m : float
        Gaussian smoothing length of the grid path [m]; doubled (up to two times) when the
        turn-rate bound is not met.
    starts_per_room : int
        Default sampling: start points are drawn from a fixed, seeded pool of this many
        cells per room, so on small planning graphs one Dijkstra per pool cell serves every
        trajectory from it; end points are any cell of the end room. Unused with
        ``sampling = "iid"``.
    center_weight, preferred_clearance_m : float
        Cell cost ``1 + center_weight * max(0, 1 - clearance / preferred_clearance_m)`` per
        metre: paths keep away from walls where there is room.
    max_attempts_factor : int
        Give up (InputError) after ``count * max_attempts_factor`` rejected draws.
    sampling : {"default", "iid"}
        ``"iid"``: every draw picks its ordered room pair uniformly among the reachable
        rooms, its start cell uniformly among the start room's cells and its end cell
        uniformly among the end room's (no shared pool: the pool's marginal), so the
        trajectories are independent and identically distributed; shortest-path trees are
        kept for at most :data:`_IID_MAX_TREES` start cells (least recently used dropped).
    speed_jitter : float
        Each trajectory's speed is ``speed_mps * (1 + u)``, u uniform on
        ``[-speed_jitter, speed_jitter]`` (in [0, 0.5]; 0: no draw, every path at
        ``speed_mps``).

    Returns
    -------
    tuple of Trajectory
        Names ``rooms-0000``...; ``start_room`` != ``end_room``.

    Raises
    ------
    InputError
        Fewer than two usable rooms, rooms unreachable from each other, bad parameters.

    Notes
    -----
    Algorithm: (1) the planning graph (:class:`~lpopt.geometry.planning.grid.PlanningGrid`):
    cells of a ``grid_resolution_m`` grid whose centre has exact clearance (:meth:`FloorPlan.clearance`)
    of at least ``clearance_m + grid_resolution_m / 4``; where the eroded free space (clearance
    >= ``clearance_m``) is thinner than two cells and joins parts of the grid that would
    otherwise stay apart (doors barely wider than twice the clearance), the cells around it are
    split into 4 x 4 sub-cells (clearance at least ``clearance_m + grid_resolution_m / 16``),
    so every door at least ``2 clearance_m + 0.4 grid_resolution_m`` wide (0.58 m for 0.25 m
    and 0.2 m) is walkable whatever its alignment to the grid; nodes whose cells touch are
    joined, weighted by length times cost; (2) for each trajectory a seeded draw picks two
    distinct reachable rooms, a pool start cell (iid: any cell of the start room) and an
    end cell; (3) the shortest
    path: on graphs of at most ``_TREE_MAX_NODES`` nodes from a Dijkstra tree
    (``scipy.sparse.csgraph``) of the start cell, cached per start, on larger ones through
    portals between rooms or by A* with a landmark heuristic (:mod:`lpopt.geometry.planning`;
    docs/model.md, "Room-to-room planning at scale"); (4) the cell path is
    resampled densely, smoothed with a Gaussian filter and followed by the unicycle (heading
    from the curve, positions integrated); (5) samples that smoothing pushed closer than
    ``clearance_m`` to a wall move the curve away from that wall with a smooth bump
    (:func:`_repair`, a few rounds); (6) the result is kept only if every sample is in free
    space with ``clearance_m`` (exact check), |omega| <= bound, and it starts in the start room
    and ends in the end room; otherwise the draw is rejected and redrawn. Rooms the graph
    cannot reach are skipped with a warning; :func:`room_reachability` lists them. Also
    warned: more than 10 % of the draws rejected, and reachable rooms in which no path
    starts or ends.
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise InputError(f"room trajectories: count must be an integer >= 0, got {count!r}")
    sampling = check_sampling(sampling)
    settings = WalkerSettings.of(locals())
    if isinstance(starts_per_room, bool) or not isinstance(starts_per_room, int) \
            or starts_per_room < 1:
        raise InputError(f"starts_per_room must be an integer >= 1, got {starts_per_room!r}")
    _check_rooms(plan, "room-to-room")
    rng = np.random.default_rng(seed)
    if count == 0:
        return ()
    return room_walks(plan, settings, rng, count=count, starts_per_room=starts_per_room,
                      max_attempts_factor=max_attempts_factor, iid=sampling == "iid")


def room_walks(plan: FloorPlan, settings: WalkerSettings, rng: np.random.Generator, *,
               count: int, iid: bool, starts_per_room: int = 8,
               max_attempts_factor: int = 20) -> tuple[Trajectory, ...]:
    """The draws of :func:`room_trajectories` (arguments checked), ``count`` >= 1."""
    # default: a seeded pool of start cells per room, shared by every path of the call;
    # iid: any cell of the start room (the pool's marginal), trees bounded
    walker = RoomWalker(plan, settings, max_trees=_IID_MAX_TREES if iid else None)
    usable, cells_of = walker.usable, walker.cells_of
    pools = cells_of if iid else {
        r: rng.choice(cells_of[r], size=min(starts_per_room, len(cells_of[r])), replace=False)
        for r in usable}
    usable_arr = np.array(usable)
    out: list[Trajectory] = []
    rejected = {"unreachable": 0, "clearance": 0, "turn_rate": 0, "rooms": 0}
    attempts = 0
    while len(out) < count:
        attempts += 1
        if attempts > max(count * max_attempts_factor, 100):
            raise InputError(f"floor plan {plan.name!r}: gave up after {attempts - 1} draws for "
                             f"{count} room trajectories ({len(out)} made; rejections: "
                             f"{rejected}); rooms may be unreachable with "
                             f"clearance_m={settings.clearance_m}")
        a, b = (int(v) for v in rng.choice(usable_arr, size=2, replace=False))
        src = int(rng.choice(pools[a]))
        dst = int(rng.choice(cells_of[b]))
        result, why = walker.walk(a, b, src, dst, settings.jittered_speed(rng))
        if result is None:
            rejected[why] += 1
            continue
        out.append(Trajectory.from_samples(result, settings.ts_s, f"rooms-{len(out):04d}",
                                           start_room=a, end_room=b))
    walker.done("room trajectories", len(out), attempts, rejected)
    walker.warn_rejections("room trajectories", attempts, rejected)
    walker.warn_unvisited(out, "room trajectories")
    return tuple(out)
