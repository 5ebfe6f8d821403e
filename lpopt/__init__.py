"""lpopt: minimum landmark placement for indoor positioning with optimality gaps.

The public names are imported lazily so that ``import lpopt`` stays cheap and the solvers
never pull in the geometry stack. For a scenario, ``lpopt.coverage_for`` (the cached clause
matrix) and ``lpopt.place`` (cover factor, the exact reductions, a solver, the answer in
candidate indices; the same as :func:`lpopt.placement.place_on_coverage`) are the pipeline
of ``lpopt place``; ``lpopt.solve`` solves a bare problem as given, without reductions, by a
method's name or its configured parameters (:mod:`lpopt.solvers.params`:
``lpopt.solve(p, lpopt.HighsParams(time_limit=10))``). The missed-detection probability is
the module
:mod:`lpopt.zeta` (``lpopt.zeta.zeta(m, n, miss_prob)``).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "LpoptError": "lpopt.errors",
    "InputError": "lpopt.errors",
    "SolverUnavailableError": "lpopt.errors",
    "CoverageProblem": "lpopt.problem",
    "check_feasible": "lpopt.problem",
    "solve": "lpopt.solvers",
    "Placement": "lpopt.solvers",
    "Status": "lpopt.solvers",
    "METHODS": "lpopt.solvers",
    # a method's parameters, checked: solve(problem, HighsParams(time_limit=10))
    "configure": "lpopt.solvers",
    "Limits": "lpopt.solvers",
    "GreedyParams": "lpopt.solvers",
    "GreedyPruneParams": "lpopt.solvers",
    "SeedGreedyParams": "lpopt.solvers",
    "IlpParams": "lpopt.solvers",
    "HighsParams": "lpopt.solvers",
    "LpRoundParams": "lpopt.solvers",
    "LagrangianParams": "lpopt.solvers",
    "CertifiedParams": "lpopt.solvers",
    "read_orlib": "lpopt.orlib",
    "zeta_complement": "lpopt.zeta",
    "zeta_monte_carlo": "lpopt.zeta",
    "landmarks_met": "lpopt.missed",
    "success_probability": "lpopt.missed",
    "find_cover_factor": "lpopt.missed",
    "CoverFactorResult": "lpopt.missed",
    "FloorPlan": "lpopt.geometry",
    "Scenario": "lpopt.scenario",
    "load_scenario": "lpopt.scenario",
    "build_environment": "lpopt.scenario",
    "list_scenarios": "lpopt.scenario",
    "Environment": "lpopt.scenario",
    "Trajectory": "lpopt.geometry",
    "build_coverage": "lpopt.coverage",
    "verify_placement": "lpopt.verify",
    "trace_trajectory": "lpopt.verify",
    # the pipeline of `lpopt place`: cached coverage, cover factor, exact reductions, solve
    "coverage_for": "lpopt.placement",
    "place_on_coverage": "lpopt.placement",
    "place": ("lpopt.placement", "place_on_coverage"),
    "prepare_cover": "lpopt.placement",
    "PlaceOutcome": "lpopt.placement",
    "read_placement_csv": "lpopt.placement",
    "write_placement_csv": "lpopt.placement",
    "marker_table": "lpopt.markers",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    if name in _EXPORTS:
        where = _EXPORTS[name]
        module, attr = where if isinstance(where, tuple) else (where, name)
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'lpopt' has no attribute {name!r}")
