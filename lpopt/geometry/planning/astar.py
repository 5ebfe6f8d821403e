"""A* with landmarks (ALT) on a planning graph: the planner of large graphs with few rooms.

The heuristic is the larger of a straight-line bound and the triangle-inequality bounds of a
few landmark nodes (Goldberg and Harrelson's ALT); the search itself is a compiled kernel
(:func:`_astar`) on the graph's CSR arrays.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csgraph

from ..._lazy import njit

__all__ = ["AStarPlanner", "landmark_distances"]


@njit(cache=True, inline="always")
def _lower_bound(xy, land, v, tx, ty, h_scale, land_t):
    # max of the straight-line bound and the landmark (triangle inequality) bounds
    h = h_scale * np.hypot(xy[v, 0] - tx, xy[v, 1] - ty)
    for m in range(land.shape[1]):
        d = land[v, m] - land_t[m]
        if d < 0.0:
            d = -d
        if d > h:
            h = d
    return h


@njit(cache=True, inline="always")
def _before(keys, heap, i, j):
    # whether heap entry i comes before entry j: smaller key, ties to the lower node
    return keys[i] < keys[j] or (keys[i] == keys[j] and heap[i] < heap[j])


@njit(cache=True, inline="always")
def _swap(keys, heap, i, j):
    keys[i], keys[j] = keys[j], keys[i]
    heap[i], heap[j] = heap[j], heap[i]


@njit(cache=True, inline="always")
def _sift_down(keys, heap, size):
    # restore the heap below the root of a binary min-heap on (key, node), ties to the
    # lower node
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        r = c + 1
        if r < size and _before(keys, heap, r, c):
            c = r
        if not _before(keys, heap, c, i):
            break
        _swap(keys, heap, i, c)
        i = c


@njit(cache=True, inline="always")
def _sift_up(keys, heap, i):
    # restore the heap above entry i (the one just appended)
    while i > 0:
        q = (i - 1) // 2
        if not _before(keys, heap, i, q):
            break
        _swap(keys, heap, i, q)
        i = q


@njit(cache=True, inline="always")
def _trace(pred, source, target, found):
    # the nodes source .. target along pred (empty when the target was not found)
    n = 0
    if found:
        node = target
        n = 1
        while node != source:
            node = pred[node]
            n += 1
    path = np.empty(n, np.int64)
    if found:
        node = target
        for i in range(n - 1, -1, -1):
            path[i] = node
            if i:
                node = pred[node]
    return path


@njit(cache=True)
def _astar(indptr, indices, weights, xy, h_scale, land, source, target, g, pred):
    """Nodes of a shortest path source -> target (A*), or an empty array when there is none.

    The heuristic is the larger of ``h_scale * |xy[v] - xy[target]|`` (consistent when every
    edge weighs at least ``h_scale`` times its length) and ``|land[v, m] - land[target, m]|``
    for every landmark m (``land[:, m]``: distances from landmark m; the triangle inequality
    of an undirected graph, Goldberg and Harrelson's ALT). Both are consistent, so the first
    time the target is popped its distance is final. A node whose distance still improves
    after it was expanded (possible only through rounding) is expanded again. ``g`` (inf)
    and ``pred`` (-1) are scratch arrays of one per node, returned to those values before
    returning; returns (path nodes, nodes expanded).
    """
    tx, ty = xy[target, 0], xy[target, 1]
    land_t = land[target].copy()
    cap = 4096
    keys = np.empty(cap)  # binary min-heap on (key, node), ties to the lower node
    heap = np.empty(cap, np.int64)
    touched = np.empty(cap, np.int64)
    g[source] = 0.0
    touched[0] = source
    n_touched = 1
    keys[0] = _lower_bound(xy, land, source, tx, ty, h_scale, land_t)
    heap[0] = source
    size = 1
    found = False
    expanded = 0
    while size > 0:
        f, u = keys[0], heap[0]
        size -= 1
        keys[0], heap[0] = keys[size], heap[size]
        _sift_down(keys, heap, size)
        gu = g[u]
        if f > gu + _lower_bound(xy, land, u, tx, ty, h_scale, land_t):
            continue  # stale entry: u was pushed again with a smaller distance
        if u == target:
            found = True
            break
        expanded += 1
        for p in range(indptr[u], indptr[u + 1]):
            v = indices[p]
            gv = gu + weights[p]
            if gv < g[v]:
                if g[v] == np.inf:
                    if n_touched == touched.shape[0]:
                        t2 = np.empty(2 * n_touched, np.int64)
                        t2[:n_touched] = touched
                        touched = t2
                    touched[n_touched] = v
                    n_touched += 1
                g[v] = gv
                pred[v] = u
                if size == keys.shape[0]:
                    k2 = np.empty(2 * size)
                    h2 = np.empty(2 * size, np.int64)
                    k2[:size] = keys
                    h2[:size] = heap
                    keys, heap = k2, h2
                keys[size] = gv + _lower_bound(xy, land, v, tx, ty, h_scale, land_t)
                heap[size] = v
                _sift_up(keys, heap, size)
                size += 1
    path = _trace(pred, source, target, found)
    for i in range(n_touched):
        g[touched[i]] = np.inf
        pred[touched[i]] = -1
    return path, expanded


def landmark_distances(graph, component: np.ndarray, n_components: int,
                       n_landmarks: int) -> np.ndarray:
    """(N, L) distances from L landmark nodes spread by farthest-point selection, in
    every component of at least a tenth of the nodes (elsewhere 0: the heuristic is then
    the straight-line bound alone; slivers cut off by the clearance are many and small)."""
    n = graph.shape[0]
    land = np.zeros((n, n_landmarks))
    sizes = np.bincount(component, minlength=n_components)
    for comp in np.flatnonzero(sizes >= max(2, n // 10)):
        nodes = np.flatnonzero(component == comp)
        # first landmark: the node farthest from the component's lowest-index node
        d = csgraph.dijkstra(graph, directed=True, indices=int(nodes[0]))
        nearest = np.full(n, np.inf)
        for m in range(n_landmarks):
            score = np.where(np.isfinite(d), d, -1.0) if m == 0 else nearest
            far = int(nodes[np.argmax(score[nodes])])
            d = csgraph.dijkstra(graph, directed=True, indices=far)
            land[nodes, m] = d[nodes]
            nearest = np.minimum(nearest, np.where(np.isfinite(d), d, np.inf))
    return land


class AStarPlanner:
    """Shortest paths on a planning grid by A* with ``n_landmarks`` landmarks.

    The landmark distances (one Dijkstra each) are computed on the first path.

    Attributes
    ----------
    n_expanded : int
        Nodes expanded by every search so far.
    """

    def __init__(self, grid, n_landmarks: int):
        self.grid = grid
        self.n_landmarks = int(n_landmarks)
        self.n_expanded = 0
        self._scratch = None

    def _arrays(self) -> tuple:
        """The kernel's graph arrays, landmark distances and scratch arrays, made once."""
        if self._scratch is None:
            grid = self.grid
            n = len(grid.xy)
            g = grid.graph
            land = landmark_distances(g, grid.component, grid.n_components, self.n_landmarks)
            self._scratch = (g.indptr.astype(np.int64), g.indices.astype(np.int64), g.data,
                             grid.xy, grid.h_scale, land,
                             np.full(n, np.inf), np.full(n, -1, np.int64))
        return self._scratch

    @property
    def landmarks(self) -> np.ndarray:
        """(N, L) landmark distances (:func:`landmark_distances`)."""
        return self._arrays()[5]

    def path(self, source: int, target: int) -> np.ndarray | None:
        """Nodes of a shortest path ``source -> target``; None when not reachable."""
        *arrays, g, pred = self._arrays()
        nodes, expanded = _astar(*arrays, int(source), int(target), g, pred)
        self.n_expanded += int(expanded)
        return nodes if len(nodes) else None

    def counts(self) -> dict[str, int]:
        """Work done so far, for the log."""
        return {"A* node expansions": self.n_expanded}
