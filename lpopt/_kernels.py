"""Compiled kernels of the clause generator (numba).

Kept apart from :mod:`lpopt.coverage` so that the pure-Python reference there stays readable
and so that importing the package does not trigger compilation.
"""

from __future__ import annotations

import numpy as np

from ._lazy import njit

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
    # The entries of F - I; a unicycle F has 7 of them, so the batched predict of
    # violation_steps costs about 70 multiply-adds per start instead of 250.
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
def _predict_update(P, F, Q, meas_h, meas_var, lo, hi, tmp, Ph):
    # Dense F: used where one covariance is propagated once per step (verification).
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


#: A start leaves the batch when the newest start bounds it: P_old <= P_new + _BOUND_TOL s I
#: in the PSD order, s the largest diagonal entry of P_new (checked by a Cholesky
#: factorisation). Measured on Willow with RGB-D: P_old - P_new has largest eigenvalue about
#: 1e-18 s ten steps after a start, and its smallest about -0.05 s (docs/model.md, "Early end
#: of a start").
_BOUND_TOL = 1e-12
#: The suspended start's answer (no clause) is taken only when every start of its bounding
#: chain stayed below (1 - _BOUND_MARGIN) xi^2 while active; otherwise it is propagated
#: again from its saved state, exactly as without suspension.
_BOUND_MARGIN = 1e-6
#: Steps between two bound checks (each compares every active start with the newest and
#: the oldest one; every step would cost the trajectories that do exceed xi about 10 %).
_CHECK_EVERY = 8
#: Envelope starts (``suspend=2``): at a check, the active starts within ``_ENVELOPE_EPS xi^2``
#: (Gershgorin bound of the largest eigenvalue of their difference) of the widest one are
#: bounded by one new start ``P_widest + eps I`` and leave the batch, provided the envelope's
#: f stays below ``_ENVELOPE_ROOM xi^2``; the envelope is then propagated in their stead.
_ENVELOPE_EPS = 1e-3
_ENVELOPE_ROOM = 0.25
#: Fewest starts an envelope replaces (besides the widest one).
_ENVELOPE_MIN = 2


@njit(cache=True)
def _bounded_by(P, a, b, tol, D):
    # whether P[:, b] + tol s I - P[:, a] is positive definite (s = max diagonal of P[:, b])
    s = P[0, b]
    for i in range(1, 5):
        if P[6 * i, b] > s:
            s = P[6 * i, b]
    for i in range(5):  # the diagonal first: most pairs fail there (an older start is wider)
        if not P[6 * i, b] + tol * s - P[6 * i, a] > 0.0:
            return False
    for i in range(5):
        for j in range(5):
            D[i, j] = P[5 * i + j, b] - P[5 * i + j, a]
        D[i, i] += tol * s
    for j in range(5):
        d = D[j, j]
        for m in range(j):
            d -= D[j, m] * D[j, m]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        D[j, j] = d
        for i in range(j + 1, 5):
            v = D[i, j]
            for m in range(j):
                v -= D[i, m] * D[j, m]
            D[i, j] = v / d
    return True


@njit(cache=True)
def _envelope(P, n, slot_of, saved, dominator, suspended_at, k, xi2_k, env_slot, tol, D):
    """Replace the active starts close to the widest one by one envelope start.

    The widest active start w (largest trace) and every active start a with
    ``lambda_max(P_a - P_w) <= _ENVELOPE_EPS xi2_k`` (Gershgorin bound ``r_a``) are bounded by
    ``E = P_w + eps I``, ``eps`` the largest ``r_a`` (a little more, for rounding): they are
    set aside with E as their dominator, and E takes a column, its slot ``env_slot``. Done
    only when at least ``_ENVELOPE_MIN`` starts besides w are replaced and
    ``f(E) = f(P_w) + eps`` stays below ``_ENVELOPE_ROOM xi2_k``. Returns the new number of
    active columns; E, when made, is the last one.
    """
    w = 0
    best = -1.0
    for a in range(n):
        tr = P[0, a] + P[6, a] + P[12, a] + P[18, a] + P[24, a]
        if tr > best:
            best, w = tr, a
    cap = _ENVELOPE_EPS * xi2_k
    s = P[0, w]
    for i in range(1, 5):
        if P[6 * i, w] > s:
            s = P[6 * i, w]
    eps = 0.0
    take = np.zeros(n, np.bool_)
    n_take = 0
    for a in range(n):
        if a == w:
            continue
        r_max = -np.inf
        for i in range(5):
            r = P[6 * i, a] - P[6 * i, w]
            for j in range(5):
                if j != i:
                    r += abs(P[5 * i + j, a] - P[5 * i + j, w])
            if r > r_max:
                r_max = r
        if r_max <= cap:
            take[a] = True
            n_take += 1
            if r_max > eps:
                eps = r_max
    if n_take < _ENVELOPE_MIN:
        return n
    eps = eps * (1.0 + 1e-9) + tol * s
    half = 0.5 * (P[0, w] - P[6, w])
    lam = 0.5 * (P[0, w] + P[6, w]) + np.sqrt(half * half + P[1, w] * P[1, w])
    if not lam + eps < _ENVELOPE_ROOM * xi2_k:
        return n
    take[w] = True
    # the envelope's covariance, in the scratch D, before columns move
    for i in range(5):
        for j in range(5):
            D[i, j] = P[5 * i + j, w]
        D[i, i] += eps
    keep = 0
    for a in range(n):
        if take[a]:
            i = slot_of[a]
            for e in range(25):
                saved[i, e] = P[e, a]
            dominator[i] = env_slot
            suspended_at[i] = k
        else:
            if keep != a:
                for e in range(25):
                    P[e, keep] = P[e, a]
                slot_of[keep] = slot_of[a]
            keep += 1
    for i in range(5):
        for j in range(5):
            P[5 * i + j, keep] = D[i, j]
    slot_of[keep] = env_slot
    return keep + 1


