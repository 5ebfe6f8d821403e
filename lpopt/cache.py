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

Trust: file names derive from the key alone (the scenario name and the method enter only as
sanitised text, :func:`safe_name`) and every path resolves inside the cache folder
(:func:`entry_path`). Every entry carries a content digest checked on load: a coverage
entry the digest of its arrays (:func:`lpopt.problem_io.arrays_digest`, checked by
:func:`lpopt.problem_io.load_problem`; :func:`check_coverage_entry` refuses an entry without
one), a solve entry the digest of its own fields and of the problem it was solved on
(:func:`problem_digest`). An entry that fails a check is rebuilt with a warning, never used.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
from functools import lru_cache
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from ._io import atomic_open
from .errors import InputError
from .problem import check_feasible
from .problem_io import has_digest
from .provenance import modules_version
from .scenario import scenario_input_files
from .solvers import Placement, Status
from .solvers.result import proven_by_bound

__all__ = ["default_cache_dir", "clause_code_version", "scenario_key", "coverage_path",
           "solver_version", "solve_path", "load_placement", "store_placement", "safe_name",
           "entry_path", "problem_digest", "check_coverage_entry"]

log = logging.getLogger(__name__)

#: The module whose import closure decides the clause matrix of a scenario.
CLAUSE_MODULE = "lpopt.coverage"
#: The module whose import closure decides a solver's answer.
SOLVER_MODULE = "lpopt.solvers"
#: Longest piece of free text (a scenario name, a method) in a cache file name.
NAME_CAP = 48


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
    source = str(params.get("source") or "")
    for f in scenario_input_files(scenario):
        if source and f == Path(source):
            continue  # the scenario file: its content is the parameters, already hashed
        h.update(str(f).encode())
        h.update(f.read_bytes() if f.is_file() else b"<missing>")
    h.update(clause_code_version().encode())
    return h.hexdigest()[:24]


def safe_name(text, cap: int = NAME_CAP) -> str:
    """``text`` as a piece of a file name: only ``[A-Za-z0-9._-]`` (others become ``_``), no
    ``..``, no leading dot or dash, at most ``cap`` characters, never empty.

    >>> safe_name("../../../outside/escaped")
    '______outside_escaped'
    """
    out = re.sub(r"[^A-Za-z0-9._-]", "_", str(text))
    out = re.sub(r"\.{2,}", "_", out)
    out = out.lstrip(".-")[:cap]
    return out or "_"


def entry_path(base, name: str) -> Path:
    """``base / name``, checked to resolve inside ``base`` (symlinks followed).

    Raises InputError naming the entry when it does not: a name with a separator or ``..``,
    or an entry that is a symlink out of the cache.
    """
    base = Path(base)
    path = base / name
    root = base.resolve()
    if Path(name).name != name or name in ("", ".", "..") or \
            not path.resolve().is_relative_to(root):
        raise InputError(f"cache entry {str(path)!r}: must resolve inside the cache folder "
                         f"{str(root)!r}")
    return path


def coverage_path(scenario, cache_dir=None) -> Path:
    """Where the coverage of ``scenario`` is (or would be) cached.

    The name is the key's (:func:`scenario_key`), with the scenario name only as sanitised
    text (:func:`safe_name`); the path always lies inside the cache folder.
    """
    base = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    sensors = "rgbd" if scenario.rgbd.enabled else "no_rgbd"
    name = safe_name(scenario.name)  # the key is what follows the last "-"
    return entry_path(base, f"coverage-{name}-{sensors}-{scenario_key(scenario)}.npz")


def check_coverage_entry(path) -> None:
    """Raise InputError unless the cached coverage file carries a content digest.

    :func:`lpopt.problem_io.load_problem` checks the digest of every file that has one; a
    cache entry must have one (an entry whose digest was removed is an edited entry).
    """
    if not has_digest(path):
        raise InputError(f"{path}: a coverage cache entry must carry the content digest of "
                         f"its arrays (key 'digest'); this one has none")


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


def problem_digest(problem) -> str:
    """SHA-256 (hex) of what a solve reads of ``problem``: its shape, rows, needs, costs
    (and row multiplicities when they are not all 1; only the seed's greedy reads them)."""
    h = hashlib.sha256()
    m = problem.matrix
    for arr in (m.indptr, m.indices, problem.need, problem.costs):
        h.update(np.ascontiguousarray(arr).tobytes())
    mult = getattr(problem, "multiplicity", None)
    if mult is not None and np.any(mult != 1):
        h.update(b"multiplicity")
        h.update(np.ascontiguousarray(mult).tobytes())
    h.update(json.dumps(list(m.shape)).encode())
    return h.hexdigest()


