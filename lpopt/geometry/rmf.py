"""Floor plans from open-rmf traffic-editor building files (``*.building.yaml``).

One level of a building file becomes one :class:`~lpopt.geometry.floorplan.FloorPlan`
(:func:`load_rmf_building`). What the file holds, per level (``levels.<name>``):
``vertices`` (``[x, y, z, name, {params}]`` in drawing pixels, y pointing down), and edges
between two vertex indices: ``walls``, ``doors``, ``lanes`` (the robot navigation graph) and
``measurements`` (``[v1, v2, {distance: [3, metres]}]``); ``floors`` are polygons of vertex
indices (the walkable area).

Conversion, each step a documented choice:

1. **Scale and frame.** Metres per pixel is the mean over the level's measurements of
   ``distance / pixel length`` (what rmf_building_map_tools does); a level without a
   measurement has no scale and is refused. The file's ``coordinate_system:
   reference_image`` has y pointing down, so ``x_m = x_px * scale`` and
   ``y_m = -y_px * scale`` (rmf_building_map_tools flips y the same way); the plan is not
   shifted.
2. **Walls** are the level's wall segments, cut where a door stands (a door edge lying
   along a wall within :data:`~lpopt.geometry.floorplan.OPENING_TOLERANCE_M` removes the
   covered interval, as GeoJSON openings do); zero-length walls are dropped. They are the
   wall centre lines, listed in file order.
3. **Free space** is the union of the floor polygons minus every wall's footprint: the
   segment grown by half of ``wall_thickness_m`` on every side with square ends, the box
   rmf_building_map_tools builds for each wall (:data:`WALL_THICKNESS_M`, 0.1 m). Doors
   are gaps between walls (or cut out of them), so they stay walkable, narrowed by the
   thickness. Pillars and closets drawn as closed walls, and rooms without a door or gap,
   are separate pieces of free space; only the largest piece is kept (the walker cannot
   reach the others) and the others are listed in ``meta["dropped_components"]`` (area
   and a point inside) and logged.
4. **Rooms** are the faces of the level's line drawing: floor outlines, walls (uncut),
   doors (a closed door separates rooms) and, where a wall ends loose, a closing segment
   to the nearest other line when that gap is narrower than ``door_width_m`` (passages
   narrower than a door separate rooms, as for ROS maps). Each floor polygon is therefore
   one room unless walls divide it; a level drawn as one floor polygon is segmented by its
   walls. Faces smaller than ``min_room_area_m2`` join the neighbour they share the longest
   edge with. A room is named after the named vertices (rmf waypoints) inside it, the first
   in file order, else ``<level>-room-NN`` (numbered top to bottom, left to right); the
   room's polygon is its face clipped to the free space.
5. **Lanes** become a :class:`~lpopt.geometry.lanegraph.LaneGraph`
   (``meta["lanes"]``): lane vertices in metres, edges (one-way unless ``bidirectional``)
   and the named lane vertices as waypoints (a name used twice gets ``-2`` on its second
   vertex); ``[trajectories] kind = "lanes"`` walks it
   (:func:`~lpopt.geometry.walks.lanes.lane_trajectories`).

Lifts, models (furniture), fiducials and the drawings are ignored. Bad input is an
:class:`~lpopt.errors.InputError` of one line naming the file, the level and the element
(``wall 12``, ``floor 0``, ...): malformed YAML, a missing level, no measurement, a vertex
index out of range, a self-intersecting floor.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
import shapely
import yaml
from shapely.geometry import LineString, Polygon
from shapely.validation import explain_validity

from ..config import RMF_WALL_THICKNESS_M
from ..errors import InputError
from .floorplan import FloorPlan, Room, _cut_openings, _polygonal, dropped_log_level
from .lanegraph import LaneGraph

__all__ = ["WALL_THICKNESS_M", "rmf_levels", "load_rmf_building"]

log = logging.getLogger(__name__)

# libyaml's parser when PyYAML has it (ten times faster on the 270 kB clinic), same result
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: Wall thickness of rmf_building_map_tools (``Wall.wall_thickness``, the Gazebo walls it
#: generates) [m]; the default of ``[floorplan] wall_thickness_m``.
WALL_THICKNESS_M = RMF_WALL_THICKNESS_M


#: Largest absolute vertex coordinate [pixels] of a level: the traffic editor draws on a
#: floor-plan image, and 10^7 pixels at 1 cm per pixel is 100 km. A vertex beyond it (1e308)
#: made a measurement's length infinite and its scale 0, which entered the mean scale.
MAX_PIXEL = 1e7


def _where(path: Path, level: str | None = None) -> str:
    return f"RMF building file {str(path)!r}" + (f" level {level!r}" if level is not None else "")


def _read(path: Path) -> dict:
    where = _where(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{where} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{where} cannot be read: {exc}") from None
    try:
        data = yaml.load(text, Loader=_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(f"{where} is not valid YAML{at}: {problem}") from None
    except RecursionError:
        raise InputError(f"{where} is not an rmf building file: it nests too deeply to "
                         f"read") from None
    if not isinstance(data, dict) or not isinstance(data.get("levels"), dict) \
            or not data["levels"]:
        raise InputError(f"{where} is not an rmf building file: it needs a 'levels' mapping "
                         f"with at least one level")
    return data


def rmf_levels(path: str | Path) -> list[str]:
    """Names of the levels of a building file, in file order."""
    return [str(k) for k in _read(Path(path))["levels"]]


def _param(params, key, default=None):
    """Value of an rmf parameter ``{key: [type, value]}``."""
    if not isinstance(params, dict) or key not in params:
        return default
    val = params[key]
    return val[1] if isinstance(val, list) and len(val) == 2 else val


class _Level:
    """Validated raw arrays of one level (vertex coordinates in pixels, y down)."""

    def __init__(self, path: Path, name: str, node) -> None:
        self.where = where = _where(path, name)
        if not isinstance(node, dict):
            raise InputError(f"{where} must be a mapping, got {type(node).__name__}")
        verts = node.get("vertices") or []
        if not isinstance(verts, list) or not verts:
            raise InputError(f"{where} has no vertices")
        xy, names = [], []
        for i, v in enumerate(verts):
            if not isinstance(v, list) or len(v) < 2 or not all(
                    isinstance(c, (int, float)) and not isinstance(c, bool)
                    and math.isfinite(c) for c in v[:2]):
                raise InputError(f"{where} vertex {i}: must be [x, y, z, name, ...] with finite "
                                 f"numbers x and y, got {v!r}")
            if max(abs(v[0]), abs(v[1])) > MAX_PIXEL:
                raise InputError(f"{where} vertex {i}: x and y must be within {MAX_PIXEL:g} "
                                 f"pixels of the origin (a floor-plan image), got "
                                 f"[{v[0]!r}, {v[1]!r}]")
            xy.append((float(v[0]), float(v[1])))
            names.append(str(v[3]) if len(v) > 3 and isinstance(v[3], str) else "")
        self.px = np.asarray(xy, dtype=float)
        self.names = names
        self.walls = self._edges(node, "walls", "wall")
        self.doors = self._edges(node, "doors", "door")
        self.lanes = self._edges(node, "lanes", "lane")
        self.measurements = self._edges(node, "measurements", "measurement")
        floors = node.get("floors") or []
        if not isinstance(floors, list) or not floors:
            raise InputError(f"{where} has no floors (the walkable area is the floor polygons)")
        self.floors = []
        for i, fl in enumerate(floors):
            idx = fl.get("vertices") if isinstance(fl, dict) else None
            if not isinstance(idx, list) or len(idx) < 3:
                raise InputError(f"{where} floor {i}: needs a list 'vertices' of at least 3 "
                                 f"vertex indices, got {idx!r}")
            self.floors.append(self._indices(idx, f"floor {i}"))

    def _indices(self, idx, what: str) -> np.ndarray:
        n = len(self.px)
        for k in idx:
            if isinstance(k, bool) or not isinstance(k, int):
                raise InputError(f"{self.where} {what}: vertex index must be an integer, "
                                 f"got {k!r}")
            if not 0 <= k < n:
                raise InputError(f"{self.where} {what}: vertex index {k} out of range (the "
                                 f"level has {n} vertices, 0..{n - 1})")
        return np.asarray(idx, dtype=int)

    def _edges(self, node, key: str, what: str) -> list:
        items = node.get(key) or []
        if not isinstance(items, list):
            raise InputError(f"{self.where}: '{key}' must be a list, got {type(items).__name__}")
        out = []
        for i, e in enumerate(items):
            if not isinstance(e, list) or len(e) < 2:
                raise InputError(f"{self.where} {what} {i}: must be [v1, v2, {{params}}], "
                                 f"got {e!r}")
            a, b = self._indices(e[:2], f"{what} {i}")
            out.append((int(a), int(b), e[2] if len(e) > 2 and isinstance(e[2], dict) else {}))
        return out

    def scale(self) -> float:
        """Metres per pixel: the mean over the measurements."""
        if not self.measurements:
            raise InputError(f"{self.where} has no measurement, so no scale (metres per pixel): "
                             f"add a measurement between two vertices with its distance")
        scales = []
        for i, (a, b, params) in enumerate(self.measurements):
            dist = _param(params, "distance")
            px = float(np.linalg.norm(self.px[a] - self.px[b]))
            if isinstance(dist, bool) or not isinstance(dist, (int, float)) \
                    or not math.isfinite(dist) or not 0 < dist <= 1e5:
                raise InputError(f"{self.where} measurement {i}: distance must be a number "
                                 f"in (0, 1e5] [m] (a measurement on one floor), got {dist!r}")
            if px <= 0:
                raise InputError(f"{self.where} measurement {i}: vertices {a} and {b} coincide "
                                 f"(zero pixel length)")
            scales.append(dist / px)
        s = float(np.mean(scales))
        if len(scales) > 1 and (max(scales) - min(scales)) > 0.05 * s:
            log.warning("%s: the measurements disagree by more than 5%% (%s m/px); using their "
                        "mean", self.where, ", ".join(f"{v:.5g}" for v in scales))
        return s


def load_rmf_building(path: str | Path, level: str = "", *,
                      wall_thickness_m: float = WALL_THICKNESS_M, door_width_m: float = 1.0,
                      min_room_area_m2: float = 4.0, name: str | None = None) -> FloorPlan:
    """One level of an open-rmf ``*.building.yaml`` file as a FloorPlan (module docstring).

    Parameters
    ----------
    path : str or Path
    level : str
        Level name (e.g. ``"L1"``); may be empty when the file has one level.
    wall_thickness_m : float
        Thickness of every wall [m], > 0.
    door_width_m : float
        Loose wall ends closer than this to another line close a room [m], > 0.
    min_room_area_m2 : float
        Smaller faces join a neighbour [m^2], >= 0.
    name : str, optional
        Plan name, default ``<building>-<level>``.

    Returns
    -------
    FloorPlan
        ``meta``: ``kind = "rmf_building"``, ``path``, ``level``, ``scale_m_per_px``,
        ``wall_thickness_m``, ``n_doors``, ``door_names``, ``n_floors``, ``n_lanes``,
        ``n_waypoints``, ``lanes`` (LaneGraph), ``n_free_components``,
        ``dropped_components`` (list of ``{"area_m2", "x_m", "y_m"}``), ``room_waypoints``
        (room name -> names of the waypoints inside).

    Raises
    ------
    InputError
        One line naming the file, the level and the element.
    """
    path = Path(path)
    for key, val, lo_open in (("wall_thickness_m", wall_thickness_m, True),
                              ("door_width_m", door_width_m, True),
                              ("min_room_area_m2", min_room_area_m2, False)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) \
                or val < 0 or (lo_open and val == 0):
            raise InputError(f"{_where(path)}: {key} must be a finite number "
                             f"{'> 0' if lo_open else '>= 0'}, got {val!r}")
    level, raw = _level(path, _read(path), level)
    where = raw.where
    scale = raw.scale()
    xy = raw.px * np.array([scale, -scale])
    floors = _floors(raw, xy)
    floor_union = shapely.union_all(floors)
    wall_segs = np.array([[xy[a], xy[b]] for a, b, _ in raw.walls]).reshape(-1, 2, 2)
    wall_segs = wall_segs[np.linalg.norm(wall_segs[:, 1] - wall_segs[:, 0], axis=1) > 1e-9]
    door_segs = np.array([[xy[a], xy[b]] for a, b, _ in raw.doors]).reshape(-1, 2, 2)
    door_segs = door_segs[np.linalg.norm(door_segs[:, 1] - door_segs[:, 0], axis=1) > 1e-9]
    used = np.zeros(len(door_segs), dtype=bool)
    walls = _cut_openings(wall_segs, [(d[None], f"door {k}") for k, d in enumerate(door_segs)],
                          used)
    free, parts, dropped = _free_space(floor_union, walls, wall_thickness_m, where)
    waypoints = [(n, i) for i, n in enumerate(raw.names) if n]
    rooms, room_wps = _rooms(level, floors, floor_union, wall_segs, door_segs, free, xy,
                             waypoints, door_width_m, min_room_area_m2)
    lanes = _lane_graph(raw, xy, where)
    building = path.name.split(".")[0]
    meta = {"kind": "rmf_building", "path": str(path), "level": level,
            "scale_m_per_px": scale, "wall_thickness_m": float(wall_thickness_m),
            "n_doors": len(raw.doors),
            "door_names": [str(_param(p, "name", "")) for _, _, p in raw.doors],
            "n_floors": len(floors), "n_lanes": len(raw.lanes),
            "n_waypoints": len(lanes.waypoints), "lanes": lanes,
            "n_free_components": len(parts), "dropped_components": dropped,
            "room_waypoints": room_wps}
    plan = FloorPlan(free=free, walls=walls, rooms=tuple(rooms),
                     name=name or f"{building}-{level}", meta=meta)
    log.info("%s: %.1f m^2 free, %d walls, %d doors, %d floors, %d rooms, %d lanes, %d "
             "waypoints", where, plan.free_area_m2, len(walls), len(raw.doors), len(floors),
             len(rooms), len(raw.lanes), len(lanes.waypoints))
    return plan


def _level(path: Path, data: dict, level: str) -> tuple[str, "_Level"]:
    """(name, raw arrays) of the level named ``level`` of a building file (the only one when
    ``level`` is empty)."""
    levels = data["levels"]
    names = [str(k) for k in levels]
    if not level:
        if len(names) != 1:
            raise InputError(f"{_where(path)} has {len(names)} levels ({', '.join(names)}); "
                             f"choose one with [floorplan] level")
        level = names[0]
    if level not in names:
        raise InputError(f"{_where(path)} has no level {level!r}; its levels: "
                         f"{', '.join(names)}")
    return level, _Level(path, level, levels[[k for k in levels if str(k) == level][0]])


def _floors(raw: "_Level", xy: np.ndarray) -> list:
    """The floor polygons of a level [m], each checked to be a valid polygon with area."""
    floors = []
    for i, idx in enumerate(raw.floors):
        poly = Polygon(xy[idx])
        if not poly.is_valid:
            raise InputError(f"{raw.where} floor {i}: not a valid polygon ({_explain(poly)}); a "
                             f"floor must be a simple polygon (no self-intersection, at least "
                             f"3 distinct vertices)")
        if not poly.area > 0:
            raise InputError(f"{raw.where} floor {i}: zero area")
        floors.append(poly)
    return floors


def _free_space(floor_union, walls: np.ndarray, wall_thickness_m: float, where: str):
    """(free space, its pieces largest first, the dropped pieces) of the floors minus the
    walls grown by half their thickness: the largest piece is the free space; the others
    (closed rooms, pillars) are dropped and logged (a warning from 10 m^2 or 1 % of the
    free area on)."""
    if len(walls):
        footprint = shapely.union_all(shapely.buffer(shapely.linestrings(walls),
                                                     wall_thickness_m / 2, cap_style="square",
                                                     join_style="mitre"))
        free_all = floor_union.difference(footprint)
    else:
        free_all = floor_union
    parts = sorted((g for g in shapely.get_parts(_polygonal(free_all)) if g.area > 0),
                   key=lambda g: -g.area)
    if not parts:
        raise InputError(f"{where}: the walls cover the whole floor; no free space is left")
    free = parts[0]
    dropped = []
    for g in parts[1:]:
        p = g.representative_point()
        dropped.append({"area_m2": round(float(g.area), 3), "x_m": round(p.x, 3),
                        "y_m": round(p.y, 3)})
    if dropped:
        area = float(sum(g.area for g in parts[1:]))
        total = area + float(free.area)
        log.log(dropped_log_level(area, total),
                "%s: %d free pieces cut off by walls are dropped (%.1f m^2, %.1f%% of the "
                "free area; closed rooms, pillars): %s", where, len(dropped), area,
                100 * area / total,
                ", ".join(f"{d['area_m2']:g} m^2 at ({d['x_m']:g}, {d['y_m']:g})"
                          for d in dropped[:8]) + (" ..." if len(dropped) > 8 else ""))
    return free, parts, dropped


def _explain(poly: Polygon) -> str:
    """shapely's reason, coordinates rounded to the millimetre."""
    text = explain_validity(poly)
    head, sep, rest = text.partition("[")
    if sep:
        try:
            x, y = (float(v) for v in rest.rstrip("]").split()[:2])
            return f"{head.strip()} at ({x:.3f}, {y:.3f}) m"
        except ValueError:
            pass
    return text


