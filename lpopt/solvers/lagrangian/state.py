"""The state every component of the Lagrangian method shares.

- :class:`Arrays`: a problem (or a core of it) as the named arrays the kernels read, with
  what a set of columns covers (:meth:`Arrays.coverage`, :meth:`Arrays.covers`,
  :meth:`Arrays.residual_need`).
- :class:`Incumbent`: the best placement and the best bound, and what follows from the two
  (:meth:`Incumbent.lower_bound`, :meth:`Incumbent.is_proven`,
  :meth:`Incumbent.proof_threshold`).
- :class:`Context`: one run's problem, options, arrays, incumbent, budget, random numbers
  and counters, handed to the components.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..._lazy import njit
from ...problem import CoverageProblem
from ..greedy import kernel_arrays
from ..result import integral_costs
from .budget import Budget

__all__ = ["Arrays", "Incumbent", "Counters", "Context", "_fixed_cover"]

logger = logging.getLogger("lpopt.solvers.lagrangian")


@njit(cache=True)
def _fixed_cover(col_ptr, col_rows, need, fixed):
    """Residual needs ``max(0, need_i - #fixed columns in row i)``, shape (n_rows,)."""
    resid = need.copy()
    for j in range(col_ptr.size - 1):
        if fixed[j]:
            for p in range(col_ptr[j], col_ptr[j + 1]):
                if resid[col_rows[p]] > 0:
                    resid[col_rows[p]] -= 1
    return resid


@dataclass(frozen=True, eq=False)
class Arrays:
    """A multicover problem as the kernels read it: CSR and CSC structure, needs, costs.

    Attributes
    ----------
    row_ptr, row_cols : ndarray of int64, shapes (n_rows + 1,), (nnz,)
        CSR: the columns of row i are ``row_cols[row_ptr[i]:row_ptr[i + 1]]``.
    col_ptr, col_rows : ndarray of int64, shapes (n_cols + 1,), (nnz,)
        CSC: the rows of column j are ``col_rows[col_ptr[j]:col_ptr[j + 1]]``.
    need : ndarray of int64, shape (n_rows,)
        Selected columns each row needs.
    costs : ndarray of float64, shape (n_cols,)

    Compared by identity (``eq=False``): a core's arrays are replaced, never changed, so
    ``a is b`` says whether a state built on ``a`` still applies.
    """

    row_ptr: np.ndarray
    row_cols: np.ndarray
    col_ptr: np.ndarray
    col_rows: np.ndarray
    need: np.ndarray
    costs: np.ndarray

    @classmethod
    def of(cls, problem: CoverageProblem) -> Arrays:
        """The arrays of the whole problem (:func:`lpopt.solvers.greedy.kernel_arrays`)."""
        return cls(*kernel_arrays(problem))

    @classmethod
    def of_columns(cls, problem: CoverageProblem, cols: np.ndarray, need: np.ndarray) -> Arrays:
        """The arrays of the columns ``cols`` (sorted global indices) of ``problem``, every
        row kept with the need ``need``: a core."""
        sub = problem.csc[:, cols] if cols.size < problem.n_cols else problem.csc
        csr = sp.csr_matrix(sub)
        csr.sort_indices()
        csc = sp.csc_matrix(sub)
        csc.sort_indices()
        return cls(csr.indptr.astype(np.int64), csr.indices.astype(np.int64),
                   csc.indptr.astype(np.int64), csc.indices.astype(np.int64),
                   need, np.ascontiguousarray(problem.costs[cols], dtype=np.float64))

    @property
    def n_rows(self) -> int:
        return self.need.size

    @property
    def n_cols(self) -> int:
        return self.col_ptr.size - 1

    def rows_of(self, j: int) -> np.ndarray:
        """The rows of column j."""
        return self.col_rows[self.col_ptr[j]:self.col_ptr[j + 1]]

    def cols_of(self, i: int) -> np.ndarray:
        """The columns of row i."""
        return self.row_cols[self.row_ptr[i]:self.row_ptr[i + 1]]

    def coverage(self, mask: np.ndarray) -> np.ndarray:
        """Selected columns in every row (int64, shape (n_rows,)) for the bool ``mask``."""
        return np.bincount(self.col_rows[np.repeat(mask, np.diff(self.col_ptr))],
                           minlength=self.n_rows)

    def covers(self, mask: np.ndarray) -> bool:
        """Does the bool ``mask`` over the columns cover every row its need?"""
        return bool(np.all(self.coverage(mask) >= self.need))

    def residual_need(self, fixed: np.ndarray) -> np.ndarray:
        """What each row still needs once the columns of the bool mask ``fixed`` are taken."""
        return _fixed_cover(self.col_ptr, self.col_rows, self.need, fixed)


class Incumbent:
    """The best placement found and the best valid lower bound, and what they prove.

    ``cost`` is the cost of ``columns`` (sorted global indices; None before the first
    placement, ``cost`` then inf); ``bound`` the largest L(u) evaluated on all columns with
    none fixed (-inf before the first), ``bound_u`` its multipliers. With integer costs the
    bound counts rounded up (:meth:`lower_bound`).
    """

    def __init__(self, costs: np.ndarray, integral: bool, mip_rel_gap: float, started: float):
        self.costs = costs
        self.integral = integral
        self.mip_rel_gap = mip_rel_gap
        self.started = started
        self.cost = math.inf
        self.columns: np.ndarray | None = None
        self.source = ""
        self.found_at = 0.0          # seconds from ``started`` to the last improvement
        self.bound = -math.inf
        self.bound_u: np.ndarray | None = None

    def offer(self, columns, source: str) -> bool:
        """Keep the placement ``columns`` (global indices) when it is cheaper; says so."""
        cost = float(self.costs[columns].sum())
        if cost < self.cost - 1e-9 * max(1.0, abs(cost)):
            self.cost = cost
            self.columns = np.sort(np.asarray(columns, dtype=np.int64))
            self.source = source
            self.found_at = time.perf_counter() - self.started
            logger.debug("lagrangian: incumbent %.6g from %s at %.3fs (LB %.6g)", cost,
                         source, self.found_at, self.bound)
            return True
        return False

    def offer_bound(self, value: float, u: np.ndarray) -> None:
        """Keep the bound ``value`` = L(u) (all columns, none fixed) when it is larger."""
        if value > self.bound:
            self.bound = value
            self.bound_u = u.copy()

    def lower_bound(self) -> float | None:
        """The reported bound: ``ceil(bound - 1e-6)`` with integer costs; None before one."""
        if not math.isfinite(self.bound):
            return None
        return float(math.ceil(self.bound - 1e-6)) if self.integral else float(self.bound)

    def proof_threshold(self) -> float:
        """The L at which the incumbent counts as proven (or within ``mip_rel_gap``)."""
        if not math.isfinite(self.cost):
            return math.inf
        thr = (self.cost - 1.0 + 2e-6 if self.integral
               else self.cost - 1e-9 * max(1.0, abs(self.cost)))
        if self.mip_rel_gap > 0:
            thr = min(thr, self.cost * (1.0 - self.mip_rel_gap))
        return thr

    def is_proven(self) -> bool:
        """Does the bound prove the incumbent optimal, or within ``mip_rel_gap``?"""
        lb = self.lower_bound()
        if lb is None or self.columns is None:
            return False
        if self.integral:
            if self.cost <= lb + 1e-9:
                return True
        elif self.cost <= lb + 1e-9 * max(1.0, abs(self.cost)):
            return True
        g = self.mip_rel_gap
        return g > 0 and self.cost > 0 and (self.cost - lb) / self.cost <= g


@dataclass
class Counters:
    """What a run reports besides its answer (the ``info`` of the placement)."""

    greedy_runs: int = 0
    refinements: int = 0
    restarts: int = 0
    lp_seconds: float = 0.0
    lp_status: str = ""
    lp_bound: float | None = None
    layers: dict | None = None
    layer_seconds: list = field(default_factory=list)


@dataclass(eq=False)
class Context:
    """One run: the problem, its options and arrays, incumbent, budget, random numbers."""

    problem: CoverageProblem
    opts: dict
    full: Arrays
    incumbent: Incumbent
    budget: Budget
    rng: np.random.Generator
    counters: Counters = field(default_factory=Counters)

    @classmethod
    def start(cls, problem: CoverageProblem, opts: dict, time_limit, seed) -> Context:
        rng = np.random.default_rng(seed)
        budget = Budget(time_limit, opts["max_iterations"])
        incumbent = Incumbent(problem.costs, integral_costs(problem), opts["mip_rel_gap"],
                              budget.started)
        return cls(problem, opts, Arrays.of(problem), incumbent, budget, rng)

    def check(self, steps: int = 0, iterations: bool = True) -> None:
        """Count ``steps`` iterations; raise :class:`~.budget.Stop` when the run is over
        (:meth:`Budget.check`)."""
        self.budget.check(self.incumbent, steps, iterations)

    def seed(self) -> int:
        """A seed for a kernel or a sub-search, drawn from the run's generator."""
        return int(self.rng.integers(0, 2**31 - 1))
