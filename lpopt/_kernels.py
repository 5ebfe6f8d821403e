"""Compiled kernels of the clause generator (numba).

Kept apart from :mod:`lpopt.coverage` so that the pure-Python reference there stays readable
and so that importing the package does not trigger compilation.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["violation_steps", "window_unions", "covariance_trace"]


@njit(cache=True)
def _scalar_updates(P, meas_h, meas_var, lo, hi, Ph):
    # One sequential scalar Kalman update per row lo..hi-1: equal to the stacked matrix
    # update when the measurement noise is diagonal, and needs no matrix inverse.
    for m in range(lo, hi):
        h = meas_h[m]
        for i in range(5):
            s = 0.0
            for l in range(5):
                s += P[i, l] * h[l]
            Ph[i] = s
        den = meas_var[m]
        for i in range(5):
            den += h[i] * Ph[i]
        inv = 1.0 / den
        for i in range(5):
            for j in range(i, 5):
                v = P[i, j] - Ph[i] * Ph[j] * inv
                P[i, j] = v
                P[j, i] = v


@njit(cache=True)
def _offdiag_terms(F, ei, ej, ev):
    # The entries of F - I; a unicycle F has 7 of them, so the predict below costs
    # about 70 multiply-adds instead of the 250 of a dense F P F^T.
    n = 0
    for i in range(5):
        for j in range(5):
            e = F[i, j] - (1.0 if i == j else 0.0)
            if e != 0.0:
                ei[n] = i
                ej[n] = j
                ev[n] = e
                n += 1
    return n


@njit(cache=True)
def _predict(P, Q, ei, ej, ev, n_terms, tmp):
    # P <- F P F^T + Q with F = I + E: tmp = P + E P, then P = tmp + tmp E^T + Q.
    for i in range(5):
        for j in range(5):
            tmp[i, j] = P[i, j]
    for t in range(n_terms):
        i = ei[t]
        j = ej[t]
        e = ev[t]
        for c in range(5):
            tmp[i, c] += e * P[j, c]
    for i in range(5):
        for j in range(5):
            P[i, j] = tmp[i, j] + Q[i, j]
    for t in range(n_terms):
        i = ei[t]
        j = ej[t]
        e = ev[t]
        for r in range(5):
            P[r, i] += e * tmp[r, j]


@njit(cache=True)
def _predict_update(P, F, Q, meas_h, meas_var, lo, hi, tmp, Ph):
    # Dense-F variant for callers that apply one trajectory once (verification).
    for i in range(5):
        for j in range(5):
            s = 0.0
            for l in range(5):
                s += F[i, l] * P[l, j]
            tmp[i, j] = s
    for i in range(5):
        for j in range(i, 5):
            s = Q[i, j]
            for l in range(5):
                s += tmp[i, l] * F[j, l]
            P[i, j] = s
            P[j, i] = s
    _scalar_updates(P, meas_h, meas_var, lo, hi, Ph)


@njit(cache=True)
def _lambda_max_xy(P):
    a = P[0, 0]
    c = P[1, 1]
    b = P[0, 1]
    half = 0.5 * (a - c)
    return 0.5 * (a + c) + np.sqrt(half * half + b * b)


@njit(cache=True)
def violation_steps(F, Q, meas_ptr, meas_h, meas_var, P0, is_start, xi2):
    """For every start q (``is_start[q]``), the first step k > q with f(P_k)^2 > xi2.

    All active starts are propagated together step by step (they share F_k, Q_k and the
    measurement rows of step k).

    Parameters
    ----------
    F, Q : (K, 5, 5) float64
        Transition and process-noise matrices; ``F[k]`` maps step k-1 to step k.
    meas_ptr : (K+1,) int64
        Rows ``meas_ptr[k]:meas_ptr[k+1]`` of ``meas_h``/``meas_var`` are the scalar
        measurements of step k.
    meas_h : (M, 5) float64
    meas_var : (M,) float64
    P0 : (K, 5, 5) float64
        Covariance assigned at a start (the reset covariance for that pose).
    is_start : (K,) bool
    xi2 : float
        Squared uncertainty bound [m^2].

    Returns
    -------
    starts, stops : (S,) int64
        Every start in increasing order and its first violating step, or -1 when the
        trajectory ends first.
    """
    K = F.shape[0]
    n_starts = 0
    for k in range(K):
        if is_start[k]:
            n_starts += 1
    starts = np.empty(n_starts, np.int64)
    stops = np.full(n_starts, -1, np.int64)
    Ps = np.empty((n_starts, 5, 5))
    slot_of = np.empty(n_starts, np.int64)  # active slot -> start number
    n_active = 0
    next_start = 0
    tmp = np.empty((5, 5))
    Ph = np.empty(5)
    ei = np.empty(25, np.int64)
    ej = np.empty(25, np.int64)
    ev = np.empty(25)
    for k in range(K):
        if n_active > 0:
            lo = meas_ptr[k]
            hi = meas_ptr[k + 1]
            n_terms = _offdiag_terms(F[k], ei, ej, ev)
            Qk = Q[k]
            w = 0
            for a in range(n_active):
                P = Ps[a]
                _predict(P, Qk, ei, ej, ev, n_terms, tmp)
                _scalar_updates(P, meas_h, meas_var, lo, hi, Ph)
                if _lambda_max_xy(P) > xi2:
                    stops[slot_of[a]] = k
                else:
                    if w != a:
                        Ps[w] = P
                        slot_of[w] = slot_of[a]
                    w += 1
            n_active = w
        if is_start[k]:
            starts[next_start] = k
            Ps[n_active] = P0[k]
            slot_of[n_active] = next_start
            next_start += 1
            n_active += 1
    return starts, stops


@njit(cache=True)
def window_unions(vis_indptr, vis_indices, n_cols, lo_steps, hi_steps):
    """Sorted union of the visible-candidate sets of steps ``lo..hi`` (inclusive) per window.

    Parameters
    ----------
    vis_indptr, vis_indices : CSR arrays of the (K, C) visibility matrix.
    n_cols : int
        Number of candidates C.
    lo_steps, hi_steps : (S,) int64
        Inclusive step windows.

    Returns
    -------
    indptr : (S+1,) int64 and indices : (nnz,) int32 — a CSR matrix of the clauses.
    """
    S = lo_steps.shape[0]
    stamp = np.full(n_cols, -1, np.int64)
    counts = np.zeros(S + 1, np.int64)
    for s in range(S):
        c = 0
        for k in range(lo_steps[s], hi_steps[s] + 1):
            for p in range(vis_indptr[k], vis_indptr[k + 1]):
                j = vis_indices[p]
                if stamp[j] != s:
                    stamp[j] = s
                    c += 1
        counts[s + 1] = c
    indptr = np.cumsum(counts)
    indices = np.empty(indptr[S], np.int32)
    stamp[:] = -1
    for s in range(S):
        w = indptr[s]
        for k in range(lo_steps[s], hi_steps[s] + 1):
            for p in range(vis_indptr[k], vis_indptr[k + 1]):
                j = vis_indices[p]
                if stamp[j] != s:
                    stamp[j] = s
                    indices[w] = j
                    w += 1
        indices[indptr[s]:indptr[s + 1]].sort()
    return indptr, indices


@njit(cache=True)
def covariance_trace(F, Q, meas_ptr, meas_h, meas_var, P0, extra_ptr, extra_h, extra_var):
    """f(P_k) along one trajectory with extra measurement rows (camera updates) per step.

    ``P_0 = P0``; for k >= 1 predict with ``F[k], Q[k]``, apply the rows of step k, then the
    extra rows ``extra_ptr[k]:extra_ptr[k+1]``. Returns f(P_k) for every k, shape (K,).
    """
    K = F.shape[0]
    out = np.empty(K)
    P = P0.copy()
    tmp = np.empty((5, 5))
    Ph = np.empty(5)
    out[0] = np.sqrt(_lambda_max_xy(P))
    for k in range(1, K):
        _predict_update(P, F[k], Q[k], meas_h, meas_var, meas_ptr[k], meas_ptr[k + 1], tmp, Ph)
        _scalar_updates(P, extra_h, extra_var, extra_ptr[k], extra_ptr[k + 1], Ph)
        out[k] = np.sqrt(_lambda_max_xy(P))
    return out
