"""Options shared by several commands, each declared once (here) with its check and help.

Every command takes ``--json``, ``--force``, ``--seed``, ``--cover``, ``--rgbd/--no-rgbd``,
``--time-limit``, ``--workers`` and ``--scheduler`` from these decorators; a command says
only what its seed seeds, or what else its ``--force`` allows, in words of its own. The
solver's ``--method`` and ``--option`` are in :mod:`lpopt.cli._solver_options` (they import
the solver registry, which a command that does not solve does not pay for).
"""

from __future__ import annotations

import click

from ..checks import MAX_COVER_N, max_workers
from ..cluster import resolve_scheduler
from ..errors import InputError

__all__ = ["workers_option", "scheduler_option", "time_limit_option", "rgbd_option",
           "json_option", "force_option", "seed_option", "cover_option"]

#: ``--rgbd/--no-rgbd``: None keeps the scenario's own sensor configuration.
rgbd_option = click.option("--rgbd/--no-rgbd", default=None,
                           help="Use the RGB-D wall measurements (default: as the scenario says).")
#: ``--json``: exactly one JSON object on stdout.
json_option = click.option("--json", "as_json", is_flag=True,
                           help="Print exactly one JSON object on stdout.")


def force_option(also: str = ""):
    """``--force``: replace an output file lpopt did not write; ``also``: what else it
    allows in this command."""
    return click.option("--force", is_flag=True,
                        help="Replace an existing output file that lpopt did not write or that "
                             "is of another kind (never an input)" + (f"; {also}" if also else "")
                             + ".")


def seed_option(default: int | None = 0, what: str = "the solver"):
    """``--seed``: an integer >= 0 (None: the default of what it seeds)."""
    return click.option("--seed", type=click.IntRange(min=0), default=default,
                        show_default=default is not None,
                        help=f"Seed of {what}, an integer >= 0 (the same seed gives the same "
                             f"answer).")


def _check_cover(ctx, param, value):
    """``--cover`` checked before any work, with one message for every command."""
    if value is not None and value < 1:
        raise InputError(f"--cover: must be an integer >= 1, got {value}")
    if value is not None and value > MAX_COVER_N:
        raise InputError(f"--cover: must be at most {MAX_COVER_N}, got {value}")
    return value


def cover_option(default: int | None = 1, *, dest: str = "cover_n", what: str = ""):
    """``--cover N``: the cover factor, 1..:data:`~lpopt.checks.MAX_COVER_N`."""
    return click.option("--cover", dest, type=int, default=default,
                        show_default=default is not None, callback=_check_cover,
                        help=f"Cover factor n (1..{MAX_COVER_N}): every clause (row) needs "
                             f"min(n, |clause|) markers (columns)" + (f"; {what}" if what else "")
                             + ".")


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
