"""A robot navigation graph: lane vertices, lanes between them, named waypoints.

Read from an open-rmf building file (:func:`lpopt.geometry.rmf.load_rmf_building`) and walked
by ``[trajectories] kind = "lanes"`` (:func:`lpopt.geometry.walks.lanes.lane_trajectories`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

from ..errors import InputError

__all__ = ["LaneGraph"]


@dataclass(frozen=True, eq=False)
class LaneGraph:
    """A robot navigation graph: lane vertices, lanes between them, named waypoints.

    Attributes
    ----------
    xy : np.ndarray, shape (N, 2)
        Lane vertices [m].
    edges : np.ndarray of int, shape (E, 2)
        Lanes as vertex index pairs ``(from, to)``.
    bidirectional : np.ndarray of bool, shape (E,)
        Whether a lane may also be driven ``to -> from``.
    waypoints : tuple of (str, int)
        Named vertices ``(name, vertex index)``, in file order.
    source : str
        Where the graph comes from, for messages (e.g. ``RMF building file '...' level 'L1'``).
    """

    xy: np.ndarray
    edges: np.ndarray
    bidirectional: np.ndarray
    waypoints: tuple = ()
    source: str = "lane graph"
    _graph: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        xy = np.asarray(self.xy, dtype=float).reshape(-1, 2)
        edges = np.asarray(self.edges, dtype=int).reshape(-1, 2)
        bidir = np.asarray(self.bidirectional, dtype=bool).reshape(-1)
        if len(bidir) != len(edges):
            raise InputError(f"{self.source}: bidirectional must have one flag per lane "
                             f"({len(edges)}), got {len(bidir)}")
        if len(edges) and (edges.min() < 0 or edges.max() >= len(xy)):
            raise InputError(f"{self.source}: a lane names a vertex out of range "
                             f"(0..{len(xy) - 1})")
        for a in (xy, edges, bidir):
            a.setflags(write=False)
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "bidirectional", bidir)
        object.__setattr__(self, "waypoints", tuple((str(n), int(i)) for n, i in self.waypoints))

    @property
    def n_lanes(self) -> int:
        return int(len(self.edges))

    @property
    def length_m(self) -> float:
        """Total lane length [m] (each lane once)."""
        return float(np.linalg.norm(self.xy[self.edges[:, 1]] - self.xy[self.edges[:, 0]],
                                    axis=1).sum()) if len(self.edges) else 0.0

    def matrix(self) -> sparse.csr_matrix:
        """Directed adjacency, weights = lane lengths [m] (parallel lanes: the shortest)."""
        if "m" not in self._graph:
            best: dict = {}
            for (a, b), both in zip(self.edges.tolist(), self.bidirectional.tolist()):
                w = max(float(np.linalg.norm(self.xy[b] - self.xy[a])), 1e-9)
                for key in ((a, b), (b, a)) if both else ((a, b),):
                    if key[0] != key[1]:
                        best[key] = min(best.get(key, math.inf), w)
            n = len(self.xy)
            if best:
                (rows, cols), wts = zip(*best.keys()), list(best.values())
            else:
                rows, cols, wts = (), (), ()
            self._graph["m"] = sparse.csr_matrix((wts, (rows, cols)), shape=(n, n))
        return self._graph["m"]

    def routes_from(self, source: int) -> np.ndarray:
        """Predecessors of the shortest lane paths from vertex ``source`` (-9999: none)."""
        _, pred = csgraph.dijkstra(self.matrix(), directed=True, indices=int(source),
                                   return_predecessors=True)
        return pred

    def route(self, source: int, target: int, pred: np.ndarray | None = None):
        """Vertex indices of the shortest lane path ``source -> target``, or None."""
        pred = self.routes_from(source) if pred is None else pred
        if target != source and pred[target] < 0:
            return None
        nodes, node = [int(target)], int(target)
        while node != source:
            node = int(pred[node])
            nodes.append(node)
        return nodes[::-1]
