"""``--method`` and ``--option KEY=VALUE``, shared by the commands that solve.

The method's ``--option`` items are read by its parameter declarations
(:mod:`lpopt.solvers.params`, :func:`solver_params`), and the commands that solve
(:class:`SolverCommand`) list every method's keys, defaults and ranges in their ``--help``
from the same declarations.
"""

from __future__ import annotations

import logging
import warnings

import click

from ..errors import InputError
from ..solvers import METHODS, Limits

__all__ = ["method_option", "solver_options_option", "solver_params", "SolverCommand"]

logger = logging.getLogger(__name__)


class _MethodOption(click.Option):
    """``--method``: its help lists every registered solver with its one-line description.

    The listing is written only when the help is printed.
    """
    def get_help_record(self, ctx):

        listing = "; ".join(f"{name}: {m.description}" + (" (exact)" if m.exact else "")
                            for name, m in METHODS.items())
        self.help = (f"Solver method, one of: {listing}. Its --option keys: see \"Options of "
                     f"--method\" below.")
        return super().get_help_record(ctx)


def method_option(default: str):
    return click.option("--method", default=default, show_default=True, cls=_MethodOption,
                        help="Solver method (see --help).")


#: ``--option KEY=VALUE`` (repeatable): one option of the chosen method.
solver_options_option = click.option(
    "--option", "solver_options", multiple=True, metavar="KEY=VALUE",
    help="An option of the method (repeatable), checked against its declaration before any "
         "work; \"Options of --method\" below lists every method's keys with their defaults "
         "and ranges. VALUE is read as an integer, a number, true/false, none, a list of "
         "integers (1,5,9) or else a string: --option lp_init=ipm --option lp_share=0.3.")


class SolverCommand(click.Command):
    """A command that solves: its ``--help`` ends with the ``--option`` keys of every method,
    each with its default, range and help, written from the methods' declarations."""

    def format_epilog(self, ctx, formatter):
        super().format_epilog(ctx, formatter)
        for name, m in METHODS.items():
            with formatter.section(f"Options of --method {name}"):
                rows = [(f"{r['key']}={r['default']}",
                         (f"{r['range']}: " if r["range"] else "") + r["doc"])
                        for r in m.params.describe()]
                if rows:
                    formatter.write_dl(rows)
                else:
                    formatter.write_text("(none)")


def solver_params(method: str, items, *, time_limit=None, seed=None) -> Limits:
    """``--method`` and its ``--option KEY=VALUE`` items as the method's checked parameters
    (:meth:`lpopt.solvers.params.Limits.from_cli`), before any long work; a deprecated
    combination is one warning line on stderr.

    >>> solver_params("lagrangian", ["lp_init=ipm", "lp_share=0.25", "core=false"]).options()
    {'lp_init': 'ipm', 'lp_share': 0.25, 'core': False}
    """
    if method not in METHODS:
        raise InputError(f"--method: must be one of {', '.join(METHODS)}; got {method!r}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DeprecationWarning)
        params = METHODS[method].params.from_cli(items, time_limit=time_limit, seed=seed)
    for w in caught:
        logger.warning("%s", w.message)
    return params
