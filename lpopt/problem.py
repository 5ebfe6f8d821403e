"""The set-multicover problem every solver works on, and the independent feasibility checker.

A :class:`CoverageProblem` is a sparse 0/1 matrix ``A`` (rows = clauses, columns = candidate
landmark locations), an integer need ``b`` per row and a positive cost ``c`` per column. A
placement ``a`` (a set of columns) is feasible when every row ``i`` has at least ``b_i`` of its
columns selected; the solvers minimise ``c . a``.

:func:`check_feasible` is the single independent checker every test uses: it counts covers
with plain numpy on the raw CSR arrays and shares no code with any solver. The exact
reductions are in :mod:`lpopt.reduce`, the ``.npz`` file format in :mod:`lpopt.problem_io`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from .checks import check_cover_n
from .errors import InputError

__all__ = ["CoverageProblem", "FeasibilityReport", "check_feasible"]

logger = logging.getLogger(__name__)

def readonly(arr: np.ndarray) -> np.ndarray:
    """A read-only view of ``arr`` (contiguous); ``arr`` itself stays as it was.

    Setting the flag on ``arr`` itself froze whoever else held it: ``CoverageProblem(m,
    costs=c)`` made ``c`` read-only, the solvers' own cost arrays among them when they
    built a sub-problem from them.
    """
    view = np.ascontiguousarray(arr).view()
    view.flags.writeable = False
    return view


def _as_csr_01(matrix, name: str) -> sp.csr_matrix:
    if sp.issparse(matrix):
        mat = sp.csr_matrix(matrix, copy=True)  # never alias (and sort) the caller's arrays
    else:
        try:
            dense = np.asarray(matrix)
        except Exception as exc:  # noqa: BLE001 - anything unconvertible is bad input
            raise InputError(f"{name}: must be a 2-D 0/1 array or scipy.sparse matrix, "
                             f"got {type(matrix).__name__}") from exc
        if dense.ndim != 2:
            raise InputError(f"{name}: must be 2-D (rows = clauses, columns = candidates), "
                             f"got an array of shape {dense.shape}")
        if dense.dtype == object or not (np.issubdtype(dense.dtype, np.number)
                                         or dense.dtype == bool):
            raise InputError(f"{name}: must hold numbers 0/1, got dtype {dense.dtype}")
        mat = sp.csr_matrix(dense)
    if mat.ndim != 2:
        raise InputError(f"{name}: must be 2-D, got shape {mat.shape}")
    if mat.dtype != bool and not np.issubdtype(mat.dtype, np.number):
        raise InputError(f"{name}: must hold numbers 0/1, got dtype {mat.dtype}")
    if np.iscomplexobj(mat.data):
        raise InputError(f"{name}: must hold real 0/1 values, got complex dtype {mat.dtype}")
    mat.sum_duplicates()
    data = mat.data
    if data.dtype != bool:
        bad = ~((data == 0) | (data == 1))
        if bad.any():
            raise InputError(f"{name}: every entry must be 0 or 1 (duplicate entries count "
                             f"twice), got {data[bad][0]!r}")
    mat.eliminate_zeros()
    mat.sort_indices()
    out = sp.csr_matrix(
        (np.ones(mat.nnz, dtype=bool), mat.indices.astype(np.int64), mat.indptr.astype(np.int64)),
        shape=mat.shape,
    )
    for arr in (out.data, out.indices, out.indptr):
        arr.flags.writeable = False
    return out


def _as_vector(values, length: int, name: str, *, integer: bool) -> np.ndarray:
    try:   # a copy: the problem must not change when the caller's array does
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: must be a 1-D array of numbers, got {values!r:.80}") from exc
    if arr.ndim == 0:
        arr = np.full(length, float(arr))
    if arr.ndim != 1 or arr.shape[0] != length:
        raise InputError(f"{name}: must have shape ({length},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        first = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise InputError(f"{name}: must be finite, got {arr[first]} at index {first}")
    if integer:
        if np.any(arr != np.round(arr)):
            first = int(np.flatnonzero(arr != np.round(arr))[0])
            raise InputError(f"{name}: must be integers, got {arr[first]} at index {first}")
        return arr.astype(np.int64)
    return arr


@dataclass(frozen=True, eq=False)
class CoverageProblem:
    """A set-multicover instance: rows (clauses) to cover ``need`` times by columns.

    Parameters
    ----------
    matrix : scipy.sparse matrix or array_like, shape (n_rows, n_cols)
        0/1 (or bool) coverage matrix: ``matrix[i, j] = 1`` when column ``j`` (a candidate
        location) covers row ``i`` (a clause). Stored as canonical read-only CSR bool.
    need : array_like of int, shape (n_rows,), optional
        How many selected columns each row needs, ``>= 0``. Default 1 for every row.
    costs : array_like of float, shape (n_cols,), optional
        Cost of each column, ``> 0`` and finite. Default 1 (count the landmarks).
    name : str, keyword-only
        Label used in messages and results.
    multiplicity : array_like of int, shape (n_rows,), keyword-only, optional
        How many identical raw rows each row stands for (``>= 1``; default 1 each). Only
        the seed's greedy (``seed-greedy``) reads it: it scores a column by the raw rows it
        covers, identical clauses counted each time. Every other method, the feasibility
        check and the optimum are the same whatever it holds.

    Raises
    ------
    InputError
        If the matrix is not 2-D 0/1, or ``need``/``costs`` have the wrong shape or values.

    Notes
    -----
    A row whose need exceeds its number of columns cannot be covered; it is kept (the
    solvers report INFEASIBLE and name it) rather than rejected here, so a generator can
    build the problem first and report afterwards.

    Examples
    --------
    >>> p = CoverageProblem([[1, 1, 0], [0, 1, 1]])
    >>> p.n_rows, p.n_cols, p.nnz
    (2, 3, 4)
    """

    matrix: sp.csr_matrix
    need: np.ndarray | None = None
    costs: np.ndarray | None = None
    name: str = field(default="", kw_only=True)
    multiplicity: np.ndarray | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        mat = _as_csr_01(self.matrix, "matrix")
        n_rows, n_cols = mat.shape
        need = (np.ones(n_rows, dtype=np.int64) if self.need is None
                else _as_vector(self.need, n_rows, "need", integer=True))
        if need.size and need.min() < 0:
            first = int(np.argmin(need))
            raise InputError(f"need: must be >= 0, got {need[first]} for row {first}")
        costs = (np.ones(n_cols, dtype=float) if self.costs is None
                 else _as_vector(self.costs, n_cols, "costs", integer=False))
        if costs.size and costs.min() <= 0:
            first = int(np.argmin(costs))
            raise InputError(f"costs: must be > 0, got {costs[first]} for column {first}")
        if not isinstance(self.name, str):
            raise InputError(f"name: must be a string, got {self.name!r}")
        object.__setattr__(self, "matrix", mat)
        object.__setattr__(self, "need", readonly(need))
        object.__setattr__(self, "costs", readonly(costs))
        if self.multiplicity is not None:
            mult = _as_vector(self.multiplicity, n_rows, "multiplicity", integer=True)
            if mult.size and mult.min() < 1:
                first = int(np.argmin(mult))
                raise InputError(f"multiplicity: must be >= 1, got {mult[first]} for row {first}")
            object.__setattr__(self, "multiplicity", readonly(mult))

    def __repr__(self) -> str:
        label = f"{self.name!r}, " if self.name else ""
        return (f"CoverageProblem({label}n_rows={self.n_rows}, n_cols={self.n_cols}, "
                f"nnz={self.nnz}, max_need={int(self.need.max()) if self.n_rows else 0})")

    @property
    def n_rows(self) -> int:
        """Number of rows (clauses)."""
        return int(self.matrix.shape[0])

    @property
    def n_cols(self) -> int:
        """Number of columns (candidate locations)."""
        return int(self.matrix.shape[1])

    @property
    def nnz(self) -> int:
        """Number of ones in the matrix."""
        return int(self.matrix.nnz)

    @cached_property
    def row_sizes(self) -> np.ndarray:
        """Number of columns covering each row, int array of shape (n_rows,)."""
        return readonly(np.diff(self.matrix.indptr))

    @cached_property
    def col_sizes(self) -> np.ndarray:
        """Number of rows each column covers, int array of shape (n_cols,)."""
        return readonly(np.bincount(self.matrix.indices, minlength=self.n_cols))

    @cached_property
    def csc(self) -> sp.csc_matrix:
        """The matrix in CSC form (column-wise access), cached, read-only."""
        out = self.matrix.tocsc()
        out.sort_indices()
        for arr in (out.data, out.indices, out.indptr):
            arr.flags.writeable = False
        return out

    @property
    def has_unit_costs(self) -> bool:
        """True when every column costs exactly 1."""
        return bool(np.all(self.costs == 1.0))

    def uncoverable_rows(self) -> np.ndarray:
        """Rows whose need exceeds their number of columns, sorted int array."""
        return np.flatnonzero(self.need > self.row_sizes)

    def with_cover(self, n: int, *, strict: bool = False) -> tuple[CoverageProblem, int]:
        """The same rows with need ``min(n, |row|)`` (the cover factor of the seed).

        Parameters
        ----------
        n : int
            Cover factor, ``>= 1``.
        strict : bool, keyword-only
            If True, rows with fewer than ``n`` columns keep need ``n`` and make the problem
            INFEASIBLE (the solvers name the first such row) instead of being capped.

        Returns
        -------
        problem : CoverageProblem
            The new problem (costs and name unchanged).
        n_capped : int
            Number of rows with ``0 < |row| < n`` whose need was capped (or, with
            ``strict``, left uncoverable). Rows with no column at all keep need ``n`` in
            either mode: an empty clause means no placement meets the bound and must never
            disappear silently.
        """
        n = check_cover_n(n)
        sizes = self.row_sizes
        short = (sizes > 0) & (sizes < n)
        need = np.full(self.n_rows, int(n), dtype=np.int64)
        if not strict:
            need[short] = sizes[short]
        return (CoverageProblem(self.matrix, need, self.costs, name=self.name,
                                multiplicity=self.multiplicity), int(short.sum()))

    def unit_costs(self) -> CoverageProblem:
        """The same problem with every column cost set to 1."""
        return CoverageProblem(self.matrix, self.need, None, name=self.name,
                               multiplicity=self.multiplicity)

    @property
    def row_multiplicity(self) -> np.ndarray:
        """:attr:`multiplicity`, or ones when it is not set; int64 array, shape (n_rows,)."""
        if self.multiplicity is None:
            return readonly(np.ones(self.n_rows, dtype=np.int64))
        return self.multiplicity

@dataclass(frozen=True)
class FeasibilityReport:
    """Outcome of :func:`check_feasible`.

    Attributes
    ----------
    ok : bool
        True when every row is covered at least ``need`` times.
    n_violated : int
        Number of rows covered fewer than ``need`` times.
    first_violated : int or None
        Index of the first such row.
    shortfall : int
        Total missing covers, ``sum_i max(0, need_i - cover_i)``.
    """

    ok: bool
    n_violated: int
    first_violated: int | None
    shortfall: int

    def __bool__(self) -> bool:
        return self.ok


def check_feasible(problem: CoverageProblem, selected) -> FeasibilityReport:
    """Count, row by row, how many selected columns cover it and compare with the need.

    Written on purpose without any solver code: it walks the raw CSR arrays.

    Parameters
    ----------
    problem : CoverageProblem
    selected : array_like of int, shape (k,)
        0-based column indices; must be distinct and in ``[0, n_cols)``.

    Returns
    -------
    FeasibilityReport

    Raises
    ------
    InputError
        If ``selected`` is not 1-D integer, has duplicates or an index out of range.
    """
    sel = np.asarray(selected if selected is not None else [], dtype=float).ravel()
    if sel.size and (np.any(sel != np.round(sel))):
        raise InputError(f"selected: must be integer column indices, got {sel[:5]}")
    sel = sel.astype(np.int64)
    if sel.size and (sel.min() < 0 or sel.max() >= problem.n_cols):
        raise InputError(f"selected: column indices must lie in [0, {problem.n_cols}), "
                         f"got {sel.min()}..{sel.max()}")
    if np.unique(sel).size != sel.size:
        raise InputError("selected: column indices must be distinct")
    chosen = np.zeros(problem.n_cols, dtype=np.int64)
    chosen[sel] = 1
    indptr = problem.matrix.indptr
    row_of_entry = np.repeat(np.arange(problem.n_rows), np.diff(indptr))
    cover = np.bincount(row_of_entry, weights=chosen[problem.matrix.indices],
                        minlength=problem.n_rows).astype(np.int64)
    missing = np.maximum(problem.need - cover, 0)
    bad = np.flatnonzero(missing)
    return FeasibilityReport(
        ok=bad.size == 0,
        n_violated=int(bad.size),
        first_violated=int(bad[0]) if bad.size else None,
        shortfall=int(missing.sum()),
    )


