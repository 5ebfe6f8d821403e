"""From a scenario to a placement, and back to the building: the facade every command uses.

1. :func:`coverage_for` — the scenario's clause matrix, from the cache when the scenario and
   the code that builds clauses are unchanged (:mod:`lpopt.cache`);
2. :func:`place_on_coverage` — cover factor n (need = min(n, |S|)), the exact reductions,
   a solver method, and the answer mapped back to candidate indices;
3. :func:`search_cover_factor` — the smallest safe n under missed detections;
4. :func:`write_placement_csv` / :func:`read_placement_csv` — the placement file
   (``candidate,x_m,y_m``) and its ``.meta.json`` sidecar.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import cache
from ._io import atomic_files, first_line_is
from .checks import check_cover_n
from .coverage import CoverageResult, build_coverage
from .errors import InputError
from .missed import CoverFactorResult, find_cover_factor, landmarks_met
from .problem import CoverageProblem
from .provenance import meta_dict, meta_path
from .reduce import FixedColumns, Reduction, fix_columns, reduce_problem
from .scenario import Environment, Scenario, build_environment
from .sensors.visibility import visibility_along
from .solvers import METHODS, Limits, Placement, configure, method_of, solve

__all__ = ["PlaceOutcome", "PreparedCover", "prepare_cover", "CoverFactorSearch",
           "coverage_for", "place_on_coverage", "placement_summary", "landmarks_met_along",
           "search_cover_factor", "write_placement_csv", "read_placement_csv",
           "is_placement_csv", "PLACEMENT_HEADER", "PLACEMENT_HEADER_FIXED"]

log = logging.getLogger(__name__)


def coverage_for(scenario: Scenario, *, env: Environment | None = None, workers: int = 1,
                 scheduler: str | None = None, use_cache: bool = True, cache_dir=None,
                 show_progress: bool = True):
    """The :class:`~lpopt.coverage.CoverageResult` of ``scenario``, cached on disk.

    Parameters
    ----------
    scenario : lpopt.scenario.Scenario
    env : Environment, optional
        Prebuilt environment (saves rebuilding it on a cache miss).
    workers : int
        Processes for clause generation on a cache miss.
    scheduler : str, optional
        Dask scheduler for clause generation (:func:`lpopt.coverage.build_coverage`).
    use_cache : bool
        Read and write the cache (``--no-cache`` turns it off: always rebuild, then store).
    cache_dir : path, optional
        Cache folder (default :func:`lpopt.cache.default_cache_dir`).
    """
    path = cache.coverage_path(scenario, cache_dir)
    key = path.stem.rpartition("-")[2]
    if use_cache and path.exists():
        try:
            cache.check_coverage_entry(path)  # it carries its content digest (issue 29)
            cov = CoverageResult.load(path)
        except InputError as exc:  # a damaged cache entry is rebuilt, never trusted
            log.warning("ignoring unreadable coverage cache file %s: %s; rebuilding", path, exc)
        else:
            why = _coverage_mismatch(cov, scenario, key)
            if why is None:
                log.info("coverage of %s from cache %s", scenario.name, path)
                return cov
            log.warning("ignoring coverage cache file %s: %s; rebuilding", path, why)
    cov = build_coverage(scenario, env=env, workers=workers, scheduler=scheduler,
                         show_progress=show_progress)
    cov = dataclasses.replace(cov, cache_key=key)
    try:
        cov.save(path)
    except OSError as exc:  # a read-only cache must not fail the computation
        log.warning("could not write cache file %s: %s", path, exc)
    return cov


def _canonical(d) -> str:
    return json.dumps(d, sort_keys=True, default=str)


def _coverage_mismatch(cov: CoverageResult, scenario: Scenario, key: str) -> str | None:
    """Why a cached coverage file is not the coverage of ``scenario`` (None: it is)."""
    if cov.cache_key != key:
        return f"it was stored under key {cov.cache_key!r}, not {key!r}"
    if _canonical(cov.scenario) != _canonical(json.loads(_canonical(scenario.to_dict()))):
        return "it was built for another scenario or sensor configuration"
    return None


@dataclass(frozen=True)
class PlaceOutcome:
    """A solved placement on a coverage problem.

    Attributes
    ----------
    placement : lpopt.solvers.Placement
        ``selected`` holds original candidate indices.
    cover_n : int
    n_capped : int
        Rows whose need was capped at their size (fewer than n candidates in view).
    reduction : dict
        Before/after counts of the exact reductions.
    n_rows, n_cols : int
        Size of the problem handed to the solver (after reductions).
    n_fixed : int
        Installed markers counted as placed (``fixed``); ``placement.selected`` includes
        them, while its objective and bound count only the markers added.
    """

    placement: Placement
    cover_n: int
    n_capped: int
    reduction: dict
    n_rows: int
    n_cols: int
    n_fixed: int = 0


@dataclass(frozen=True)
class PreparedCover:
    """The problem of one cover factor, shared by every method solved on it.

    ``reduction`` holds the row-reduced problem (the greedy columns solve it; the column
    pass on top of it, :meth:`column_reduction`, is what the exact methods, lp-round and the
    Lagrangian method solve); ``problem`` the merged but unreduced one, rows weighted by
    their clause multiplicity, for the methods registered with ``reduction="none"`` (the
    seed's greedy). :meth:`problem_for` says which one a method gets.
    """

    reduction: Reduction
    cover_n: int
    n_capped: int
    problem: CoverageProblem | None = None
    fixed: FixedColumns | None = None
    _columns: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def column_reduction(self) -> Reduction:
        """The column pass on top of :attr:`reduction` (multicover column dominance, rows
        re-dominated, to a fixpoint; :func:`lpopt.reduce.reduce_problem` with
        ``columns=True``), made once. It keeps the optimum, so the methods registered with
        ``reduction="columns"`` (the exact ones, lp-round, the Lagrangian method) solve it;
        the greedy columns keep :attr:`reduction`, whose matrix is the one the tables'
        greedy columns mean."""
        if "reduction" not in self._columns:
            self._columns["reduction"] = reduce_problem(self.reduction.problem, columns=True)
        return self._columns["reduction"]

    def problem_for(self, method: str) -> CoverageProblem:
        """The problem :func:`place_on_coverage` hands ``method`` (its registered
        ``reduction``: none, rows, or rows and columns)."""
        kind = _reduction_of(method)
        if kind == "none":
            if self.problem is None:
                raise InputError(f"method {method!r} needs the unreduced problem: prepare "
                                 f"it with prepare_cover")
            return self.problem
        return self.column_reduction().problem if kind == "columns" else \
            self.reduction.problem

    def candidates_of(self, method: str, selected) -> np.ndarray:
        """Candidate indices of a placement of :meth:`problem_for` ``(method)``."""
        kind = _reduction_of(method)
        return self.to_original(selected, reduced=kind != "none", columns=kind == "columns")

    def column_candidates(self, method: str) -> np.ndarray:
        """The candidate index of every column of :meth:`problem_for` ``(method)``, shape
        (n_cols,) (the inverse of :meth:`candidates_of`, column by column)."""
        kind = _reduction_of(method)
        n = self.problem_for(method).n_cols
        cols = np.arange(n, dtype=np.int64)
        if kind == "columns":
            cols = np.asarray(self.column_reduction().column_map, dtype=np.int64)[cols]
        if kind != "none":
            cols = np.asarray(self.reduction.column_map, dtype=np.int64)[cols]
        if self.fixed is not None:
            cols = np.asarray(self.fixed.cols, dtype=np.int64)[cols]
        return cols

    def to_original(self, selected, *, reduced: bool = True,
                    columns: bool = False) -> np.ndarray:
        """Candidate indices of a placement of the reduced problem (``columns``: of
        :meth:`column_reduction`'s problem; ``reduced=False``: of ``problem``), installed
        markers included."""
        if columns:
            selected = self.column_reduction().to_original(selected)
        sel = self.reduction.to_original(selected) if reduced \
            else np.sort(np.asarray(selected, dtype=np.int64))
        return sel if self.fixed is None else self.fixed.to_original(sel)


def _reduction_of(method: str) -> str:
    # an unknown name reaches lpopt.solvers.solve, which names the methods there are
    return METHODS[method].reduction if method in METHODS else "rows"


def raw_problem(cov: CoverageResult) -> CoverageProblem:
    """The merged clause matrix of ``cov`` with each row's multiplicity attached."""
    if cov.problem.multiplicity is not None:
        return cov.problem
    return dataclasses.replace(cov.problem, multiplicity=cov.clause_multiplicity)


def prepare_cover(cov: CoverageResult, cover_n: int, *, strict: bool = False,
                  fixed=None) -> PreparedCover:
    """Cover factor n (need = min(n, |S|), or n with ``strict``) and the exact reductions.

    ``fixed`` (candidate indices of installed markers) are forced into the placement first
    (:func:`lpopt.reduce.fix_columns`: cost 0, the rows they satisfy removed, their covers
    subtracted from the others' need); the reductions then apply to what is left.
    """
    cover_n = check_cover_n(cover_n)
    prob_n, n_capped = raw_problem(cov).with_cover(cover_n, strict=strict)
    fx = None
    if fixed is not None and len(fixed):
        fx = fix_columns(prob_n, fixed)
        prob_n = fx.problem
    return PreparedCover(reduce_problem(prob_n), cover_n, int(n_capped), prob_n, fx)


def place_on_coverage(cov: CoverageResult, *, cover_n: int | None = None,
                      method: str | Limits = "highs", time_limit=None,
                      seed=0, strict: bool = False, options=None,
                      prepared: PreparedCover | None = None, use_cache: bool = False,
                      cache_dir=None, fixed=None, initial=None) -> PlaceOutcome:
    """Solve the placement problem of a coverage result with cover factor ``cover_n``.

    Parameters
    ----------
    cov : lpopt.coverage.CoverageResult
    cover_n : int >= 1, optional
        Every clause must be covered ``min(n, |S|)`` times (``strict``: n times, so a
        clause with fewer candidates makes the problem INFEASIBLE). Default 1, or the cover
        factor of ``prepared``; giving both with different values is an error.
    method, time_limit, seed, options
        Passed to :func:`lpopt.solvers.solve`: a method name and its options, or its
        configured parameters (:func:`lpopt.solvers.configure`).
    prepared : PreparedCover, optional
        The output of :func:`prepare_cover` for this ``cover_n`` (saves redoing it when
        several methods solve the same cell).
    use_cache, cache_dir
        Re-use a cached answer of the same method on the same reduced problem
        (:func:`lpopt.cache.solve_path`), and store new answers.
    fixed : array_like of int, optional
        Candidate indices of markers already installed: counted as placed (cost 0) and
        included in the placement; only the missing markers are chosen.
    initial : array_like of int, optional
        Candidate indices of a previous placement to start from (the methods with a
        ``warm_columns`` option, ``highs`` and ``certified``: the candidates that are columns
        of the reduced problem, completed greedily); other methods ignore it.
    """
    params = configure(method, time_limit=time_limit, seed=seed, options=options)
    method = method_of(method, params)
    if prepared is None:
        prepared = prepare_cover(cov, 1 if cover_n is None else cover_n, strict=strict,
                                 fixed=fixed)
    elif cover_n is not None and check_cover_n(cover_n) != prepared.cover_n:
        raise InputError(f"cover_n = {cover_n} but the prepared problem is for cover factor "
                         f"{prepared.cover_n}")
    red = prepared.reduction
    target = prepared.problem_for(method)
    if initial is not None and "warm_columns" in params.option_help():
        colcand = prepared.column_candidates(method)
        wanted = np.isin(colcand, np.asarray(initial, dtype=np.int64))
        params = params.replace(warm_columns=np.flatnonzero(wanted).tolist())
    pl = None
    if use_cache:
        path = cache.solve_path(target, method, seed=params.seed,
                                time_limit=params.time_limit,
                                options=params.options() or None, cache_dir=cache_dir)
        pl = cache.load_placement(path, target) if path.exists() else None
    if pl is None:
        # (a method registered without declarations is known by its name only)
        pl = solve(target, params) if method == params.METHOD else solve(
            target, method, time_limit=params.time_limit, seed=params.seed,
            options=params.options() or None)
        if use_cache:
            cache.store_placement(path, pl, target)
    if pl.selected is not None:
        pl = dataclasses.replace(pl, selected=prepared.candidates_of(method, pl.selected))
    n_fixed = 0 if prepared.fixed is None else int(prepared.fixed.fixed.size)
    counts = red.counts()
    # with the column pass: before of the first pass, after of the second, summed per kind
    if _reduction_of(method) == "columns":
        second = prepared.column_reduction().counts()
        counts = {k: (counts[k] if k.endswith("_before") else second[k] if k.endswith("_after")
                      else counts[k] + second[k]) for k in counts}
    return PlaceOutcome(pl, prepared.cover_n, prepared.n_capped, counts,
                        target.n_rows, target.n_cols, n_fixed)


def placement_summary(placement, n_rows: int, n_cols: int) -> dict:
    """The keys ``lpopt solve --json`` prints, for a placement."""
    sel = placement.selected
    return {
        "method": placement.method,
        "status": placement.status.name if hasattr(placement.status, "name")
        else str(placement.status),
        "objective": placement.objective,
        "lower_bound": placement.lower_bound,
        "gap": placement.gap,
        "n_selected": None if sel is None else int(len(sel)),
        "selected": None if sel is None else [int(i) for i in sel],
        "runtime_s": placement.runtime_s,
        "n_rows": int(n_rows),
        "n_cols": int(n_cols),
    }


def landmarks_met_along(scenario: Scenario, landmarks_xy, *,
                        env: Environment | None = None) -> np.ndarray:
    """m_i: distinct placed landmarks seen (detection area, line of sight) on each trajectory.

    Parameters
    ----------
    scenario : lpopt.scenario.Scenario
    landmarks_xy : (L, 2) array_like
        Placed landmark positions [m].

    Returns
    -------
    (T,) int64
    """
    if env is None:
        env = build_environment(scenario)
    lm = np.asarray(landmarks_xy, dtype=np.float64).reshape(-1, 2)
    vis, offsets = visibility_along(env.trajectories, lm, env.plan.walls, scenario.camera)
    return landmarks_met([vis[offsets[i]:offsets[i + 1]] for i in range(len(offsets) - 1)],
                         np.arange(lm.shape[0]))


@dataclass(frozen=True)
class CoverFactorSearch:
    """A cover-factor search on a scenario (the seed's eq. 8) and the placement it chose.

    Attributes
    ----------
    result : lpopt.missed.CoverFactorResult
    outcome : PlaceOutcome
        The placement for the chosen n (or for the best n tried when none works).
    """

    result: CoverFactorResult
    outcome: PlaceOutcome

    def summary(self) -> dict:
        r = self.result
        return {
            "cover_search_status": r.status,
            "cover_n_found": r.n,
            "miss_prob": r.miss_prob,
            "confidence": r.confidence,
            "min_success": float(np.min(r.success)) if r.success.size else 1.0,
            "success_per_trajectory": [float(v) for v in r.success],
            "landmarks_met_per_trajectory": [int(v) for v in r.m],
            "search_history": [{"n": s.n, "n_selected": s.n_selected,
                                "min_success": s.min_success} for s in r.history],
        }


def search_cover_factor(scenario: Scenario, cov: CoverageResult, *, miss_prob: float, confidence: float,
                        method: str = "highs", time_limit=None, seed=0, env=None,
                        n_max: int = 20, use_cache: bool = False,
                        cache_dir=None, options=None) -> CoverFactorSearch:
    """Smallest n with 1 - zeta(m_i, n) > confidence on every trajectory of ``scenario``.

    Each n is solved with ``method`` (and its ``options``) on ``cov`` and m_i recounted on
    that placement; ``use_cache`` re-uses cached solves (:func:`place_on_coverage`).
    """
    if env is None:
        env = build_environment(scenario)
    outcomes: dict[int, PlaceOutcome] = {}

    def place(n):
        outcomes[n] = place_on_coverage(cov, cover_n=n, method=method, time_limit=time_limit,
                                        seed=seed, use_cache=use_cache, cache_dir=cache_dir,
                                        options=options)
        sel = outcomes[n].placement.selected
        if sel is None:
            raise _NoPlacement(n)
        return sel

    def met(selected):
        return landmarks_met_along(scenario, cov.candidates[np.asarray(selected, int)], env=env)

    try:
        res = find_cover_factor(place, met, miss_prob=miss_prob, confidence=confidence,
                                n_max=n_max)
    except _NoPlacement as stop:
        # A solver outcome, not bad input: the search ends with its own status.
        pl = outcomes[stop.n].placement
        empty = np.zeros(0, dtype=np.int64)
        res = CoverFactorResult(
            status="SOLVER_FAILED", n=None, selected=empty, m=empty, success=np.zeros(0),
            history=[], miss_prob=float(miss_prob), confidence=float(confidence),
            message=f"cover factor {stop.n}: the solver returned no placement "
                    f"({pl.status.value}: {pl.message})")
        return CoverFactorSearch(res, outcomes[stop.n])
    chosen = res.n if res.n is not None else next(
        (s.n for s in res.history if np.array_equal(outcomes[s.n].placement.selected,
                                                    res.selected)), res.history[-1].n)
    return CoverFactorSearch(res, outcomes[chosen])


class _NoPlacement(Exception):
    """Raised inside the cover-factor search when the solver returns no placement for n."""

    def __init__(self, n: int):
        super().__init__(n)
        self.n = n


#: Header of a placement CSV; a file starting with it is one lpopt wrote.
PLACEMENT_HEADER = "candidate,x_m,y_m"
#: Header of a placement CSV with installed markers (``lpopt place --fixed``): ``fixed`` is
#: 1 on the rows of the markers that were already there, 0 on the markers added.
PLACEMENT_HEADER_FIXED = PLACEMENT_HEADER + ",fixed"


def is_placement_csv(path) -> bool:
    """Whether ``path`` is a placement CSV (its first line is :data:`PLACEMENT_HEADER` or
    :data:`PLACEMENT_HEADER_FIXED`)."""
    return first_line_is(path, PLACEMENT_HEADER) or first_line_is(path, PLACEMENT_HEADER_FIXED)


def write_placement_csv(path, candidates_xy: np.ndarray, selected, meta: dict, *,
                        fixed=None) -> None:
    """CSV ``candidate,x_m,y_m`` and its ``.meta.json`` sidecar: both appear, or neither.

    ``meta`` (scenario, method, seed, status, ...) goes through
    :func:`lpopt.provenance.meta_dict`. With ``fixed`` (candidate indices of installed
    markers, all in ``selected``) the CSV gets a fourth column ``fixed`` (1 for them, 0 for
    the markers added).
    """
    path = Path(path)
    sel = np.asarray(selected, dtype=np.int64)
    is_fixed = None if fixed is None else np.isin(sel, np.asarray(fixed, dtype=np.int64))
    record = json.dumps(meta_dict(**meta), indent=2, sort_keys=True, default=str)
    with atomic_files(path, meta_path(path)) as (tmp_csv, tmp_meta):
        with open(tmp_csv, "w", newline="") as fh:
            fh.write((PLACEMENT_HEADER if is_fixed is None else PLACEMENT_HEADER_FIXED) + "\n")
            for r, j in enumerate(sel):
                end = "" if is_fixed is None else f",{int(is_fixed[r])}"
                fh.write(f"{int(j)},{candidates_xy[j, 0]:.6f},{candidates_xy[j, 1]:.6f}{end}\n")
        tmp_meta.write_text(record)


def read_placement_csv(path, *, candidates_xy: np.ndarray | None = None,
                       tolerance_m: float = 1e-3) -> np.ndarray:
    """Landmark coordinates (L, 2) [m] from a placement CSV with columns x_m, y_m.

    Rules (the README's "Guarantees"): coordinates must be finite; two rows at the same
    position (within ``tolerance_m``) are refused, because one marker cannot count twice;
    with ``candidates_xy`` given and a ``candidate`` column present, every index must be an
    integer in ``[0, n_candidates)`` whose candidate lies at the row's coordinates, except
    on rows flagged ``fixed`` (installed markers; ``lpopt place --fixed`` makes those that
    lie on no candidate extra candidates, which another scenario does not have): their
    coordinates are what counts.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"placement file {path}: no such file")
    try:
        df = pd.read_csv(p, comment="#")
    except Exception as exc:  # noqa: BLE001 - pandas raises several parser error types
        raise InputError(f"placement file {path}: not a readable CSV ({exc})") from None
    missing = [c for c in ("x_m", "y_m") if c not in df.columns]
    if missing:
        raise InputError(f"placement file {path}: missing column(s) {missing}; "
                         f"expected candidate,x_m,y_m")
    xy = df[["x_m", "y_m"]].to_numpy()
    if xy.size and not (np.issubdtype(xy.dtype, np.number) and np.all(np.isfinite(xy))):
        raise InputError(f"placement file {path}: x_m and y_m must be finite numbers")
    xy = xy.astype(float).reshape(-1, 2)
    if len(xy) > 1:
        key = np.round(xy / tolerance_m).astype(np.int64)
        _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
        if np.any(counts > 1):
            dup = int(first[np.argmax(counts > 1)])
            again = int(np.flatnonzero(np.all(key == key[dup], axis=1))[1])
            raise InputError(f"placement file {path}: rows {dup + 2} and {again + 2} are the "
                             f"same marker ({xy[dup, 0]:.3f}, {xy[dup, 1]:.3f}) m; list each "
                             f"marker once")
    if candidates_xy is not None and "candidate" in df.columns and len(df):
        raw = df["candidate"].to_numpy()
        # numbers, not text: a non-numeric index is NaN here and refused below by its row
        idx = pd.to_numeric(df["candidate"], errors="coerce").to_numpy(dtype=float)
        n = len(candidates_xy)
        if "fixed" in df.columns:
            flag = pd.to_numeric(df["fixed"], errors="coerce").fillna(0).to_numpy() != 0
            idx, raw, xy_c, line = idx[~flag], raw[~flag], xy[~flag], np.flatnonzero(~flag) + 2
        else:
            xy_c, line = xy, np.arange(len(xy)) + 2
        bad = ~np.isfinite(idx) | (idx != np.round(idx)) | (np.abs(idx) > 2.0**62)
        if np.any(bad):
            r = int(np.argmax(bad))
            raise InputError(f"placement file {path}: row {line[r]}: column candidate must "
                             f"hold integer candidate indices, got {str(raw[r])!r}")
        idx = idx.astype(np.int64)
        out = (idx < 0) | (idx >= n)
        if np.any(out):
            r = int(np.argmax(out))
            raise InputError(f"placement file {path}: row {line[r]}: candidate {idx[r]} is not "
                             f"one of this scenario's {n} candidates (0..{n - 1})")
        off = np.hypot(*(candidates_xy[idx] - xy_c).T) > tolerance_m
        if np.any(off):
            r = int(np.argmax(off))
            c = candidates_xy[idx[r]]
            raise InputError(f"placement file {path}: row {line[r]}: candidate {idx[r]} lies at "
                             f"({c[0]:.3f}, {c[1]:.3f}) m, not at the row's ({xy_c[r, 0]:.3f}, "
                             f"{xy_c[r, 1]:.3f}) m; the file was made for other candidates")
    return xy
