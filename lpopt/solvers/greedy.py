"""Greedy multicover (the seed's Section III-B) and greedy with reverse-delete pruning."""

from __future__ import annotations

import numpy as np

from ..problem import CoverageProblem
from ._common import (Placement, Status, check_options, greedy_kernel, kernel_arrays,
                      make_placement, prune_kernel)

__all__ = ["greedy", "greedy_prune", "greedy_order", "prune"]


def greedy_order(problem: CoverageProblem, initial: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Columns picked by the greedy rule, in pick order.

    Parameters
    ----------
    problem : CoverageProblem
    initial : ndarray of bool, shape (n_cols,), optional
        Columns already placed (the greedy then repairs this partial placement).

    Returns
    -------
    picks : ndarray of int, shape (k,)
        Newly picked columns in the order chosen.
    n_open : int
        Rows still short of their need (non-zero only if some row cannot be covered).
    """
    rp, rc, cp_, cr, need, costs = kernel_arrays(problem)
    mask = (np.zeros(problem.n_cols, dtype=np.bool_) if initial is None
            else np.array(initial, dtype=np.bool_))
    picks, n_open = greedy_kernel(rp, rc, cp_, cr, need, costs, mask)
    return picks, int(n_open)


def prune(problem: CoverageProblem, selected: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Reverse delete: drop the columns of ``order`` (in that order) that are redundant.

    Parameters
    ----------
    selected : ndarray of int, shape (k,)
        A feasible placement.
    order : ndarray of int
        The columns to try removing, first tried first.

    Returns
    -------
    ndarray of int
        The sorted pruned placement; it is still feasible and no column in ``order`` left
        in it can be removed on its own.
    """
    rp, rc, cp_, cr, need, _ = kernel_arrays(problem)
    mask = np.zeros(problem.n_cols, dtype=np.bool_)
    mask[np.asarray(selected, dtype=np.int64)] = True
    prune_kernel(rp, rc, cp_, cr, need, mask, np.asarray(order, dtype=np.int64))
    return np.flatnonzero(mask)


def greedy(problem: CoverageProblem, *, time_limit=None, seed=None, options=None) -> Placement:
    """Greedy set multicover, re-sorted after every pick (seed Section III-B).

    Each step places the column covering the most rows still short of their need (per
    unit cost when costs differ), ties broken by the lowest index, until every row is
    covered. ``time_limit`` and ``seed`` are accepted for a uniform interface and unused:
    the method is deterministic and runs in O(nnz log n_cols).

    Notes
    -----
    Approximation ratio H(max column size) for weighted set cover (Chvatal 1979), also for
    multicover with binary columns (Dobson 1982).
    """
    check_options("greedy", options, {})
    picks, n_open = greedy_order(problem)
    if n_open:
        return make_placement(problem, None, Status.ERROR,
                              message=f"greedy left {n_open} rows uncovered")
    return make_placement(problem, picks, Status.FEASIBLE,
                          info={"pick_order": picks.tolist()})


def greedy_prune(problem: CoverageProblem, *, time_limit=None, seed=None,
                 options=None) -> Placement:
    """Greedy, then reverse delete of redundant picks, most expensive (then latest) first."""
    check_options("greedy-prune", options, {})
    picks, n_open = greedy_order(problem)
    if n_open:
        return make_placement(problem, None, Status.ERROR,
                              message=f"greedy left {n_open} rows uncovered")
    position = np.arange(picks.size)
    order = picks[np.lexsort((-position, -problem.costs[picks]))]
    kept = prune(problem, picks, order)
    return make_placement(problem, kept, Status.FEASIBLE,
                          info={"n_greedy": int(picks.size), "n_pruned": int(picks.size - kept.size)})
