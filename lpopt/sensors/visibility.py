"""What the sensors see: landmark candidates in the floor camera's detection area and walls
in the RGB-D camera's detection area, with occlusion by walls.

Both detection areas (SDAs) are annular sectors in the robot frame: apex at the sensor
(``mount_x_m`` ahead of the rear-axle midpoint on the robot axis, looking forward),
distances ``near_m <= d <= far_m``, bearing ``|phi| <= half_angle``. The seed draws a
trapezoid; the annular sector is the exact truncated cone (docs/model.md, "Floor camera"),
and :func:`sector_polygon` returns it polygonised (:func:`lpopt.geometry.candidates.sector_rings`,
the one definition the candidate grid and its guarantee test use too).

The batch functions are compiled with numba (single thread; parallelism belongs to the
caller's process pool) and use uniform grids over candidates and walls, so their cost is
proportional to the number of poses times what a pose can see, not to the map size.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse
import shapely

from .._lazy import njit
from ..config import CameraConfig, RgbdConfig
from ..errors import InputError
from ..geometry.candidates import sector_rings

__all__ = ["visibility_along", "sector_polygon", "visible_candidates", "visible_walls"]

_CHUNK = 1 << 16


# --------------------------------------------------------------------------- validation


def _poses(poses) -> np.ndarray:
    arr = np.asarray(poses, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise InputError(f"poses must have shape (K, 3) [x_m, y_m, theta_rad], got shape "
                         f"{arr.shape}")
    arr = np.ascontiguousarray(arr[:, :3])
    if not np.all(np.isfinite(arr)):
        raise InputError("poses must be finite, got non-finite values")
    return arr


def _points(candidates) -> np.ndarray:
    arr = np.asarray(candidates, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"candidates must have shape (C, 2) [x_m, y_m], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError("candidates must be finite, got non-finite values")
    return np.ascontiguousarray(arr)


def _segments(walls) -> np.ndarray:
    arr = np.asarray(walls, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, 2, 2))
    if arr.ndim != 3 or arr.shape[1:] != (2, 2):
        raise InputError(f"walls must have shape (W, 2, 2) (segment endpoints in metres), got "
                         f"shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError("walls must be finite, got non-finite values")
    return np.ascontiguousarray(arr)


def _cone(near_m, far_m, half_angle_rad, name):
    if not (math.isfinite(near_m) and math.isfinite(far_m) and 0 <= near_m < far_m):
        raise InputError(f"{name}: need 0 <= near_m < far_m, got near_m={near_m!r}, "
                         f"far_m={far_m!r}")
    if not (math.isfinite(half_angle_rad) and 0 < half_angle_rad < math.pi / 2):
        raise InputError(f"{name}: half-angle must be in (0, 90) deg, got "
                         f"{math.degrees(half_angle_rad)!r} deg")


# --------------------------------------------------------------------------- SDA polygon


def sector_polygon(pose, near_m: float, far_m: float, half_angle_rad: float,
                mount_x_m: float = 0.0, *, n_arc: int = 32) -> shapely.Polygon:
    """Detection area of a sensor at ``pose`` as a shapely polygon (world frame, metres).

    The annular sector ``near_m <= d <= far_m``, ``|bearing| <= half_angle_rad`` around the
    apex ``pose_xy + mount_x_m (cos theta, sin theta)``; each arc is replaced by ``n_arc``
    chords, so the polygon lies inside the exact sector (the far arc's chords cut at most
    ``far_m (1 - cos(half_angle / n_arc))``, 0.2 mm with the defaults).

    Parameters
    ----------
    pose : array_like, shape (3,)
        ``[x_m, y_m, theta_rad]`` of the reference point.
    near_m, far_m : float
        Distances from the apex [m], ``0 <= near_m < far_m``.
    half_angle_rad : float
        Half-aperture [rad], in ``(0, pi/2)``.
    mount_x_m : float
        Forward offset of the apex from the reference point [m].

    Returns
    -------
    shapely.Polygon
    """
    p = np.asarray(pose, dtype=np.float64).reshape(-1)
    if p.shape[0] < 3 or not np.all(np.isfinite(p[:3])):
        raise InputError(f"pose must be finite [x_m, y_m, theta_rad], got {pose!r}")
    _cone(near_m, far_m, half_angle_rad, "sector_polygon")
    return shapely.Polygon(sector_rings(p[None, :3], near_m, far_m, half_angle_rad, mount_x_m,
                                        n_arc=n_arc)[0])


# --------------------------------------------------------------------------- grids


class _Grid:
    """CSR bucket grid: ``items[ptr[c]:ptr[c+1]]`` are the items registered in cell ``c``."""

    def __init__(self, x0, y0, cell, nx, ny, ptr, items):
        self.x0, self.y0, self.cell, self.nx, self.ny = x0, y0, cell, nx, ny
        self.ptr, self.items = ptr, items

    def packed(self) -> tuple:
        """``(ptr, items, x0, y0, cell, nx, ny)``: the form the compiled kernels take."""
        return (self.ptr, self.items, float(self.x0), float(self.y0), float(self.cell),
                int(self.nx), int(self.ny))


def _grid_extent(lo, hi, cell):
    cell = max(cell, float(np.max(hi - lo)) / 2048.0, 1e-6)  # keep the grid under ~4M cells
    n = np.maximum(1, np.ceil((hi - lo) / cell).astype(np.int64) + 1)
    return cell, int(n[0]), int(n[1])


def _point_grid(points: np.ndarray, cell: float) -> _Grid:
    if len(points) == 0:
        return _Grid(0.0, 0.0, 1.0, 1, 1, np.zeros(2, np.int64), np.zeros(0, np.int64))
    lo, hi = points.min(0), points.max(0)
    cell, nx, ny = _grid_extent(lo, hi, cell)
    ix = np.minimum(((points[:, 0] - lo[0]) / cell).astype(np.int64), nx - 1)
    iy = np.minimum(((points[:, 1] - lo[1]) / cell).astype(np.int64), ny - 1)
    cid = iy * nx + ix
    order = np.argsort(cid, kind="stable").astype(np.int64)
    ptr = np.zeros(nx * ny + 1, np.int64)
    np.add.at(ptr, cid + 1, 1)
    return _Grid(float(lo[0]), float(lo[1]), cell, nx, ny, np.cumsum(ptr), order)


@njit(cache=True)
def _seg_cells(walls, x0, y0, cell, nx, ny, out_w, out_c, count_only):
    """Register each wall in every cell whose disc of radius cell/sqrt2 it touches."""
    n = 0
    half_diag = cell * 0.7072
    for w in range(walls.shape[0]):
        ax, ay, bx, by = walls[w, 0, 0], walls[w, 0, 1], walls[w, 1, 0], walls[w, 1, 1]
        i0 = max(0, int((min(ax, bx) - x0) / cell) - 1)
        i1 = min(nx - 1, int((max(ax, bx) - x0) / cell) + 1)
        j0 = max(0, int((min(ay, by) - y0) / cell) - 1)
        j1 = min(ny - 1, int((max(ay, by) - y0) / cell) + 1)
        dx, dy = bx - ax, by - ay
        L2 = dx * dx + dy * dy
        for j in range(j0, j1 + 1):
            cy = y0 + (j + 0.5) * cell
            for i in range(i0, i1 + 1):
                cx = x0 + (i + 0.5) * cell
                t = 0.0
                if L2 > 0:
                    t = ((cx - ax) * dx + (cy - ay) * dy) / L2
                    t = min(1.0, max(0.0, t))
                ex, ey = ax + t * dx - cx, ay + t * dy - cy
                if ex * ex + ey * ey <= half_diag * half_diag:
                    if not count_only:
                        out_w[n] = w
                        out_c[n] = j * nx + i
                    n += 1
    return n


def _wall_grid(walls: np.ndarray, cell: float) -> _Grid:
    if len(walls) == 0:
        return _Grid(0.0, 0.0, 1.0, 1, 1, np.zeros(2, np.int64), np.zeros(0, np.int64))
    pts = walls.reshape(-1, 2)
    lo, hi = pts.min(0), pts.max(0)
    cell, nx, ny = _grid_extent(lo, hi, cell)
    x0, y0 = float(lo[0]), float(lo[1])
    dummy = np.zeros(0, np.int64)
    n = _seg_cells(walls, x0, y0, cell, nx, ny, dummy, dummy, True)
    out_w, out_c = np.empty(n, np.int64), np.empty(n, np.int64)
    _seg_cells(walls, x0, y0, cell, nx, ny, out_w, out_c, False)
    order = np.argsort(out_c, kind="stable")
    ptr = np.zeros(nx * ny + 1, np.int64)
    np.add.at(ptr, out_c + 1, 1)
    return _Grid(x0, y0, cell, nx, ny, np.cumsum(ptr), out_w[order])


@njit(cache=True, inline="always")
def _sector_bbox(ax, ay, th, far, beta):
    """Bounding box of the sector of radius ``far`` around bearing ``th`` (with its apex)."""
    xmin, xmax, ymin, ymax = ax, ax, ay, ay
    for k in range(2):
        phi = th - beta if k == 0 else th + beta
        px, py = ax + far * math.cos(phi), ay + far * math.sin(phi)
        xmin, xmax = min(xmin, px), max(xmax, px)
        ymin, ymax = min(ymin, py), max(ymax, py)
    # axis directions inside the bearing range put an arc extreme on the box
    for q in range(-4, 5):
        ang = q * math.pi / 2
        d = ang - th
        d = d - 2 * math.pi * math.floor((d + math.pi) / (2 * math.pi))
        if abs(d) <= beta:
            px, py = ax + far * math.cos(ang), ay + far * math.sin(ang)
            xmin, xmax = min(xmin, px), max(xmax, px)
            ymin, ymax = min(ymin, py), max(ymax, py)
    return xmin, xmax, ymin, ymax


@njit(cache=True, inline="always")
def _cell_range(lo, hi, o, cell, n):
    i0 = int(math.floor((lo - o) / cell))
    i1 = int(math.floor((hi - o) / cell))
    return max(0, i0), min(n - 1, i1)


@njit(cache=True, inline="always")
def _seg_point_dist2(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    L2 = dx * dx + dy * dy
    t = 0.0
    if L2 > 0:
        t = ((px - ax) * dx + (py - ay) * dy) / L2
        t = min(1.0, max(0.0, t))
    ex, ey = ax + t * dx - px, ay + t * dy - py
    return ex * ex + ey * ey


@njit(cache=True, inline="always")
def _crosses(px, py, qx, qy, ax, ay, bx, by):
    """Segments p-q and a-b cross (half-open orientation convention, see visible_candidates)."""
    o1 = (qx - px) * (ay - py) - (qy - py) * (ax - px)
    o2 = (qx - px) * (by - py) - (qy - py) * (bx - px)
    if (o1 > 0) == (o2 > 0):
        return False
    o3 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    o4 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
    return (o3 > 0) != (o4 > 0)


@njit(cache=True)
def _gather_items(grid, xmin, xmax, ymin, ymax, k, stamp, local):
    """Distinct items of the grid cells overlapping a box, in cell order, into ``local``.

    ``stamp[item] == k`` marks an item already taken for pose ``k``. Returns the count.
    """
    ptr, items, x0, y0, cell, nx, ny = grid
    nloc = 0
    if xmax < x0 or ymax < y0:
        return 0
    i0, i1 = _cell_range(xmin, xmax, x0, cell, nx)
    j0, j1 = _cell_range(ymin, ymax, y0, cell, ny)
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            cidx = j * nx + i
            for t in range(ptr[cidx], ptr[cidx + 1]):
                w = items[t]
                if stamp[w] == k:
                    continue
                stamp[w] = k
                local[nloc] = w
                nloc += 1
    return nloc


# --------------------------------------------------------------------------- candidates


@njit(cache=True)
def _visible_candidates_chunk(poses, k0, k1, cand, cgrid, walls, wgrid, near, far, beta, mount,
                              counts, out, stamp, local):
    n = 0
    tb = math.tan(beta)
    near2, far2 = near * near, far * far
    cap = out.shape[0]
    cptr, citems, cx0, cy0, ccell, cnx, cny = cgrid
    for k in range(k0, k1):
        x, y, th = poses[k, 0], poses[k, 1], poses[k, 2]
        c, s = math.cos(th), math.sin(th)
        ax, ay = x + mount * c, y + mount * s
        xmin, xmax, ymin, ymax = _sector_bbox(ax, ay, th, far, beta)
        # walls that can block a ray inside this SDA, gathered once per pose
        ngot = _gather_items(wgrid, xmin, xmax, ymin, ymax, k, stamp, local)
        nloc = 0
        for m in range(ngot):
            w = local[m]
            if _seg_point_dist2(ax, ay, walls[w, 0, 0], walls[w, 0, 1],
                                walls[w, 1, 0], walls[w, 1, 1]) <= far2:
                local[nloc] = w
                nloc += 1
        cnt = 0
        i0, i1 = _cell_range(xmin, xmax, cx0, ccell, cnx)
        j0, j1 = _cell_range(ymin, ymax, cy0, ccell, cny)
        if xmax >= cx0 and ymax >= cy0:
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    cidx = j * cnx + i
                    for t in range(cptr[cidx], cptr[cidx + 1]):
                        q = citems[t]
                        dx, dy = cand[q, 0] - ax, cand[q, 1] - ay
                        d2 = dx * dx + dy * dy
                        if d2 < near2 or d2 > far2:
                            continue
                        u = c * dx + s * dy
                        v = -s * dx + c * dy
                        if u <= 0 or abs(v) > u * tb:
                            continue
                        blocked = False
                        for m in range(nloc):
                            w = local[m]
                            if _crosses(ax, ay, cand[q, 0], cand[q, 1], walls[w, 0, 0],
                                        walls[w, 0, 1], walls[w, 1, 0], walls[w, 1, 1]):
                                blocked = True
                                break
                        if blocked:
                            continue
                        if n < cap:
                            out[n] = q
                        n += 1
                        cnt += 1
        counts[k - k0] = cnt
    return n


def visible_candidates(poses, candidates, walls, camera: CameraConfig) -> scipy.sparse.csr_matrix:
    """Which candidate landmark locations the floor camera sees from each pose.

    A candidate is seen when it lies in the camera SDA (``camera.near_m <= d <= far_m``,
    bearing within ``half_angle_deg``, apex ``camera.mount_x_m`` ahead of the pose) and the
    segment apex -> candidate crosses no wall. Crossing uses strict orientation signs with a
    half-open convention (a ray exactly through a wall endpoint or along a wall's line is
    decided consistently but arbitrarily; such cases have measure zero).

    Parameters
    ----------
    poses : array_like, shape (K, 3) (extra columns ignored)
        ``[x_m, y_m, theta_rad]`` of the reference point; a nominal state array (K, 5) works.
    candidates : array_like, shape (C, 2)
        Candidate positions [m].
    walls : array_like, shape (W, 2, 2)
        Wall segments [m].
    camera : CameraConfig

    Returns
    -------
    scipy.sparse.csr_matrix, shape (K, C), dtype bool
        Row ``k`` holds the candidates seen from pose ``k`` (column indices sorted).

    Notes
    -----
    Candidates and walls are bucketed in uniform grids; per pose the walls near the SDA are
    gathered once and every candidate in the sector is tested against them. Cost is about
    ``K * (candidates in the SDA's box + walls near the SDA * candidates in the sector)``.
    """
    P = _poses(poses)
    C = _points(candidates)
    W = _segments(walls)
    beta = math.radians(camera.half_angle_deg)
    _cone(camera.near_m, camera.far_m, beta, "camera")
    K = len(P)
    if K == 0 or len(C) == 0:
        return scipy.sparse.csr_matrix((K, len(C)), dtype=bool)
    cell = max(camera.far_m / 2, 0.25)
    cg, wg = _point_grid(C, cell), _wall_grid(W, cell)
    stamp = np.full(max(len(W), 1), -1, np.int64)
    local = np.empty(max(len(W), 1), np.int64)
    counts = np.empty(K, np.int64)
    parts = []
    cap = 1 << 16
    for k0 in range(0, K, _CHUNK):
        k1 = min(K, k0 + _CHUNK)
        while True:
            out = np.empty(cap, np.int64)
            n = _visible_candidates_chunk(
                P, k0, k1, C, cg.packed(), W, wg.packed(),
                float(camera.near_m), float(camera.far_m), beta, float(camera.mount_x_m),
                counts[k0:k1], out, stamp, local)
            if n <= cap:
                break
            cap = int(n * 1.25) + 16
        parts.append(out[:n].copy())
    indptr = np.zeros(K + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices = np.concatenate(parts) if parts else np.zeros(0, np.int64)
    mat = scipy.sparse.csr_matrix((np.ones(len(indices), bool), indices, indptr),
                                  shape=(K, len(C)))
    mat.sort_indices()
    return mat


# --------------------------------------------------------------------------- walls


@njit(cache=True, inline="always")
def _clip_halfplane(t0, t1, h0, h1):
    """Clip parameter interval [t0, t1] of a segment to {h >= 0}, h linear from h0 to h1."""
    if h0 < 0 and h1 < 0:
        return 1.0, 0.0
    if h0 >= 0 and h1 >= 0:
        return t0, t1
    tc = h0 / (h0 - h1)
    if h0 < 0:
        return max(t0, tc), t1
    return t0, min(t1, tc)


@njit(cache=True, inline="always")
def _add_wall(walls, w, ax, ay, c, s, near, far, beta, delta, cos_r, sin_r, depth, owner,
              nloc, wrho, wphin, wpsia, wpsib, wpsin):
    # Wall w seen from apex (ax, ay) with heading (c, s): when a part of it lies in the
    # wedge within far, record it as local wall nloc (its line's distance rho and normal
    # bearing, its in-range bearings relative to the normal, the too-near half-width) and
    # claim the bins whose centre ray meets it nearest (z-buffer); returns 1, else 0.
    sb, cb = math.sin(beta), math.cos(beta)
    n_rays = depth.shape[0]
    # endpoints in the sensor frame (u forward, v left)
    dxa, dya = walls[w, 0, 0] - ax, walls[w, 0, 1] - ay
    dxb, dyb = walls[w, 1, 0] - ax, walls[w, 1, 1] - ay
    ua, va = c * dxa + s * dya, -s * dxa + c * dya
    ub, vb = c * dxb + s * dyb, -s * dxb + c * dyb
    if _seg_point_dist2(0.0, 0.0, ua, va, ub, vb) > far * far:
        return 0
    # clip to the wedge |bearing| <= beta
    t0, t1 = 0.0, 1.0
    t0, t1 = _clip_halfplane(t0, t1, sb * ua - cb * va, sb * ub - cb * vb)
    if t0 > t1:
        return 0
    t0, t1 = _clip_halfplane(t0, t1, sb * ua + cb * va, sb * ub + cb * vb)
    if t0 > t1:
        return 0
    du, dv = ub - ua, vb - va
    L = math.sqrt(du * du + dv * dv)
    if L <= 0:
        return 0
    nu, nv = -dv / L, du / L
    rho = nu * ua + nv * va
    if rho < 0:
        nu, nv, rho = -nu, -nv, -rho
    if rho < 1e-9:  # seen edge-on from its own line
        return 0
    phin = math.atan2(nv, nu)
    p0 = math.atan2(va + t0 * dv, ua + t0 * du)
    p1 = math.atan2(va + t1 * dv, ua + t1 * du)
    pa, pb = min(p0, p1), max(p0, p1)
    # in-range part along the wall, as bearings relative to the normal
    psif = math.acos(min(1.0, rho / far)) if rho < far else 0.0
    psin = math.acos(rho / near) if rho < near else 0.0
    wrho[nloc] = rho
    wphin[nloc] = phin
    wpsia[nloc] = max(pa - phin, -psif)
    wpsib[nloc] = min(pb - phin, psif)
    wpsin[nloc] = psin
    jb0 = max(0, int(math.ceil((pa + beta) / delta - 0.5)))
    jb1 = min(n_rays - 1, int(math.floor((pb + beta) / delta - 0.5)))
    for j in range(jb0, jb1 + 1):
        den = nu * cos_r[j] + nv * sin_r[j]
        if den <= 0:
            continue
        dist = rho / den
        if dist < depth[j]:
            depth[j] = dist
            owner[j] = nloc
    return 1


@njit(cache=True, inline="always")
def _owned_lengths(owner, beta, delta, wrho, wphin, wpsia, wpsib, wpsin, acc, nloc):
    # acc[m]: the length of local wall m in the bins it owns, minus its too-near part. A
    # run of consecutive bins with one owner is one bearing interval of that wall, and
    # length along a wall is additive in bearing (s = rho tan psi): one pass per run
    n_rays = owner.shape[0]
    for m in range(nloc):
        acc[m] = 0.0
    j = 0
    while j < n_rays:
        m = owner[j]
        j_end = j
        while j_end + 1 < n_rays and owner[j_end + 1] == m:
            j_end += 1
        if m >= 0:
            lo = -beta + j * delta - wphin[m]
            hi = -beta + (j_end + 1) * delta - wphin[m]
            lo, hi = max(lo, wpsia[m]), min(hi, wpsib[m])
            if lo < hi:
                pn = wpsin[m]
                rho = wrho[m]
                # length of [lo, hi] minus the too-near bearings (-pn, pn)
                if hi <= -pn or lo >= pn:
                    acc[m] += rho * (math.tan(hi) - math.tan(lo))
                else:
                    if lo < -pn:
                        acc[m] += rho * (math.tan(-pn) - math.tan(lo))
                    if hi > pn:
                        acc[m] += rho * (math.tan(hi) - math.tan(pn))
        j = j_end + 1


@njit(cache=True)
def _visible_walls_chunk(poses, k0, k1, walls, wgrid, near, far, beta, mount, n_rays, min_len,
                         counts, out_w, out_l, stamp, gathered, local, scratch):
    n = 0
    cap = out_w.shape[0]
    wrho, wphin, wpsia, wpsib, wpsin, acc = scratch
    delta = 2 * beta / n_rays
    cos_r = np.empty(n_rays)
    sin_r = np.empty(n_rays)
    for j in range(n_rays):
        phi = -beta + (j + 0.5) * delta
        cos_r[j], sin_r[j] = math.cos(phi), math.sin(phi)
    depth = np.empty(n_rays)
    owner = np.empty(n_rays, np.int64)
    for k in range(k0, k1):
        x, y, th = poses[k, 0], poses[k, 1], poses[k, 2]
        c, s = math.cos(th), math.sin(th)
        ax, ay = x + mount * c, y + mount * s
        xmin, xmax, ymin, ymax = _sector_bbox(ax, ay, th, far, beta)
        for j in range(n_rays):
            depth[j] = np.inf
            owner[j] = -1
        nloc = 0
        ngot = _gather_items(wgrid, xmin, xmax, ymin, ymax, k, stamp, gathered)
        for g in range(ngot):
            w = gathered[g]
            if _add_wall(walls, w, ax, ay, c, s, near, far, beta, delta, cos_r, sin_r, depth,
                         owner, nloc, wrho, wphin, wpsia, wpsib, wpsin):
                local[nloc] = w
                nloc += 1
        _owned_lengths(owner, beta, delta, wrho, wphin, wpsia, wpsib, wpsin, acc, nloc)
        cnt = 0
        for m in range(nloc):
            if acc[m] >= min_len and acc[m] > 0:
                if n < cap:
                    out_w[n] = local[m]
                    out_l[n] = acc[m]
                n += 1
                cnt += 1
        counts[k - k0] = cnt
    return n


def visible_walls(poses, walls, rgbd: RgbdConfig, *, n_rays: int = 720
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walls the RGB-D camera measures from each pose, with occlusion by nearer walls.

    A wall yields a measurement when the length of it that is visible inside the RGB-D SDA
    (``rgbd.near_m <= d <= far_m``, bearing within ``half_angle_deg``, apex
    ``rgbd.mount_x_m`` ahead of the pose) is at least ``rgbd.min_wall_length_m``. Walls
    nearer than ``near_m`` cannot be measured but still occlude.

    Parameters
    ----------
    poses : array_like, shape (K, 3) (extra columns ignored)
        ``[x_m, y_m, theta_rad]`` of the reference point.
    walls : array_like, shape (W, 2, 2)
        Wall segments [m]; zero-length segments are never seen.
    rgbd : RgbdConfig
    n_rays : int, keyword-only
        Angular bins across the field of view used to resolve occlusion.

    Returns
    -------
    ptr : numpy.ndarray, shape (K + 1,), int64
        Pose ``k`` sees walls ``wall_index[ptr[k]:ptr[k+1]]`` (in order of first discovery).
    wall_index : numpy.ndarray, shape (M,), int64
    visible_length_m : numpy.ndarray, shape (M,), float64
        Visible length of each of those walls [m].

    Notes
    -----
    Occlusion is a z-buffer over ``n_rays`` bearing bins of width ``2 beta / n_rays``: each
    bin belongs to the wall nearest along its centre ray. Within a bin, the owner's length is
    exact: its segment is clipped to the bin's bearings, to its own endpoints and to the
    ``[near_m, far_m]`` range analytically (``s = rho tan psi`` along the wall). So a wall
    without occluders (every corridor wall) gets its exact visible length; each occlusion
    boundary is placed to within one bin, i.e. an error of at most ``d^2 delta / rho`` in
    the occluded wall's length (``d`` the distance, ``rho`` the wall line's distance,
    ``delta = 1/12 deg`` with the defaults: 1.4 cm at 4 m for a wall faced squarely). A wall
    whose whole bearing extent falls between two bin centres is not seen.
    """
    P = _poses(poses)
    W = _segments(walls)
    beta = math.radians(rgbd.half_angle_deg)
    _cone(rgbd.near_m, rgbd.far_m, beta, "rgbd")
    if not (isinstance(n_rays, (int, np.integer)) and n_rays >= 1):
        raise InputError(f"n_rays must be a positive integer, got {n_rays!r}")
    K = len(P)
    ptr = np.zeros(K + 1, np.int64)
    if K == 0 or len(W) == 0:
        return ptr, np.zeros(0, np.int64), np.zeros(0)
    wg = _wall_grid(W, max(rgbd.far_m / 4, 0.5))
    nW = len(W)
    stamp = np.full(nW, -1, np.int64)
    local = np.empty(nW, np.int64)
    scratch = tuple(np.empty(nW) for _ in range(6))
    gathered = np.empty(nW, np.int64)
    counts = np.empty(K, np.int64)
    parts_w, parts_l = [], []
    cap = 1 << 16
    for k0 in range(0, K, _CHUNK):
        k1 = min(K, k0 + _CHUNK)
        while True:
            out_w, out_l = np.empty(cap, np.int64), np.empty(cap)
            n = _visible_walls_chunk(
                P, k0, k1, W, wg.packed(),
                float(rgbd.near_m), float(rgbd.far_m), beta, float(rgbd.mount_x_m),
                int(n_rays), float(rgbd.min_wall_length_m), counts[k0:k1], out_w, out_l,
                stamp, gathered, local, scratch)
            if n <= cap:
                break
            cap = int(n * 1.25) + 16
        parts_w.append(out_w[:n].copy())
        parts_l.append(out_l[:n].copy())
    np.cumsum(counts, out=ptr[1:])
    return ptr, np.concatenate(parts_w), np.concatenate(parts_l)


def visibility_along(trajectories, landmarks_xy, walls, camera: CameraConfig):
    """Which landmarks each pose of every trajectory sees, in one batched call.

    Parameters
    ----------
    trajectories : sequence of lpopt.geometry.Trajectory
    landmarks_xy : (L, 2) array_like
        Landmark positions [m].
    walls : (W, 2, 2) array_like
        Wall segments [m] (they block the line of sight).
    camera : CameraConfig

    Returns
    -------
    vis : scipy.sparse.csr_matrix, shape (sum K_i, L)
        Rows of trajectory i are ``offsets[i]:offsets[i+1]``.
    offsets : (T+1,) int64
    """
    trajs = list(trajectories)
    offsets = np.zeros(len(trajs) + 1, np.int64)
    offsets[1:] = np.cumsum([t.n_steps for t in trajs])
    lm = np.asarray(landmarks_xy, dtype=np.float64).reshape(-1, 2)
    walls = np.asarray(walls, dtype=np.float64).reshape(-1, 2, 2)
    if not trajs:
        return visible_candidates(np.zeros((0, 3)), lm, walls, camera), offsets
    poses = np.vstack([np.column_stack([t.xy, t.theta]) for t in trajs]).astype(np.float64)
    return visible_candidates(poses, lm, walls, camera).tocsr(), offsets
