"""The options of :func:`lpopt.solvers.lagrangian.lagrangian`: their descriptions and their
parsing into a dict of checked values (defaults filled in)."""

from __future__ import annotations

import numpy as np

from ...errors import InputError
from ..result import check_options, float_option, int_option

__all__ = ["LAGRANGIAN_OPTIONS", "_parse_options"]

#: Options :func:`lagrangian` accepts in ``options``.
LAGRANGIAN_OPTIONS = {
    "max_iterations": "total subgradient iterations over all phases, an integer >= 1 "
                      "(default 20000 without a time limit, unlimited with one)",
    "mip_rel_gap": "stop once (objective - lower_bound) / objective <= this, in [0, 1) "
                   "(default 0: stop only on a proof of optimality)",
    "step_factor": "initial Held-Karp step factor lambda, in (0, 2] (default 0.1)",
    "heuristic_iterations": "subgradient iterations of a heuristic phase, each followed by "
                            "a greedy on Lagrangian costs, an integer >= 1 (default 100)",
    "fix_fraction": "column fixing: share of the residual greedy's picks fixed per round, "
                    "in (0, 1] (default 0.1)",
    "refine_fraction": "refinement: initial share of rows covered by the fixed part of the "
                       "best placement, in (0, 1) (default 0.3)",
    "core": "'auto' (default: a core when n_cols > 10 n_rows), True or False: work on a "
            "core of low reduced-cost columns, re-priced on the full problem",
    "core_per_row": "core: columns kept per row beyond its need, an integer >= 1 "
                    "(default 5)",
    "max_stall_restarts": "stop after this many restarts in a row that found no better "
                          "placement, an integer >= 0 (default 3 without a time limit, "
                          "unlimited with one)",
    "weighting_ratio": "steps of the row-weighting local search per subgradient iteration, "
                       "a number >= 0 (default when all costs are equal, where it is the "
                       "main primal heuristic and runs on the whole problem: 1000 with a "
                       "time limit, 100 without; else 10, on the core; 0 turns it off)",
    "local_search": "drop redundant columns and try add-one/drop-some swaps on every "
                    "heuristic placement (default True)",
    "lp_init": "start the multipliers from the LP dual solved by HiGHS: 'auto' (default: "
               "IPM without crossover when nnz <= 5e6 and no core is used), 'simplex', "
               "'ipm', 'pdlp' or False "
               "(start from min c_j/|col j|); the dual's L(u) is offered as a bound",
    "lp_share": "with a time limit, the LP gets at most this share of it, in (0, 1) "
                "(default 0.4)",
    "layers": "multicover: first build a placement as layers, one set cover per unit of need "
              "(each a Lagrangian search of its own, the later ones started from the first "
              "one's multipliers), whose union covers every row its need: 'auto' (default: "
              "with a time limit, some row needing >= 2 and nnz >= 2e5), True or False",
    "layers_share": "with a time limit, the layers get this share of it, in (0, 1) "
                    "(default 0.75)",
}


def _parse_options(options, time_limit, unit_costs):
    opts = check_options("lagrangian", options, LAGRANGIAN_OPTIONS)
    out = {
        "max_iterations": int_option(opts, "max_iterations",
                                     20000 if time_limit is None else None, 1, True),
        "mip_rel_gap": float_option(opts, "mip_rel_gap", 0.0, 0.0, 1.0, False, True),
        "step_factor": float_option(opts, "step_factor", 0.1, 0.0, 2.0, True, False),
        "heuristic_iterations": int_option(opts, "heuristic_iterations", 100, 1),
        "fix_fraction": float_option(opts, "fix_fraction", 0.1, 0.0, 1.0, True, False),
        "refine_fraction": float_option(opts, "refine_fraction", 0.3, 0.0, 1.0, True, True),
        "core_per_row": int_option(opts, "core_per_row", 5, 1),
        "max_stall_restarts": int_option(opts, "max_stall_restarts",
                                         3 if time_limit is None else None, 0, True),
    }
    if out["max_iterations"] is None and out["max_stall_restarts"] is None \
            and time_limit is None:
        raise InputError("options['max_iterations']: None (no limit) needs a time_limit or "
                         "max_stall_restarts")
    out["weighting_ratio"] = float_option(opts, "weighting_ratio",
                                          (1000.0 if time_limit is not None else 100.0)
                                          if unit_costs else 10.0, 0.0, 1e6, False,
                                          False)
    core = opts.get("core", "auto")
    if core not in ("auto", True, False):
        raise InputError(f"options['core']: must be 'auto', True or False, got {core!r}")
    out["core"] = core
    lp_init = opts.get("lp_init", "auto")
    if lp_init is True:
        lp_init = "auto"
    if lp_init not in ("auto", "simplex", "ipm", "pdlp", False):
        raise InputError(f"options['lp_init']: must be 'auto', 'simplex', 'ipm', 'pdlp' or "
                         f"False, got {lp_init!r}")
    out["lp_init"] = lp_init
    out["lp_share"] = float_option(opts, "lp_share", 0.4, 0.0, 1.0, True, True)
    ls = opts.get("local_search", True)
    if not isinstance(ls, (bool, np.bool_)):
        raise InputError(f"options['local_search']: must be True or False, got {ls!r}")
    out["local_search"] = bool(ls)
    layers = opts.get("layers", "auto")
    if layers not in ("auto", True, False):
        raise InputError(f"options['layers']: must be 'auto', True or False, got {layers!r}")
    out["layers"] = layers
    out["layers_share"] = float_option(opts, "layers_share", 0.75, 0.0, 1.0, True, True)
    return out
