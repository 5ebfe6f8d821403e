"""The planning graph of room-to-room paths: grid cells that keep the clearance, 8-neighbours.

:class:`PlanningGrid` is the graph (nodes, weighted edges, components) and the fast clearance
check of the samples made along it; :func:`planning_grid` caches it per plan. The shortest
paths on it are the planners' (:mod:`lpopt.geometry.planning`).
"""

from __future__ import annotations

import logging
import math
import weakref

import numpy as np
import shapely
from scipy import sparse
from scipy.sparse import csgraph

from ...errors import InputError
from ..floorplan import FloorPlan

__all__ = ["PlanningGrid", "planning_grid", "reachable"]

log = logging.getLogger(__name__)

#: The four neighbour directions (row, column) that join every pair of 8-neighbours once.
_HALF_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))


def _neighbour_pairs(grid_nodes: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Node pairs ``(a, b)`` of 8-neighbouring cells of a (ny, nx) grid of node ids (-1: no
    node), one array pair per direction of :data:`_HALF_NEIGHBOURS`."""
    ny, nx = grid_nodes.shape
    out = []
    for di, dj in _HALF_NEIGHBOURS:
        j0, j1 = max(0, -dj), nx - max(0, dj)
        a = grid_nodes[0:ny - di, j0:j1].ravel()
        b = grid_nodes[di:ny, j0 + dj:j1 + dj].ravel()
        ok = (a >= 0) & (b >= 0)
        out.append((a[ok], b[ok]))
    return out


def _clearance_at(plan: FloorPlan, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(in free space, exact clearance; 0 outside) of every point [m]."""
    free = plan.contains(pts)
    clr = np.zeros(len(pts))
    clr[free] = plan.clearance(pts[free])
    return free, clr


class PlanningGrid:
    """Planning graph over the plan: grid cells whose centre keeps the clearance, 8-neighbours.

    Nodes are the cells of a ``resolution_m`` grid whose centre lies in the eroded free space
    with a little slack (exact clearance >= ``clearance_m + slack * resolution_m``: smoothing
    may cut corners; samples are re-checked exactly afterwards). Where the eroded free space
    is thinner than two cells (doors barely wider than twice the clearance), the coarse cells
    that touch it are replaced by ``refine x refine`` sub-cells with the same rule at their
    size, so such passages are not lost to the alignment of the grid. Two nodes are joined
    when their cells touch (sides or corners); an edge weighs its length times the mean cost
    of its two ends.

    Attributes
    ----------
    xy, clearance : np.ndarray, shapes (N, 2) and (N,)
        Node positions (coarse cells first, then sub-cells) and their clearance [m].
    room : np.ndarray of int, shape (N,)
        Room of every node (-1: none).
    graph : scipy.sparse.csr_matrix, shape (N, N)
        Edge weights, both directions stored.
    h_scale : float
        Smallest weight per metre of any edge (>= 1): A*'s straight-line bound.
    n_components, component
        Connected components of the graph.
    large_planner : Planner or None
        The planner of a large graph, made once (:func:`lpopt.geometry.planning.planner_for`).
    """

    def __init__(self, plan: FloorPlan, resolution_m: float, clearance_m: float,
                 center_weight: float, preferred_clearance_m: float, refine: int = 4,
                 slack: float = 0.25):
        x0, y0, x1, y1 = plan.bounds
        nx = int(math.ceil((x1 - x0) / resolution_m))
        ny = int(math.ceil((y1 - y0) / resolution_m))
        xs = x0 + (np.arange(nx) + 0.5) * resolution_m
        ys = y0 + (np.arange(ny) + 0.5) * resolution_m
        gx, gy = np.meshgrid(xs, ys)
        centers = np.column_stack([gx.ravel(), gy.ravel()])
        free, clr = _clearance_at(plan, centers)
        coarse_ok = free & (clr >= clearance_m + slack * resolution_m)
        k = int(refine)
        fine = self._fine_cells(plan, centers, free, clr, coarse_ok, (ny, nx), resolution_m,
                                clearance_m, k, slack)
        fine_xy, fine_clr, fine_cell, sub_ij, n_refined = fine
        coarse_idx = np.flatnonzero(coarse_ok)
        n_coarse = len(coarse_idx)
        # clearance of every cell centre (-1: outside): a Lipschitz bound certifies most samples
        self._origin = np.array([x0, y0])
        self._res, self._shape = resolution_m, (ny, nx)
        self._cell_clr = np.where(free, clr, -1.0)
        self.xy = np.concatenate([centers[coarse_idx], fine_xy])
        self.clearance = np.concatenate([clr[coarse_idx], fine_clr])
        self.n_fine = len(fine_xy)
        n = len(self.xy)
        self.room = plan.room_of(self.xy) if n else np.zeros(0, dtype=int)
        cost = 1.0 + center_weight * np.clip(
            (preferred_clearance_m - self.clearance) / preferred_clearance_m, 0.0, 1.0)
        block = np.full(len(centers), -1)
        block[coarse_idx] = np.arange(n_coarse)
        grid_nodes = block.reshape(ny, nx)
        key = self._edge_keys(grid_nodes, n, fine_cell, sub_ij, k)
        rows, cols = key // max(n, 1), key % max(n, 1)
        length = np.linalg.norm(self.xy[rows] - self.xy[cols], axis=1)
        wts = length * 0.5 * (cost[rows] + cost[cols])
        upper = sparse.csr_matrix((wts, (rows.astype(int), cols.astype(int))), shape=(n, n))
        self.graph = (upper + upper.T).tocsr()  # both directions: directed Dijkstra is faster
        # A*: every edge weighs at least h_scale times its length (the cost is >= 1 per metre)
        self.h_scale = float(np.min(wts / length)) if len(key) else 1.0
        self.n_components, self.component = csgraph.connected_components(self.graph,
                                                                          directed=False)
        self.large_planner = None
        log.debug("planning grid: %d cells of %.3g m, %d sub-cells of %.3g m in %d refined "
                  "cells, %d edges, %d components", n_coarse, resolution_m, self.n_fine,
                  resolution_m / k, n_refined, len(key), self.n_components)

    @classmethod
    def _fine_cells(cls, plan: FloorPlan, centers: np.ndarray, free: np.ndarray,
                    clr: np.ndarray, coarse_ok: np.ndarray, shape: tuple, resolution_m: float,
                    clearance_m: float, k: int, slack: float):
        """The sub-cell nodes of the refined coarse cells (:meth:`_refine_cells`).

        Returns (xy, clearance, coarse cell, (row, col) within the cell, cells refined).
        """
        # cells that may hold eroded free space without their centre being in it
        half_diag = resolution_m / math.sqrt(2)
        maybe = ~coarse_ok & np.where(free, clr >= clearance_m - half_diag,
                                      clr <= half_diag - clearance_m)
        none = (np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=int), np.zeros((0, 2), int), 0)
        if k <= 1 or not maybe.any():
            return none
        cand = cls._refine_cells(plan, centers, coarse_ok, maybe, shape, resolution_m,
                                 clearance_m)
        if not len(cand):
            return none
        h = resolution_m / 2
        sub = (np.arange(k) + 0.5) / k * resolution_m - h
        sx, sy = np.meshgrid(sub, sub)
        off = np.column_stack([sx.ravel(), sy.ravel()])
        pts = (centers[cand][:, None, :] + off[None, :, :]).reshape(-1, 2)
        cell = np.repeat(cand, k * k)
        ffree, fclr = _clearance_at(plan, pts)
        ok = ffree & (fclr >= clearance_m + slack * resolution_m / k)
        m = np.tile(np.arange(k * k), len(cand))[ok]  # sub-cell (row, col)
        sub_ij = np.column_stack([m // k, m % k])
        return pts[ok], fclr[ok], cell[ok], sub_ij, len(cand)

    def _edge_keys(self, grid_nodes: np.ndarray, n: int, fine_cell: np.ndarray,
                   sub_ij: np.ndarray, k: int) -> np.ndarray:
        """Sorted keys ``a * n + b`` (a < b) of every edge of the graph.

        Coarse nodes touch their 8 coarse neighbours; a sub-cell node touches the 8 sub-cells
        around it on the (ny k, nx k) lattice, each of which is a sub-cell node, part of a
        coarse node's k x k block, or nothing (coarse nodes are never refined).
        """
        ny, nx = grid_nodes.shape
        n_coarse = n - self.n_fine
        keys = [a.astype(np.int64) * n + b for a, b in _neighbour_pairs(grid_nodes)]
        if self.n_fine:
            ci, cj = np.divmod(fine_cell, nx)
            fr, fc = ci * k + sub_ij[:, 0], cj * k + sub_ij[:, 1]
            lx = nx * k
            fkey = fr.astype(np.int64) * lx + fc
            order = np.argsort(fkey)
            fkey_sorted = fkey[order]
            fid = n_coarse + np.arange(self.n_fine)
            for di, dj in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
                r, c = fr + di, fc + dj
                ok = (r >= 0) & (r < ny * k) & (c >= 0) & (c < lx)
                r, c, src = r[ok], c[ok], fid[ok]
                nkey = r.astype(np.int64) * lx + c
                pos = np.minimum(np.searchsorted(fkey_sorted, nkey), self.n_fine - 1)
                hit = fkey_sorted[pos] == nkey
                other = np.where(hit, n_coarse + order[pos], grid_nodes[r // k, c // k])
                sel = other >= 0
                lo, hi = np.minimum(src[sel], other[sel]), np.maximum(src[sel], other[sel])
                keys.append(lo.astype(np.int64) * n + hi)
        # coarse keys are distinct (a < b, one per cell and direction); only the sub-cell
        # keys repeat, and the two sets are disjoint (a sub-cell key has a node >= n_coarse)
        coarse_keys, fine_keys = keys[:4], keys[4:]
        return np.sort(np.concatenate(coarse_keys + ([np.unique(np.concatenate(fine_keys))]
                                                     if fine_keys else [])))

    @staticmethod
    def _refine_cells(plan: FloorPlan, centers: np.ndarray, coarse_ok: np.ndarray,
                      maybe: np.ndarray, shape: tuple, resolution_m: float,
                      clearance_m: float) -> np.ndarray:
        """Coarse cells to split: they touch a thin part of the eroded free space that joins
        two coarse components (or none), i.e. a passage the coarse grid may have lost.

        Thin parts are what a morphological opening with a ``resolution_m`` disc removes from
        the eroded free space (shapely buffers, arcs of 4 segments per quarter circle; the
        sub-cells are checked exactly afterwards). Thin parts that touch a single component
        (slivers along walls, corners) are left alone: they add no connection.
        """
        eroded = plan.free.buffer(-clearance_m, quad_segs=4) if clearance_m > 0 else plan.free
        thick = eroded.buffer(-resolution_m, quad_segs=4).buffer(resolution_m, quad_segs=4)
        thin = eroded.difference(thick)
        if thin.is_empty:
            return np.zeros(0, dtype=int)
        parts = np.array([g for g in getattr(thin, "geoms", [thin]) if g.area > 0], dtype=object)
        if not len(parts):
            return np.zeros(0, dtype=int)
        cand = np.flatnonzero(maybe)
        h = resolution_m / 2
        c = centers[cand]
        boxes = shapely.box(c[:, 0] - h, c[:, 1] - h, c[:, 0] + h, c[:, 1] + h)
        cell_i, part_j = shapely.STRtree(parts).query(boxes, predicate="intersects")
        if not len(cell_i):
            return np.zeros(0, dtype=int)
        # components of the coarse grid alone (8-neighbours)
        ny, nx = shape
        node = np.full(ny * nx, -1)
        idx = np.flatnonzero(coarse_ok)
        node[idx] = np.arange(len(idx))
        grid_nodes = node.reshape(ny, nx)
        pairs = _neighbour_pairs(grid_nodes)
        rows, cols = [a for a, _ in pairs], [b for _, b in pairs]
        g = sparse.csr_matrix((np.ones(sum(len(r) for r in rows)),
                               (np.concatenate(rows), np.concatenate(cols))),
                              shape=(len(idx), len(idx)))
        _, comp = csgraph.connected_components(g, directed=False)
        comp_grid = np.full((ny + 2, nx + 2), -1)
        comp_grid[1:-1, 1:-1] = np.where(grid_nodes >= 0, comp[np.maximum(grid_nodes, 0)], -1)
        ci, cj = np.divmod(cand[cell_i], nx)
        neigh = np.stack([comp_grid[ci + 1 + di, cj + 1 + dj] for di in (-1, 0, 1)
                          for dj in (-1, 0, 1)], axis=1)  # (pairs, 9)
        pj = np.repeat(part_j, 9)
        nc = neigh.ravel()
        sel = nc >= 0
        pairs = np.unique(np.column_stack([pj[sel], nc[sel]]), axis=0)
        n_comp = np.bincount(pairs[:, 0], minlength=len(parts)) if len(pairs) \
            else np.zeros(len(parts), dtype=int)
        useful = n_comp != 1
        return np.unique(cand[cell_i[useful[part_j]]])

    def violations(self, plan: FloorPlan, xy: np.ndarray, clearance_m: float,
                   prior: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Points closer than ``clearance_m`` to a wall or outside the free space.

        Clearance is 1-Lipschitz, so a point within distance d of a free cell centre with
        clearance c has clearance >= c - d, and a point that moved by d since a previous check
        keeps that check's bound minus d (``prior``); only points that these bounds cannot
        certify go to the exact (slower) :meth:`FloorPlan.clearance`.

        Parameters
        ----------
        plan : FloorPlan
        xy : np.ndarray, shape (K, 2)
        clearance_m : float
        prior : (xy, lower) from an earlier call, optional

        Returns
        -------
        bad : np.ndarray of int
            Indices of the points that lack the clearance.
        lower : np.ndarray, shape (K,)
            A lower bound of every point's clearance (exact where it was computed; -inf when
            outside) [m], to pass back as ``prior``.
        """
        ij = np.floor((xy - self._origin) / self._res).astype(int)
        ny, nx = self._shape
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
        bound = np.full(len(xy), -np.inf)
        flat = ij[inside, 1] * nx + ij[inside, 0]
        centre = self._origin + (ij[inside] + 0.5) * self._res
        bound[inside] = self._cell_clr[flat] - np.linalg.norm(xy[inside] - centre, axis=1)
        if prior is not None:
            pxy, plow = prior
            m = min(len(pxy), len(xy))
            bound[:m] = np.maximum(bound[:m], plow[:m] - np.linalg.norm(xy[:m] - pxy[:m], axis=1))
        unsure = np.flatnonzero(~((bound >= clearance_m) & (bound > 0)))
        if len(unsure):
            rest = xy[unsure]
            exact = np.where(plan.contains(rest), plan.clearance(rest), -np.inf)
            bound[unsure] = exact
            return unsure[exact < clearance_m], bound
        return unsure, bound

    def clear_of_walls(self, plan: FloorPlan, xy: np.ndarray, clearance_m: float) -> bool:
        """Whether every point is in free space at least ``clearance_m`` from the boundary."""
        return not len(self.violations(plan, xy, clearance_m)[0])


_GRIDS: "weakref.WeakKeyDictionary[FloorPlan, dict]" = weakref.WeakKeyDictionary()


def planning_grid(plan: FloorPlan, resolution_m: float, clearance_m: float,
                  center_weight: float, preferred_clearance_m: float) -> PlanningGrid:
    """The planning grid of ``plan`` for these parameters, cached per plan (two at most)."""
    key = (float(resolution_m), float(clearance_m), float(center_weight),
           float(preferred_clearance_m))
    per_plan = _GRIDS.setdefault(plan, {})
    if key not in per_plan:
        if len(per_plan) >= 2:
            per_plan.pop(next(iter(per_plan)))
        per_plan[key] = PlanningGrid(plan, resolution_m, clearance_m, center_weight,
                                     preferred_clearance_m)
    return per_plan[key]


def reachable(plan: FloorPlan, grid: PlanningGrid, clearance_m: float):
    """Rooms the walker can walk between: (cells per room, main component, rooms, unreachable).

    The main component is the connected part of the planning graph that reaches the most
    rooms; a room is unreachable when none of its cells is in it (no cell of the room keeps
    the clearance, or its cells are cut off).
    """
    cells_of = {r: np.flatnonzero(grid.room == r) for r in range(plan.n_rooms)}
    usable = [r for r, c in cells_of.items() if len(c)]
    if len(usable) < 2:
        raise InputError(f"floor plan {plan.name!r}: only {len(usable)} room(s) have space for "
                         f"the walker with clearance_m={clearance_m}; need at least two")
    comp_rooms: dict[int, set] = {}
    for r in usable:
        for comp in np.unique(grid.component[cells_of[r]]):
            comp_rooms.setdefault(int(comp), set()).add(r)
    main = max(sorted(comp_rooms), key=lambda c: len(comp_rooms[c]))
    if len(comp_rooms[main]) < 2:
        raise InputError(f"floor plan {plan.name!r}: no two rooms are connected by a passage "
                         f"with clearance_m={clearance_m}")
    reach = sorted(comp_rooms[main])
    return cells_of, main, reach, sorted(set(range(plan.n_rooms)) - set(reach))
