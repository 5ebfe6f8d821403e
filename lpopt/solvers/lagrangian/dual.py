"""The Lagrangian dual: L(u), its subgradient, and Held-Karp steps with CFT's step rule.

``L(u) = sum_i need_i u_i + sum_j min(0, c_j - sum_{i in col j} u_i)`` is a lower bound on
every placement for every ``u >= 0`` (see :func:`lpopt.solvers.lagrangian.lagrangian`,
Notes); its subgradient at u is ``s_i = need_i - #{j in row i: rc_j < 0}``.
"""

from __future__ import annotations

import numpy as np

from ..._lazy import njit
from ...errors import InputError
from ...problem import CoverageProblem
from .state import Arrays

__all__ = ["lagrangian_bound", "value", "initial_multipliers", "StepRule", "PERIOD",
           "_lagrangian_value", "_subgradient", "_subgradient_steps"]

#: Step-factor adaptation period p (CFT): lambda changes every p steps.
PERIOD = 20


@njit(cache=True)
def _lagrangian_value(col_ptr, col_rows, need, costs, col_active, u, rcost):
    """L(u) on the active columns; fills ``rcost`` (shape (n_cols,), +inf when inactive).

    ``L(u) = sum_i need_i u_i + sum_{j active} min(0, c_j - sum_{i in col j} u_i)``.
    """
    total = 0.0
    for i in range(need.size):
        total += need[i] * u[i]
    for j in range(col_ptr.size - 1):
        if not col_active[j]:
            rcost[j] = np.inf
            continue
        r = costs[j]
        for p in range(col_ptr[j], col_ptr[j + 1]):
            r -= u[col_rows[p]]
        rcost[j] = r
        if r < 0.0:
            total += r
    return total


@njit(cache=True)
def _subgradient(col_ptr, col_rows, need, u, rcost, s):
    """The subgradient of L at u into ``s`` (shape (n_rows,)), projected on ``u >= 0``.

    ``s_i = need_i - #{j in row i: rcost_j < 0}`` (``rcost`` the reduced costs at u, from
    :func:`_lagrangian_value`), set to 0 where ``u_i = 0`` and ``s_i < 0``. Returns |s|^2.
    """
    n_rows = need.size
    for i in range(n_rows):
        s[i] = need[i]
    for j in range(col_ptr.size - 1):
        if rcost[j] < 0.0:
            for p in range(col_ptr[j], col_ptr[j + 1]):
                s[col_rows[p]] -= 1.0
    norm = 0.0
    for i in range(n_rows):
        if s[i] < 0.0 and u[i] <= 0.0:
            s[i] = 0.0
        norm += s[i] * s[i]
    return norm


@njit(cache=True)
def _step_factor(hist, lam):
    """CFT's rule: halve lambda when the last p values of L spread by more than 1 %,
    times 1.5 (at most 2) when by less than 0.1 %."""
    hi = hist.max()
    lo = hist.min()
    spread = (hi - lo) / max(abs(hi), 1e-12)
    if spread > 0.01:
        return lam * 0.5
    if spread < 0.001:
        return min(lam * 1.5, 2.0)
    return lam


