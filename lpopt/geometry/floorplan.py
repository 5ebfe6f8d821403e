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
     "walls": "derived",                         # optional: "derived" (default) or "listed"
     "features": [
       {"type": "Feature", "properties": {"kind": "free"},
        "geometry": {"type": "Polygon", "coordinates": [outer_ring, hole_ring, ...]}},
       {"type": "Feature", "properties": {"kind": "room", "name": "office 1"},
        "geometry": {"type": "Polygon", ...}},
       {"type": "Feature", "properties": {"kind": "keepout"},
        "geometry": {"type": "Polygon", ...}},
       {"type": "Feature", "properties": {"kind": "wall"},
        "geometry": {"type": "LineString", "coordinates": [[x0, y0], [x1, y1], ...]}},
       {"type": "Feature", "properties": {"kind": "opening", "name": "door 3"},
        "geometry": {"type": "LineString", ...}}]}

``properties.kind`` gives every feature's role. ``kind = "free"`` features (Polygon or
MultiPolygon, holes are obstacles) are united into the free space; at least one is required.
``kind = "room"`` features need a unique ``name`` and are clipped to the free space; rooms do
not have to cover all of it. ``kind = "keepout"`` polygons are areas where no landmark may be
placed. Every polygon must be valid (no self-intersection, non-zero area): an invalid one is
an :class:`~lpopt.errors.InputError` naming the feature and shapely's reason.

Walls. With ``"walls": "derived"`` (the default) the plan's walls are, in this order:

1. the boundary of the united free space (holes included), vectorised into straight pieces
   (:func:`boundary_segments`), exactly as for files without wall features;
2. every edge that two free polygons share with the polygons on opposite sides (two rooms
   drawn side by side as separate ``free`` features): the union hides it, but it is a wall,
   except where an ``opening`` covers it; pieces shorter than ``min_wall_length_m`` are
   left out of 1. and 2.;
3. every ``kind = "wall"`` LineString, split into its straight pieces, except where an
   ``opening`` covers it and except pieces already listed by 1. or 2.

``kind = "opening"`` LineStrings (doors; optional ``name``) lie along a shared edge or a wall
feature (within :data:`OPENING_TOLERANCE_M`, parallel) and cut the covered interval out of it;
they never cut the boundary of the free space. Interior walls (2. and 3.) are real obstacles
everywhere: :meth:`FloorPlan.clearance` measures the distance to them as well and
:meth:`FloorPlan.placeable_area` keeps the wall margin from them. ``"walls": "listed"``
(what :func:`save_geojson` writes) makes the ``wall`` features the complete wall list, in
file order, so that a save/load round trip gives back exactly the same walls.

Wall and opening features must be LineStrings of positive length whose vertices lie within
:data:`WALL_TOLERANCE_M` of the free space; anything else is an InputError naming the file,
the feature index and the problem.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Iterable

import numpy as np
import shapely
from shapely.geometry import (
    MultiLineString,
    MultiPolygon,
    Polygon,
    box,
    mapping,
    shape,
)
from shapely.validation import explain_validity

from .._io import atomic_open
from ..errors import InputError

__all__ = ["Room", "FloorPlan", "corridor", "load_geojson", "save_geojson", "boundary_segments",
           "WALL_TOLERANCE_M", "OPENING_TOLERANCE_M"]

log = logging.getLogger(__name__)

#: Largest distance of a GeoJSON wall or opening vertex from the free space [m] (a wall drawn
#: on the outer face of a thick wall is fine; one far away is a mistake).
WALL_TOLERANCE_M = 0.5
#: Largest distance of an opening from the wall it cuts, and the angle tolerance in the same
#: units per metre of length [m].
OPENING_TOLERANCE_M = 0.05
_ON_WALL_M = 1e-7  # a wall piece this close to the free-space boundary lies on it
#: Free space a loader drops (pieces cut off from the main one) is a warning from this area
#: [m^2] or this fraction of the free area (kept plus dropped) on; less is information.
DROPPED_WARN_M2 = 10.0
DROPPED_WARN_FRACTION = 0.01


