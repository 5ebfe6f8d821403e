"""Floor plans: walkable free space, wall segments and named rooms.

A :class:`FloorPlan` is the geometric input of everything downstream: candidates are placed in
its free space, trajectories run through it, the floor camera's line of sight and the RGB-D
camera's wall measurements use its ``walls``. All coordinates are metres in one world frame.

Builders: :func:`corridor` (the paper's 4 m x 70 m corridor), :func:`load_geojson` (a
documented GeoJSON schema) and :func:`lpopt.geometry.rosmap.load_ros_map` (ROS
``map_server`` occupancy grids).

GeoJSON schema (coordinates in metres, any CRS member is ignored)::

    {"type": "FeatureCollection",
     "name": "my-building",                      # optional, default: the file stem
     "features": [
       {"type": "Feature", "properties": {"kind": "free"},
        "geometry": {"type": "Polygon", "coordinates": [outer_ring, hole_ring, ...]}},
       {"type": "Feature", "properties": {"kind": "room", "name": "office 1"},
        "geometry": {"type": "Polygon", ...}},
       {"type": "Feature", "properties": {"kind": "keepout"},
        "geometry": {"type": "Polygon", ...}}]}

``kind = "free"`` features (Polygon or MultiPolygon, holes are obstacles) are united into the
free space; at least one is required. ``kind = "room"`` features need a unique ``name`` and are
clipped to the free space; rooms do not have to cover all of it. ``kind = "keepout"`` polygons
are areas where no landmark may be placed. Every polygon must be valid (no self-intersection,
non-zero area): an invalid one is an :class:`~lpopt.errors.InputError` naming the feature and
shapely's reason.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Iterable

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, box, mapping, shape
from shapely.validation import explain_validity

from ..errors import InputError

__all__ = ["Room", "FloorPlan", "corridor", "load_geojson", "save_geojson", "boundary_segments"]


@dataclass(frozen=True)
class Room:
    """A named region of the free space.

    Attributes
    ----------
    name : str
        Unique name within its floor plan.
    polygon : shapely.Polygon or shapely.MultiPolygon
        Region [m]; a subset of the plan's free space.
    """

    name: str
    polygon: Polygon | MultiPolygon

    @property
    def area_m2(self) -> float:
        """Area of the room [m^2]."""
        return float(self.polygon.area)


def boundary_segments(geom: Polygon | MultiPolygon, *, min_length_m: float = 0.0,
                      collinear_tol_rad: float = 1e-6) -> np.ndarray:
    """Vectorise the boundary of a polygon (exterior and holes) into straight segments.

    Consecutive boundary edges that are collinear within ``collinear_tol_rad`` are merged into
    one segment, so every returned segment is one straight wall.

    Parameters
    ----------
    geom : shapely.Polygon or shapely.MultiPolygon
        Free space [m].
    min_length_m : float, optional
        Segments shorter than this are left out [m].
    collinear_tol_rad : float, optional
        Angle below which two consecutive edges count as one wall [rad].

    Returns
    -------
    np.ndarray, shape (W, 2, 2)
        ``[[x0, y0], [x1, y1]]`` per wall [m], in ring order.
    """
    polys = list(geom.geoms) if isinstance(geom, MultiPolygon) else [geom]
    out = []
    for poly in polys:
        if poly.is_empty:
            continue
        for ring in [poly.exterior, *poly.interiors]:
            pts = np.asarray(ring.coords, dtype=float)[:-1]
            if len(pts) < 3:
                continue
            out.extend(_merge_ring(pts, collinear_tol_rad))
    if not out:
        return np.zeros((0, 2, 2))
    segs = np.asarray(out, dtype=float).reshape(-1, 2, 2)
    length = np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)
    return segs[length >= max(min_length_m, 1e-12)]


def _merge_ring(pts: np.ndarray, tol: float) -> list:
    d = np.roll(pts, -1, axis=0) - pts
    keep = np.linalg.norm(d, axis=1) > 1e-12
    pts = pts[keep]
    if len(pts) < 3:
        return []
    d = np.roll(pts, -1, axis=0) - pts
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((ang - np.roll(ang, 1) + np.pi) % (2 * np.pi) - np.pi)
    corners = np.flatnonzero(turn > tol)  # vertex i starts a new wall
    if len(corners) == 0:
        return []
    n = len(pts)
    segs = []
    for a, b in zip(corners, np.roll(corners, -1)):
        segs.append([pts[a], pts[b % n]])
    return segs


def _check_polygon(geom, what: str):
    if geom.is_empty or not isinstance(geom, (Polygon, MultiPolygon)):
        raise InputError(f"{what} must be a non-empty Polygon or MultiPolygon, "
                         f"got {geom.geom_type if not geom.is_empty else 'an empty geometry'}")
    if not geom.is_valid:
        raise InputError(f"{what} must be a valid polygon (no self-intersection), "
                         f"got {explain_validity(geom)}")
    if not geom.area > 0:
        raise InputError(f"{what} must have a positive area, got {geom.area!r}")


@dataclass(frozen=True, eq=False)
class FloorPlan:
    """Walkable free space, wall segments and named rooms of one floor.

    Attributes
    ----------
    free : shapely.Polygon or shapely.MultiPolygon
        Walkable free space [m]; holes are obstacles.
    walls : np.ndarray, shape (W, 2, 2)
        Wall segments ``[[x0, y0], [x1, y1]]`` [m]: the boundary of ``free`` (holes included)
        vectorised into straight pieces, each a feature the RGB-D camera can measure and an
        obstacle for the floor camera's line of sight. Builders may leave out pieces shorter
        than a configurable length; ``free`` keeps them.
    rooms : tuple of Room
        Named regions; room ``i`` is the index returned by :meth:`room_of`.
    name : str
        Plan name (for titles and provenance).
    keepouts : tuple of shapely.Polygon
        Areas where no landmark may be placed [m] (GeoJSON ``keepout`` features).
    meta : dict
        Builder information (source file, cleaning statistics); not used in computations.

    Notes
    -----
    The constructor validates but does no work; the spatial indexes behind
    :meth:`contains`, :meth:`clearance` and :meth:`room_of` are built on first use.
    """

    free: Polygon | MultiPolygon
    walls: np.ndarray
    rooms: tuple = ()
    name: str = "floorplan"
    keepouts: tuple = ()
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_polygon(self.free, f"floor plan {self.name!r}: free space")
        walls = np.asarray(self.walls, dtype=float)
        if walls.size == 0:
            walls = walls.reshape(0, 2, 2)
        if walls.ndim != 3 or walls.shape[1:] != (2, 2):
            raise InputError(f"floor plan {self.name!r}: walls must have shape (W, 2, 2), "
                             f"got {walls.shape}")
        if not np.all(np.isfinite(walls)):
            raise InputError(f"floor plan {self.name!r}: walls must be finite")
        walls = walls.copy()
        walls.setflags(write=False)
        object.__setattr__(self, "walls", walls)
        rooms = tuple(self.rooms)
        names = [r.name for r in rooms]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InputError(f"floor plan {self.name!r}: room names must be unique, "
                             f"got duplicates {dup}")
        for r in rooms:
            if not isinstance(r, Room):
                raise InputError(f"floor plan {self.name!r}: rooms must be Room objects, got {r!r}")
        object.__setattr__(self, "rooms", rooms)
        object.__setattr__(self, "keepouts", tuple(self.keepouts))

    # -- derived geometry -------------------------------------------------------------------
    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the free space [m]."""
        return tuple(float(v) for v in self.free.bounds)

    @property
    def free_area_m2(self) -> float:
        """Area of the free space [m^2]."""
        return float(self.free.area)

    @property
    def n_rooms(self) -> int:
        """Number of rooms."""
        return len(self.rooms)

    @cached_property
    def _prepared_free(self):
        shapely.prepare(self.free)
        return self.free

    @cached_property
    def _boundary_tree(self):
        segs = boundary_segments(self.free)
        lines = shapely.linestrings(segs) if len(segs) else np.array([], dtype=object)
        return shapely.STRtree(lines)

    @cached_property
    def _room_geoms(self):
        geoms = [r.polygon for r in self.rooms]
        for g in geoms:
            shapely.prepare(g)
        return geoms

    def placeable_area(self, wall_margin_m: float, keepouts: Iterable = ()) -> Polygon | MultiPolygon:
        """Where landmarks may go: free space eroded by ``wall_margin_m``, minus keep-outs.

        Parameters
        ----------
        wall_margin_m : float
            Smallest distance from any wall [m], >= 0.
        keepouts : iterable of shapely polygons, optional
            Extra areas to remove (the plan's own ``keepouts`` are always removed).

        Returns
        -------
        shapely.Polygon or shapely.MultiPolygon
            Possibly empty.
        """
        if not (isinstance(wall_margin_m, (int, float)) and math.isfinite(wall_margin_m)
                and wall_margin_m >= 0):
            raise InputError(f"wall_margin_m must be a finite number >= 0, got {wall_margin_m!r}")
        area = self.free.buffer(-float(wall_margin_m), join_style="mitre") \
            if wall_margin_m > 0 else self.free
        ko = [*self.keepouts, *keepouts]
        for i, k in enumerate(ko):
            _check_polygon(k, f"keep-out polygon {i}")
        if ko:
            area = area.difference(shapely.union_all(ko))
        return area

    def contains(self, xy) -> np.ndarray:
        """Whether points lie in the free space (boundary counts as inside).

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Points [m].

        Returns
        -------
        np.ndarray of bool, shape (N,)
        """
        xy = _as_points(xy)
        return shapely.intersects_xy(self._prepared_free, xy[:, 0], xy[:, 1])

    def clearance(self, xy) -> np.ndarray:
        """Distance from each point to the nearest boundary of the free space [m].

        Points outside the free space also get their distance to the boundary; combine with
        :meth:`contains` when the side matters.

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Points [m].

        Returns
        -------
        np.ndarray, shape (N,)
        """
        xy = _as_points(xy)
        if len(xy) == 0:
            return np.zeros(0)
        pts = shapely.points(xy)
        idx, dist = self._boundary_tree.query_nearest(pts, return_distance=True, all_matches=False)
        out = np.full(len(xy), np.inf)
        out[idx[0]] = dist
        return out

    def room_of(self, xy) -> np.ndarray:
        """Index of the room containing each point, -1 where no room does.

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Points [m].

        Returns
        -------
        np.ndarray of int, shape (N,)
            Index into :attr:`rooms`; the first room wins where rooms overlap.
        """
        xy = _as_points(xy)
        out = np.full(len(xy), -1, dtype=int)
        for i in range(len(self.rooms) - 1, -1, -1):
            inside = shapely.intersects_xy(self._room_geoms[i], xy[:, 0], xy[:, 1])
            out[inside] = i
        return out

    def summary(self) -> dict:
        """Plain dict of headline figures (free area, rooms, walls, bounds)."""
        return {"name": self.name, "free_area_m2": round(self.free_area_m2, 3),
                "n_rooms": self.n_rooms, "n_walls": int(len(self.walls)),
                "bounds_m": [round(v, 3) for v in self.bounds]}