def _lane_graph(raw: _Level, xy: np.ndarray, where: str) -> LaneGraph:
    used = sorted({v for a, b, _ in raw.lanes for v in (a, b)})
    remap = {v: k for k, v in enumerate(used)}
    edges = np.array([[remap[a], remap[b]] for a, b, _ in raw.lanes], dtype=int).reshape(-1, 2)
    bidir = np.array([bool(_param(p, "bidirectional", True)) for _, _, p in raw.lanes],
                     dtype=bool)
    wps, seen = [], {}
    for v in used:
        nm = raw.names[v]
        if not nm:
            continue
        seen[nm] = seen.get(nm, 0) + 1
        if seen[nm] > 1:  # two waypoints with one name: the later ones get a suffix
            log.info("%s: waypoint name %r is used by more than one lane vertex; vertex "
                        "%d is called %r", where, nm, v, f"{nm}-{seen[nm]}")
            nm = f"{nm}-{seen[nm]}"
        wps.append((nm, remap[v]))
    wps = tuple(wps)
    return LaneGraph(xy=xy[used].reshape(-1, 2), edges=edges, bidirectional=bidir,
                     waypoints=wps, source=where)


def _gap_closers(wall_segs: np.ndarray, door_segs: np.ndarray, floor_lines: list,
                 max_gap_m: float) -> list:
    """Segments from each loose wall end to the nearest other line, when shorter than the gap.

    A wall end is loose when no other wall or door ends at the same point (within 1 mm).
    The closer from a point to its nearest line crosses no line, so it only closes a gap.
    """
    if not len(wall_segs):
        return []
    ends = wall_segs.reshape(-1, 2)
    others = np.concatenate([door_segs.reshape(-1, 2)]) if len(door_segs) else np.zeros((0, 2))
    every = np.concatenate([ends, others])
    d = np.linalg.norm(ends[:, None, :] - every[None, :, :], axis=2)
    d[np.arange(len(ends)), np.arange(len(ends))] = np.inf
    loose = np.flatnonzero(d.min(axis=1) > 1e-3)
    if not len(loose):
        return []
    lines = list(shapely.linestrings(wall_segs))
    if len(door_segs):
        lines += list(shapely.linestrings(door_segs))
    lines += floor_lines
    lines = np.array(lines, dtype=object)
    out = []
    for k in loose:
        p = shapely.points(ends[k])
        dist = shapely.distance(p, lines)
        dist[k // 2] = np.inf  # its own wall
        j = int(np.argmin(dist))
        if 1e-9 < dist[j] <= max_gap_m:
            q = shapely.get_coordinates(shapely.shortest_line(p, lines[j]))[1]
            out.append(LineString([ends[k], q]))
    return out


def _rooms(level: str, floors: list, floor_union, wall_segs: np.ndarray, door_segs: np.ndarray,
           free, xy: np.ndarray, waypoints: list, door_width_m: float,
           min_room_area_m2: float) -> tuple[list, dict]:
    """Rooms: faces of floors, walls, doors and gap closers (module docstring, step 4)."""
    floor_lines = [LineString(f.exterior.coords) for f in floors]
    lines = floor_lines + list(shapely.linestrings(wall_segs)) \
        + (list(shapely.linestrings(door_segs)) if len(door_segs) else []) \
        + _gap_closers(wall_segs, door_segs, floor_lines, door_width_m)
    noded = shapely.union_all(lines)
    faces = [f for f in shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
             if f.area > 1e-9]
    inside = shapely.contains_xy(floor_union, *np.array(
        [f.representative_point().coords[0] for f in faces]).T) if faces else []
    faces = [f for f, ok in zip(faces, inside) if ok]
    shapely.prepare(free)
    # faces whose free part is empty (pillars, dropped pieces) are no rooms
    faces = [f for f in faces if f.intersects(free) and f.intersection(free).area > 1e-6]
    faces = _merge_small(faces, min_room_area_m2)
    order = sorted(range(len(faces)), key=lambda i: (-round(faces[i].centroid.y, 3),
                                                     round(faces[i].centroid.x, 3)))
    faces = [faces[i] for i in order]
    wp_xy = np.array([xy[i] for _, i in waypoints]).reshape(-1, 2)
    rooms, room_wps, taken = [], {}, set()
    unnamed = 0
    for f in faces:
        inside = shapely.intersects_xy(f, wp_xy[:, 0], wp_xy[:, 1]) if len(wp_xy) \
            else np.zeros(0, dtype=bool)
        names = [waypoints[k][0] for k in np.flatnonzero(inside)]
        base = names[0] if names else ""
        if not base:
            unnamed += 1
            base = f"{level}-room-{unnamed:02d}"
        nm, k = base, 2
        while nm in taken:
            nm, k = f"{base}-{k}", k + 1
        taken.add(nm)
        poly = _polygonal(f.intersection(free))
        rooms.append(Room(nm, poly))
        room_wps[nm] = names
    return rooms, room_wps


def _merge_small(faces: list, min_area: float) -> list:
    """Faces smaller than ``min_area`` join the neighbour they share the longest edge with."""
    faces = list(faces)
    alone: set = set()  # small faces that touch no other face stay rooms of their own
    while len(faces) > 1:
        small = [i for i, f in enumerate(faces) if f.area < min_area and id(f) not in alone]
        if not small:
            break
        i = min(small, key=lambda k: faces[k].area)
        best, best_len = -1, 0.0
        for j, g in enumerate(faces):
            if j != i:
                shared = faces[i].boundary.intersection(g.boundary).length
                if shared > best_len + 1e-12:
                    best, best_len = j, shared
        if best < 0:
            alone.add(id(faces[i]))
            continue
        faces[best] = shapely.union_all([faces[i], faces[best]])
        del faces[i]
    return faces