def dropped_log_level(dropped_m2: float, total_m2: float) -> int:
    """``logging.WARNING`` when dropping ``dropped_m2`` of ``total_m2`` free space is
    material (:data:`DROPPED_WARN_M2`, :data:`DROPPED_WARN_FRACTION`), else ``INFO``.

    Parameters
    ----------
    dropped_m2, total_m2 : float
        Dropped free area and all free area before dropping [m^2].
    """
    material = dropped_m2 >= DROPPED_WARN_M2 or dropped_m2 >= DROPPED_WARN_FRACTION * total_m2
    return logging.WARNING if material and dropped_m2 > 0 else logging.INFO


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
        than a configurable length; ``free`` keeps them. Walls may also run through the
        free space (:attr:`interior_walls`, e.g. GeoJSON wall features or the shared edge of
        two rooms); those count as boundary in :meth:`clearance` and
        :meth:`placeable_area`.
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
    def interior_walls(self) -> np.ndarray:
        """Walls that do not lie on the boundary of :attr:`free`, shape (I, 2, 2) [m].

        A wall counts as interior when a point at 1/4, 1/2 or 3/4 of its length is farther
        than 1e-7 m from the boundary of the free space. Empty for every plan whose walls
        are pieces of its boundary (corridor, ROS maps, GeoJSON files without wall
        features or shared edges).
        """
        if len(self.walls) == 0:
            return self.walls
        t = np.array([0.25, 0.5, 0.75])
        pts = self.walls[:, None, 0, :] + t[None, :, None] * (self.walls[:, None, 1, :]
                                                             - self.walls[:, None, 0, :])
        boundary = self.free.boundary
        shapely.prepare(boundary)
        d = shapely.distance(shapely.points(pts.reshape(-1, 2)), boundary).reshape(-1, 3)
        out = self.walls[d.max(axis=1) > _ON_WALL_M]
        out.setflags(write=False)
        return out

    @cached_property
    def _boundary_tree(self):
        segs = boundary_segments(self.free)
        if len(self.interior_walls):
            segs = np.concatenate([segs.reshape(-1, 2, 2), self.interior_walls])
        lines = shapely.linestrings(segs) if len(segs) else np.array([], dtype=object)
        return shapely.STRtree(lines)

    @cached_property
    def _room_geoms(self):
        geoms = [r.polygon for r in self.rooms]
        for g in geoms:
            shapely.prepare(g)
        return geoms

    @cached_property
    def _room_bounds(self) -> np.ndarray:
        return np.array([r.polygon.bounds for r in self.rooms], dtype=float).reshape(-1, 4)

    def placeable_area(self, wall_margin_m: float, keepouts: Iterable = ()) -> Polygon | MultiPolygon:
        """Where landmarks may go: free space eroded by ``wall_margin_m``, minus keep-outs.

        Interior walls (:attr:`interior_walls`) are kept ``wall_margin_m`` away from too.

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
        if wall_margin_m > 0 and len(self.interior_walls):
            area = area.difference(MultiLineString(list(self.interior_walls)).buffer(
                float(wall_margin_m)))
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
        """Distance from each point to the nearest boundary of the free space or interior wall [m].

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
        if len(xy) == 0:
            return out
        # only the points inside a room's bounding box are tested against it (points sorted
        # by x, a slice per room): a building of 750 rooms would test every point 750 times
        b = self._room_bounds
        if len(xy) * len(b) <= 1 << 20:  # few points (a path's ends): one box test for all
            inbox = ((xy[:, None, 0] >= b[None, :, 0]) & (xy[:, None, 0] <= b[None, :, 2])
                     & (xy[:, None, 1] >= b[None, :, 1]) & (xy[:, None, 1] <= b[None, :, 3]))
            for i in np.flatnonzero(inbox.any(axis=0))[::-1]:
                sel = np.flatnonzero(inbox[:, i])
                inside = shapely.intersects_xy(self._room_geoms[i], xy[sel, 0], xy[sel, 1])
                out[sel[inside]] = i
            return out
        order = np.argsort(xy[:, 0], kind="stable")
        xs = xy[order, 0]
        for i in range(len(self.rooms) - 1, -1, -1):
            x0, y0, x1, y1 = self._room_bounds[i]
            lo, hi = np.searchsorted(xs, x0, side="left"), np.searchsorted(xs, x1, side="right")
            sel = order[lo:hi]
            sel = sel[(xy[sel, 1] >= y0) & (xy[sel, 1] <= y1)]
            if len(sel):
                inside = shapely.intersects_xy(self._room_geoms[i], xy[sel, 0], xy[sel, 1])
                out[sel[inside]] = i
        return out
        # one spatial-index query instead of one point-in-polygon pass per room: a building
        # of 750 rooms would test every point 750 times
        pts, room = self._room_tree.query(shapely.points(xy), predicate="intersects")
        if len(pts):
            first = np.full(len(xy), len(self.rooms), dtype=int)
            np.minimum.at(first, pts, room)
            hit = first < len(self.rooms)
            out[hit] = first[hit]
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