#: Floating-point freedoms of the batched propagation (fused multiply-adds, reciprocals,
#: signless zeros); its helpers are inlined into it and compiled with the same.
_FAST = {"contract", "arcp", "nsz"}


@njit(cache=True, inline="always", fastmath=_FAST)
def _batch_predict(P, T, n, Fk, Qk, ei, ej, ev):
    # T = P + E P (E = F - I), then P = T + T E^T + Q, for the n active columns of P
    n_terms = _offdiag_terms(Fk, ei, ej, ev)
    for e in range(25):
        for a in range(n):
            T[e, a] = P[e, a]
    for t in range(n_terms):
        i, j, v = ei[t], ej[t], ev[t]
        for c in range(5):
            dst, src = 5 * i + c, 5 * j + c
            for a in range(n):
                T[dst, a] += v * P[src, a]
    for r in range(5):
        for c in range(5):
            q = Qk[r, c]
            e = 5 * r + c
            for a in range(n):
                P[e, a] = T[e, a] + q
    for t in range(n_terms):
        i, j, v = ei[t], ej[t], ev[t]
        for r in range(5):
            dst, src = 5 * r + i, 5 * r + j
            for a in range(n):
                P[dst, a] += v * T[src, a]


@njit(cache=True, inline="always", fastmath=_FAST)
def _batch_update(P, Ph, inv, n, meas_h, meas_var, lo, hi, nz):
    # sequential scalar updates of rows lo..hi-1 (exact for diagonal measurement noise),
    # only the nonzero entries of each row applied
    for m in range(lo, hi):
        h = meas_h[m]
        n_nz = 0
        for l in range(5):
            if h[l] != 0.0:
                nz[n_nz] = l
                n_nz += 1
        for i in range(5):
            for a in range(n):
                Ph[i, a] = 0.0
            for t in range(n_nz):
                l = nz[t]
                hl = h[l]
                for a in range(n):
                    Ph[i, a] += P[5 * i + l, a] * hl
        r_var = meas_var[m]
        for a in range(n):
            inv[a] = r_var
        for t in range(n_nz):
            l = nz[t]
            hl = h[l]
            for a in range(n):
                inv[a] += hl * Ph[l, a]
        for a in range(n):
            inv[a] = 1.0 / inv[a]
        for i in range(5):
            for j in range(i, 5):
                e1, e2 = 5 * i + j, 5 * j + i
                for a in range(n):
                    v = P[e1, a] - Ph[i, a] * Ph[j, a] * inv[a]
                    P[e1, a] = v
                    P[e2, a] = v


@njit(cache=True, inline="always", fastmath=_FAST)
def _retire(P, n, slot_of, stops, clean, k, xi2_k, near2_k):
    # retire the starts that exceed the bound (the last active column fills the gap);
    # returns the number of active columns left
    a = 0
    while a < n:
        half = 0.5 * (P[0, a] - P[6, a])
        lam = 0.5 * (P[0, a] + P[6, a]) + np.sqrt(half * half + P[1, a] * P[1, a])
        if lam > near2_k:
            clean[slot_of[a]] = False
        if lam > xi2_k:
            stops[slot_of[a]] = k
            n -= 1
            if a != n:
                for e in range(25):
                    P[e, a] = P[e, n]
                slot_of[a] = slot_of[n]
        else:
            a += 1
    return n


