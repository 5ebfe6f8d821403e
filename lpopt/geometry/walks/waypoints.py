"""Trajectories the unicycle can follow, from waypoints or logged odometry in a CSV.

Columns (:data:`WAYPOINT_COLUMNS`, then optionally ``t_s`` and ``weight``)::

    trajectory, x_m, y_m[, t_s][, weight]
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...checks import check_memory
from ...errors import InputError
from ..csvrows import MAX_TIME_S, CsvRows, row_weight
from ..curves import polyline_samples
from ..floorplan import FloorPlan
from ..paths import Trajectory, check_positive, placed_on
from .sampling import BYTES_PER_STEP, check_sampling, repeat_warning

__all__ = ["waypoint_trajectories", "WAYPOINT_COLUMNS"]

#: Columns of a waypoint / odometry CSV; ``t_s`` and ``weight`` are optional.
WAYPOINT_COLUMNS = ("trajectory", "x_m", "y_m")


def _jitter_polyline(poly: np.ndarray, offset_m: float) -> np.ndarray:
    """The polyline moved sideways by ``offset_m`` (left of the direction of travel > 0).

    Each vertex moves along the bisector of its two segment normals, scaled so that both
    segments stay exactly ``offset_m`` from the originals (a mitred parallel curve); the
    direction of travel is kept.
    """
    if offset_m == 0.0 or len(poly) < 2:
        return poly.copy()
    d = np.diff(poly, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    nrm = np.column_stack([-u[:, 1], u[:, 0]])
    vert = np.empty_like(poly)
    vert[0], vert[-1] = nrm[0], nrm[-1]
    if len(poly) > 2:
        b = nrm[:-1] + nrm[1:]
        cos_half = np.maximum(np.linalg.norm(b, axis=1) / 2, 0.2)  # mitre limit 5x
        b_len = np.linalg.norm(b, axis=1)
        b_unit = np.where(b_len[:, None] > 1e-12, b / np.maximum(b_len, 1e-12)[:, None],
                          nrm[:-1])
        vert[1:-1] = b_unit / cos_half[:, None]
    return poly + offset_m * vert


def waypoint_trajectories(path: str | Path, *, speed_mps: float, ts_s: float,
                          max_turn_rate_radps: float, jitter_m: float = 0.0, copies: int = 1,
                          seed=0, default_weight: float = 1.0,
                          plan: FloorPlan | None = None, sampling: str = "default",
                          count: int | None = None) -> tuple[Trajectory, ...]:
    """Trajectories the unicycle can follow, from waypoints or logged odometry in a CSV.

    Parameters
    ----------
    path : str or Path
        CSV with columns ``trajectory, x_m, y_m`` and optionally ``t_s`` (a timestamp per
        row, strictly increasing within a trajectory: logged odometry) and ``weight``
        (> 0, one value per trajectory). Rows of a trajectory are consecutive; with ``t_s``
        they may come in any order and are sorted by it.
    speed_mps, ts_s : float
        Walking speed [m/s] (with ``t_s``: the log's mean speed, path length over duration,
        instead) and sampling period [s] of the result.
    max_turn_rate_radps : float
        Bound on |omega| [rad/s].
    jitter_m : float
        Standard deviation of a seeded sideways offset of each copy [m], drawn once per
        copy and clipped to 2 standard deviations, so copies of one path through a corridor
        are spread across it instead of lying on one line. 0: no offset.
    copies : int
        Trajectories made from each path of the file (>= 1), named ``<name>#<copy>`` when
        more than one.
    seed : int, Generator or None
        Seed of the offsets.
    default_weight : float
        Weight of a trajectory without a ``weight`` value.
    plan : FloorPlan, optional
        When given, every trajectory must stay in its free space
        (:func:`check_in_free_space`); start and end rooms are set.
    sampling : {"default", "iid"}
        ``"default"``: ``copies`` trajectories of every path, in file order. ``"iid"``:
        ``count`` trajectories, each a uniformly drawn path of the file (with replacement)
        with its own sideways offset draw, named ``<name>#<k>`` (k the trajectory's index);
        without ``jitter_m`` the draws repeat the file's paths exactly.
    count : int, optional
        ``sampling = "iid"``: number of draws (>= 1; default: paths in the file x
        ``copies``). Unused by ``"default"``.

    Returns
    -------
    tuple of Trajectory
        Sampled every ``ts_s``, consistent with the discrete unicycle to rounding error.
        More trajectories than distinct paths without ``jitter_m`` are a warning (exact
        repeats).

    Raises
    ------
    InputError
        Missing file or column, bad number, fewer than two distinct points, timestamps not
        increasing, a path that cannot be followed within the turn-rate bound, a path that
        leaves the free space (naming the trajectory and the point).

    Notes
    -----
    The same construction as lane paths (:func:`lpopt.geometry.walks.lanes.lane_trajectories`): the polyline's corners
    become circular arcs of radius ``1.1 v / max_turn_rate`` where the segments are long
    enough (a right-angle corner needs 1.1 v / max_turn_rate of straight line on both
    sides), else the polyline is smoothed with a Gaussian of that width (up to four times
    wider) until the bound holds; the unicycle then follows the curve (heading from the
    curve, positions integrated at ``ts_s``), so every step satisfies the motion model.
    The result starts on the first point heading along the first segment and ends within
    about one step of the last point.
    """
    path = Path(path)
    speed_mps = check_positive("speed_mps", speed_mps)
    ts_s = check_positive("ts_s", ts_s)
    max_turn_rate_radps = check_positive("max_turn_rate_radps", max_turn_rate_radps)
    jitter_m = check_positive("jitter_m", jitter_m, allow_zero=True)
    if isinstance(copies, bool) or not isinstance(copies, int) or copies < 1:
        raise InputError(f"copies must be an integer >= 1, got {copies!r}")
    sampling = check_sampling(sampling)
    if count is not None and (isinstance(count, bool) or not isinstance(count, int)
                              or count < 1):
        raise InputError(f"waypoint trajectories: count must be an integer >= 1, got "
                         f"{count!r}")
    where = f"waypoint CSV {str(path)!r}"
    prepared = _paths(_read_waypoints(path, where), speed_mps, ts_s, default_weight, where)
    rng = np.random.default_rng(seed)
    draws = sampling == "iid" and count is not None
    _check_steps(prepared, copies, count if draws else None, ts_s, where)
    bound = max_turn_rate_radps * (1 - 1e-9)

    def follow(path_, label):
        name, poly, speed, weight, ds = path_
        off = 0.0
        if jitter_m > 0:
            off = float(np.clip(rng.normal(0.0, jitter_m), -2 * jitter_m, 2 * jitter_m))
        res, _ = polyline_samples(_jitter_polyline(poly, off), speed=speed, ts=ts_s,
                                  bound=bound, ds=ds)
        if res is None:
            raise InputError(f"{where}: trajectory {label!r} cannot be followed with "
                             f"|omega| <= {math.degrees(max_turn_rate_radps):g} deg/s at "
                             f"{speed:.3g} m/s (its corners are too close together); "
                             f"raise [trajectories] max_turn_rate_deg_s or add room "
                             f"between the corners")
        return Trajectory.from_samples(res, ts_s, label, weight=weight)

    if sampling == "default":
        out = [follow(p, p[0] if copies == 1 else f"{p[0]}#{c}")
               for p in prepared for c in range(copies)]
    else:
        out = []
        for k in range(len(prepared) * copies if count is None else count):
            p = prepared[int(rng.integers(len(prepared)))]
            out.append(follow(p, f"{p[0]}#{k}"))
    if jitter_m == 0:
        repeat_warning(len(out), len(prepared), where)
    return placed_on(plan, out, where)


def _read_waypoints(path: Path, where: str) -> tuple[dict, dict, dict, bool]:
    """The rows ``[x, y(, t)]`` of every path of the file (in file order), their line
    numbers, the weights the file gives, and whether it has timestamps."""
    rows = CsvRows(path, where, WAYPOINT_COLUMNS, ("t_s", "weight"),
                   expected=f"{','.join(WAYPOINT_COLUMNS)}[,t_s][,weight]")
    has_t = rows.has("t_s")
    names = ("x_m", "y_m", "t_s") if has_t else ("x_m", "y_m")
    what = f"x_m, y_m{', t_s' if has_t else ''} must be numbers"
    groups: dict[str, list] = {}
    lines: dict[str, list] = {}
    weights: dict[str, float] = {}
    seen_done: set = set()
    last = None
    for line_no, row in rows:
        name = row[rows.col["trajectory"]].strip()
        vals = rows.numbers(row, line_no, names, what)
        rows.check_position(vals[0], vals[1], row, line_no)
        if has_t and abs(vals[2]) > MAX_TIME_S:
            raise InputError(f"{where} line {line_no}: t_s must be within "
                             f"{MAX_TIME_S:g} s of 0, got {row[rows.col['t_s']]!r}")
        if name != last:
            if name in seen_done:
                raise InputError(f"{where} line {line_no}: rows of trajectory {name!r} "
                                 f"must be consecutive")
            if last is not None:
                seen_done.add(last)
            last = name
        if rows.has("weight"):
            weights[name] = row_weight(row[rows.col["weight"]], weights.get(name), where,
                                       line_no, name)
        groups.setdefault(name, []).append(vals)
        lines.setdefault(name, []).append(line_no)
    if not groups:
        raise InputError(f"{where} has no rows")
    return groups, lines, weights, has_t


def _paths(read: tuple, speed_mps: float, ts_s: float, default_weight: float,
           where: str) -> list[tuple]:
    """``(name, polyline, speed, weight, ds)`` of every path of the file: rows in time order
    (with timestamps), repeated points dropped, the speed of a log its mean speed."""
    groups, lines, weights, has_t = read
    prepared = []
    for name, rows in groups.items():
        a = np.asarray(rows, dtype=float)
        speed = speed_mps
        if has_t:
            order = np.argsort(a[:, 2], kind="stable")
            a = a[order]
            dt = np.diff(a[:, 2])
            if np.any(dt <= 0):
                k = int(np.flatnonzero(dt <= 0)[0])
                raise InputError(f"{where} line {lines[name][order[k + 1]]}: trajectory "
                                 f"{name!r} repeats the timestamp t_s = {a[k + 1, 2]:g}; "
                                 f"timestamps must increase")
        poly = a[:, :2]
        keep = np.concatenate([[True], np.linalg.norm(np.diff(poly, axis=0), axis=1) > 1e-9])
        poly = poly[keep]
        if len(poly) < 2:
            raise InputError(f"{where}: trajectory {name!r} needs at least two distinct "
                             f"points, got {len(poly)}")
        length = float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum())
        if has_t:
            speed = length / float(a[-1, 2] - a[0, 2])
            if not 0.01 <= speed <= 5.0:
                raise InputError(f"{where}: trajectory {name!r} has a mean speed of "
                                 f"{speed:.3g} m/s from its timestamps; expected 0.01-5 m/s "
                                 f"(a walker that moves)")
        if length < speed * ts_s:
            raise InputError(f"{where}: trajectory {name!r} is {length:.3g} m long, shorter "
                             f"than one step ({speed * ts_s:.3g} m at ts_s = {ts_s:g})")
        weight = weights.get(name, default_weight)
        prepared.append((name, poly, speed, weight, min(0.02, speed * ts_s / 4)))
    return prepared


def _check_steps(prepared: list, copies: int, count: int | None, ts_s: float,
                 where: str) -> None:
    """Refuse, before any is made, trajectories whose steps would not fit in memory:
    ``copies`` of every path, or (``count`` given) ``count`` draws of the longest."""
    steps = [float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum()) / (speed * ts_s) + 1
             for _, poly, speed, _, _ in prepared]
    n_traj = len(prepared) * copies if count is None else count
    total = copies * sum(steps) if count is None else count * max(steps)
    check_memory([(f"{total:.3g} trajectory steps ({n_traj} trajectories: "
                   + (f"{len(prepared)} paths of {where} x copies = {copies}"
                      if count is None
                      else f"count = {count} draws of the {len(prepared)} paths of {where}")
                   + f", ts_s = {ts_s:g})", total * BYTES_PER_STEP)],
                 "the waypoint trajectories")