def _geojson_features(feats: list, where: str) -> tuple[list, list, list, list]:
    """The features of a GeoJSON plan by kind: free polygons, rooms ``(name, polygon,
    label)``, keep-outs and walls or openings ``(kind, pieces, label)``, each checked."""
    free_parts, rooms, keepouts, lines = [], [], [], []
    for i, feat in enumerate(feats):
        if not isinstance(feat, dict):
            raise InputError(f"{where} feature {i}: must be a GeoJSON Feature object, got "
                             f"{type(feat).__name__} {str(feat)[:40]!r}")
        props = feat.get("properties") or {}
        if not isinstance(props, dict):
            raise InputError(f"{where} feature {i}: properties must be an object, got "
                             f"{type(props).__name__}")
        kind = props.get("kind")
        label = f"{where} feature {i}" + (f" ({props['name']!r})" if "name" in props else "")
        if kind not in _GEOJSON_KINDS:
            raise InputError(f"{label}: properties.kind must be one of "
                             f"{', '.join(repr(k) for k in _GEOJSON_KINDS)}, got {kind!r}")
        try:
            geom = shape(feat["geometry"])
        except Exception as exc:  # shapely raises several types on malformed geometry
            msg = " ".join(str(exc).split())
            raise InputError(f"{label}: malformed geometry: {msg}") from None
        if kind in ("wall", "opening"):
            lines.append((kind, _line_pieces(geom, f"{label}: {kind}"), label))
            continue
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
    return free_parts, rooms, keepouts, lines


def _geojson_walls(free, free_parts: list, lines: list, wall_mode: str,
                   min_wall_length_m: float, where: str) -> np.ndarray:
    """The walls of a GeoJSON plan: the ``wall`` features (``walls = "listed"``), or the
    boundary of the free space, the shared edges of its features and the ``wall`` features
    not on them (``"derived"``); openings cut from the shared edges and wall features."""
    openings = [(pieces, label) for kind, pieces, label in lines if kind == "opening"]
    used = np.zeros(len(openings), dtype=bool)
    listed = [pc for kind, pieces, _ in lines if kind == "wall" for pc in pieces]
    listed = _cut_openings(np.asarray(listed, dtype=float).reshape(-1, 2, 2), openings, used)
    if wall_mode == "listed":
        walls = listed
    else:
        walls = boundary_segments(free, min_length_m=min_wall_length_m)
        shared = _cut_openings(_shared_edges(free_parts, free), openings, used)
        shared = shared[np.linalg.norm(shared[:, 1] - shared[:, 0], axis=1)
                        >= max(min_wall_length_m, 1e-12)]
        known = np.concatenate([walls.reshape(-1, 2, 2), shared])
        listed = listed[~_covered(listed, known)]
        walls = np.concatenate([walls.reshape(-1, 2, 2), shared, listed])
        if len(shared) or len(listed):
            log.info("%s: %d boundary walls, %d shared-edge walls, %d wall features", where,
                     len(walls) - len(shared) - len(listed), len(shared), len(listed))
    for (_, label), ok in zip(openings, used):
        if not ok:
            log.warning("%s: the opening lies on no shared edge or wall feature (within %g m); "
                        "it cuts nothing", label, OPENING_TOLERANCE_M)
    return walls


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
    except RecursionError:
        raise InputError(f"GeoJSON file {str(path)!r} nests its arrays or objects too deeply "
                         f"to read (a GeoJSON file needs a few levels)") from None


