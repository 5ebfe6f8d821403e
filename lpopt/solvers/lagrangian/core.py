"""Core pricing (CFT): the subgradient and the heuristics work on the columns of low
reduced cost, re-priced on the whole problem."""

from __future__ import annotations

import numpy as np

from ..._lazy import njit
from ...problem import CoverageProblem
from .dual import _lagrangian_value
from .state import Arrays, Incumbent

__all__ = ["Core", "_row_best"]


@njit(cache=True)
def _row_best(row_ptr, row_cols, rcost, need, k, n_cols):
    """Mask of the need_i + k columns of lowest reduced cost in every row."""
    keep = np.zeros(n_cols, dtype=np.bool_)
    for i in range(row_ptr.size - 1):
        a = row_ptr[i]
        b = row_ptr[i + 1]
        want = need[i] + k
        if b - a <= want:
            for q in range(a, b):
                keep[row_cols[q]] = True
            continue
        vals = np.empty(b - a)
        for q in range(a, b):
            vals[q - a] = rcost[row_cols[q]]
        idx = np.argsort(vals, kind="mergesort")
        for t in range(want):
            keep[row_cols[a + idx[t]]] = True
    return keep


class Core:
    """The columns the search works on, their arrays and the scratch of the subgradient.

    Without a core (``enabled`` False) it is every column, built once. With one it is, for
    multipliers u: the columns of reduced cost < 0.1 (at most ``5 n_rows``, least first),
    the ``need_i + per_row`` columns of least reduced cost of every row, and the
    incumbent's columns.

    Attributes
    ----------
    cols : ndarray of int64 or None
        Global indices of the core's columns, sorted (None before :meth:`build`).
    arrays : Arrays or None
        The core's arrays (the full needs, the core's costs); a new object on every new
        core.
    size : int
    rcost, subgradient : ndarray
        Scratch of the subgradient kernel: reduced costs (n_cols of the core) and the
        subgradient (n_rows).
    sizes : list of int
        Size of every core built.
    n_pricings : int
        Times the whole problem was priced.
    """

    def __init__(self, problem: CoverageProblem, full: Arrays, enabled: bool, per_row: int):
        self.problem = problem
        self.full = full
        self.enabled = enabled
        self.per_row = per_row
        self.cols: np.ndarray | None = None
        self.arrays: Arrays | None = None
        self.size = 0
        self.rcost = np.empty(0)
        self.subgradient = np.empty(0)
        self.sizes: list[int] = []
        self.n_pricings = 0
        self._full_rcost = np.empty(full.n_cols)

    def _priced_columns(self, u: np.ndarray, incumbent: Incumbent):
        """Price the whole problem at u (offering L(u) as a bound): (L(u), core columns)."""
        full = self.full
        n = full.n_cols
        rc = self._full_rcost
        lval = _lagrangian_value(full.col_ptr, full.col_rows, full.need, full.costs,
                                 np.ones(n, np.bool_), u, rc)
        self.n_pricings += 1
        incumbent.offer_bound(lval, u)
        keep = np.zeros(n, dtype=bool)
        neg = np.flatnonzero(rc < 0.1)
        if neg.size > 5 * full.n_rows:
            neg = neg[np.argsort(rc[neg], kind="stable")[:5 * full.n_rows]]
        keep[neg] = True
        # per row the need + per_row columns of lowest reduced cost
        keep |= _row_best(full.row_ptr, full.row_cols, rc, full.need, self.per_row, n)
        if incumbent.columns is not None:
            keep[incumbent.columns] = True
        return lval, np.flatnonzero(keep).astype(np.int64)

    def build(self, u: np.ndarray, incumbent: Incumbent):
        """The core for multipliers u; returns L(u) on the whole problem (None without a
        core). The same columns as before keep their arrays (and with them the weighting
        search's state)."""
        lval = None
        if not self.enabled:
            cols = np.arange(self.full.n_cols, dtype=np.int64)
        else:
            lval, cols = self._priced_columns(u, incumbent)
            if self.cols is not None and np.array_equal(cols, self.cols):
                return lval
        self.cols = cols
        self.arrays = Arrays.of_columns(self.problem, cols, self.full.need)
        self.sizes.append(int(cols.size))
        self.size = int(cols.size)
        self.rcost = np.empty(self.size)
        self.subgradient = np.empty(self.full.n_rows)
        return lval

    def mask_of(self, global_cols: np.ndarray) -> np.ndarray:
        """Bool mask over the core of the global columns ``global_cols`` (all in the core)."""
        pos = np.searchsorted(self.cols, global_cols)
        if np.any(pos >= self.size) or np.any(self.cols[np.minimum(pos, self.size - 1)]
                                              != global_cols):
            raise AssertionError("a column of the incumbent is outside the core")
        mask = np.zeros(self.size, dtype=np.bool_)
        mask[pos] = True
        return mask
