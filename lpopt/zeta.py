"""Probability of a run of consecutive missed landmark detections (the seed's zeta).

The seed (Section III-C) covers every clause ``n`` times and asks that a walker does not
miss ``n`` consecutive landmarks along a trajectory on which it meets ``m`` of them, each
missed independently with probability ``gamma``. That probability is its recursion

    zeta(m, n) = 0                                                     if n > m
    zeta(m, n) = gamma**n + sum_{j=1}^{n} (1 - gamma) gamma**(j-1) zeta(m - j, n)   otherwise

(the first ``n`` all missed, or a first detection at position ``j <= n`` after which the
remaining ``m - j`` landmarks are a fresh problem).

This module evaluates it exactly (up to floating-point rounding), iteratively, vectorised
over arrays of ``m``, without the cancellation that ``1 - (1 - zeta)`` causes for tiny
values; see :func:`zeta` Notes.
"""

from __future__ import annotations

import numbers

import numpy as np

from ._lazy import njit
from .checks import check_cover_n, check_probability
from .errors import InputError

__all__ = ["zeta", "zeta_complement", "zeta_monte_carlo"]

# Monte Carlo draws are made in blocks of at most this many Bernoulli trials, so that
# memory stays bounded (~ 8 MB of int8 and 32 MB of int32 per block) for any runs * m.
_MC_BLOCK_TRIALS = 4_000_000


def _check_m(m) -> np.ndarray:
    """Validate landmark counts; return an int64 array of the same shape."""
    arr = np.asarray(m)
    if arr.dtype == object or arr.dtype.kind not in "iuf":
        raise InputError(
            f"m (landmarks met) must be a non-negative integer or an array of them; "
            f"got {m!r}"
        )
    if arr.dtype.kind == "f":
        bad = ~np.isfinite(arr) | (arr != np.round(arr))
        if np.any(bad):
            raise InputError(
                f"m (landmarks met) must be a non-negative integer; got {arr[bad].flat[0]!r}"
            )
    if np.any(arr < 0):
        raise InputError(
            f"m (landmarks met) must be a non-negative integer; got {arr[arr < 0].flat[0]!r}"
        )
    return arr.astype(np.int64)


