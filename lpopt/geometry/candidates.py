"""Candidate landmark locations: a lattice fine enough that every detection area holds one.

Rule (docs/model.md, "Candidates"): let rho* be the radius of the largest disc
inside the floor camera's detection area (SDA). A square lattice of spacing sqrt(2) rho* (its
largest empty disc has radius spacing / sqrt(2) = rho*) or a triangular ("hex") lattice of side
sqrt(3) rho* (largest empty disc = circumradius of a triangle = rho*) puts at least one lattice
point inside that disc, hence inside the SDA, for every pose; keeping the lattice points that
lie in the placeable area loses none of them when the SDA lies in the placeable area.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon, shape
from shapely.validation import explain_validity

from ..config import CameraConfig
from ..errors import InputError
from .csvrows import CsvRows
from .floorplan import FloorPlan

__all__ = ["sda_inscribed_radius", "sector_rings", "sda_polygon", "sda_polygons",
           "grid_spacing", "candidate_grid", "read_points_csv", "read_allowed_areas",
           "merge_points", "SAME_POSITION_M"]

#: Two candidates (or a marker and a candidate) closer than this are one position [m].
SAME_POSITION_M = 1e-3


def sda_inscribed_radius(near_m: float, far_m: float, half_angle_deg: float) -> tuple[float, float]:
    """Largest disc inside the detection area: radius rho* and centre distance from the apex.

    The SDA is the annular sector between the rays at +-beta from the camera axis and the
    arcs at distance ``near_m`` and ``far_m`` from the apex (a trapezoid with straight ends
    at those distances gives the same answer, because the disc centre lies on the axis). A disc centred at
    distance c on the axis has room ``min(c sin(beta), far - c, c - near)``; the function is
    concave and piecewise linear in c, so its maximum is at a breakpoint.

    Parameters
    ----------
    near_m, far_m : float
        Near and far distances r < R [m].
    half_angle_deg : float
        Half-aperture beta, in (0, 90) [deg].

    Returns
    -------
    (float, float)
        ``(rho_star_m, centre_m)``. For r = 0.3, R = 1.7, beta = 30 deg: (0.5667, 1.1333).
    """
    if not (0 <= near_m < far_m) or not (0 < half_angle_deg < 90):
        raise InputError(f"detection area needs 0 <= near_m < far_m and 0 < half_angle_deg < 90, "
                         f"got near_m={near_m!r}, far_m={far_m!r}, half_angle_deg={half_angle_deg!r}")
    s = math.sin(math.radians(half_angle_deg))
    r, R = float(near_m), float(far_m)
    cands = [R / (1 + s), (R + r) / 2]
    if s < 1:
        cands.append(r / (1 - s))
    best = max(((min(c * s, R - c, c - r), c) for c in cands if r <= c <= R))
    return best


def grid_spacing(camera: CameraConfig, grid: str = "square") -> float:
    """Lattice spacing [m]: sqrt(2) rho* (square) or sqrt(3) rho* (hex, triangle side)."""
    rho, _ = sda_inscribed_radius(camera.near_m, camera.far_m, camera.half_angle_deg)
    if grid == "square":
        return math.sqrt(2) * rho
    if grid == "hex":
        return math.sqrt(3) * rho
    raise InputError(f"grid must be 'square' or 'hex', got {grid!r}")


def sector_rings(poses, near_m: float, far_m: float, half_angle_rad: float,
                 mount_x_m: float = 0.0, *, n_arc: int = 32) -> np.ndarray:
    """Polygon rings of detection areas: annular sectors, one per pose.

    The detection area of a sensor (docs/model.md, "Floor camera") is the annular sector
    ``near_m <= d <= far_m``, ``|bearing| <= half_angle_rad`` around the apex, which lies
    ``mount_x_m`` ahead of the pose along its heading. Each arc is replaced by ``n_arc``
    chords, so the ring lies inside the exact sector (the far arc's chords cut at most
    ``far_m (1 - cos(half_angle / n_arc))``, 0.2 mm for the floor camera's defaults).

    Parameters
    ----------
    poses : array_like, shape (N, 3)
        ``(x, y, theta)`` of the reference point [m, m, rad].
    near_m, far_m : float
        Distances from the apex [m].
    half_angle_rad : float
        Half-aperture [rad].
    mount_x_m : float
        Forward offset of the apex [m].
    n_arc : int
        Chords per arc.

    Returns
    -------
    np.ndarray, shape (N, 2 (n_arc + 1), 2), or (N, n_arc + 2, 2) when ``near_m == 0``
        Counter-clockwise ring vertices (far arc, then near arc back) [m].
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    phi = np.linspace(-half_angle_rad, half_angle_rad, n_arc + 1)
    local = far_m * np.column_stack([np.cos(phi), np.sin(phi)])
    if near_m > 0:
        local = np.vstack([local, near_m * np.column_stack([np.cos(phi[::-1]),
                                                            np.sin(phi[::-1])])])
    else:
        local = np.vstack([local, [[0.0, 0.0]]])
    local[:, 0] += mount_x_m
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = poses[:, None, 0] + c[:, None] * local[None, :, 0] - s[:, None] * local[None, :, 1]
    y = poses[:, None, 1] + s[:, None] * local[None, :, 0] + c[:, None] * local[None, :, 1]
    return np.stack([x, y], axis=-1)


def sda_polygons(poses, camera: CameraConfig, *, n_arc: int = 32) -> np.ndarray:
    """Floor-camera detection areas of many poses as rings, shape (N, M, 2) [m].

    See :func:`sector_rings`; the same shape :mod:`lpopt.sensors.visibility` tests against.
    """
    return sector_rings(poses, camera.near_m, camera.far_m, math.radians(camera.half_angle_deg),
                        camera.mount_x_m, n_arc=n_arc)


def sda_polygon(pose, camera: CameraConfig, *, n_arc: int = 32) -> Polygon:
    """Floor-camera detection area of one pose ``(x, y, theta)`` as a shapely polygon [m]."""
    return Polygon(sda_polygons(np.asarray(pose, dtype=float)[None, :], camera,
                                n_arc=n_arc)[0])


def candidate_grid(plan: FloorPlan, camera: CameraConfig, *, grid: str = "square",
                   wall_margin_m: float = 0.2, keepouts=(), allowed=None) -> np.ndarray:
    """Candidate landmark locations: lattice points inside the placeable area.

    Parameters
    ----------
    plan : FloorPlan
    camera : CameraConfig
        Its detection area sets the spacing (module docstring).
    grid : {"square", "hex"}
        Square lattice of spacing sqrt(2) rho*, or triangular lattice of side sqrt(3) rho*
        (rows sqrt(3)/2 side apart, odd rows shifted by half a side).
    wall_margin_m : float
        No candidate closer than this to a wall [m].
    keepouts : iterable of shapely polygons, optional
        Extra areas without candidates (the plan's own keep-outs always apply).
    allowed : shapely (Multi)Polygon, optional
        Only lattice points inside it (and in the placeable area) are kept: user-drawn
        areas where markers may go (:func:`read_allowed_areas`). The lattice itself is
        anchored on the placeable area as without it.

    Returns
    -------
    np.ndarray, shape (C, 2)
        Row-major order (increasing y, then x) [m]; empty ``(0, 2)`` when nothing fits.

    Notes
    -----
    Anchoring is deterministic: the lattice is centred on the bounding box of the placeable
    area (the leftover of ``extent mod spacing`` is split evenly between both sides in x and
    in y), so a rectangle gets a symmetric grid. The 4 m x 70 m corridor with the default
    camera (r = 0.3, R = 1.7, beta = 30 deg, spacing 0.801 m) and 0.2 m wall margin gives
    87 x 5 = 435 candidates (the paper: 430).
    """
    spacing = grid_spacing(camera, grid)
    area = plan.placeable_area(wall_margin_m, keepouts)
    if area.is_empty:
        return np.zeros((0, 2))
    x0, y0, x1, y1 = area.bounds
    if grid == "square":
        dx, dy = spacing, spacing
    else:
        dx, dy = spacing, spacing * math.sqrt(3) / 2
    eps = 1e-9
    nx = int(math.floor((x1 - x0) / dx + eps)) + 1
    ny = int(math.floor((y1 - y0) / dy + eps)) + 1
    ox = x0 + ((x1 - x0) - (nx - 1) * dx) / 2
    oy = y0 + ((y1 - y0) - (ny - 1) * dy) / 2
    # hex rows alternate their shift; one extra column so shifted rows still span the box
    xs = ox + dx * np.arange(-1 if grid == "hex" else 0, nx)
    ys = oy + dy * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys)
    if grid == "hex":
        gx = gx + (np.arange(ny)[:, None] % 2) * dx / 2
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    shapely.prepare(area)
    inside = shapely.intersects_xy(area, pts[:, 0], pts[:, 1])
    if allowed is not None:
        shapely.prepare(allowed)
        inside &= shapely.intersects_xy(allowed, pts[:, 0], pts[:, 1])
    pts = pts[inside]
    order = np.lexsort((pts[:, 0], pts[:, 1]))
    return pts[order]


