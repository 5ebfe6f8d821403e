"""Shortest paths from kept shortest-path trees: one Dijkstra per source node.

The planner of small planning graphs (:data:`lpopt.geometry.planning._TREE_MAX_NODES`):
room paths start from a small pool of cells, so one tree per start cell serves every path
from it.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph

__all__ = ["TreePlanner"]


class TreePlanner:
    """Paths on ``graph`` from one Dijkstra tree per source, kept for later paths from it.

    Parameters
    ----------
    graph : scipy.sparse.csr_matrix, shape (N, N)
        Positive edge weights, both directions stored.
    max_trees : int, optional
        Keep at most this many trees, the least recently used dropped first (paths from
        fresh start cells would otherwise keep one array of 4 B a node per path); None:
        every tree is kept.

    Attributes
    ----------
    trees : dict of int to np.ndarray
        Predecessor array (int32, -9999: not reached) of every kept source, least recently
        used first.
    n_trees : int
        Trees computed so far.
    """

    def __init__(self, graph: sparse.csr_matrix, max_trees: int | None = None):
        self.graph = graph
        self.max_trees = max_trees
        self.trees: dict[int, np.ndarray] = {}
        self.n_trees = 0

    def _tree(self, source: int) -> np.ndarray:
        pred = self.trees.get(source)
        if pred is None:
            _, pred = csgraph.dijkstra(self.graph, directed=True, indices=source,
                                       return_predecessors=True)
            pred = pred.astype(np.int32)  # 4 bytes a node; a list of ints took 36
            self.n_trees += 1
            if self.max_trees is not None:
                while len(self.trees) >= max(int(self.max_trees), 1):
                    self.trees.pop(next(iter(self.trees)))  # least recently used
            self.trees[source] = pred
        elif self.max_trees is not None:
            self.trees[source] = self.trees.pop(source)  # now the most recently used
        return pred

    def path(self, source: int, target: int) -> np.ndarray | None:
        """Nodes of a shortest path ``source -> target`` (both included); None if none."""
        pred = self._tree(source)
        if target != source and pred[target] < 0:
            return None
        nodes, node = [target], target
        while node != source:
            node = int(pred[node])
            nodes.append(node)
        return np.asarray(nodes[::-1], dtype=np.int64)

    def counts(self) -> dict[str, int]:
        """Work done so far, for the log."""
        return {"shortest-path trees": self.n_trees}
