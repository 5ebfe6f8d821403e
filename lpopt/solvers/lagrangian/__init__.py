"""Lagrangian-relaxation heuristic for weighted set multicover (CFT 1999, Beasley 1990).

The method of :func:`lagrangian`: subgradient optimisation of the Lagrangian dual of the
multicover ILP gives a certified lower bound, and the multipliers drive primal heuristics
(greedy on Lagrangian costs, column fixing, refinement, local search) that give the
incumbent. Every hot loop is a numba kernel, compiled with ``cache=True``.

One module per component, each usable on its own:

- :mod:`.state`: the shared state: :class:`~.state.Arrays` (a problem or a core as named
  arrays, and what a set of columns covers), :class:`~.state.Incumbent` (best placement,
  best bound, proof), :class:`~.state.Context` (one run).
- :mod:`.budget`: :class:`~.budget.Budget`, deadline, iterations and target in one.
- :mod:`.dual`: L(u), its subgradient, the Held-Karp step with CFT's step rule.
- :mod:`.primal`: CFT's greedy on Lagrangian costs (one lazy heap).
- :mod:`.local_search`: redundant columns out, add-one/drop-some swaps.
- :mod:`.weighting`: the row-weighting local search (RWLS).
- :mod:`.core`: core pricing.
- :mod:`.lp_start`: LP-dual starts and LP roundings.
- :mod:`.layers`: layers and re-layering for multicover.
- :mod:`.cft`: CFT's three phases and refinement's fixing.
- :mod:`.driver`: the phase driver of a run, :class:`~.driver.Search`.
- :mod:`.method`: :func:`lagrangian` and :func:`warm_up`.
- :mod:`.options`: :data:`LAGRANGIAN_OPTIONS` and their parsing.
"""

from __future__ import annotations

# The kernels and helpers with a leading underscore are imported here for the tests and
# benchmarks that call them by their old names (``from lpopt.solvers.lagrangian import
# _local_search``, ...).
from .core import _row_best  # noqa: F401
from .dual import _lagrangian_value, _subgradient_steps, lagrangian_bound  # noqa: F401
from .local_search import _local_search  # noqa: F401
from .method import _WARM_NNZ, lagrangian, warm_up  # noqa: F401
from .options import LAGRANGIAN_OPTIONS, _parse_options  # noqa: F401
from .primal import _greedy_lagrangian
from .state import _fixed_cover  # noqa: F401
from .weighting import (  # noqa: F401
    _weighting_search,
    _wls_can_add,
    _wls_flip,
    _wls_gain,
    _wls_init,
    _wls_pick_removal,
)

__all__ = ["lagrangian", "LAGRANGIAN_OPTIONS", "lagrangian_bound", "warm_up"]
