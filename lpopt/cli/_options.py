"""Options shared by several commands, each defined once with its unit and default."""

from __future__ import annotations

import re

import click

from ..checks import max_workers
from ..cluster import resolve_scheduler
from ..errors import InputError
from ..problem import CoverageProblem
from ..solvers import METHODS, solve

__all__ = ["method_option", "workers_option", "scheduler_option", "time_limit_option",
           "rgbd_option", "json_option", "solver_options_option", "parse_solver_options"]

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


def _check_workers(ctx, param, value):
    """``--workers`` above 4 per CPU is refused before any work (not clipped: a number the
    user typed is not silently changed)."""
    cap = max_workers()
    if value is not None and value > cap:
        raise click.BadParameter(f"at most {cap} (4 per CPU of this machine: more processes "
                                 f"only compete for the cores, and each holds its own copy of "
                                 f"the arrays); got {value}", ctx=ctx, param=param)
    return value


def _check_scheduler(ctx, param, value):
    """``--scheduler`` (or ``$LPOPT_DASK_SCHEDULER``) checked before any work: a scheduler
    file that does not exist is named at once."""
    resolve_scheduler(value)  # InputError: one line, exit 2
    return value


def workers_option(default: int):
    return click.option("--workers", default=default, show_default=True,
                        type=click.IntRange(min=1), callback=_check_workers,
                        help="Processes that generate clauses in parallel (one trajectory "
                             "batch each; 1 runs in this process; at most 4 per CPU).")


def scheduler_option(what: str = "Clause generation"):
    return click.option("--scheduler", default=None, metavar="ADDRESS",
                        callback=_check_scheduler,
                        help=f"{what} on Dask: 'local' starts a LocalCluster of --workers "
                             "processes, an address (tcp://host:8786) or a scheduler file "
                             "(*.json) uses a running cluster (default: "
                             "$LPOPT_DASK_SCHEDULER, else lpopt's own process pool).")


def time_limit_option(help_text: str = "Time limit of the solve [s] (default: no limit)."):
    return click.option("--time-limit", "time_limit",
                        type=click.FloatRange(min=0, min_open=True), default=None,
                        help=help_text)


#: ``--option KEY=VALUE`` (repeatable): one option of the chosen method's ``solve()``.
solver_options_option = click.option(
    "--option", "solver_options", multiple=True, metavar="KEY=VALUE",
    help="An option of the method, as solve(options=...) takes it (repeatable; see "
         "--method's help for each method's keys). VALUE is read as an integer, a number, "
         "true/false, or else a string: --option lp_init=ipm --option lp_share=0.3.")

_INT = re.compile(r"[+-]?\d+")


def _value(text: str):
    """``KEY=VALUE``'s value: int, float, bool (true/false, any case) or the string."""
    if _INT.fullmatch(text):
        return int(text)
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        return float(text)
    except ValueError:
        return text


def parse_solver_options(method: str, items, *, time_limit=None) -> dict:
    """The ``--option KEY=VALUE`` items as an options dict, checked against ``method``.

    Keys are checked against ``METHODS[method].options``; values by solving a two-column
    problem with them (the method's own checks, so the error is the one the real solve
    would raise), before any long work. Every error is one :class:`InputError` line that
    names the option and the method's keys.

    >>> parse_solver_options("lagrangian", ["lp_init=ipm", "lp_share=0.25", "core=false"])
    {'lp_init': 'ipm', 'lp_share': 0.25, 'core': False}
    """
    allowed = METHODS[method].options
    keys = ", ".join(sorted(allowed)) or "none"
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError(f"--option {item!r}: must be KEY=VALUE (method {method!r} "
                             f"takes: {keys})")
        if key not in allowed:
            raise InputError(f"--option {item}: method {method!r} has no option {key!r} "
                             f"(its options: {keys})")
        if key in out:
            raise InputError(f"--option {item}: {key!r} is given twice (method {method!r} "
                             f"takes: {keys})")
        out[key] = _value(text.strip())
    if out:
        probe = CoverageProblem([[1, 1]], costs=[1.0, 2.0], name="option-check")
        try:
            solve(probe, method, time_limit=time_limit, seed=0, options=dict(out))
        except InputError as exc:
            raise InputError(f"--option {' '.join(items)}: {exc} (method {method!r} "
                             f"takes: {keys})") from None
    return out
