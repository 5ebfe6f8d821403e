"""Shortest paths on a large planning graph through a graph of portals between regions.

A building's planning graph (:class:`lpopt.geometry.planning.grid.PlanningGrid`) has
hundreds of thousands of nodes, but its rooms meet at a few doors. This planner splits the
graph into *regions* (connected parts of one room; cells in no room, such as door gaps, form
regions of their own) and keeps, of the edges between two regions, *portals*: one edge per
stretch of about ``spacing_m`` of their common boundary (the middle edge of the stretch). A
path may cross from one region to another only through a portal. Then:

* one Dijkstra per portal end, inside its own region only (a region is small: a room, a
  corridor), gives the distance and the path from that portal to every node of the region;
* the *portal graph* joins the portal ends of a region by those distances and the two ends of
  a portal by the portal edge; its shortest-path trees are small (a few thousand nodes) and are
  cached per portal end;
* a path from ``s`` to ``t``: the best of ``d(s, p) + D(p, q) + d(q, t)`` over the portal ends
  ``p`` of s's region and ``q`` of t's region, stitched from the trees above.

The result is a shortest path of the planning graph among those that cross region boundaries
only at portals (tests/test_planning.py checks this against Dijkstra on the graph with every
other crossing edge removed). Through a door about a metre wide that is the door's middle,
which is where a person walks. Work and memory grow with the number of portals times the
size of their regions, not with the number of paths times the building: on the 31k-candidate
generated office (407k nodes, 1,000 paths) planning takes about 3 s against 29 s for A*
(docs/model.md, "Room-to-room planning at scale").
"""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

__all__ = ["PortalPlanner"]

log = logging.getLogger(__name__)


