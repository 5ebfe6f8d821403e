"""Options shared by several commands, each defined once with its unit and default."""

from __future__ import annotations

import click

from ..solvers import METHODS

__all__ = ["method_option", "workers_option", "scheduler_option", "time_limit_option",
           "rgbd_option", "json_option"]

#: ``--rgbd/--no-rgbd``: None keeps the scenario's own sensor configuration.
rgbd_option = click.option("--rgbd/--no-rgbd", default=None,
                           help="Use the RGB-D wall measurements (default: as the scenario says).")
#: ``--json``: exactly one JSON object on stdout.
json_option = click.option("--json", "as_json", is_flag=True,
                           help="Print exactly one JSON object on stdout.")


class _MethodOption(click.Option):
    """``--method``: its help lists every registered solver with its one-line description.

    The registry (and so numba and the solver backends) is imported only when the help is
    printed, so ``lpopt --help`` and commands that do not solve stay cheap.
    """
    def get_help_record(self, ctx):

        listing = "; ".join(f"{name}: {m.description}" + (" (exact)" if m.exact else "")
                            + (f" [solve() options: {', '.join(m.options)}]" if m.options else "")
                            for name, m in METHODS.items())
        self.help = f"Solver method, one of: {listing}."
        return super().get_help_record(ctx)


def method_option(default: str):
    return click.option("--method", default=default, show_default=True, cls=_MethodOption,
                        help="Solver method (see --help).")


def workers_option(default: int):
    return click.option("--workers", default=default, show_default=True,
                        type=click.IntRange(min=1),
                        help="Processes that generate clauses in parallel (one trajectory "
                             "batch each; 1 runs in this process).")


def scheduler_option(what: str = "Clause generation"):
    return click.option("--scheduler", default=None, metavar="ADDRESS",
                        help=f"{what} on Dask: 'local' starts a LocalCluster of --workers "
                             "processes, an address (tcp://host:8786) or a scheduler file "
                             "(*.json) uses a running cluster (default: "
                             "$LPOPT_DASK_SCHEDULER, else lpopt's own process pool).")


def time_limit_option(help_text: str = "Time limit of the solve [s] (default: no limit)."):
    return click.option("--time-limit", "time_limit",
                        type=click.FloatRange(min=0, min_open=True), default=None,
                        help=help_text)
