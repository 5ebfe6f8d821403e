"""Helpers shared by the test files: one definition each (``conftest.py`` has the fixtures).

- :func:`run_cli` runs the command line in this process through click's ``CliRunner``, as a
  fresh ``python -m lpopt`` process would see it (exit code, stdout, stderr, logging);
  :func:`run_process` starts the real process, for what only a process shows (a signal,
  a resource limit, an exit code of the interpreter, worker processes, a TTY).
- :func:`brute_force` and :func:`brute_force_budget`: optima by enumerating every subset,
  independent of every solver.
- :func:`random_problem`: the seeded random set-multicover instances of the solver tests.
- :data:`MINI_CORRIDOR`: the 4 m x 20 m corridor scenario of the CLI and fault tests.

The module is imported by name (``from _helpers import ...``): pytest puts ``tests/`` on
``sys.path`` (the test files have no package), and a ``conftest.py`` is not meant to be
imported.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import traceback
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lpopt.problem import CoverageProblem

__all__ = ["Ran", "run_cli", "run_process", "one_error_line", "brute_force",
           "brute_force_budget", "random_problem", "MINI_CORRIDOR", "corridor_toml", "ROOT",
           "ORLIB", "EXAMPLE_PLAN"]

#: The checkout (the folder holding ``lpopt/`` and ``tests/``).
ROOT = Path(__file__).resolve().parents[1]
#: The OR-Library files of the tests (see their README.md).
ORLIB = ROOT / "tests" / "data" / "orlib"
#: The example office GeoJSON of the README (the ``example_plan`` fixture loads it).
EXAMPLE_PLAN = ROOT / "experiments" / "example_plan.geojson"


# ------------------------------------------------------------------ the command line

@dataclass(frozen=True)
class Ran:
    """What a run of the command line gave: the fields of ``subprocess.CompletedProcess``
    the tests read, for a run in this process and a real one alike."""

    args: list
    returncode: int
    stdout: str
    stderr: str
    exception: BaseException | None = None


@contextmanager
def _process_like(cwd):
    """The working directory ``cwd`` and the logging of a fresh interpreter for one run.

    The CLI configures logging with ``logging.basicConfig`` (level from ``-v``, to stderr),
    which does nothing when the root logger has handlers, as it has under pytest: without
    them for the run, the CLI's warnings and ``-v`` output reach the run's stderr as in a
    real process (a test that no warning is printed could otherwise not fail).
    """
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    old_cwd = os.getcwd()
    root.handlers.clear()
    try:
        if cwd is not None:
            os.chdir(cwd)
        yield
    finally:
        os.chdir(old_cwd)
        for h in root.handlers:  # basicConfig's, on the runner's closed stream
            root.removeHandler(h)
        root.handlers[:] = handlers
        root.setLevel(level)


def run_cli(*args, env: dict | None = None, env_extra: dict | None = None, cwd=None,
          input: str | None = None) -> Ran:
    """``lpopt ARGS`` in this process (click's ``CliRunner``), as a fresh process runs it.

    Parameters
    ----------
    *args
        The command line after ``lpopt`` (converted with ``str``).
    env : dict, optional
        The whole environment of the run, as ``subprocess.run``'s ``env=`` (variables of
        this process not in it are unset for the run); None keeps this process's.
    env_extra : dict, optional
        Variables set on top of ``env`` for the run.
    cwd : path, optional
        The working directory during the run.
    input : str, optional
        Standard input (empty by default).

    Returns
    -------
    Ran
        An exception the command line lets escape (not ``SystemExit``) is printed on
        ``stderr`` as Python would print it, with ``returncode`` 1: a test that stderr
        holds no traceback holds for the real process too.
    """
    from click.testing import CliRunner

    from lpopt.cli import main

    argv = [str(a) for a in args]
    overrides = {}
    if env is not None:
        overrides = {k: None for k in os.environ if k not in env}
        overrides.update({k: str(v) for k, v in env.items()})
    overrides.update({k: str(v) for k, v in (env_extra or {}).items()})
    with _process_like(cwd):
        r = CliRunner().invoke(main, argv, env=overrides, input=input, prog_name="lpopt")
    stderr = r.stderr
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        stderr += "Traceback (most recent call last):\n" + "".join(
            traceback.format_exception(r.exception)[1:])
    return Ran(argv, r.exit_code, r.stdout, stderr, r.exception)


def run_process(*args, env: dict | None = None, env_extra: dict | None = None, cwd=None,
                  module: str = "lpopt", timeout: float = 600,
                  **kwargs) -> subprocess.CompletedProcess:
    """``python -m lpopt ARGS`` in a real process (text output captured).

    For what only a process shows: a signal, a resource limit (``preexec_fn=``), worker
    processes, the interpreter's exit code. ``env`` and ``env_extra`` as for :func:`run_cli`;
    the other keywords go to ``subprocess.run``. The checkout is put first on ``PYTHONPATH``,
    so the process runs this checkout's lpopt from any ``cwd``.
    """
    env = {**(os.environ if env is None else env), **(env_extra or {})}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    kwargs.setdefault("capture_output", True)
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], env=env, cwd=cwd,
                          text=True, timeout=timeout, **kwargs)


def one_error_line(r, *words, code: int = 2) -> str:
    """Assert ``r`` failed with ``code`` and one line ``lpopt: error: ...`` holding ``words``
    on stderr, no traceback; return the line."""
    assert r.returncode == code, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lpopt: error:"), r.stderr
    assert "Traceback" not in r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


# ------------------------------------------------------------------ scenarios

#: The 4 m x 20 m corridor with 6 straight paths at xi = 0.2 m: seconds to generate.
MINI_CORRIDOR = """name = "{name}"
[floorplan]
kind = "corridor"
width_m = 4.0
length_m = 20.0
[trajectories]
kind = "straight"
count = {count}
[placement]
xi_m = 0.2
"""


def corridor_toml(name: str = "mini", *, count: int = 6, extra: str = "") -> str:
    """:data:`MINI_CORRIDOR` with a name, a path count and more TOML after it."""
    return MINI_CORRIDOR.format(name=name, count=count) + extra


# ------------------------------------------------------------------ problems and optima

def _subsets(n: int) -> np.ndarray:
    """Every subset of ``n`` columns as a (2^n, n) 0/1 matrix."""
    return ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(np.int64)


def brute_force(p: CoverageProblem) -> float | None:
    """Cheapest subset of columns covering every row its need, over all 2^n subsets (None:
    no subset does). Independent of every solver; for up to about 16 columns."""
    dense = p.matrix.toarray().astype(np.int64)
    masks = _subsets(dense.shape[1])
    ok = np.all(masks @ dense.T >= p.need[None, :], axis=1)
    return float((masks[ok] @ p.costs).min()) if ok.any() else None


def brute_force_budget(p: CoverageProblem, weights, budget: int) -> float:
    """Largest weight of the rows satisfied (covered at least ``need`` times: a row of need 0
    always is) by at most ``budget`` columns, over all subsets."""
    dense = p.matrix.toarray().astype(np.int64)
    w = np.asarray(weights, dtype=float)
    masks = _subsets(dense.shape[1])
    masks = masks[masks.sum(axis=1) <= budget]
    satisfied = masks @ dense.T >= p.need[None, :]
    return float((satisfied @ w).max())


def random_problem(seed: int, n_rows: int = 60, n_cols: int = 40, density: float = 0.15,
                   cover: int = 1, kind: str = "integer", *, max_cost: int = 30,
                   name: str | None = None) -> CoverageProblem:
    """A seeded random instance: each entry with probability ``density``, every row with at
    least one column, costs ``kind`` ("unit", "integer" in [1, max_cost), "real" in
    [0.1, 5]), every need ``cover`` (capped at the row's columns by ``with_cover``).

    The integer costs are drawn for every kind, the real ones after them: the instances are
    those the tests were written on.
    """
    rng = np.random.default_rng(seed)
    dense = (rng.random((n_rows, n_cols)) < density).astype(int)
    dense[np.arange(n_rows), rng.integers(0, n_cols, n_rows)] = 1
    integer = rng.integers(1, max_cost, n_cols)
    costs = {"unit": None, "integer": integer,
             "real": np.round(rng.uniform(0.1, 5.0, n_cols), 3) if kind == "real" else None}[kind]
    return CoverageProblem(dense, None, costs, name=name or f"r{seed}").with_cover(cover)[0]