@njit(cache=True)
def _all_pole(drive: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """y[t] = drive[t] + sum_j coef[j] y[t-1-j]: the all-pole recursion, summed directly."""
    y = np.empty(drive.shape[0])
    J = coef.shape[0]
    for t in range(drive.shape[0]):
        acc = drive[t]
        for j in range(min(J, t)):
            acc += coef[j] * y[t - 1 - j]
        y[t] = acc
    return y


def _no_run_table(m_max: int, n: int, gamma: float) -> np.ndarray:
    """q[t] = P(no run of ``n`` misses among ``t`` trials) for t = 0..m_max, shape (m_max+1,).

    ``q`` obeys q[t] = 1 for t < n and q[t] = sum_{j=1}^{n} (1-gamma) gamma**(j-1) q[t-j]
    otherwise. Written as an all-pole recursion driven by x[t] = gamma**t (t < n) and summed
    directly (:func:`_all_pole`), every intermediate is a sum of non-negative terms, so the
    result carries a relative error of a few ulps per step even when q is far below 1e-300
    in scale.
    """
    length = m_max + 1
    if n > m_max:
        return np.ones(length)
    coef = (1.0 - gamma) * gamma ** np.arange(n, dtype=float)
    # Trailing coefficients that underflow to exactly 0 contribute nothing; dropping them
    # keeps the cost at O(m_max * j) with j the last non-zero lag instead of O(m_max * n).
    nonzero = np.flatnonzero(coef)
    coef = coef[: nonzero[-1] + 1] if nonzero.size else coef[:1]
    drive = np.zeros(length)
    drive[:n] = gamma ** np.arange(n, dtype=float)
    q = _all_pole(drive, coef)
    # The recursion is exact in exact arithmetic; clip the last-ulp overshoot above 1.
    return np.minimum(q, 1.0)


def _tables(m_max: int, n: int, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """(zeta, 1 - zeta) for t = 0..m_max, each shape (m_max+1,), both without cancellation."""
    q = _no_run_table(m_max, n, gamma)
    z = np.zeros(m_max + 1)
    if n <= m_max:
        # A first run of n misses ends at trial t exactly when trials t-n+1..t are missed,
        # trial t-n is detected and trials before it hold no run: summing these disjoint
        # events gives zeta[t] = gamma**n (1 + (1-gamma) sum_{s<=t-n-1} q[s]), a sum of
        # non-negative terms, so tiny zeta keeps its relative accuracy.
        partial = np.concatenate(([0.0], np.cumsum(q[: m_max - n])))
        z[n:] = gamma**n * (1.0 + (1.0 - gamma) * partial)
        z = np.minimum(z, 1.0)
    return z, q


def _evaluate(m, n, miss_prob, which: int):
    m_arr = _check_m(m)
    n = check_cover_n(n)
    gamma = check_probability(miss_prob, "miss_prob")
    if m_arr.size == 0:
        return np.zeros(m_arr.shape)
    table = _tables(int(m_arr.max()), n, gamma)[which]
    out = table[m_arr]
    return float(out) if out.ndim == 0 else out


def zeta(m, n, miss_prob):
    """Probability of at least ``n`` consecutive misses among ``m`` landmark detections.

    Parameters
    ----------
    m : int or array_like of int, any shape
        Number of landmarks met along each trajectory (>= 0, integer-valued).
    n : int
        Run length, i.e. the cover factor of every clause (>= 1).
    miss_prob : float
        Probability gamma in [0, 1] that one landmark in view is not detected, independently
        of all others.

    Returns
    -------
    float or numpy.ndarray of float64
        zeta(m, n): a float for scalar ``m``, otherwise an array of the shape of ``m``.

    Raises
    ------
    lpopt.errors.InputError
        If ``m`` is negative or not integer-valued, ``n`` is not an integer >= 1, or
        ``miss_prob`` is NaN or outside [0, 1].

    See Also
    --------
    zeta_complement : 1 - zeta, accurate when zeta is close to 1.
    zeta_monte_carlo : sampled estimate of the same probability.

    Notes
    -----
    Defined edge cases: ``n > m`` gives 0 (including ``m = 0``); ``miss_prob = 0`` gives 0;
    ``miss_prob = 1`` gives 1 whenever ``n <= m``.

    The seed's recursion is evaluated through its complement q(t) (no run in t trials),
    q(t) = sum_{j=1}^{n} (1-gamma) gamma**(j-1) q(t-j), and the identity
    zeta(t) = gamma**n (1 + (1-gamma) sum_{s=0}^{t-n-1} q(s)) for t >= n. Both are sums of
    non-negative terms, so neither zeta nor 1 - zeta suffers cancellation: values far
    below machine epsilon keep their relative accuracy. The table is computed once up to
    ``max(m)`` in O(max(m) * n) time (compiled loop, :func:`_all_pole`) and O(max(m))
    memory, then indexed; there is no recursion, so ``m`` of 10**5 and more is fine.
    Relative rounding error grows at most linearly in ``max(m)``.

    References
    ----------
    Magnago et al., "Optimal Landmark Placement for Indoor Positioning using Context
    Information and Multi-sensor Data", Section III-C.

    Examples
    --------
    >>> round(zeta(5, 5, 0.4), 6)  # all five missed
    0.01024
    >>> zeta([0, 3, 6], 4, 0.5).tolist()
    [0.0, 0.0, 0.125]
    """
    return _evaluate(m, n, miss_prob, 0)


def zeta_complement(m, n, miss_prob):
    """Probability 1 - zeta(m, n) that no ``n`` consecutive detections are missed.

    Same parameters, shapes, edge cases and errors as :func:`zeta`. Computed directly as a
    sum of non-negative terms rather than as ``1 - zeta``, so it stays accurate when it is
    tiny (``miss_prob`` near 1, long trajectories).

    Examples
    --------
    >>> round(zeta_complement(5, 5, 0.4), 6)
    0.98976
    """
    return _evaluate(m, n, miss_prob, 1)


def zeta_monte_carlo(m, n, miss_prob, *, runs: int, seed=None) -> tuple[float, float]:
    """Monte Carlo estimate of :func:`zeta` by sampling independent miss patterns.

    Parameters
    ----------
    m : int
        Number of landmarks met (>= 0).
    n : int
        Run length (>= 1).
    miss_prob : float
        Miss probability gamma in [0, 1].
    runs : int
        Number of sampled patterns of ``m`` detections (>= 1).
    seed : int, numpy.random.Generator or None
        Source of randomness, passed to :func:`numpy.random.default_rng`.

    Returns
    -------
    estimate : float
        Fraction of runs with at least ``n`` consecutive misses.
    stderr : float
        Its standard error sqrt(estimate (1 - estimate) / runs).

    Raises
    ------
    lpopt.errors.InputError
        On invalid ``m``, ``n``, ``miss_prob`` (as :func:`zeta`) or ``runs < 1``.

    Notes
    -----
    A run of ``n`` misses exists iff some window of ``n`` consecutive trials holds ``n``
    misses; window sums come from an integer cumulative sum, so the test is exact. Patterns
    are drawn in blocks of at most 4e6 trials: memory is bounded for any ``runs * m``.
    """
    m_arr = _check_m(m)
    if m_arr.ndim != 0:
        raise InputError(
            f"m (landmarks met) must be a single integer here; got shape {m_arr.shape}"
        )
    m_int = int(m_arr)
    n = check_cover_n(n)
    gamma = check_probability(miss_prob, "miss_prob")
    if isinstance(runs, bool) or not isinstance(runs, numbers.Integral) or runs < 1:
        raise InputError(f"runs must be an integer >= 1; got {runs!r}")
    rng = np.random.default_rng(seed)
    if n > m_int:
        return 0.0, 0.0
    block = max(1, _MC_BLOCK_TRIALS // max(m_int, 1))
    hits = 0
    done = 0
    while done < runs:
        size = min(block, runs - done)
        missed = rng.random((size, m_int)) < gamma
        csum = np.zeros((size, m_int + 1), dtype=np.int32)
        np.cumsum(missed, axis=1, out=csum[:, 1:])
        window = csum[:, n:] - csum[:, :-n]
        hits += int(np.count_nonzero((window == n).any(axis=1)))
        done += size
    estimate = hits / runs
    return estimate, float(np.sqrt(estimate * (1.0 - estimate) / runs))
