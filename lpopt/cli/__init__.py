"""The ``lpopt`` command line. The CLI owns stdout; logs and progress go to stderr.

Each command lives in a module of this package (:data:`COMMANDS` says which) and registers
itself on :data:`main`; a module is imported only when one of its commands runs, so a
command pays for the libraries it uses and no others. With ``--json`` a command prints
exactly one JSON object on stdout. Every :class:`~lpopt.errors.LpoptError` becomes one line
on stderr and exit code 2.
"""

from __future__ import annotations

import importlib
import json
import logging
import math
import sys

import click
import numpy as np

from ..errors import LpoptError

__all__ = ["main", "emit_json", "EXIT_NO_PLACEMENT", "EXIT_INPUT", "EXIT_VIOLATIONS",
           "EXIT_NO_SAFE_COVER"]

#: Exit codes of every command (README, "Guarantees"). 0 is success.
EXIT_NO_PLACEMENT = 1  # the solver returned no placement (infeasible, error, limit with none)
EXIT_INPUT = 2         # bad input: one line on stderr naming the input
EXIT_VIOLATIONS = 3    # lpopt verify: some trajectory exceeds xi with every detection made
EXIT_NO_SAFE_COVER = 4  # lpopt place --miss-prob: no cover factor up to the limit is safe

#: Command name -> (module of this package that defines it, one-line help for ``--help``).
COMMANDS = {
    "scenarios": ("environment", "List the built-in scenarios, or every default with --defaults."),
    "plot": ("plot", "Draw a scenario: plan, walls, rooms, candidates, trajectories."),
    "coverage": ("place", "Generate the clause (coverage) matrix of a scenario as an .npz."),
    "place": ("place", "Place landmarks for a scenario and write them as CSV."),
    "verify": ("verify", "Run the full EKF with a placement along every trajectory."),
    "solve": ("solve", "Solve a set-multicover problem (OR-Library file or coverage .npz)."),
    "reproduce": ("reproduce", "Recompute the seed's Tables III and IV, gaps and figures."),
    "generate": ("generate", "Write a synthetic office, mall or terminal as GeoJSON."),
    "export": ("export", "Export a placement's markers: CSV, GeoJSON, ROS YAML, install sheet."),
}


class _InputFailure(click.ClickException):
    exit_code = EXIT_INPUT

    def show(self, file=None) -> None:
        click.echo(f"lpopt: error: {self.message}", err=True)


class _Group(click.Group):
    """Lazy commands; every LpoptError raised by a command becomes one line and exit code 2."""

    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        if name in COMMANDS and name not in self.commands:
            importlib.import_module(f"{__name__}.{COMMANDS[name][0]}")
        return super().get_command(ctx, name)

    def format_commands(self, ctx, formatter):
        # The static one-liners: listing the commands must not import every command module.
        rows = [(name, COMMANDS[name][1]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except LpoptError as exc:
            raise _InputFailure(str(exc)) from None
        except OSError as exc:  # a read-only or full disk, a missing folder: one line
            where = exc.filename if exc.filename is not None else ""
            what = exc.strerror or type(exc).__name__
            raise _InputFailure(f"{where}: {what}" if where else f"{what}: {exc}") from None

    def main(self, *args, **kwargs):
        """Argument errors are one line too (click prints usage, a hint and the error)."""
        kwargs.pop("standalone_mode", None)
        try:
            rv = super().main(*args, standalone_mode=False, **kwargs)
        except click.UsageError as exc:
            where = f"{exc.ctx.command_path}: " if exc.ctx is not None else ""
            click.echo(f"lpopt: error: {where}{exc.format_message()} (see --help)", err=True)
            sys.exit(EXIT_INPUT)
        except click.ClickException as exc:
            exc.show()
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("lpopt: aborted", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More log output on stderr (-v info, -vv debug).")
@click.version_option(package_name="lpopt")
def main(verbose: int) -> None:
    """lpopt: fewest landmarks that keep a walker's position uncertainty below a bound."""
    level = logging.WARNING - 10 * min(verbose, 2)
    logging.basicConfig(level=level, stream=sys.stderr,
                        format="%(levelname)s %(name)s: %(message)s")


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def emit_json(payload: dict) -> None:
    """Print exactly one JSON object on stdout (NaN/inf become null)."""
    click.echo(json.dumps(_jsonable(payload), sort_keys=False))
