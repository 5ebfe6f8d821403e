"""The exact reductions of a :class:`~lpopt.problem.CoverageProblem`, and the one identical-row merge.

:func:`merge_identical_rows` is the only place identical rows are found, for clause
generation (which keeps each distinct clause once) and for :func:`reduce_problem` alike.
:func:`reduce_problem` drops rows with need 0, merges identical rows, drops rows that a
smaller row with at least the same need dominates and drops columns that cover nothing;
every step is exact and reported (docs/model.md, "Reductions").

>>> from lpopt.problem import CoverageProblem
>>> red = reduce_problem(CoverageProblem([[1, 1, 0], [1, 1, 0], [1, 1, 1], [0, 0, 0]],
...                                      need=[1, 1, 1, 0]))
>>> red.counts()["n_duplicate_rows"], red.counts()["n_dominated_rows"], red.problem.n_rows
(1, 1, 1)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ._lazy import njit
from .errors import InputError
from .problem import CoverageProblem, readonly

__all__ = ["Reduction", "reduce_problem", "merge_identical_rows", "RowMerger", "take_rows",
           "Component", "components", "FixedColumns", "fix_columns"]


def merge_identical_rows(indptr: np.ndarray, indices: np.ndarray):
    """Exact duplicate-row merge of a CSR 0/1 matrix with sorted rows.

    Returns
    -------
    keep : (R',) int64
        Index of the first occurrence of every distinct row, in increasing order.
    inverse : (R,) int64
        For every row, the position in ``keep`` of its representative.
    """
    n = indptr.shape[0] - 1
    if n == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    # Two independent random 64-bit hashes per row narrow the candidates; equal rows are then
    # confirmed exactly, so a hash collision can never merge two different rows.
    rng = np.random.default_rng(0x5EED)
    w1 = rng.integers(1, 2**63 - 1, size=int(indices.max(initial=0)) + 1, dtype=np.uint64)
    w2 = rng.integers(1, 2**63 - 1, size=w1.shape[0], dtype=np.uint64)
    h1, h2, lengths = _row_hashes(indptr, indices, w1, w2)
    order = np.lexsort((np.arange(n), h2, h1, lengths))
    a_rows, b_rows = order[1:], order[:-1]
    cand = np.flatnonzero((lengths[a_rows] == lengths[b_rows]) & (h1[a_rows] == h1[b_rows])
                          & (h2[a_rows] == h2[b_rows]))
    same = np.zeros(n - 1, bool)
    # Confirm every hash match entry by entry, all pairs at once.
    same[cand] = _rows_equal(indptr, indices, a_rows[cand], indptr, indices, b_rows[cand])
    # A row equal to its predecessor in the sorted order joins the predecessor's group; the
    # group's representative is its first (lowest-index) row because ties sort by index.
    group_start = np.ones(n, bool)
    group_start[1:] = ~same
    group_id = np.cumsum(group_start) - 1
    rep_sorted = order[group_start][group_id]
    rep = np.empty(n, np.int64)
    rep[order] = rep_sorted
    keep = np.flatnonzero(rep == np.arange(n))
    pos = np.full(n, -1, np.int64)
    pos[keep] = np.arange(keep.shape[0])
    inverse = pos[rep]
    return keep, inverse


def _row_hashes(indptr: np.ndarray, indices: np.ndarray, w1: np.ndarray, w2: np.ndarray):
    """Two independent random 64-bit hashes of every CSR row (0 for an empty row)."""
    n = indptr.shape[0] - 1
    lengths = np.diff(indptr)
    h1 = np.zeros(n, np.uint64)
    h2 = np.zeros(n, np.uint64)
    nz = lengths > 0
    if indices.size:
        starts = indptr[:-1][nz]
        with np.errstate(over="ignore"):
            h1[nz] = np.add.reduceat(w1[indices], starts)
            h2[nz] = np.add.reduceat(w2[indices] * w2[indices], starts)
    return h1, h2, lengths


def _rows_equal(ptr_a, idx_a, rows_a, ptr_b, idx_b, rows_b) -> np.ndarray:
    """Whether row ``rows_a[p]`` of matrix a equals row ``rows_b[p]`` of matrix b, for every
    pair p at once (entry by entry; rows sorted)."""
    len_a = ptr_a[rows_a + 1] - ptr_a[rows_a]
    len_b = ptr_b[rows_b + 1] - ptr_b[rows_b]
    same = len_a == len_b
    pairs = np.flatnonzero(same & (len_a > 0))
    if pairs.size:
        plen = len_a[pairs]
        seg = np.zeros(pairs.size + 1, np.int64)
        seg[1:] = np.cumsum(plen)
        offs = np.arange(seg[-1]) - np.repeat(seg[:-1], plen)
        pa = np.repeat(ptr_a[rows_a[pairs]], plen) + offs
        pb = np.repeat(ptr_b[rows_b[pairs]], plen) + offs
        same[pairs] = np.logical_and.reduceat(idx_a[pa] == idx_b[pb], seg[:-1])
    return same


@njit(cache=True)
def take_rows(indptr, indices, order):  # pragma: no cover - compiled
    """The CSR rows ``order`` of (indptr, indices), in that order, without an index temporary."""
    out_ptr = np.zeros(order.size + 1, np.int64)
    for i in range(order.size):
        r = order[i]
        out_ptr[i + 1] = out_ptr[i] + indptr[r + 1] - indptr[r]
    out_idx = np.empty(out_ptr[-1], indices.dtype)
    for i in range(order.size):
        r = order[i]
        out_idx[out_ptr[i]:out_ptr[i + 1]] = indices[indptr[r]:indptr[r + 1]]
    return out_ptr, out_idx


class RowMerger:
    """Incremental exact identical-row merge of 0/1 CSR rows that arrive in batches.

    Every batch of rows (sorted column indices per row) is merged into the distinct rows
    seen so far, so that the rows of a large matrix never have to be held all at once:
    memory is the distinct rows plus one batch. Each row comes with an order ``key`` (its
    position in the full matrix, e.g. ``(trajectory << 32) | start``), a ``count`` (how many
    rows it stands for) and a ``payload`` (an int64 carried with the first occurrence).
    :meth:`finish` returns the distinct rows ordered by their smallest key, with the summed
    counts and the payload of the smallest key: the same rows, order and multiplicities as
    :func:`merge_identical_rows` on the whole matrix at once, whatever the order and size of
    the batches (``tests/test_chunked_coverage.py``).

    Parameters
    ----------
    n_cols : int
        Number of columns (column indices lie in ``[0, n_cols)``).
    budget : callable, optional
        Called with the bytes the distinct rows are about to occupy whenever the store grows;
        may raise (clause generation checks them against the memory limit).
    """

    def __init__(self, n_cols: int, *, budget=None) -> None:
        rng = np.random.default_rng(0x5EED)
        self.n_cols = int(n_cols)
        self._w1 = rng.integers(1, 2**63 - 1, size=max(self.n_cols, 1), dtype=np.uint64)
        self._w2 = rng.integers(1, 2**63 - 1, size=max(self.n_cols, 1), dtype=np.uint64)
        self._budget = budget
        self._n = 0
        self._nnz = 0
        self._ptr = np.zeros(1, np.int64)
        self._idx = np.zeros(0, np.int32)
        self._h2 = np.zeros(0, np.uint64)
        self._key = np.zeros(0, np.int64)
        self._count = np.zeros(0, np.int64)
        self._payload = np.zeros(0, np.int64)
        self._sorted_h1 = np.zeros(0, np.uint64)  # h1 of every distinct row, ascending
        self._sorted_id = np.zeros(0, np.int64)

    @property
    def n_rows(self) -> int:
        """Distinct rows so far."""
        return self._n

    @property
    def nbytes(self) -> int:
        """Bytes held by the distinct rows and their lookup arrays."""
        return int(sum(a.nbytes for a in (self._ptr, self._idx, self._h2, self._key,
                                          self._count, self._payload, self._sorted_h1,
                                          self._sorted_id)))

    def _reserve(self, n_rows: int, nnz: int) -> None:
        """Grow the buffers (by half again) so that n_rows rows and nnz entries fit."""
        if n_rows + 1 > self._ptr.size or nnz > self._idx.size:
            rows_cap = max(n_rows + 1, int(self._ptr.size * 1.5))
            nnz_cap = max(nnz, int(self._idx.size * 1.5))
            if self._budget is not None:
                self._budget(rows_cap * 56 + nnz_cap * 4 + n_rows * 16)
            self._ptr = _grown(self._ptr, rows_cap, self._n + 1)
            self._idx = _grown(self._idx, nnz_cap, self._nnz)
            for name in ("_h2", "_key", "_count", "_payload"):
                setattr(self, name, _grown(getattr(self, name), rows_cap - 1, self._n))

    def add(self, indptr, indices, key, count=None, payload=None) -> np.ndarray:
        """Merge a batch of rows.

        Parameters
        ----------
        indptr : (B+1,) int and indices : (nnz,) int
            The batch as CSR, column indices sorted within each row.
        key : (B,) int64
            Order key of every row (distinct over all batches).
        count : (B,) int64, optional
            Rows each stands for (default 1).
        payload : (B,) int64, optional
            Carried with the row of the smallest key (default 0).

        Returns
        -------
        ids : (B,) int64
            The distinct row every batch row was merged into (ids in order of arrival;
            :meth:`finish` reorders them by key).
        """
        indptr = np.asarray(indptr, np.int64)
        indices = np.asarray(indices, np.int32)
        b = indptr.size - 1
        key = np.asarray(key, np.int64)
        count = np.ones(b, np.int64) if count is None else np.asarray(count, np.int64)
        payload = np.zeros(b, np.int64) if payload is None else np.asarray(payload, np.int64)
        if b == 0:
            return np.zeros(0, np.int64)
        if indices.size and (indices.min() < 0 or indices.max() >= self.n_cols):
            raise InputError(f"indices: must lie in [0, {self.n_cols}), "
                             f"got {indices.min()}..{indices.max()}")
        # 1. identical rows within the batch: one representative each, counts summed, the
        #    smallest key (and its payload) kept
        keep, inverse = merge_identical_rows(indptr, indices)
        g_count = np.bincount(inverse, weights=count, minlength=keep.size).astype(np.int64)
        g_key = np.full(keep.size, np.iinfo(np.int64).max, np.int64)
        np.minimum.at(g_key, inverse, key)
        first = np.flatnonzero(key == g_key[inverse])
        g_payload = np.zeros(keep.size, np.int64)
        g_payload[inverse[first]] = payload[first]
        h1, h2, lengths = _row_hashes(indptr, indices, self._w1, self._w2)
        h1, h2 = h1[keep], h2[keep]
        # 2. look every representative up among the distinct rows so far: candidates share
        #    h1, then h2, then the rows are compared entry by entry
        lo = np.searchsorted(self._sorted_h1, h1, side="left")
        hi = np.searchsorted(self._sorted_h1, h1, side="right")
        n_cand = hi - lo
        g_id = np.full(keep.size, -1, np.int64)
        if n_cand.any():
            pair_g = np.repeat(np.arange(keep.size), n_cand)
            offs = np.arange(pair_g.size) - np.repeat(np.cumsum(n_cand) - n_cand, n_cand)
            pair_old = self._sorted_id[np.repeat(lo, n_cand) + offs]
            ok = self._h2[pair_old] == h2[pair_g]
            pair_g, pair_old = pair_g[ok], pair_old[ok]
            ok = _rows_equal(indptr, indices, keep[pair_g],
                             self._ptr, self._idx, pair_old)
            g_id[pair_g[ok]] = pair_old[ok]  # distinct rows so far: at most one match each
        old = np.flatnonzero(g_id >= 0)
        if old.size:
            ids = g_id[old]
            self._count[ids] += g_count[old]
            better = g_key[old] < self._key[ids]
            self._key[ids[better]] = g_key[old[better]]
            self._payload[ids[better]] = g_payload[old[better]]
        new = np.flatnonzero(g_id < 0)
        if new.size:
            rows = keep[new]
            new_len = lengths[rows]
            self._reserve(self._n + new.size, self._nnz + int(new_len.sum()))
            sel_ptr, sel_idx = take_rows(indptr, indices, rows)
            self._idx[self._nnz:self._nnz + sel_idx.size] = sel_idx
            self._ptr[self._n + 1:self._n + 1 + new.size] = self._nnz + sel_ptr[1:]
            ids = np.arange(self._n, self._n + new.size, dtype=np.int64)
            self._h2[ids] = h2[new]
            self._key[ids] = g_key[new]
            self._count[ids] = g_count[new]
            self._payload[ids] = g_payload[new]
            order = np.argsort(h1[new], kind="stable")
            pos = np.searchsorted(self._sorted_h1, h1[new][order], side="right")
            self._sorted_h1 = np.insert(self._sorted_h1, pos, h1[new][order])
            self._sorted_id = np.insert(self._sorted_id, pos, ids[order])
            g_id[new] = ids
            self._n += new.size
            self._nnz += int(sel_idx.size)
        return g_id[inverse]

    def finish(self):
        """The distinct rows, ordered by their smallest key; the merger is empty afterwards.

        Returns
        -------
        indptr : (R+1,) int64 and indices : (nnz,) int32
            The distinct rows as CSR.
        key, count, payload : (R,) int64
            Smallest key, summed count and the payload of the smallest key of every row.
        """
        n, nnz = self._n, self._nnz
        key, count, payload = self._key[:n].copy(), self._count[:n].copy(), self._payload[:n].copy()
        if n > 1 and not np.all(key[1:] > key[:-1]):
            order = np.argsort(key, kind="stable")
            ptr, idx = take_rows(self._ptr[:n + 1], self._idx[:nnz], order)
            key, count, payload = key[order], count[order], payload[order]
        else:
            # already in key order (chunks merged in order): shrink the buffers in place
            # instead of copying them, so the end of a merge does not double its peak
            ptr, idx = self._ptr, self._idx
            self._ptr = self._idx = None
            ptr.resize(n + 1, refcheck=False)
            idx.resize(nnz, refcheck=False)
        out = (ptr, idx, key, count, payload)
        self.__init__(self.n_cols, budget=self._budget)  # the store is handed over: release it
        return out


def _grown(arr: np.ndarray, size: int, used: int) -> np.ndarray:
    """``arr`` enlarged to ``size`` entries, in place where the allocator can (realloc)."""
    if arr.base is None and arr.flags.owndata:
        arr.resize(size, refcheck=False)
        return arr
    out = np.zeros(size, arr.dtype)
    out[:used] = arr[:used]
    return out


@njit(cache=True)
def _dominated_rows(indptr, indices, need, n_cols):  # pragma: no cover - compiled
    """Rows that strictly contain a kept row whose need is at least theirs (rows distinct).

    Candidates for supersets of row s come from the posting list of s's rarest column,
    restricted (binary search; postings are filled in order of row size) to longer rows.
    A bit signature of every row (an exact bitset when n_cols <= 512, a column-mod-512
    filter otherwise) rejects almost every non-superset in a few word operations; the
    exact sorted-index check runs only on the survivors.
    """
    n_rows = indptr.size - 1
    size = indptr[1:] - indptr[:-1]
    n_words = min(8, max(1, (n_cols + 63) // 64))
    n_bits = 64 * n_words
    exact_sig = n_cols <= n_bits
    sig = np.zeros((n_rows, n_words), dtype=np.uint64)
    for r in range(n_rows):
        for k in range(indptr[r], indptr[r + 1]):
            b = indices[k] % n_bits
            sig[r, b // 64] |= np.uint64(1) << np.uint64(b % 64)
    counts = np.zeros(n_cols + 1, dtype=np.int64)
    for k in range(indices.size):
        counts[indices[k] + 1] += 1
    col_ptr = np.cumsum(counts)
    fill = col_ptr[:-1].copy()
    col_rows = np.empty(indices.size, dtype=np.int64)
    for r in np.argsort(size, kind="mergesort"):
        for k in range(indptr[r], indptr[r + 1]):
            c = indices[k]
            col_rows[fill[c]] = r
            fill[c] += 1
    drop = np.zeros(n_rows, dtype=np.bool_)
    for s in range(n_rows):
        # A dropped row never needs to act: whatever it dominates, its dominator does too.
        if drop[s] or size[s] == 0 or need[s] > size[s]:
            continue
        best = indices[indptr[s]]
        for k in range(indptr[s] + 1, indptr[s + 1]):
            c = indices[k]
            if col_ptr[c + 1] - col_ptr[c] < col_ptr[best + 1] - col_ptr[best]:
                best = c
        lo = col_ptr[best]
        hi = col_ptr[best + 1]
        while lo < hi:  # first posting whose row is longer than s
            mid = (lo + hi) // 2
            if size[col_rows[mid]] <= size[s]:
                lo = mid + 1
            else:
                hi = mid
        for p in range(lo, col_ptr[best + 1]):
            r = col_rows[p]
            if drop[r] or need[r] > need[s]:
                continue
            passes = True
            for w in range(n_words):
                if sig[s, w] & ~sig[r, w]:
                    passes = False
                    break
            if not passes:
                continue
            contained = True
            if not exact_sig:
                lo0 = indptr[r]
                hi0 = indptr[r + 1]
                for k in range(indptr[s], indptr[s + 1]):
                    c = indices[k]
                    a = lo0
                    b = hi0
                    while a < b:
                        mid = (a + b) // 2
                        if indices[mid] < c:
                            a = mid + 1
                        else:
                            b = mid
                    if a == hi0 or indices[a] != c:
                        contained = False
                        break
                    lo0 = a + 1  # both index lists are sorted
            if contained:
                drop[r] = True
    return drop


@njit(cache=True)
def _dominated_cols(col_ptr, col_rows, row_ptr, row_cols, need, costs, frozen):  # pragma: no cover - compiled
    """Columns removable by multicover dominance, decided one by one in a fixed order.

    Column j goes when at least ``max_{i in j} need_i`` other columns still present each
    contain every row of j and cost no more than j (see :func:`reduce_problem`, Notes).
    Columns are visited by increasing size, then index; a removed column never counts as
    a dominator afterwards, so each removal is exact for the problem left at that point.
    Columns with ``frozen`` set (they cover a row that cannot be met) are never removed.
    Candidates for j come from the row of j with the fewest columns; containment is an
    exact merge of the two sorted row lists.
    """
    n_cols = col_ptr.size - 1
    size = col_ptr[1:] - col_ptr[:-1]
    row_len = row_ptr[1:] - row_ptr[:-1]
    removed = np.zeros(n_cols, dtype=np.bool_)
    order = np.argsort(size, kind="mergesort")
    for t in range(n_cols):
        j = order[t]
        a0 = col_ptr[j]
        a1 = col_ptr[j + 1]
        if a1 == a0 or frozen[j]:
            continue
        bmax = 0
        rare = col_rows[a0]
        for p in range(a0, a1):
            i = col_rows[p]
            if need[i] > bmax:
                bmax = need[i]
            if row_len[i] < row_len[rare]:
                rare = i
        if bmax == 0:
            continue
        found = 0
        for q in range(row_ptr[rare], row_ptr[rare + 1]):
            k = row_cols[q]
            if k == j or removed[k] or size[k] < a1 - a0 or costs[k] > costs[j]:
                continue
            # is every row of j a row of k? (both sorted)
            b = col_ptr[k]
            b1 = col_ptr[k + 1]
            ok = True
            for p in range(a0, a1):
                i = col_rows[p]
                while b < b1 and col_rows[b] < i:
                    b += 1
                if b == b1 or col_rows[b] != i:
                    ok = False
                    break
            if ok:
                found += 1
                if found >= bmax:
                    break
        if found >= bmax:
            removed[j] = True
    return removed


def _rows_round(mat, need, row_ids):
    """One row pass on the live sub-matrix: need-0 rows, identical rows, dominated rows.

    Returns the kept positions (into ``row_ids``), their needs and the three counts.
    """
    live = np.flatnonzero(need > 0)
    n_zero = need.size - live.size
    sub_live = mat[live]
    keep, inverse = merge_identical_rows(sub_live.indptr.astype(np.int64),
                                         sub_live.indices.astype(np.int64))
    live_need = need[live].astype(np.int64)
    rneed = np.zeros(keep.size, dtype=np.int64)
    np.maximum.at(rneed, inverse, live_need)
    best = np.flatnonzero(live_need == rneed[inverse])  # rows at their group's maximum
    first = np.full(keep.size, live.size, dtype=np.int64)
    np.minimum.at(first, inverse[best], best)
    reps = live[first] if keep.size else np.zeros(0, dtype=np.int64)
    n_dup = live.size - reps.size
    if reps.size:
        sub = mat[reps]
        drop = _dominated_rows(sub.indptr.astype(np.int64), sub.indices.astype(np.int64),
                               rneed, mat.shape[1])
    else:
        drop = np.zeros(0, dtype=bool)
    return reps[~drop], rneed[~drop], int(n_zero), int(n_dup), int(drop.sum())


def reduce_problem(problem: CoverageProblem, *, columns: bool = False,
                   max_rounds: int = 10) -> Reduction:
    """Apply the exact reductions to ``problem`` (docs/model.md, "Reductions"); report before/after counts.

    Row pass: rows with need 0 are dropped (always satisfied); identical rows are merged
    keeping the largest need; a row that is a strict superset of another row whose need
    is the same or larger is dropped (covering the smaller row ``b`` times covers the
    larger one ``b`` times); columns that then cover no row are dropped. With
    ``columns=True`` a column pass follows: column ``j`` is dropped when at least
    ``max_{i in j} need_i`` other columns each cover every row of ``j`` at no higher cost
    (multicover column dominance), and the row and column passes alternate until neither
    removes anything (at most ``max_rounds`` rounds). The column pass is off by default:
    it is exact, but the heuristics then run on a different (smaller) problem, and on the
    seed's 70 m corridor it leaves 20 rows x 19 columns on which even the seed's greedy
    is optimal, so the tables' greedy columns would stop being the seed's greedy on the
    seed's problem. The exact path at scale (``experiments/bench_certified.py``) turns it
    on. Rows that cannot be covered (need > size) are kept, never used to drop another
    row, and their columns are never dropped, so the INFEASIBLE message still names them.

    Every feasible placement of the reduced problem, mapped back with
    :meth:`Reduction.to_original`, is feasible for ``problem`` with the same cost, and
    both optima are equal.

    Returns
    -------
    Reduction

    Notes
    -----
    **Column dominance with needs.** With binary ``x`` and ``need > 1``, ``j subset of k``
    and ``c_k <= c_j`` do *not* make ``j`` removable: an optimum may need both (a row
    ``{j, k}`` with need 2). What is exact: if ``t >= max_{i in j} need_i`` columns
    ``k_1..k_t`` each contain every row of ``j`` and cost at most ``c_j``, take an optimum
    ``x*`` with ``j``. If some ``k_s`` is not in ``x*``, ``x* - j + k_s`` covers every row
    at least as often (``k_s`` has all of ``j``'s rows) at no higher cost. If all are in
    ``x*``, every row ``i`` of ``j`` has ``t >= need_i`` selected columns besides ``j``, so
    ``x* - j`` is feasible and cheaper. Either way an optimum without ``j`` exists. With
    need 1 everywhere this is the classic rule (one dominator). Columns are decided one at
    a time against the columns still present, so chains and identical columns are safe.

    Superset search (numba): each row is tested only against the longer rows that
    contain its rarest column, first by a bit signature (a few word operations, exact
    when ``n_cols <= 512``), then by an exact sorted-index check; about
    ``O(sum_r |posting(rarest(r))|)`` word operations, never a false drop. The column pass
    is the same idea on the transpose: ``O(sum_j |row(rarest(j))| x |j|)``.
    """
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, (int, np.integer)) \
            or max_rounds < 1:
        raise InputError(f"max_rounds: must be an integer >= 1, got {max_rounds!r}")
    mat = problem.matrix
    row_ids = np.arange(problem.n_rows, dtype=np.int64)
    col_ids = np.arange(problem.n_cols, dtype=np.int64)
    need = problem.need.astype(np.int64)
    costs = problem.costs
    n_zero = n_dup = n_dom = n_dom_cols = n_empty = 0
    rounds = 0
    while True:
        rounds += 1
        if not mat.has_sorted_indices:
            mat = mat.copy()
            mat.sort_indices()
        kept, kneed, z, d, dom = _rows_round(mat, need, row_ids)
        n_zero += z
        n_dup += d
        n_dom += dom
        mat = mat[kept]
        row_ids = row_ids[kept]
        need = kneed
        used = np.flatnonzero(np.bincount(mat.indices, minlength=mat.shape[1]) > 0)
        n_empty += mat.shape[1] - used.size
        mat = mat[:, used]
        col_ids = col_ids[used]
        costs = costs[used]
        if not columns or rounds >= max_rounds or mat.shape[1] == 0:
            break
        csc = sp.csc_matrix(mat)
        csc.sort_indices()
        mat = sp.csr_matrix(mat)
        mat.sort_indices()
        row_len = np.diff(mat.indptr)
        bad_rows = np.flatnonzero(need > row_len)
        frozen = np.zeros(mat.shape[1], dtype=bool)
        if bad_rows.size:
            frozen[np.unique(mat[bad_rows].indices)] = True
        removed = _dominated_cols(csc.indptr.astype(np.int64), csc.indices.astype(np.int64),
                                  mat.indptr.astype(np.int64), mat.indices.astype(np.int64),
                                  need, np.ascontiguousarray(costs, dtype=np.float64), frozen)
        n_rm = int(removed.sum())
        if n_rm == 0:
            break
        n_dom_cols += n_rm
        keep_c = np.flatnonzero(~removed)
        mat = mat[:, keep_c]
        col_ids = col_ids[keep_c]
        costs = costs[keep_c]
    reduced = CoverageProblem(mat, need, costs, name=problem.name)
    return Reduction(
        problem=reduced,
        column_map=readonly(col_ids.astype(np.int64)),
        row_map=readonly(row_ids.astype(np.int64)),
        n_rows_before=problem.n_rows,
        n_rows_after=reduced.n_rows,
        n_cols_before=problem.n_cols,
        n_cols_after=reduced.n_cols,
        n_zero_need_rows=int(n_zero),
        n_duplicate_rows=int(n_dup),
        n_dominated_rows=int(n_dom),
        n_empty_cols=int(n_empty),
        n_dominated_cols=int(n_dom_cols),
        n_rounds=int(rounds),
    )


@dataclass(frozen=True, eq=False)
class Reduction:
    """Result of :func:`reduce_problem`.

    Attributes
    ----------
    problem : CoverageProblem
        The reduced problem.
    column_map : ndarray of int, shape (problem.n_cols,)
        Original column index of every reduced column.
    row_map : ndarray of int, shape (problem.n_rows,)
        Original index of the row kept for every reduced row (for merged duplicates, a row
        with the largest need).
    n_rows_before, n_rows_after, n_cols_before, n_cols_after : int
        Sizes before and after.
    n_zero_need_rows, n_duplicate_rows, n_dominated_rows, n_empty_cols, n_dominated_cols : int
        How many rows/columns each reduction removed (summed over the rounds).
    n_rounds : int
        Row passes done (the row and column passes alternate until neither removes
        anything).
    """

    problem: CoverageProblem
    column_map: np.ndarray
    row_map: np.ndarray
    n_rows_before: int
    n_rows_after: int
    n_cols_before: int
    n_cols_after: int
    n_zero_need_rows: int
    n_duplicate_rows: int
    n_dominated_rows: int
    n_empty_cols: int
    n_dominated_cols: int = 0
    n_rounds: int = 1

    def to_original(self, selected) -> np.ndarray:
        """Map reduced column indices (array of int) to sorted original column indices."""
        sel = np.asarray(selected, dtype=np.int64).ravel()
        if sel.size and (sel.min() < 0 or sel.max() >= self.column_map.size):
            raise InputError(f"selected: reduced column indices must lie in "
                             f"[0, {self.column_map.size}), got {sel.min()}..{sel.max()}")
        return np.sort(self.column_map[sel])

    def counts(self) -> dict[str, int]:
        """Before/after and per-reduction counts as a plain dict (for logs and JSON)."""
        return {k: getattr(self, k) for k in (
            "n_rows_before", "n_rows_after", "n_cols_before", "n_cols_after",
            "n_zero_need_rows", "n_duplicate_rows", "n_dominated_rows", "n_empty_cols",
            "n_dominated_cols", "n_rounds")}


@dataclass(frozen=True, eq=False)
class Component:
    """One independent part of a problem: its rows, its columns and its sub-problem.

    Attributes
    ----------
    problem : CoverageProblem
        ``problem.matrix[rows][:, cols]`` with those rows' needs and columns' costs.
    rows, cols : ndarray of int
        Indices of the component's rows and columns in the parent problem (sorted).
    """

    problem: CoverageProblem
    rows: np.ndarray
    cols: np.ndarray


def components(problem: CoverageProblem) -> list[Component]:
    """Connected components of the row-column graph, largest first (ties by first row).

    Rows ``i`` and columns ``j`` are the nodes, ``A_ij = 1`` the edges. No row of one
    component shares a column with another, so the multicover splits into independent
    multicovers: a placement is feasible iff its part in every component is, its cost is
    the sum of the parts' costs, the optimum is the sum of the components' optima and a
    lower bound is the sum of the components' lower bounds. Columns that cover no row
    form no component (an optimum never takes them).

    >>> from lpopt.problem import CoverageProblem
    >>> [c.cols.tolist() for c in components(CoverageProblem([[1, 1, 0, 0], [0, 0, 1, 0]]))]
    [[0, 1], [2]]
    """
    m, n = problem.n_rows, problem.n_cols
    if m == 0:
        return []
    mat = problem.matrix
    rows_of = np.repeat(np.arange(m, dtype=np.int64), np.diff(mat.indptr))
    graph = sp.coo_matrix((np.ones(mat.nnz, dtype=np.int8), (rows_of, m + mat.indices)),
                          shape=(m + n, m + n))
    n_comp, label = connected_components(graph, directed=False)
    row_label = label[:m]
    col_label = label[m:]
    col_used = np.bincount(mat.indices, minlength=n) > 0
    r_order = np.argsort(row_label, kind="stable")
    r_groups, r_start = np.unique(row_label[r_order], return_index=True)
    used_cols = np.flatnonzero(col_used)
    c_order = used_cols[np.argsort(col_label[used_cols], kind="stable")]
    c_groups, c_start = np.unique(col_label[c_order], return_index=True)
    r_split = np.split(r_order, r_start[1:])
    c_split = dict(zip(c_groups.tolist(), np.split(c_order, c_start[1:])))
    out = []
    for g, rows in zip(r_groups.tolist(), r_split):
        rows = np.sort(rows)
        cols = np.sort(c_split.get(g, np.zeros(0, dtype=np.int64)))
        sub = CoverageProblem(mat[rows][:, cols], problem.need[rows], problem.costs[cols],
                              name=problem.name)
        out.append(Component(sub, readonly(rows), readonly(cols)))
    out.sort(key=lambda c: (-c.problem.nnz, int(c.rows[0])))
    return out


@dataclass(frozen=True)
class FixedColumns:
    """A problem with some columns forced into the placement (markers already installed).

    Attributes
    ----------
    problem : CoverageProblem
        The rows the fixed columns leave short, with need reduced by the covers the fixed
        columns give, over the other columns (costs and name kept).
    rows : (R',) int64
        Original row of every remaining row.
    cols : (C',) int64
        Original column of every remaining column.
    fixed : (F,) int64
        The fixed columns (sorted, distinct).
    """

    problem: CoverageProblem
    rows: np.ndarray
    cols: np.ndarray
    fixed: np.ndarray

    def to_original(self, selected) -> np.ndarray:
        """Columns of the original problem: ``cols[selected]`` and the fixed ones, sorted."""
        sel = np.asarray(selected, dtype=np.int64)
        return np.unique(np.concatenate([self.cols[sel], self.fixed]))

    @property
    def n_rows_satisfied(self) -> int:
        """Rows with need > 0 that the fixed columns alone satisfy."""
        return int(self._n_satisfied)


def fix_columns(problem: CoverageProblem, fixed) -> FixedColumns:
    """Force ``fixed`` columns into every placement: cost 0, need and rows reduced.

    A row's need drops by the number of fixed columns covering it; rows left with need 0
    (satisfied already) are removed and so are the fixed columns. A placement of the
    result plus the fixed columns is feasible for ``problem`` exactly when the result's
    placement is feasible for the result (:meth:`FixedColumns.to_original`), and the cost
    of the added columns is the result's objective.

    >>> fx = fix_columns(CoverageProblem([[1, 1, 0], [0, 1, 1], [0, 0, 1]]), [0])
    >>> fx.rows.tolist(), fx.cols.tolist(), fx.to_original([1]).tolist()
    ([1, 2], [1, 2], [0, 2])
    """
    fixed = np.unique(np.asarray(fixed, dtype=np.int64).reshape(-1))
    if fixed.size and (fixed[0] < 0 or fixed[-1] >= problem.n_cols):
        raise InputError(f"fixed columns must lie in [0, {problem.n_cols}), got "
                         f"{fixed[0]}..{fixed[-1]}")
    chosen = np.zeros(problem.n_cols, np.int64)
    chosen[fixed] = 1
    indptr = problem.matrix.indptr
    row_of = np.repeat(np.arange(problem.n_rows), np.diff(indptr))
    cover = np.bincount(row_of, weights=chosen[problem.matrix.indices],
                        minlength=problem.n_rows).astype(np.int64)
    need = problem.need - cover
    rows = np.flatnonzero(need > 0)
    cols = np.flatnonzero(chosen == 0)
    sub = problem.matrix[rows][:, cols]
    mult = None if problem.multiplicity is None else problem.multiplicity[rows]
    out = CoverageProblem(sub, np.maximum(need[rows], 0), problem.costs[cols],
                          name=problem.name, multiplicity=mult)
    fx = FixedColumns(out, readonly(rows.astype(np.int64)), readonly(cols.astype(np.int64)),
                      readonly(fixed))
    object.__setattr__(fx, "_n_satisfied", int(((problem.need > 0) & (need <= 0)).sum()))
    return fx
