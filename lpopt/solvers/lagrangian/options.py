"""The options of :func:`lpopt.solvers.lagrangian.lagrangian`: their help, from the declaration
(:class:`~lpopt.solvers.params.LagrangianParams`), and the run's settings with the defaults
that depend on the run resolved."""

from __future__ import annotations

from ..params import LagrangianParams

__all__ = ["LAGRANGIAN_OPTIONS", "_parse_options"]

#: ``{option: help}`` of :func:`lagrangian`, from its declaration
#: (:class:`~lpopt.solvers.params.LagrangianParams`).
LAGRANGIAN_OPTIONS = LagrangianParams.option_help()


def _parse_options(options, time_limit, unit_costs):
    """The run's settings: ``options`` (a :class:`LagrangianParams`, or a dict of its keys,
    checked there) with the defaults that depend on the run (None) resolved."""
    p = options if isinstance(options, LagrangianParams) else \
        LagrangianParams.from_options(options)
    out = {f.name: getattr(p, f.name) for f in p.option_fields()}
    if time_limit is None:
        for key, default in (("max_iterations", 20000), ("max_stall_restarts", 3)):
            if out[key] is None:
                out[key] = default
    if out["weighting_ratio"] is None:
        out["weighting_ratio"] = (1000.0 if time_limit is not None else 100.0) \
            if unit_costs else 10.0
    if out["lp_init"] is True:
        out["lp_init"] = "auto"
    return out