class PortalPlanner:
    """Paths between nodes of an undirected weighted graph, crossing regions only at portals.

    Parameters
    ----------
    graph : scipy.sparse.csr_matrix, shape (N, N)
        Symmetric, positive weights (both directions stored).
    xy : np.ndarray, shape (N, 2)
        Node positions [m] (portal stretches are measured along the boundary).
    label : np.ndarray of int, shape (N,)
        Room of every node (-1: none). Regions are the connected parts of each label.
    spacing_m : float
        Length of boundary one portal stands for [m].
    """

    def __init__(self, graph: sparse.csr_matrix, xy: np.ndarray, label: np.ndarray, *,
                 spacing_m: float = 1.0):
        n = graph.shape[0]
        self.n = n
        coo = graph.tocoo()
        rows, cols, w = coo.row.astype(np.int64), coo.col.astype(np.int64), coo.data
        same = label[rows] == label[cols]
        intra = sparse.csr_matrix((w[same], (rows[same], cols[same])), shape=(n, n))
        self.n_regions, region = csgraph.connected_components(intra, directed=False)
        self.region = region.astype(np.int64)
        # crossing edges, once each (u < v), grouped by the pair of regions they join
        cross = (self.region[rows] != self.region[cols]) & (rows < cols)
        cu, cv, cw = rows[cross], cols[cross], w[cross]
        ra, rb = self.region[cu], self.region[cv]
        lo, hi = np.minimum(ra, rb), np.maximum(ra, rb)
        order = np.lexsort((cv, cu, hi, lo))
        cu, cv, cw, lo, hi = cu[order], cv[order], cw[order], lo[order], hi[order]
        pair = lo * self.n_regions + hi
        starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]]) if len(pair) else \
            np.zeros(0, dtype=int)
        ends = np.r_[starts[1:], len(pair)]
        mid = 0.5 * (xy[cu] + xy[cv])
        chosen = []
        for a, b in zip(starts, ends):
            chosen.extend(a + self._stretches(mid[a:b], spacing_m))
        chosen = np.asarray(chosen, dtype=np.int64)
        pu, pv, pw = cu[chosen], cv[chosen], cw[chosen]
        self.n_crossing, self.n_portals = int(len(cu)), int(len(chosen))
        self.portal_edges = np.column_stack([pu, pv])  # (n_portals, 2) graph node pairs
        # portal ends: the graph nodes at either end of a portal edge
        ends_nodes = np.unique(np.concatenate([pu, pv]))
        self.port_node = ends_nodes
        index = {int(v): i for i, v in enumerate(ends_nodes)}
        m = len(ends_nodes)
        # regions as contiguous blocks of a permutation: a region's subgraph is a row slice
        perm = np.argsort(self.region, kind="stable")
        self._local = np.empty(n, dtype=np.int64)
        counts = np.bincount(self.region, minlength=self.n_regions)
        offset = np.r_[0, np.cumsum(counts)]
        self._local[perm] = np.arange(n) - offset[self.region[perm]]
        self._members = perm
        self._offset = offset
        self._intra_p = intra[perm][:, perm].tocsr()
        port_region = self.region[ends_nodes]
        by_region = np.argsort(port_region, kind="stable")
        r_starts = np.searchsorted(port_region[by_region], np.arange(self.n_regions + 1))
        self._ports_of: dict[int, np.ndarray] = {}
        self._dist: dict[int, np.ndarray] = {}
        self._pred: dict[int, np.ndarray] = {}
        pg_rows, pg_cols, pg_w = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0)]
        stored = 0
        for r in np.unique(port_region):
            ports = by_region[r_starts[r]:r_starts[r + 1]]  # portal-end indices
            sub = self._region_graph(int(r))
            local = self._local[ends_nodes[ports]]
            dist, pred = csgraph.dijkstra(sub, directed=True, indices=local,
                                          return_predecessors=True)
            self._ports_of[int(r)] = ports
            self._dist[int(r)] = dist
            self._pred[int(r)] = pred.astype(np.int32)
            stored += dist.size
            if len(ports) > 1:
                i, j = np.triu_indices(len(ports), 1)
                d = dist[i, local[j]]
                ok = np.isfinite(d)
                pg_rows.append(ports[i[ok]])
                pg_cols.append(ports[j[ok]])
                pg_w.append(d[ok])
        pg_rows.append(np.array([index[int(u)] for u in pu], dtype=np.int64))
        pg_cols.append(np.array([index[int(v)] for v in pv], dtype=np.int64))
        pg_w.append(pw)
        r_, c_, w_ = (np.concatenate(x) for x in (pg_rows, pg_cols, pg_w))
        upper = sparse.csr_matrix((w_, (r_, c_)), shape=(m, m))
        self.portal_graph = (upper + upper.T).tocsr()
        self._trees: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.n_stored = stored
        log.debug("portal planner: %d regions, %d crossing edges, %d portals, %d portal ends, "
                  "%d region distances stored", self.n_regions, self.n_crossing, self.n_portals,
                  m, stored)

    @staticmethod
    def _stretches(mid: np.ndarray, spacing_m: float) -> np.ndarray:
        """Indices of one edge per ``spacing_m`` of boundary, from the edges' midpoints.

        The midpoints are ordered along their principal axis and cut where consecutive ones
        are more than twice the typical gap apart (two doors in the same wall) and every
        ``spacing_m`` otherwise; each piece keeps its middle edge.
        """
        k = len(mid)
        if k == 1:
            return np.zeros(1, dtype=np.int64)
        c = mid - mid.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        s = c @ vt[0]
        order = np.argsort(s, kind="stable")
        s = s[order]
        gap = np.diff(s)
        typical = max(float(np.median(gap)), 1e-9) if len(gap) else 1.0
        out, first = [], 0
        for i in range(1, k + 1):
            if i == k or gap[i - 1] > max(2.5 * typical, 0.5 * spacing_m) \
                    or s[i] - s[first] > spacing_m:
                piece = order[first:i]
                centre = 0.5 * (s[first] + s[i - 1])
                out.append(int(piece[np.argmin(np.abs(s[first:i] - centre))]))
                first = i
        return np.asarray(out, dtype=np.int64)

    def _tree(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        tree = self._trees.get(p)
        if tree is None:
            d, pred = csgraph.dijkstra(self.portal_graph, directed=True, indices=p,
                                       return_predecessors=True)
            tree = self._trees[p] = (d, pred.astype(np.int32))
        return tree

    def _in_region(self, r: int, k: int, node: int) -> np.ndarray:
        """Graph nodes from ``node`` to the ``k``-th portal end of region ``r`` (its tree)."""
        pred = self._pred[r][k]
        members = self._members[self._offset[r]:self._offset[r + 1]]
        out, v = [node], int(self._local[node])
        while pred[v] >= 0:
            v = int(pred[v])
            out.append(int(members[v]))
        return np.asarray(out, dtype=np.int64)

    def cost_to_ports(self, node: int) -> tuple[np.ndarray, np.ndarray]:
        """(portal-end indices of the node's region, distances from the node to them)."""
        r = int(self.region[node])
        ports = self._ports_of.get(r)
        if ports is None:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        return ports, self._dist[r][:, self._local[node]]

    def path(self, source: int, target: int) -> np.ndarray | None:
        """Graph nodes of the shortest portal-crossing path source -> target; None if none.

        Source and target in the same region: the path inside the region when it is no
        longer than any path through the portals.
        """
        source, target = int(source), int(target)
        if source == target:
            return np.array([source], dtype=np.int64)
        ra, rb = int(self.region[source]), int(self.region[target])
        pa, da = self.cost_to_ports(source)
        pb, db = self.cost_to_ports(target)
        best, best_pq = math.inf, None
        for i, p in enumerate(pa):
            if not np.isfinite(da[i]):
                continue
            d, _ = self._tree(int(p))
            tot = da[i] + d[pb] + db
            j = int(np.argmin(tot)) if len(tot) else -1
            if j >= 0 and tot[j] < best:
                best, best_pq = float(tot[j]), (i, j)
        if ra == rb:
            inside = self._inside(ra, source, target)
            if inside is not None and inside[0] <= best:
                return inside[1]
        if best_pq is None:
            return None
        i, j = best_pq
        p, q = int(pa[i]), int(pb[j])
        _, pred = self._tree(p)
        chain = [q]
        while chain[-1] != p:
            chain.append(int(pred[chain[-1]]))
        chain = chain[::-1]  # portal ends p .. q
        k_of = {}
        nodes = list(self._in_region(ra, i, source))  # source .. p
        for u, v in zip(chain[:-1], chain[1:]):
            nu, nv = int(self.port_node[u]), int(self.port_node[v])
            r = int(self.region[nu])
            if self.region[nv] != r:
                nodes.append(nv)  # a portal edge
                continue
            if r not in k_of:
                k_of[r] = {int(x): k for k, x in enumerate(self._ports_of[r])}
            # the tree of u reaches v: v .. u reversed
            seg = self._in_region(r, k_of[r][u], nv)[::-1]
            nodes.extend(int(x) for x in seg[1:])
        tail = self._in_region(rb, j, target)[::-1]  # q .. target
        nodes.extend(int(x) for x in tail[1:])
        return np.asarray(nodes, dtype=np.int64)

    def counts(self) -> dict[str, int]:
        """Work done so far, for the log."""
        return {"portal-graph trees": len(self._trees)}

    def _inside(self, r: int, source: int, target: int):
        members = self._members[self._offset[r]:self._offset[r + 1]]
        sub = self._region_graph(r)
        d, pred = csgraph.dijkstra(sub, directed=True, indices=int(self._local[source]),
                                   return_predecessors=True)
        lt = int(self._local[target])
        if not np.isfinite(d[lt]):
            return None
        out, v = [target], lt
        while pred[v] >= 0:
            v = int(pred[v])
            out.append(int(members[v]))
        return float(d[lt]), np.asarray(out[::-1], dtype=np.int64)

    def _region_graph(self, r: int) -> sparse.csr_matrix:
        # regions are diagonal blocks of the permuted intra-region graph: a row slice whose
        # columns all fall in the block
        o0, o1 = int(self._offset[r]), int(self._offset[r + 1])
        sub = self._intra_p[o0:o1]
        return sparse.csr_matrix((sub.data, sub.indices - o0, sub.indptr - sub.indptr[0]),
                                 shape=(o1 - o0, o1 - o0))