def read_points_csv(path, plan: FloorPlan, *, what: str = "candidate CSV",
                    allow_empty: bool = False) -> np.ndarray:
    """Positions from a CSV with columns ``x_m, y_m`` (others ignored), all in free space.

    Parameters
    ----------
    path : str or Path
    plan : FloorPlan
        Every point must lie in its free space (boundary included, 1 mm tolerance).
    what : str
        How the file is named in messages.
    allow_empty : bool
        Whether a file with a header and no rows is fine (installed markers: none yet); a
        candidate file without a row would leave nothing to place.

    Returns
    -------
    np.ndarray, shape (N, 2)
        In file order [m].

    Raises
    ------
    InputError
        Missing or unreadable file, missing column, a value that is not a finite number, a
        point outside the free space or two rows at one position (within
        :data:`SAME_POSITION_M`); the message names the file and the row (line number).
    """
    path = Path(path)
    where = f"{what} {str(path)!r}"
    rows = CsvRows(path, where, ("x_m", "y_m"), comment="#", skipinitialspace=True)
    pts, lines = [], []
    for line_no, row in rows:
        x, y = (row[rows.col[c]] for c in ("x_m", "y_m"))
        try:
            vals = [float(x), float(y)]
        except ValueError:
            vals = [math.nan]
        if not all(math.isfinite(v) for v in vals):
            raise InputError(f"{where} line {line_no}: x_m and y_m must be finite numbers, got "
                             f"{x.strip()!r}, {y.strip()!r}")
        pts.append(vals)
        lines.append(line_no)
    xy = np.asarray(pts, dtype=float)
    xy = xy.reshape(-1, 2)
    if not len(xy) and not allow_empty:
        raise InputError(f"{where} has a header but no rows; expected one row (x_m,y_m) per "
                         f"candidate position")
    if len(xy):
        region = plan.free.buffer(SAME_POSITION_M)
        shapely.prepare(region)
        out = ~shapely.intersects_xy(region, xy[:, 0], xy[:, 1])
        if out.any():
            r = int(np.argmax(out))
            raise InputError(f"{where} line {lines[r]}: ({xy[r, 0]:.3f}, {xy[r, 1]:.3f}) m is "
                             f"outside the free space of {plan.name!r}")
        key = np.round(xy / SAME_POSITION_M).astype(np.int64)
        _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        dup = np.flatnonzero(first[inv.ravel()] != np.arange(len(xy)))
        if dup.size:
            r = int(dup[0])
            raise InputError(f"{where} lines {lines[int(first[inv.ravel()[r]])]} and "
                             f"{lines[r]} are the same position ({xy[r, 0]:.3f}, "
                             f"{xy[r, 1]:.3f}) m; list each once")
    return xy


