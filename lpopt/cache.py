"""On-disk cache of coverage matrices, keyed by the scenario and the code that builds them.

The key is a SHA-256 of the scenario's resolved parameters (``Scenario.to_dict()``, which
includes the sensor choice), of the content of every file it reads (floor plan, ROS map
image, trajectory CSV) and of the source of every module that clause generation imports,
found from the import statements (:func:`lpopt.provenance.module_closure` of
:mod:`lpopt.coverage`), so moving or adding a module that shapes clauses can never serve a
stale matrix. Changing a parameter or that code gives a new key; stale entries are simply
never read again.
Entries are written atomically by :meth:`lpopt.coverage.CoverageResult.save`.

Solver answers are cached too (``solves/``), keyed by the content of the reduced problem,
the method, seed, time limit, options and a hash of the solver code and HiGHS/cvxpy
versions, so a second ``lpopt reproduce`` re-solves nothing.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from functools import lru_cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from ._io import atomic_open
from .problem import check_feasible
from .provenance import modules_version
from .scenario import scenario_input_files
from .solvers import Placement

__all__ = ["default_cache_dir", "clause_code_version", "scenario_key", "coverage_path",
           "solver_version", "solve_path", "load_placement", "store_placement"]

log = logging.getLogger(__name__)

#: The module whose import closure decides the clause matrix of a scenario.
CLAUSE_MODULE = "lpopt.coverage"
#: The module whose import closure decides a solver's answer.
SOLVER_MODULE = "lpopt.solvers"


def default_cache_dir() -> Path:
    """``$LPOPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/lpopt``, else ``~/.cache/lpopt``."""
    if os.environ.get("LPOPT_CACHE_DIR"):
        return Path(os.environ["LPOPT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or (Path.home() / ".cache")
    return Path(base) / "lpopt"


def clause_code_version() -> str:
    """Hash of the source of every module clause generation imports (16 hex digits)."""
    return modules_version(CLAUSE_MODULE)


def scenario_key(scenario) -> str:
    """Cache key of a scenario's coverage matrix: parameters, input file contents, code."""
    params = scenario.to_dict()
    h = hashlib.sha256(json.dumps(params, sort_keys=True, default=str).encode())
    for f in scenario_input_files(scenario):
        if f.suffix.lower() == ".toml":
            continue  # its content is the parameters, already hashed
        h.update(str(f).encode())
        h.update(f.read_bytes() if f.is_file() else b"<missing>")
    h.update(clause_code_version().encode())
    return h.hexdigest()[:24]


def coverage_path(scenario, cache_dir=None) -> Path:
    """Where the coverage of ``scenario`` is (or would be) cached."""
    base = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    sensors = "rgbd" if scenario.rgbd.enabled else "no_rgbd"
    return base / f"coverage-{scenario.name}-{sensors}-{scenario_key(scenario)}.npz"


@lru_cache(maxsize=1)
def solver_version() -> str:
    """Hash of the solver code and the HiGHS / cvxpy versions (a solve cache key part)."""

    h = hashlib.sha256(modules_version(SOLVER_MODULE).encode())
    for pkg in ("highspy", "cvxpy"):
        try:
            h.update(f"{pkg}={version(pkg)}".encode())
        except PackageNotFoundError:
            h.update(f"{pkg}=none".encode())
    return h.hexdigest()[:16]


def solve_path(problem, method: str, *, seed, time_limit, options, cache_dir=None) -> Path:
    """Where the answer of ``method`` on ``problem`` (content-addressed) is cached."""
    h = hashlib.sha256()
    m = problem.matrix
    for arr in (m.indptr, m.indices, problem.need, problem.costs):
        h.update(np.ascontiguousarray(arr).tobytes())
    mult = getattr(problem, "multiplicity", None)
    if mult is not None and np.any(mult != 1):  # only the seed's greedy reads it
        h.update(b"multiplicity")
        h.update(np.ascontiguousarray(mult).tobytes())
    h.update(json.dumps({"shape": list(m.shape), "method": method, "seed": seed,
                         "time_limit": time_limit, "options": options,
                         "solver": solver_version()}, sort_keys=True, default=str).encode())
    base = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return base / "solves" / f"{method}-{h.hexdigest()[:24]}.json"


def load_placement(path: Path, problem=None) -> Placement | None:
    """A cached :class:`~lpopt.solvers.Placement`, or None if absent, unreadable or wrong.

    An entry is used only when it names the file it was stored under (its key), its
    placement passes the independent :func:`lpopt.problem.check_feasible` on ``problem``,
    its objective is the cost of that placement and its bound does not exceed it. Anything
    else is logged as a warning and the problem is solved again.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        pl = Placement.from_dict(data, info={"cached": True})
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.warning("ignoring unreadable solve cache entry %s: %s", path, exc)
        return None
    why = None
    if data.get("key") != path.stem:
        why = f"it was stored under key {data.get('key')!r}, not {path.stem!r}"
    elif problem is not None and pl.selected is not None:
        sel = pl.selected
        if sel.size and (sel.min() < 0 or sel.max() >= problem.n_cols):
            why = "its placement names columns the problem does not have"
        elif not check_feasible(problem, sel).ok:
            why = "its placement leaves a row short of its need"
        elif pl.objective is None or abs(pl.objective - float(problem.costs[sel].sum())) > 1e-6:
            why = "its objective is not the cost of its placement"
        elif pl.lower_bound is not None and pl.lower_bound > pl.objective + 1e-6:
            why = "its lower bound exceeds its objective"
    if why:
        log.warning("ignoring solve cache entry %s: %s; solving again", path, why)
        return None
    return pl


def store_placement(path: Path, placement: Placement) -> None:
    """Cache a placement under its key (atomic; a read-only cache is not an error)."""
    path = Path(path)
    try:
        with atomic_open(path, "w") as fh:
            json.dump({**placement.to_dict(), "key": path.stem}, fh)
    except OSError as exc:
        log.warning("could not write solve cache entry %s: %s", path, exc)