def _as_points(xy) -> np.ndarray:
    xy = np.asarray(xy, dtype=float)
    if xy.size == 0:
        return xy.reshape(0, 2)
    if xy.ndim == 1 and xy.shape == (2,):
        xy = xy[None, :]
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise InputError(f"points must have shape (N, 2), got {xy.shape}")
    return xy


def corridor(width_m: float = 4.0, length_m: float = 70.0, *, name: str | None = None) -> FloorPlan:
    """The paper's straight corridor: the rectangle [0, length_m] x [0, width_m].

    Parameters
    ----------
    width_m, length_m : float
        Corridor size [m], both > 0.
    name : str, optional
        Plan name, default ``"corridor-{width}x{length}"``.

    Returns
    -------
    FloorPlan
        Walls are the 4 sides. Rooms: two halves, ``"west"`` (x < length/2) and ``"east"``,
        so that every straight end-to-end path starts and ends in different rooms like the
        room-to-room trajectories of real buildings do (and room trajectories also work here).
    """
    for key, val in (("width_m", width_m), ("length_m", length_m)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) \
                or val <= 0:
            raise InputError(f"corridor {key} must be a finite number > 0, got {val!r}")
    w, L = float(width_m), float(length_m)
    free = box(0.0, 0.0, L, w)
    walls = np.array([[[0, 0], [L, 0]], [[L, 0], [L, w]], [[L, w], [0, w]], [[0, w], [0, 0]]],
                     dtype=float)
    rooms = (Room("west", box(0.0, 0.0, L / 2, w)), Room("east", box(L / 2, 0.0, L, w)))
    return FloorPlan(free=free, walls=walls, rooms=rooms,
                     name=name or f"corridor-{w:g}x{L:g}", meta={"kind": "corridor"})