@njit(cache=True)
def _subgradient_steps(col_ptr, col_rows, need, costs, col_active, u, target, stop_at,
                       n_iter, state, hist, best_u, rcost, s):
    """Run up to ``n_iter`` Held-Karp subgradient steps on u (shape (n_rows,)) in place.

    ``state`` (float64, shape (4,)) carries [lambda, best L, steps done, last L] between
    calls; ``hist`` (shape (p,)) holds the last p values of L for the step-factor rule
    (:func:`_step_factor`); ``best_u`` receives the multipliers of the best L. Step
    ``u_i <- max(0, u_i + lambda (target - L) s_i / |s|^2)`` with the projected
    subgradient s (:func:`_subgradient`).

    Returns
    -------
    int
        Steps done; ``state[3]`` is L of the last step.
    int
        0: ran all steps; 1: zero subgradient (u solves the dual, L is the LP value);
        2: L reached ``stop_at``.
    """
    n_rows = need.size
    p_len = hist.size
    lam = state[0]
    best = state[1]
    k = int(state[2])
    done = 0
    flag = 0
    for _ in range(n_iter):
        lval = _lagrangian_value(col_ptr, col_rows, need, costs, col_active, u, rcost)
        state[3] = lval
        done += 1
        if lval > best:
            best = lval
            best_u[:] = u
        hist[k % p_len] = lval
        k += 1
        if k % p_len == 0:
            lam = _step_factor(hist, lam)
        if lval >= stop_at:
            flag = 2
            break
        norm = _subgradient(col_ptr, col_rows, need, u, rcost, s)
        if norm == 0.0:
            flag = 1
            break
        step = lam * max(target - lval, 1e-9 * max(1.0, abs(lval))) / norm
        for i in range(n_rows):
            v = u[i] + step * s[i]
            u[i] = v if v > 0.0 else 0.0
    state[0] = lam
    state[1] = best
    state[2] = k
    return done, flag


def value(arrays: Arrays, u: np.ndarray, rcost: np.ndarray | None = None) -> float:
    """L(u) over all columns of ``arrays``; the reduced costs go to ``rcost`` when given."""
    if rcost is None:
        rcost = np.empty(arrays.n_cols)
    return float(_lagrangian_value(arrays.col_ptr, arrays.col_rows, arrays.need, arrays.costs,
                                   np.ones(arrays.n_cols, np.bool_), u, rcost))


def lagrangian_bound(problem: CoverageProblem, u) -> float:
    """The Lagrangian lower bound L(u) of ``problem`` for multipliers ``u >= 0``.

    Parameters
    ----------
    problem : CoverageProblem
    u : array_like of float, shape (n_rows,)
        One multiplier per row, ``>= 0`` (cost units per unit of cover).

    Returns
    -------
    float
        ``sum_i need_i u_i + sum_j min(0, c_j - sum_{i in col j} u_i)``, a lower bound on
        the cost of every feasible placement (see :func:`lagrangian`, Notes).
    """
    u = np.asarray(u, dtype=np.float64)
    if u.shape != (problem.n_rows,) or not np.all(np.isfinite(u)) or np.any(u < 0):
        raise InputError(f"u: must be finite, >= 0 and of shape ({problem.n_rows},), "
                         f"got shape {u.shape}")
    return value(Arrays.of(problem), u)


def initial_multipliers(arrays: Arrays) -> np.ndarray:
    """Beasley's start: ``u_i = min over the columns j of row i of c_j / |col j|`` (0 for a
    row that needs nothing or has no column)."""
    col_size = np.maximum(np.diff(arrays.col_ptr), 1)
    ratio = arrays.costs / col_size
    u = np.zeros(arrays.n_rows)
    live = arrays.need > 0
    sizes = np.diff(arrays.row_ptr)
    for i in np.flatnonzero(live & (sizes > 0)):
        u[i] = ratio[arrays.cols_of(i)].min()
    return u


class StepRule:
    """The step factor, the best L and its multipliers of one subgradient phase.

    Carries :func:`_subgradient_steps`'s state between calls: a phase makes one and calls
    :meth:`steps` as often as it likes (:mod:`.cft`).
    """

    def __init__(self, step_factor: float, u: np.ndarray):
        self.state = np.array([step_factor, -np.inf, 0.0, 0.0])
        self.hist = np.zeros(PERIOD)
        self.best_u = u.copy()

    @property
    def step_factor(self) -> float:
        return float(self.state[0])

    @property
    def best(self) -> float:
        """The best L of the phase so far (-inf before a step)."""
        return self.state[1]

    def steps(self, arrays: Arrays, need, active, u, target, stop_at, n_steps, rcost,
              s) -> tuple[int, int]:
        """Up to ``n_steps`` steps on u in place (:func:`_subgradient_steps`): (done, flag)."""
        return _subgradient_steps(arrays.col_ptr, arrays.col_rows, need, arrays.costs, active,
                                  u, float(target), float(stop_at), n_steps, self.state,
                                  self.hist, self.best_u, rcost, s)
