"""Waypoint-to-waypoint walks along the shortest lane paths of a navigation graph."""

from __future__ import annotations

import logging
import math

import numpy as np

from ...errors import InputError
from ..curves import polyline_samples
from ..floorplan import FloorPlan
from ..lanegraph import LaneGraph
from ..paths import Trajectory, check_positive
from .sampling import check_sampling, repeat_warning

__all__ = ["lane_trajectories"]

log = logging.getLogger(__name__)


def lane_trajectories(plan: FloorPlan, lanes: LaneGraph | None, *, count: int = 100, seed=0,
                      speed_mps: float = 0.6, ts_s: float = 0.1, clearance_m: float = 0.3,
                      max_turn_rate_radps: float = 1.0,
                      sampling: str = "default") -> tuple[Trajectory, ...]:
    """Waypoint-to-waypoint walks along the shortest lane paths of a navigation graph.

    Parameters
    ----------
    plan : FloorPlan
        The level the lanes belong to (same frame).
    lanes : LaneGraph
        Needs at least one lane and two named waypoints joined by lanes.
    count : int
        Number of trajectories (>= 0).
    seed : int, np.random.Generator or None
        Order of the waypoint pairs; same seed, same trajectories.
    speed_mps, ts_s : float
        Nominal speed [m/s] and sampling period [s].
    clearance_m : float
        Every sample is at least this far from every wall and the free-space boundary [m].
    max_turn_rate_radps : float
        Bound on |omega| [rad/s].
    sampling : {"default", "iid"}
        ``"default"``: every usable route once (seeded order) before any repeats, so
        ``count`` = the number of usable routes walks each route exactly once.
        ``"iid"``: every trajectory an independent, uniformly drawn usable route (with
        replacement).

    Returns
    -------
    tuple of Trajectory
        Names ``lanes-0000 <from>-><to>``...

    Raises
    ------
    InputError
        No lanes or fewer than two waypoints (naming the graph's source: the file and
        level), no pair of waypoints with a usable route, bad parameters.

    Notes
    -----
    (1) Every ordered pair of distinct waypoints joined by lanes (one-way lanes respected)
    gets its shortest lane path (Dijkstra, ``scipy.sparse.csgraph``, lengths in metres).
    (2) The path's corners become circular arcs of radius ``1.1 speed / max_turn_rate``
    (the tightest the motion model allows, with 10 % margin) where the lane segments are
    long enough, else the path is smoothed with a Gaussian of that width (doubled up to
    twice); the unicycle follows the curve (heading from the curve, positions
    integrated), so it starts on the first waypoint heading along the first lane. (3) A
    route is usable when every sample has ``clearance_m`` (exact
    :meth:`FloorPlan.clearance`, inside the free space) and |omega| <= the bound; the
    others are skipped with a warning naming them (lanes into lifts cross the lift wall).
    (4) The trajectories run through the usable routes in seeded random order, every route
    once before any repeats (lane paths are deterministic, so ``count`` above the number of
    routes repeats routes, which is a warning naming both numbers).
    """
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise InputError(f"lane trajectories: count must be an integer >= 0, got {count!r}")
    speed_mps = check_positive("speed_mps", speed_mps)
    ts_s = check_positive("ts_s", ts_s)
    clearance_m = check_positive("clearance_m", clearance_m, allow_zero=True)
    max_turn_rate_radps = check_positive("max_turn_rate_radps", max_turn_rate_radps)
    sampling = check_sampling(sampling)
    _check_lanes(plan, lanes)
    rng = np.random.default_rng(seed)
    if count == 0:
        return ()
    routes, skipped = _lane_routes(plan, lanes, speed=speed_mps, ts=ts_s,
                                   clearance_m=clearance_m,
                                   bound=max_turn_rate_radps * (1 - 1e-9))
    no_path = sum(1 for s in skipped if s[2] == "no lane path")
    blocked = [s for s in skipped if s[2] != "no lane path"]
    if blocked:
        n_turn = sum(1 for s in blocked if s[2] == "turn rate")
        log.warning("%s: %d of %d waypoint routes are skipped (%d over the turn-rate bound "
                    "%.3g deg/s at %.3g m/s, %d lacking clearance %.3g m; %d pairs not joined "
                    "by lanes): %s", lanes.source, len(blocked), len(routes) + len(blocked),
                    n_turn, math.degrees(max_turn_rate_radps), speed_mps,
                    len(blocked) - n_turn, clearance_m, no_path,
                    "; ".join(f"{a}->{b}: {why}" for a, b, why in blocked[:5])
                    + (" ..." if len(blocked) > 5 else ""))
    if not routes:
        raise InputError(f"{lanes.source}: no usable lane route between its "
                         f"{len(lanes.waypoints)} waypoints ({no_path} pairs not joined by "
                         f"lanes; {len(blocked)} lacking clearance_m={clearance_m} or the "
                         f"turn-rate bound, e.g. {blocked[0] if blocked else '-'})")
    if sampling == "iid":
        order = rng.integers(0, len(routes), size=count)
    else:
        order = np.concatenate([rng.permutation(len(routes))
                                for _ in range(-(-count // len(routes)))])[:count]
    repeat_warning(count, len(routes), f"lane trajectories on {plan.name}")
    out = []
    for k, r in enumerate(order):
        a_name, b_name, samples, _ = routes[int(r)]
        out.append(Trajectory.from_samples(samples, ts_s, f"lanes-{k:04d} {a_name}->{b_name}",
                                           plan=plan))
    log.info("lane trajectories on %s: %d made from %d routes (%d with arcs), %d pairs not "
             "joined, %d skipped", plan.name, len(out), len(routes),
             sum(r[3] == "arcs" for r in routes), no_path, len(blocked))
    return tuple(out)


def _check_lanes(plan: FloorPlan, lanes: LaneGraph | None) -> None:
    """Refuse a plan without a lane graph, or a graph without lanes or two waypoints."""
    if lanes is None:
        raise InputError(f"floor plan {plan.name!r} has no lane graph; [trajectories] kind = "
                         f"'lanes' needs [floorplan] kind = 'rmf_building'")
    if lanes.n_lanes == 0:
        raise InputError(f"{lanes.source} has no lanes; [trajectories] kind = 'lanes' needs "
                         f"the level's lane graph")
    if len(lanes.waypoints) < 2:
        raise InputError(f"{lanes.source} has {len(lanes.waypoints)} named lane vertex "
                         f"(waypoint); [trajectories] kind = 'lanes' needs at least two")


def _lane_routes(plan: FloorPlan, lanes: LaneGraph, *, speed: float, ts: float,
                 clearance_m: float, bound: float) -> tuple[list, list]:
    """The usable routes ``(from, to, samples, how)`` between every ordered pair of
    waypoints, and the pairs skipped ``(from, to, why)``: not joined by lanes, over the
    turn-rate bound, or lacking the clearance (naming the point)."""
    ds = min(0.02, speed * ts / 4)
    routes, skipped = [], []
    for a_name, a in lanes.waypoints:
        pred = lanes.routes_from(a)
        for b_name, b in lanes.waypoints:
            if a == b:
                continue
            nodes = lanes.route(a, b, pred)
            if nodes is None:
                skipped.append((a_name, b_name, "no lane path"))
                continue
            res, how = polyline_samples(lanes.xy[nodes], speed=speed, ts=ts, bound=bound,
                                        ds=ds)
            if res is None:
                skipped.append((a_name, b_name, "turn rate"))
                continue
            xy = res[0]
            inside = plan.contains(xy)
            clr = np.where(inside, plan.clearance(xy), -np.inf)
            if clr.min() < clearance_m:
                k = int(np.argmin(clr))
                skipped.append((a_name, b_name, f"clearance {max(clr[k], 0.0):.2f} m at "
                                f"({xy[k, 0]:.2f}, {xy[k, 1]:.2f})"))
                continue
            routes.append((a_name, b_name, res, how))
    return routes, skipped