@njit(cache=True, inline="always", fastmath=_FAST)
def _suspend_bounded(P, n, slot_of, saved, dominator, suspended_at, k, n_starts, tol, D):
    # set aside every active start that the newest or the oldest of the real starts
    # (envelopes are neither) bounds (_bounded_by); returns the number of active columns
    newest = -1
    oldest = -1
    for a in range(n):
        if slot_of[a] < n_starts:
            if newest < 0 or slot_of[a] > slot_of[newest]:
                newest = a
            if oldest < 0 or slot_of[a] < slot_of[oldest]:
                oldest = a
    s_new, s_old = -1, -1
    if newest >= 0:
        s_new, s_old = slot_of[newest], slot_of[oldest]
    a = 0
    while a < n and newest >= 0:
        i = slot_of[a]
        by = -1
        if i != s_new and i != s_old:
            if _bounded_by(P, a, newest, tol, D):
                by = s_new
            elif _bounded_by(P, a, oldest, tol, D):
                by = s_old
        if by >= 0:
            for e in range(25):
                saved[i, e] = P[e, a]
            dominator[i] = by
            suspended_at[i] = k
            n -= 1
            if a != n:
                for e in range(25):
                    P[e, a] = P[e, n]
                slot_of[a] = slot_of[n]
                if newest == n:
                    newest = a
                if oldest == n:
                    oldest = a
        else:
            a += 1
    return n


@njit(cache=True, inline="always", fastmath=_FAST)
def _add_starts(P, n, slot_of, start_step, start_P, next_start, k):
    # the starts after step k join the batch; returns (active columns, next start)
    while next_start < start_step.shape[0] and start_step[next_start] == k:
        for r in range(5):
            for c in range(5):
                P[5 * r + c, n] = start_P[next_start, r, c]
        slot_of[n] = next_start
        next_start += 1
        n += 1
    return n, next_start


@njit(cache=True, fastmath=_FAST)
def _propagate(F, Q, meas_ptr, meas_h, meas_var, start_step, start_P, xi2, suspend, tol,
               near2):
    """Propagate starts ``start_P[i]`` (after step ``start_step[i]``, sorted) to their first
    step with f(P)^2 > xi2; see :func:`violation_steps`.

    All active starts are propagated together step by step: they share F_k, Q_k and the
    measurement rows of step k, so their covariances are stored entry-major, ``P[e, a]``
    for entry e = 5 i + j of start a, and every operation is a loop over the active starts
    that the compiler vectorises. Only the nonzero terms of F_k - I and of each measurement
    row are applied.

    With ``suspend``, every ``_CHECK_EVERY`` steps each active start that the newest or the
    oldest active start bounds (:func:`_bounded_by`) leaves the batch: its state is saved
    with the step and the bounding start. ``clean[i]`` is False once start i came above ``near2`` while active.

    Returns stops (-1: reached the end or suspended), dominator (-1: not suspended),
    suspended_at, saved (S, 25) and clean, all per start.
    """
    K = F.shape[0]
    n_starts = start_step.shape[0]
    # envelope starts are numbered n_starts, n_starts + 1, ... (one per check at most)
    n_env_cap = K // _CHECK_EVERY + 2 if suspend >= 2 else 0
    tot = n_starts + n_env_cap
    stops = np.full(tot, -1, np.int64)
    dominator = np.full(tot, -1, np.int64)
    suspended_at = np.full(tot, -1, np.int64)
    saved = np.zeros((tot, 25))
    clean = np.ones(tot, np.bool_)
    D = np.empty((5, 5))
    width = max(n_starts + 1, 1)
    P = np.empty((25, width))
    T = np.empty((25, width))
    Ph = np.empty((5, width))
    inv = np.empty(width)
    slot_of = np.empty(width, np.int64)  # active column -> start number
    n_env = 0
    n = 0
    next_start = 0
    ei = np.empty(25, np.int64)
    ej = np.empty(25, np.int64)
    ev = np.empty(25)
    nz = np.empty(5, np.int64)
    for k in range(K):
        if n > 0:
            _batch_predict(P, T, n, F[k], Q[k], ei, ej, ev)
            _batch_update(P, Ph, inv, n, meas_h, meas_var, meas_ptr[k], meas_ptr[k + 1], nz)
            n = _retire(P, n, slot_of, stops, clean, k, xi2[k], near2[k])
            if suspend >= 1 and n > 2 and k % _CHECK_EVERY == 0:
                n = _suspend_bounded(P, n, slot_of, saved, dominator, suspended_at, k,
                                     n_starts, tol, D)
            if suspend >= 2 and n > _ENVELOPE_MIN and k % _CHECK_EVERY == 0 \
                    and n_env < n_env_cap:
                n = _envelope(P, n, slot_of, saved, dominator, suspended_at, k, xi2[k],
                              n_starts + n_env, tol, D)
                if slot_of[n - 1] == n_starts + n_env:
                    n_env += 1
        n, next_start = _add_starts(P, n, slot_of, start_step, start_P, next_start, k)
    return stops, dominator, suspended_at, saved, clean