def load_geojson(path: str | Path, *, min_wall_length_m: float = 0.0) -> FloorPlan:
    """Load a floor plan from GeoJSON (schema and wall rules in the module docstring).

    Parameters
    ----------
    path : str or Path
        GeoJSON FeatureCollection, coordinates in metres.
    min_wall_length_m : float, optional
        Boundary pieces and shared-edge pieces shorter than this are left out of ``walls``
        [m]; ``wall`` features are kept whatever their length.

    Returns
    -------
    FloorPlan

    Raises
    ------
    InputError
        Missing file, bad JSON, unknown feature kind, invalid (e.g. self-intersecting) or
        empty polygon, missing or duplicate room name, room outside the free space; a wall
        or opening that is not a LineString, has zero length or has a vertex farther than
        :data:`WALL_TOLERANCE_M` from the free space. The message names the file and the
        feature index.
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
    wall_mode = data.get("walls", "derived")
    if wall_mode not in ("derived", "listed"):
        raise InputError(f"{where}: top-level 'walls' must be 'derived' or 'listed', "
                         f"got {wall_mode!r}")
    free_parts, rooms, keepouts, lines = _geojson_features(feats, where)
    if not free_parts:
        raise InputError(f"{where} must contain at least one feature with kind 'free'")
    free = shapely.union_all(free_parts)
    _check_polygon(free, f"{where}: union of free features")
    for kind, pieces, label in lines:
        _check_near(pieces, free, f"{label}: {kind}")
    room_objs = []
    for name, geom, label in rooms:
        clipped = geom.intersection(free)
        if clipped.area <= 1e-9:
            raise InputError(f"{label}: room must overlap the free space, got overlap area "
                             f"{clipped.area:g} m^2")
        clipped = _polygonal(clipped)
        room_objs.append(Room(name, clipped))
    walls = _geojson_walls(free, free_parts, lines, wall_mode, min_wall_length_m, where)
    return FloorPlan(free=free, walls=walls, rooms=tuple(room_objs),
                     name=str(data.get("name") or path.stem), keepouts=tuple(keepouts),
                     meta={"kind": "geojson", "path": str(path)})


_GEOJSON_KINDS = ("free", "room", "keepout", "wall", "opening")


def _line_pieces(geom, what: str) -> np.ndarray:
    """Straight pieces of a wall/opening LineString, shape (P, 2, 2); errors name ``what``."""
    if geom.geom_type != "LineString":
        raise InputError(f"{what} must be a LineString, got {geom.geom_type}")
    pts = np.asarray(geom.coords, dtype=float)[:, :2]
    if len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise InputError(f"{what} must have at least two finite vertices, got {pts.tolist()}")
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    if not step.sum() > 0:
        raise InputError(f"{what} has zero length (all vertices at "
                         f"({pts[0, 0]:g}, {pts[0, 1]:g}))")
    pts = pts[np.concatenate([[True], step > 1e-12])]
    # merge consecutive collinear pieces: a straight polyline is one wall
    d = np.diff(pts, axis=0)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(ang) + np.pi) % (2 * np.pi) - np.pi)
    keep = np.concatenate([[0], np.flatnonzero(turn > 1e-9) + 1, [len(pts) - 1]])
    knots = pts[keep]
    return np.stack([knots[:-1], knots[1:]], axis=1)


def _check_near(pieces: np.ndarray, free, what: str) -> None:
    pts = pieces.reshape(-1, 2)
    dist = shapely.distance(shapely.points(pts), free)
    bad = np.flatnonzero(dist > WALL_TOLERANCE_M)
    if len(bad):
        k = int(bad[0])
        raise InputError(f"{what} vertex ({pts[k, 0]:g}, {pts[k, 1]:g}) is {dist[k]:.3g} m "
                         f"outside the free space (allowed: {WALL_TOLERANCE_M} m)")


def _shared_edges(parts, union) -> np.ndarray:
    """Edges two free polygons share with the polygons on opposite sides, shape (S, 2, 2)."""
    polys = [g for part in parts for g in getattr(part, "geoms", [part])]
    if len(polys) < 2:
        return np.zeros((0, 2, 2))
    tree = shapely.STRtree(polys)
    a_idx, b_idx = tree.query(polys, predicate="intersects")
    out = []
    for a, b in zip(a_idx, b_idx):
        if a >= b:
            continue
        common = shapely.intersection(polys[a].boundary, polys[b].boundary)
        lines = [g for g in shapely.get_parts(common) if g.geom_type == "LineString"]
        if not lines:
            continue
        merged = shapely.line_merge(MultiLineString(lines)) if len(lines) > 1 else lines[0]
        for line in shapely.get_parts(merged):
            out.extend(_line_pieces(line, "shared edge"))
    if not out:
        return np.zeros((0, 2, 2))
    segs = np.asarray(out, dtype=float)
    # keep an edge only when free space lies on both sides (not on the union's boundary)
    mid = segs.mean(axis=1)
    d = segs[:, 1] - segs[:, 0]
    n = np.column_stack([-d[:, 1], d[:, 0]]) / np.linalg.norm(d, axis=1)[:, None]
    eps = 1e-6
    shapely.prepare(union)
    both = (shapely.contains_xy(union, *(mid + eps * n).T)
            & shapely.contains_xy(union, *(mid - eps * n).T))
    return segs[both]


def _cut_openings(segs: np.ndarray, openings, used: np.ndarray) -> np.ndarray:
    """Cut the intervals covered by openings out of wall segments (parameter space, exact)."""
    if not openings or len(segs) == 0:
        return segs
    tol = OPENING_TOLERANCE_M
    out = []
    for p0, p1 in segs:
        d = p1 - p0
        length = float(np.hypot(*d))
        u = d / length
        nrm = np.array([-u[1], u[0]])
        gaps = []
        for j, (pieces, _) in enumerate(openings):
            for q0, q1 in pieces:
                off = np.array([(q0 - p0) @ nrm, (q1 - p0) @ nrm])
                if np.abs(off).max() > tol:
                    continue
                t = sorted([float((q0 - p0) @ u), float((q1 - p0) @ u)])
                lo, hi = max(t[0], 0.0), min(t[1], length)
                if hi - lo > 1e-9:
                    gaps.append((lo, hi))
                    used[j] = True
        if not gaps:
            out.append([p0, p1])
            continue
        pos = 0.0
        for lo, hi in sorted(gaps):
            if lo > pos + 1e-9:
                out.append([p0 + pos * u, p0 + lo * u])
            pos = max(pos, hi)
        if length > pos + 1e-9:
            out.append([p0 + pos * u, p1])
    return np.asarray(out, dtype=float).reshape(-1, 2, 2)


def _covered(segs: np.ndarray, known: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Which segments lie within ``tol`` of the already known walls."""
    if len(segs) == 0 or len(known) == 0:
        return np.zeros(len(segs), dtype=bool)
    zone = MultiLineString(list(known)).buffer(tol)
    shapely.prepare(zone)
    return shapely.covers(zone, shapely.linestrings(segs))


