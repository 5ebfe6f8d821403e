"""``lpopt solve``: solve an OR-Library file or a coverage ``.npz`` with any method."""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import click

from .. import _io
from ..errors import InputError
from ..orlib import packaged_instance_path, packaged_instances, read_orlib
from ..problem_io import load_problem
from ..solvers import solve
from . import emit_json, main
from ._options import cover_option, json_option, seed_option, time_limit_option
from ._solver_options import SolverCommand, method_option, solver_options_option, solver_params

__all__ = ["solve_command", "load_any_problem", "resolve_problem_path"]

logger = logging.getLogger(__name__)


def resolve_problem_path(path: str | Path) -> Path:
    """``path`` itself, or the shipped OR-Library file when ``path`` is a built-in name.

    A bare name with no folder (``scp41`` or ``scp41.txt``) that is not an existing file but
    is one of :func:`lpopt.orlib.packaged_instances` means that shipped instance; anything
    else is taken as a path.
    """
    p = Path(path)
    if not p.exists() and p.parent == Path("."):
        stem = p.name[:-4] if p.name.lower().endswith(".txt") else p.name
        if stem in packaged_instances():
            return packaged_instance_path(stem)
    return p


def load_any_problem(path: str | Path):
    """A :class:`~lpopt.problem.CoverageProblem` from ``.npz`` (lpopt), ``scp*/rail*`` text,
    or the name of an OR-Library instance shipped with lpopt (``scp41``)."""
    path = resolve_problem_path(path)
    if path.suffix.lower() == ".npz":
        loaded = load_problem(path)
        mult = loaded.extras.get("clause_multiplicity")
        if mult is not None and loaded.problem.multiplicity is None:
            # a coverage file: the seed's greedy counts each merged clause this often
            return dataclasses.replace(loaded.problem, multiplicity=mult)
        return loaded.problem
    name = path.name.lower()
    if name.startswith(("scp", "rail")):
        if not path.exists() and path.parent == Path("."):
            raise InputError(f"{path}: OR-Library file not found (and not a built-in instance; "
                             f"built-in: {', '.join(packaged_instances())})")
        return read_orlib(path)
    raise InputError(f"{path}: PROBLEM must be an lpopt coverage .npz, an OR-Library "
                     f"scp*.txt / rail*.txt file or a built-in instance name "
                     f"({', '.join(packaged_instances())})")


@main.command("solve", cls=SolverCommand)
@click.argument("problem_path", metavar="PROBLEM", type=click.Path(dir_okay=False))
@cover_option(None, dest="cover")
@method_option("greedy")
@time_limit_option()
@click.option("--unit-costs", is_flag=True, help="Set every column cost to 1.")
@seed_option(None, "the method (default: its own)")
@solver_options_option
@json_option
def solve_command(problem_path, cover, method, time_limit, unit_costs, seed, solver_options,
                  as_json):
    """Solve the set-multicover PROBLEM (OR-Library scp*/rail* file or lpopt .npz).

    PROBLEM may also be the name of an OR-Library instance shipped with lpopt:
    `lpopt solve scp41` solves lpopt/data/orlib/scp41.txt.

    Exit code 0 when a placement is returned (OPTIMAL, FEASIBLE, LIMIT_REACHED with a
    placement), 1 otherwise (INFEASIBLE, ERROR, a limit with no placement), 2 on bad input.
    """
    if as_json:
        _io.set_quiet(True)
    params = solver_params(method, solver_options, time_limit=time_limit, seed=seed)
    options = params.options()
    problem = load_any_problem(problem_path)
    if unit_costs:
        problem = problem.unit_costs()
    if cover is not None:
        problem, n_capped = problem.with_cover(cover)
        if n_capped:
            logger.warning("%d rows have fewer than %d columns: their need was capped",
                           n_capped, cover)
    result = solve(problem, params)
    payload = {
        "method": result.method,
        "status": result.status.value,
        "objective": result.objective,
        "lower_bound": result.lower_bound,
        "gap": result.gap,
        "n_selected": result.n_selected,
        "selected": None if result.selected is None else result.selected.tolist(),
        "runtime_s": result.runtime_s,
        "n_rows": problem.n_rows,
        "n_cols": problem.n_cols,
        "options": options,
    }
    if "stages" in result.info:  # a composition (method certified): its stages and times
        payload["stages"] = result.info["stages"]
    if as_json:
        emit_json(payload)
    else:
        lb = "-" if result.lower_bound is None else f"{result.lower_bound:g}"
        gap = "-" if result.gap is None else f"{100 * result.gap:.2f}%"
        obj = "-" if result.objective is None else f"{result.objective:g}"
        opts = "".join(f" {k}={v}" for k, v in options.items())
        click.echo(f"{problem.name or Path(problem_path).name}: {problem.n_rows} rows x "
                   f"{problem.n_cols} columns, method {result.method}"
                   + (f" (options{opts})" if opts else ""))
        click.echo(f"status {result.status.value}  objective {obj}  lower bound {lb}  "
                   f"gap {gap}  selected {result.n_selected if result.selected is not None else '-'}"
                   f"  time {result.runtime_s:.3f} s")
        if result.message:
            click.echo(result.message)
    if result.selected is None:
        click.get_current_context().exit(1)
