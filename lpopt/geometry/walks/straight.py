"""The paper's straight corridor paths: lateral offsets, both directions."""

from __future__ import annotations

import math

import numpy as np

from ...errors import InputError
from ..floorplan import FloorPlan
from ..paths import Trajectory, check_positive
from .sampling import check_sampling

__all__ = ["straight_trajectories"]


def straight_trajectories(plan_or_dims, *, count: int = 100, speed_mps: float = 0.6,
                          ts_s: float = 0.1, margin_m: float = 0.3, seed=0,
                          sampling: str = "default") -> tuple[Trajectory, ...]:
    """The paper's straight corridor paths: ``count / 2`` lateral offsets, both directions.

    Parameters
    ----------
    plan_or_dims : FloorPlan or (length_m, width_m)
        The corridor; for a plan its bounding box is used (x along the corridor).
    count : int
        Number of trajectories: an even integer >= 2 (``sampling = "iid"``: any integer
        >= 1).
    speed_mps, ts_s : float
        Nominal speed [m/s] and sampling period [s].
    margin_m : float
        Lateral offsets run evenly from ``margin_m`` to ``width - margin_m`` (both included);
        paths start and end ``margin_m`` from the end walls [m].
    seed : int, np.random.Generator or None
        Seed of the ``"iid"`` draws (unused by ``"default"``, which is deterministic).
    sampling : {"default", "iid"}
        ``"default"``: the even, deterministic design above. ``"iid"``: every path an
        independent draw, eastbound or westbound with probability 1/2 each and its lateral
        offset uniform on ``[margin_m, width - margin_m]`` [m] (:func:`check_sampling`).

    Returns
    -------
    tuple of Trajectory
        Default: first the eastbound paths (theta = 0) by increasing offset, then the
        westbound ones (theta = pi), named ``straight-e-00``...; iid: in draw order, named
        ``straight-0000-e``... Each has ``floor((length - 2 margin) / (speed ts)) + 1``
        samples.
    """
    sampling = check_sampling(sampling)
    if sampling == "iid":
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise InputError(f"straight trajectories: count must be an integer >= 1 with "
                             f"sampling = 'iid', got {count!r}")
    elif isinstance(count, bool) or not isinstance(count, int) or count < 2 or count % 2:
        raise InputError(f"straight trajectories: count must be an even integer >= 2, got {count!r}")
    speed_mps = check_positive("speed_mps", speed_mps)
    ts_s = check_positive("ts_s", ts_s)
    margin_m = check_positive("margin_m", margin_m, allow_zero=True)
    plan = None
    if isinstance(plan_or_dims, FloorPlan):
        plan = plan_or_dims
        x0, y0, x1, y1 = plan.bounds
    else:
        try:
            length_m, width_m = (float(v) for v in plan_or_dims)
        except (TypeError, ValueError):
            raise InputError(f"plan_or_dims must be a FloorPlan or (length_m, width_m), "
                             f"got {plan_or_dims!r}") from None
        x0, y0, x1, y1 = 0.0, 0.0, check_positive("length_m", length_m), check_positive("width_m", width_m)
    if x1 - x0 <= 2 * margin_m or y1 - y0 < 2 * margin_m:
        raise InputError(f"straight trajectories: margin_m={margin_m} leaves no room in a "
                         f"{x1 - x0:g} m x {y1 - y0:g} m corridor")
    step = speed_mps * ts_s
    k = int(math.floor((x1 - x0 - 2 * margin_m) / step + 1e-9)) + 1
    along = np.arange(k) * step
    if sampling == "iid":
        rng = np.random.default_rng(seed)
        east = rng.random(count) < 0.5
        offsets = rng.uniform(y0 + margin_m, y1 - margin_m, count)
        out = []
        for j, (e, y) in enumerate(zip(east.tolist(), offsets.tolist())):
            xs = x0 + margin_m + along if e else x1 - margin_m - along
            xy = np.column_stack([xs, np.full(k, y)])
            rooms = plan.room_of(xy[[0, -1]]) if plan is not None else (-1, -1)
            out.append(Trajectory(xy=xy, theta=np.full(k, 0.0 if e else math.pi),
                                  v=np.full(k, speed_mps), omega=np.zeros(k), ts_s=ts_s,
                                  name=f"straight-{j:04d}-{'e' if e else 'w'}",
                                  start_room=int(rooms[0]), end_room=int(rooms[1])))
        return tuple(out)
    n_off = count // 2
    offsets = np.linspace(y0 + margin_m, y1 - margin_m, n_off) if n_off > 1 \
        else np.array([(y0 + y1) / 2])
    out = []
    for direction, theta, xs in (("e", 0.0, x0 + margin_m + along),
                                 ("w", math.pi, x1 - margin_m - along)):
        for j, y in enumerate(offsets):
            xy = np.column_stack([xs, np.full(k, y)])
            rooms = plan.room_of(xy[[0, -1]]) if plan is not None else (-1, -1)
            out.append(Trajectory(xy=xy, theta=np.full(k, theta), v=np.full(k, speed_mps),
                                  omega=np.zeros(k), ts_s=ts_s, name=f"straight-{direction}-{j:02d}",
                                  start_room=int(rooms[0]), end_room=int(rooms[1])))
    return tuple(out)
