"""The compiled clause kernels against plain numpy on random linear systems."""

import numpy as np
import pytest

from lpopt import _kernels
from lpopt.reduce import merge_identical_rows


def _random_system(rng, K, max_rows=4):
    F = np.tile(1.02 * np.eye(5), (K, 1, 1)) + 0.05 * rng.standard_normal((K, 5, 5))
    B = 0.05 * rng.standard_normal((K, 5, 2))
    Q = B @ B.transpose(0, 2, 1)
    counts = rng.integers(0, max_rows + 1, K)
    ptr = np.zeros(K + 1, np.int64)
    ptr[1:] = np.cumsum(counts)
    H = rng.standard_normal((ptr[-1], 5))
    var = rng.uniform(0.01, 1.0, ptr[-1])
    return F, Q, ptr, H, var


def _numpy_trace(F, Q, ptr, H, var, P0, start, xi2):
    """Joseph-form stacked updates, one start, until f(P)^2 > xi2."""
    P = P0.copy()
    for k in range(start + 1, F.shape[0]):
        P = F[k] @ P @ F[k].T + Q[k]
        lo, hi = ptr[k], ptr[k + 1]
        if hi > lo:
            Hk, R = H[lo:hi], np.diag(var[lo:hi])
            S = Hk @ P @ Hk.T + R
            G = np.linalg.solve(S, Hk @ P).T
            A = np.eye(5) - G @ Hk
            P = A @ P @ A.T + G @ R @ G.T
        if np.max(np.linalg.eigvalsh(P[:2, :2])) > np.broadcast_to(xi2, F.shape[:1])[k]:
            return k
    return -1


def _random_starts(seed: int, K: int = 120):
    """A random system of K steps, a covariance per step, random starts (step 0 one of
    them) and f(P)^2 along the trajectory from step 0 (the range a bound should lie in)."""
    rng = np.random.default_rng(seed)
    F, Q, ptr, H, var = _random_system(rng, K)
    A = 0.1 * rng.standard_normal((5, 5))
    P0 = np.tile(A @ A.T + 0.01 * np.eye(5), (K, 1, 1))
    is_start = rng.random(K) < 0.6
    is_start[0] = True
    lam = _kernels.covariance_trace(F, Q, ptr, H, var, P0[0], np.zeros(K + 1, np.int64),
                                    np.zeros((0, 5)), np.zeros(0)) ** 2
    return (F, Q, ptr, H, var), P0, is_start, lam


@pytest.mark.parametrize("seed", range(6))
def test_violation_steps_equal_per_start_numpy(seed):
    K = 120
    (F, Q, ptr, H, var), P0, is_start, lam = _random_starts(seed, K)
    # A bound inside the range that f(P)^2 takes along the trajectory from step 0.
    xi2 = float(np.quantile(lam[1:], 0.9))
    starts, stops = _kernels.violation_steps(F, Q, ptr, H, var, P0, is_start, np.full(K, xi2))
    np.testing.assert_array_equal(starts, np.flatnonzero(is_start))
    expected = [_numpy_trace(F, Q, ptr, H, var, P0[q], q, xi2) for q in starts]
    assert list(stops) == expected
    # not vacuous: some starts violate the bound and some reach the end first
    assert (stops >= 0).any() and (stops == -1).any()


@pytest.mark.parametrize("seed", range(4))
def test_violation_steps_per_step_bound_equal_numpy(seed):
    """A bound that changes along the trajectory (``[[zones]]``): the same first steps."""
    K = 120
    (F, Q, ptr, H, var), P0, is_start, lam = _random_starts(100 + seed, K)
    lo, hi = np.quantile(lam[1:], [0.5, 0.95])
    xi2 = np.where((np.arange(K) // 15) % 2 == 0, lo, hi)  # alternating tight and loose
    starts, stops = _kernels.violation_steps(F, Q, ptr, H, var, P0, is_start, xi2)
    expected = [_numpy_trace(F, Q, ptr, H, var, P0[q], q, xi2) for q in starts]
    assert list(stops) == expected
    # the per-step bound matters: the constant loose bound gives other first steps
    _, loose = _kernels.violation_steps(F, Q, ptr, H, var, P0, is_start, np.full(K, hi))
    assert list(loose) != list(stops)


def test_covariance_trace_matches_numpy_with_extra_rows():
    rng = np.random.default_rng(7)
    K = 80
    F, Q, ptr, H, var = _random_system(rng, K)
    _, _, eptr, eH, evar = _random_system(rng, K, max_rows=3)
    P0 = np.diag([0.01, 0.02, 0.001, 0.01, 0.01])
    got = _kernels.covariance_trace(F, Q, ptr, H, var, P0, eptr, eH, evar)
    P = P0.copy()
    want = [np.sqrt(np.max(np.linalg.eigvalsh(P[:2, :2])))]
    for k in range(1, K):
        P = F[k] @ P @ F[k].T + Q[k]
        rows = np.vstack([H[ptr[k]:ptr[k + 1]], eH[eptr[k]:eptr[k + 1]]])
        v = np.concatenate([var[ptr[k]:ptr[k + 1]], evar[eptr[k]:eptr[k + 1]]])
        if len(v):
            S = rows @ P @ rows.T + np.diag(v)
            P = P - P @ rows.T @ np.linalg.solve(S, rows @ P)
        want.append(np.sqrt(np.max(np.linalg.eigvalsh(P[:2, :2]))))
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_window_unions_are_set_unions():
    rng = np.random.default_rng(3)
    K, C = 60, 25
    vis = rng.random((K, C)) < 0.08
    indptr = np.zeros(K + 1, np.int64)
    indptr[1:] = np.cumsum(vis.sum(1))
    indices = np.flatnonzero(vis.ravel()) % C
    lo = rng.integers(0, K, 40)
    hi = np.minimum(lo + rng.integers(0, 15, 40), K - 1)
    ptr, idx = _kernels.window_unions(indptr, indices.astype(np.int64), C, lo, hi)
    for s in range(40):
        want = sorted(set(np.flatnonzero(vis[lo[s]:hi[s] + 1].any(0)).tolist()))
        assert idx[ptr[s]:ptr[s + 1]].tolist() == want


def test_merge_identical_rows_against_dict():
    rng = np.random.default_rng(1)
    for _ in range(100):
        R, C = int(rng.integers(0, 40)), int(rng.integers(1, 6))
        M = rng.random((R, C)) < 0.4
        indptr = np.zeros(R + 1, np.int64)
        indptr[1:] = np.cumsum(M.sum(1))
        indices = (np.flatnonzero(M.ravel()) % C).astype(np.int32)
        keep, inverse = merge_identical_rows(indptr, indices)
        first, inv = {}, []
        for i, row in enumerate(map(tuple, M)):
            first.setdefault(row, len(first))
            inv.append(first[row])
        assert keep.tolist() == sorted({tuple(M[i]): i for i in range(R - 1, -1, -1)}.values())
        assert inverse.tolist() == inv
