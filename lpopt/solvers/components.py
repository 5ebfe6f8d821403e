"""Solve a multicover component by component and recombine (exact: see
:func:`lpopt.reduce.components`)."""

from __future__ import annotations

import time

import numpy as np

from ..problem import CoverageProblem
from ..reduce import components
from . import solve
from .result import Placement, Status, make_placement

__all__ = ["solve_components"]

# The worst status of the parts is the status of the whole, in this order.
_ORDER = [Status.OPTIMAL, Status.FEASIBLE, Status.LIMIT_REACHED, Status.ERROR,
          Status.INFEASIBLE]


def solve_components(problem: CoverageProblem, method: str = "highs", *, time_limit=None,
                     seed=None, options=None) -> Placement:
    """Solve every connected component with ``method`` apart; the union is the placement.

    The time limit is shared out by nonzeros (a component gets its share of what is left
    when it starts, so time a small part does not use goes to the next). The lower bound
    is the sum of the parts' bounds (None when a part has none), the status the worst of
    the parts' (OPTIMAL only when every part is proven). ``info["components"]`` is the
    number of parts, ``info["parts"]`` their sizes, objectives and bounds (largest 20).

    >>> from lpopt.problem import CoverageProblem
    >>> r = solve_components(CoverageProblem([[1, 1, 0, 0], [0, 0, 1, 1]]), "highs", seed=0)
    >>> r.objective, r.lower_bound, r.info["components"]
    (2.0, 2.0, 2)
    """
    t0 = time.perf_counter()
    parts = components(problem)
    if not parts:
        return solve(problem, method, time_limit=time_limit, seed=seed, options=options)
    nnz_left = float(sum(c.problem.nnz for c in parts))
    selected = []
    bound = 0.0
    status = Status.OPTIMAL
    records = []
    messages = []
    for comp in parts:
        limit = None
        if time_limit is not None:
            left = float(time_limit) - (time.perf_counter() - t0)
            limit = max(1e-3, left * comp.problem.nnz / max(nnz_left, 1.0))
        nnz_left -= comp.problem.nnz
        r = solve(comp.problem, method, time_limit=limit, seed=seed, options=options)
        if _ORDER.index(r.status) > _ORDER.index(status):
            status = r.status
        if r.message and r.status is not Status.OPTIMAL:
            messages.append(r.message)
        if r.selected is None:
            selected = None
        elif selected is not None:
            selected.append(comp.cols[r.selected])
        bound = None if (bound is None or r.lower_bound is None) else bound + r.lower_bound
        records.append({"rows": comp.problem.n_rows, "cols": comp.problem.n_cols,
                        "objective": r.objective, "lower_bound": r.lower_bound,
                        "status": r.status.value})
    info = {"components": len(parts), "parts": records[:20]}
    sel = None if selected is None else np.sort(np.concatenate(selected))
    if sel is None and status in (Status.OPTIMAL, Status.FEASIBLE):
        status = Status.ERROR
    return make_placement(problem, sel, status, lower_bound=bound,
                          message="; ".join(dict.fromkeys(messages))[:500], info=info)