def _polygonal(geom):
    """Keep only the polygonal parts of an intersection result."""
    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
    return shapely.union_all(parts)


def save_geojson(path: str | Path, plan: FloorPlan) -> None:
    """Write ``plan`` in the schema read by :func:`load_geojson` (atomic write).

    Free space, rooms, keep-outs and every wall (one two-point ``wall`` LineString each, in
    :attr:`FloorPlan.walls` order) under ``"walls": "listed"``, so loading the file gives back
    the same free space, rooms, keep-outs and exactly the same walls.
    """

    feats = [{"type": "Feature", "properties": {"kind": "free"}, "geometry": mapping(plan.free)}]
    feats += [{"type": "Feature", "properties": {"kind": "room", "name": r.name},
               "geometry": mapping(r.polygon)} for r in plan.rooms]
    feats += [{"type": "Feature", "properties": {"kind": "keepout"}, "geometry": mapping(k)}
              for k in plan.keepouts]
    feats += [{"type": "Feature", "properties": {"kind": "wall"},
               "geometry": {"type": "LineString", "coordinates": w.tolist()}}
              for w in plan.walls]
    with atomic_open(path, "w", encoding="utf-8") as fh:
        json.dump({"type": "FeatureCollection", "name": plan.name, "walls": "listed",
                   "features": feats}, fh)