def _read_json(path: Path):
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"GeoJSON file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"GeoJSON file {str(path)!r} cannot be read: {exc}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"GeoJSON file {str(path)!r} is not valid JSON: {exc}") from None


def load_geojson(path: str | Path, *, min_wall_length_m: float = 0.0) -> FloorPlan:
    """Load a floor plan from GeoJSON (schema in the module docstring).

    Parameters
    ----------
    path : str or Path
        GeoJSON FeatureCollection, coordinates in metres.
    min_wall_length_m : float, optional
        Boundary pieces shorter than this are left out of ``walls`` [m].

    Returns
    -------
    FloorPlan

    Raises
    ------
    InputError
        Missing file, bad JSON, unknown feature kind, invalid (e.g. self-intersecting) or
        empty polygon, missing or duplicate room name, room outside the free space.
    """
    path = Path(path)
    data = _read_json(path)
    where = f"GeoJSON file {str(path)!r}"
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise InputError(f"{where} must be a FeatureCollection, got "
                         f"{data.get('type') if isinstance(data, dict) else type(data).__name__!r}")
    feats = data.get("features")
    if not isinstance(feats, list):
        raise InputError(f"{where}: 'features' must be a list")
    free_parts, rooms, keepouts = [], [], []
    for i, feat in enumerate(feats):
        props = (feat or {}).get("properties") or {}
        kind = props.get("kind")
        label = f"{where} feature {i}" + (f" ({props['name']!r})" if "name" in props else "")
        if kind not in ("free", "room", "keepout"):
            raise InputError(f"{label}: properties.kind must be 'free', 'room' or 'keepout', "
                             f"got {kind!r}")
        try:
            geom = shape(feat["geometry"])
        except Exception as exc:  # shapely raises several types on malformed geometry
            raise InputError(f"{label}: malformed geometry: {exc}") from None
        _check_polygon(geom, label)
        if kind == "free":
            free_parts.append(geom)
        elif kind == "keepout":
            keepouts.append(geom)
        else:
            name = props.get("name")
            if not isinstance(name, str) or not name:
                raise InputError(f"{label}: a room needs a non-empty string properties.name, "
                                 f"got {name!r}")
            rooms.append((name, geom, label))
    if not free_parts:
        raise InputError(f"{where} must contain at least one feature with kind 'free'")
    free = shapely.union_all(free_parts)
    _check_polygon(free, f"{where}: union of free features")
    room_objs = []
    for name, geom, label in rooms:
        clipped = geom.intersection(free)
        if clipped.area <= 1e-9:
            raise InputError(f"{label}: room must overlap the free space, got overlap area "
                             f"{clipped.area:g} m^2")
        clipped = _polygonal(clipped)
        room_objs.append(Room(name, clipped))
    walls = boundary_segments(free, min_length_m=min_wall_length_m)
    return FloorPlan(free=free, walls=walls, rooms=tuple(room_objs),
                     name=str(data.get("name") or path.stem), keepouts=tuple(keepouts),
                     meta={"kind": "geojson", "path": str(path)})


def _polygonal(geom):
    """Keep only the polygonal parts of an intersection result."""
    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
    return shapely.union_all(parts)


def save_geojson(path: str | Path, plan: FloorPlan) -> None:
    """Write ``plan`` in the schema read by :func:`load_geojson` (atomic write)."""
    from .._io import atomic_open

    feats = [{"type": "Feature", "properties": {"kind": "free"}, "geometry": mapping(plan.free)}]
    feats += [{"type": "Feature", "properties": {"kind": "room", "name": r.name},
               "geometry": mapping(r.polygon)} for r in plan.rooms]
    feats += [{"type": "Feature", "properties": {"kind": "keepout"}, "geometry": mapping(k)}
              for k in plan.keepouts]
    with atomic_open(path, "w", encoding="utf-8") as fh:
        json.dump({"type": "FeatureCollection", "name": plan.name, "features": feats}, fh)