def read_allowed_areas(path) -> Polygon:
    """The union of the Polygon / MultiPolygon features of a GeoJSON file [m].

    Any ``properties`` are ignored; other geometry types are an error naming the feature.
    """
    path = Path(path)
    where = f"allowed-area GeoJSON {str(path)!r}"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{where} does not exist") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{where} is not readable JSON ({exc})") from None
    except RecursionError:
        raise InputError(f"{where} nests its arrays or objects too deeply to read") from None
    feats = data.get("features") if isinstance(data, dict) else None
    if not isinstance(feats, list):
        raise InputError(f"{where} must be a FeatureCollection with a features list")
    polys = []
    for i, feat in enumerate(feats):
        geom = (feat or {}).get("geometry") if isinstance(feat, dict) else None
        try:
            g = shape(geom)
        except Exception as exc:  # noqa: BLE001 - shapely raises several types on bad input
            raise InputError(f"{where} feature {i}: not a valid geometry ({exc})") from None
        if g.geom_type not in ("Polygon", "MultiPolygon"):
            raise InputError(f"{where} feature {i}: must be a Polygon or MultiPolygon, got "
                             f"{g.geom_type}")
        if not g.is_valid or g.area <= 0:
            raise InputError(f"{where} feature {i}: polygon is invalid or has no area "
                             f"({explain_validity(g)})")
        polys.append(g)
    if not polys:
        raise InputError(f"{where} has no polygon features")
    return shapely.union_all(polys)


def merge_points(base: np.ndarray, extra: np.ndarray,
                 tol_m: float = SAME_POSITION_M) -> tuple[np.ndarray, np.ndarray]:
    """``base`` followed by the points of ``extra`` that are not already in it.

    Returns
    -------
    points : np.ndarray, shape (C, 2)
        ``base`` unchanged, then the new points of ``extra`` in their order [m].
    index : np.ndarray of int64, shape (len(extra),)
        Row of ``points`` that each point of ``extra`` is (a ``base`` row within ``tol_m``
        where there is one, the nearest of them).
    """
    base = np.asarray(base, dtype=float).reshape(-1, 2)
    extra = np.asarray(extra, dtype=float).reshape(-1, 2)
    index = np.empty(len(extra), np.int64)
    new = []
    if len(base) and len(extra):
        tree = shapely.STRtree(shapely.points(base))
        near, dist = tree.query_nearest(shapely.points(extra), return_distance=True,
                                        all_matches=False)
        hit = np.full(len(extra), -1, np.int64)
        ok = dist <= tol_m
        hit[near[0][ok]] = near[1][ok]
    else:
        hit = np.full(len(extra), -1, np.int64)
    for i in range(len(extra)):
        if hit[i] >= 0:
            index[i] = hit[i]
        else:
            index[i] = len(base) + len(new)
            new.append(extra[i])
    pts = np.vstack([base, np.asarray(new).reshape(-1, 2)]) if new else base.copy()
    return pts, index
