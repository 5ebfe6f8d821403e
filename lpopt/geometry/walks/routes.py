"""Every route of the room graph: ``copies`` walks for each ordered pair of rooms."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from ...errors import InputError
from ..floorplan import FloorPlan
from ..paths import Trajectory
from ..planning import reachable
from .rooms import _IID_MAX_TREES, RoomWalker, WalkerSettings, _check_rooms, reasons, room_walks
from .sampling import check_sampling

__all__ = ["route_trajectories"]

log = logging.getLogger(__name__)

#: Draws of start cell, end cell and speed tried per room pair by :func:`route_trajectories`
#: before the pair is reported as skipped.
_ROUTE_TRIES = 10


def route_trajectories(plan: FloorPlan, *, copies: int = 1, seed=0, speed_mps: float = 0.6,
                       ts_s: float = 0.1, clearance_m: float = 0.3,
                       max_turn_rate_radps: float = 1.0, grid_resolution_m: float = 0.2,
                       smoothing_m: float = 0.4, center_weight: float = 2.0,
                       preferred_clearance_m: float = 1.0, speed_jitter: float = 0.0,
                       sampling: str = "default",
                       max_tries: int = _ROUTE_TRIES) -> tuple[Trajectory, ...]:
    """Every route of the room graph: ``copies`` walks for each ordered pair of rooms.

    Parameters
    ----------
    plan : FloorPlan
        Needs at least two rooms that the walker can reach with ``clearance_m``.
    copies : int
        Trajectories per ordered pair of distinct reachable rooms (>= 1); the number of
        trajectories is ``n_pairs * copies`` with ``n_pairs = n (n - 1)`` for ``n``
        reachable rooms.
    seed : int, np.random.Generator or None
        Drives the start and end cells and the speeds; same seed, same trajectories.
    speed_mps, ts_s : float
        Nominal speed [m/s] and sampling period [s].
    clearance_m, max_turn_rate_radps, grid_resolution_m, smoothing_m : float
        As for :func:`room_trajectories` [m, rad/s].
    center_weight, preferred_clearance_m : float
        As for :func:`room_trajectories`.
    speed_jitter : float
        Each trajectory's speed is ``speed_mps * (1 + u)``, u uniform on
        ``[-speed_jitter, speed_jitter]`` (in [0, 0.5]); the turn-rate bound holds at that
        speed.
    sampling : {"default", "iid"}
        ``"default"``: pair by pair in room order, each pair ``copies`` times. ``"iid"``:
        the same number of trajectories, each an independent draw of its ordered pair
        (uniform), cells and speed: the marginal of the default design, i.e. the
        distribution of :func:`room_trajectories` with ``sampling = "iid"``.
    max_tries : int
        Draws of start cell, end cell and speed tried per trajectory before its pair is
        reported as skipped (default design; >= 1).

    Returns
    -------
    tuple of Trajectory
        Names ``routes-0000 <start room>-><end room>``...; ``start_room`` and ``end_room``
        are the pair's rooms.

    Raises
    ------
    InputError
        Fewer than two usable rooms, rooms unreachable from each other, bad parameters, or
        not a single pair that could be walked.

    Notes
    -----
    Each trajectory is made as a room-to-room path (:func:`room_trajectories`, steps (3) to
    (6)) from a start cell drawn uniformly among the start room's planning-grid cells to an
    end cell drawn uniformly in the end room: the random cells are the lateral variation
    (where in the room, hence where across a corridor, the walk begins and ends; the shortest
    path between them is deterministic). A draw the checks reject (clearance, turn rate,
    ends outside the rooms) is redrawn up to ``max_tries`` times; pairs still without a
    path are skipped and reported in one warning with their count, as are reachable rooms
    that no path starts or ends in.
    """
    if isinstance(copies, bool) or not isinstance(copies, int) or copies < 1:
        raise InputError(f"route trajectories: copies must be an integer >= 1, got {copies!r}")
    if isinstance(max_tries, bool) or not isinstance(max_tries, int) or max_tries < 1:
        raise InputError(f"route trajectories: max_tries must be an integer >= 1, got "
                         f"{max_tries!r}")
    sampling = check_sampling(sampling)
    settings = WalkerSettings.of(locals())
    _check_rooms(plan, "route")
    rng = np.random.default_rng(seed)
    if sampling == "iid":
        n = len(reachable(plan, settings.grid(plan), settings.clearance_m)[2])
        trajs = room_walks(plan, settings, rng, count=n * (n - 1) * copies, iid=True)
        return tuple(dataclasses.replace(
            t, name=f"routes-{k:04d} {plan.rooms[t.start_room].name}->"
                    f"{plan.rooms[t.end_room].name}") for k, t in enumerate(trajs))
    walker = RoomWalker(plan, settings, max_trees=_IID_MAX_TREES)
    out: list[Trajectory] = []
    rejected = {"unreachable": 0, "clearance": 0, "turn_rate": 0, "rooms": 0}
    skipped: list[tuple[int, int, str]] = []
    draws = 0
    for a in walker.usable:
        for b in walker.usable:
            if a == b:
                continue
            for _ in range(copies):
                result, n_draws, why = _walk_pair(walker, rng, a, b, max_tries, rejected)
                draws += n_draws
                if result is None:
                    skipped.append((a, b, why))
                    continue
                name = f"routes-{len(out):04d} {plan.rooms[a].name}->{plan.rooms[b].name}"
                out.append(Trajectory.from_samples(result, settings.ts_s, name, start_room=a,
                                                   end_room=b))
    n_pairs = len(walker.usable) * (len(walker.usable) - 1)
    walker.done(f"route trajectories ({n_pairs} room pairs x {copies})", len(out), draws,
                rejected)
    walker.warn_rejections("route trajectories", draws, rejected)
    _warn_skipped(plan, skipped, n_pairs, copies, max_tries)
    if not out:
        raise InputError(f"floor plan {plan.name!r}: none of the {n_pairs} room pairs could "
                         f"be walked with clearance_m={settings.clearance_m} and the "
                         f"turn-rate bound (rejections: {rejected})")
    walker.warn_unvisited(out, "route trajectories")
    return tuple(out)


def _walk_pair(walker: RoomWalker, rng: np.random.Generator, a: int, b: int, max_tries: int,
               rejected: dict):
    """One walk from room ``a`` to room ``b``: up to ``max_tries`` draws of start cell, end
    cell and speed, each rejection counted in ``rejected``; (samples or None, draws, why)."""
    why = "unreachable"
    for k in range(max_tries):
        src = int(rng.choice(walker.cells_of[a]))
        dst = int(rng.choice(walker.cells_of[b]))
        result, why = walker.walk(a, b, src, dst, walker.settings.jittered_speed(rng))
        if result is not None:
            return result, k + 1, why
        rejected[why] += 1
    return None, max_tries, why


def _warn_skipped(plan: FloorPlan, skipped: list, n_pairs: int, copies: int,
                  max_tries: int) -> None:
    """One warning naming the paths skipped after ``max_tries`` draws each."""
    if not skipped:
        return
    kinds: dict = {}
    for *_, why in skipped:
        kinds[why] = kinds.get(why, 0) + 1
    pairs = sorted({(a, b) for a, b, _ in skipped})
    log.warning("route trajectories on %s: %d of %d paths skipped (%d of %d room pairs) "
                "after %d draws each (%s): %s", plan.name, len(skipped), n_pairs * copies,
                len(pairs), n_pairs, max_tries, reasons(kinds),
                "; ".join(f"{plan.rooms[a].name}->{plan.rooms[b].name}"
                          for a, b in pairs[:5]) + (" ..." if len(pairs) > 5 else ""))