def violation_steps(F, Q, meas_ptr, meas_h, meas_var, P0, is_start, xi2):
    """For every start q (``is_start[q]``), the first step k > q with f(P_k)^2 > xi2[k].

    ``xi2`` is a number (one bound) or one per step (``[[zones]]``); the compiled kernel
    (:func:`_violation_steps`, documented there) always receives one per step.
    """
    xi2 = np.ascontiguousarray(np.broadcast_to(np.asarray(xi2, dtype=np.float64),
                                               (F.shape[0],)))
    return _violation_steps(F, Q, meas_ptr, meas_h, meas_var, P0, is_start, xi2)


@njit(cache=True)
def _violation_steps(F, Q, meas_ptr, meas_h, meas_var, P0, is_start, xi2):
    """For every start q (``is_start[q]``), the first step k > q with f(P_k)^2 > xi2[k].

    The batched propagation of :func:`_propagate`, with an early end for starts whose answer
    is already known: when another active start q' (the newest one, or the oldest: in a
    corridor the older start is the wider along it) bounds an active start q in the PSD
    order (``P_q <= P_q' + tol I``, :func:`_bounded_by`), every later covariance
    of q stays below that of q' (the Riccati recursion is monotone, docs/model.md, "Reset
    covariance"), so if q' never exceeds xi, neither does q. q is then set aside with its
    state; at the end, a set-aside start whose bounding chain reached the end of the
    trajectory staying below ``(1 - _BOUND_MARGIN) xi2`` emits nothing, and every other one
    is propagated again from its saved state (a second pass, the same arithmetic), so the
    result is the one of the plain batched loop. Envelope starts (:func:`_envelope`) bound
    groups of close starts at once where no active start bounds them yet (the corridor with
    RGB-D, whose starts converge slowly): they join the bounding chains. This removes the
    O(K^2) work of trajectories that never exceed xi (typical with RGB-D), while starts that
    do exceed xi cost about what they cost before (docs/model.md, "Early end of a start").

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
    xi2 : (K,) float64
        Squared uncertainty bound of every step [m^2] (``[[zones]]`` make it vary; a
        constant array gives the single-bound answer). The early end stays exact with a
        per-step bound: a bounded start's covariance stays below its bounding start's at
        every later step, so it is below that step's bound whenever the bounding one is.

    Returns
    -------
    starts, stops : (S,) int64
        Every start in increasing order and its first violating step, or -1 when the
        trajectory ends first.
    """
    starts = np.flatnonzero(is_start).astype(np.int64)
    S = starts.shape[0]
    start_P = np.empty((S, 5, 5))
    for i in range(S):
        start_P[i] = P0[starts[i]]
    near2 = (1.0 - _BOUND_MARGIN) * xi2  # per step, like xi2
    stops, dominator, suspended_at, saved, clean = _propagate(
        F, Q, meas_ptr, meas_h, meas_var, starts, start_P, xi2, 2, _BOUND_TOL, near2)
    # chain_ok[i]: i and every start bounding it (real or envelope) stayed below near2 while
    # active, and the last of the chain reached the end of the trajectory
    tot = stops.shape[0]
    state = np.zeros(tot, np.int8)  # 0 unknown, 1 ok, 2 not ok
    path = np.empty(tot, np.int64)
    for i0 in range(tot):
        if state[i0] != 0:
            continue
        m = 0
        i = i0
        while state[i] == 0:
            path[m] = i
            m += 1
            d = dominator[i]
            if d < 0:
                break
            i = d
        # the first known state on the chain (or the root's own outcome) decides downwards
        if state[i] != 0:
            ok = state[i] == 1
        else:
            ok = clean[i] and stops[i] < 0
        for t in range(m - 1, -1, -1):
            j = path[t]
            ok = ok and clean[j]
            state[j] = 1 if ok else 2
    n_again = 0
    for i in range(S):
        d = dominator[i]
        if d >= 0 and state[d] != 1:
            n_again += 1
    if n_again:
        again = np.empty(n_again, np.int64)
        j = 0
        for i in range(S):
            d = dominator[i]
            if d >= 0 and state[d] != 1:
                again[j] = i
                j += 1
        order = np.argsort(suspended_at[again], kind="mergesort")
        again = again[order]
        step2 = suspended_at[again]
        P2 = np.empty((n_again, 5, 5))
        for j in range(n_again):
            for e in range(25):
                P2[j, e // 5, e % 5] = saved[again[j], e]
        stops2, _, _, _, _ = _propagate(F, Q, meas_ptr, meas_h, meas_var, step2, P2, xi2,
                                        0, _BOUND_TOL, near2)
        for j in range(n_again):
            stops[again[j]] = stops2[j]
    stops = stops[:S].copy()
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