def solve_path(problem, method: str, *, seed, time_limit, options, cache_dir=None) -> Path:
    """Where the answer of ``method`` on ``problem`` (content-addressed) is cached."""
    h = hashlib.sha256(problem_digest(problem).encode())
    h.update(json.dumps({"method": method, "seed": seed,
                         "time_limit": time_limit, "options": options,
                         "solver": solver_version()}, sort_keys=True, default=str).encode())
    base = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    solves = entry_path(base, "solves")
    return entry_path(solves, f"{safe_name(method)}-{h.hexdigest()[:24]}.json")


def _entry_digest(data: dict) -> str:
    """SHA-256 of a solve entry's fields but the digest itself (canonical JSON)."""
    body = {k: v for k, v in data.items() if k != "entry_digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def _redundant_column(problem, sel: np.ndarray) -> int | None:
    """A selected column of positive cost whose removal leaves every row covered (an
    optimal placement has none), or None."""
    if sel.size == 0:
        return None
    sub = problem.matrix[:, sel].astype(np.int64).tocsr()
    cover = np.asarray(sub.sum(axis=1)).ravel()
    tight = cover <= problem.need  # rows that lose their need with any of their columns
    in_tight = np.asarray(sub[tight].sum(axis=0)).ravel()
    free = np.flatnonzero((in_tight == 0) & (problem.costs[sel] > 0))
    return int(sel[free[0]]) if free.size else None


def load_placement(path: Path, problem=None) -> Placement | None:
    """A cached :class:`~lpopt.solvers.Placement`, or None if absent, unreadable or wrong.

    An entry is used only when it names the file it was stored under (its key), its
    content digest is that of its fields, it records the digest of ``problem`` (the problem
    it was solved on), its placement passes the independent
    :func:`lpopt.problem.check_feasible` on ``problem``, its objective is the cost of that
    placement, its bound does not exceed it, and an OPTIMAL claim is consistent: its bound
    proves it and no selected column of positive cost can be dropped. Anything else is
    logged as a warning and the problem is solved again.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        pl = Placement.from_dict(data, info={"cached": True})
    except (OSError, ValueError, KeyError, TypeError, RecursionError) as exc:
        log.warning("ignoring unreadable solve cache entry %s: %s", path, exc)
        return None
    why = None
    if not isinstance(data, dict):
        why = "it is not a JSON object"
    elif data.get("key") != path.stem:
        why = f"it was stored under key {data.get('key')!r}, not {path.stem!r}"
    elif data.get("entry_digest") != _entry_digest(data):
        why = "its content digest is not that of its fields (the entry was edited)"
    elif problem is not None and data.get("problem_digest") != problem_digest(problem):
        why = "it was not solved on this problem (its problem digest differs)"
    elif problem is not None and pl.selected is not None:
        sel = pl.selected
        if sel.size and (sel.min() < 0 or sel.max() >= problem.n_cols):
            why = "its placement names columns the problem does not have"
        elif not check_feasible(problem, sel).ok:
            why = "its placement leaves a row short of its need"
        elif pl.objective is None or abs(pl.objective - float(problem.costs[sel].sum())) > \
                1e-9 * abs(float(problem.costs[sel].sum())):
            why = "its objective is not the cost of its placement"
        elif pl.lower_bound is not None and pl.lower_bound > pl.objective + \
                1e-9 * abs(pl.objective):
            why = "its lower bound exceeds its objective"
        elif pl.status is Status.OPTIMAL and pl.lower_bound is not None and \
                not proven_by_bound(problem, pl.objective, pl.lower_bound):
            why = "it claims OPTIMAL with its objective above its lower bound"
        elif pl.status is Status.OPTIMAL and _redundant_column(problem, sel) is not None:
            why = (f"it claims OPTIMAL with column {_redundant_column(problem, sel)} that "
                   f"can be dropped")
    if why:
        log.warning("ignoring solve cache entry %s: %s; solving again", path, why)
        return None
    return pl


def store_placement(path: Path, placement: Placement, problem=None) -> None:
    """Cache a placement under its key (atomic; a read-only cache is not an error), with
    the digest of ``problem`` (the problem it was solved on) and its own content digest."""
    path = Path(path)
    data = {**placement.to_dict(), "key": path.stem,
            "problem_digest": None if problem is None else problem_digest(problem)}
    data = json.loads(json.dumps(data))  # the form it is read back in
    data["entry_digest"] = _entry_digest(data)
    try:
        with atomic_open(path, "w") as fh:
            json.dump(data, fh)
    except OSError as exc:
        log.warning("could not write solve cache entry %s: %s", path, exc)
