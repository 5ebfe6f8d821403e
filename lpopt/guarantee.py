"""Placements that hold beyond the sampled paths: fresh-path checks and constraint generation.

A placement that satisfies every clause of a scenario's sampled trajectories keeps f(P) <= xi
on *those* paths. Whether it holds for the building is a statement about the distribution the
paths come from: the scenario's own trajectory generator with ``[trajectories] sampling =
"iid"``, where every path is an independent draw from the generator's marginal distribution
(docs/model.md, "Sampling"). This module

1. draws fresh paths of that distribution (:func:`fresh_scenario`) and checks a placement on
   them with the full EKF (:func:`check_fresh_paths`), reporting the violating count and a
   one-sided Clopper-Pearson upper confidence bound on the probability that a random path of
   the generator violates (:func:`clopper_pearson_upper`);
2. wraps any placement method in constraint generation (:func:`place_with_guarantee`): solve
   on the sample; draw a fresh check batch; if some of its paths violate, add their clauses and
   solve again; until a check batch has no violating path. The check batch that certifies the
   answer is drawn after the placement it checks was fixed and is never used to build it.

The confidence holds for the whole procedure, not only for its last test: round r tests at
level alpha_r = (1 - C) / 2^r, so the probability that *any* round accepts a placement whose
violation probability exceeds EPS is at most sum_r alpha_r < 1 - C. A round's check batch
therefore has :func:`paths_for_guarantee` ``(EPS, 1 - alpha_r)`` paths, the smallest N with
(1 - EPS)^N <= alpha_r (N(0.001, 0.95) = 2995 for a single test; 3688, 4381, ... for rounds
1, 2, ...).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy import stats

from .checks import check_cover_n
from .coverage import CoverageResult, build_coverage
from .errors import InputError
from .placement import PlaceOutcome, place_on_coverage
from .problem import CoverageProblem
from .scenario import Environment, Scenario, build_environment
from .solvers import Status
from .verify import VerifyResult, verify_placement

__all__ = ["clopper_pearson_upper", "paths_for_guarantee", "fresh_scenario", "fresh_seed",
           "FreshCheck", "check_fresh_paths", "merge_coverage", "GuaranteeRound",
           "GuaranteeResult", "place_with_guarantee", "MAX_ROUNDS"]

log = logging.getLogger(__name__)

#: Rounds of constraint generation before ``place_with_guarantee`` gives up (NOT_CERTIFIED).
MAX_ROUNDS = 8

#: Spawn-key tag of the seeds of fresh batches (so they never coincide with a sample's seed
#: drawn by another rule).
_FRESH_TAG = 0x6C706F70  # "lpop"


def _check_confidence(confidence, name: str = "confidence") -> float:
    if isinstance(confidence, bool) or not isinstance(confidence, (int, float, np.floating)) \
            or not 0.0 < float(confidence) < 1.0:
        raise InputError(f"{name}: must be a number in (0, 1), got {confidence!r}")
    return float(confidence)


def clopper_pearson_upper(n_violating: int, n_paths: int, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson upper confidence bound on a violation probability.

    Parameters
    ----------
    n_violating : int
        Violating paths among ``n_paths`` independent draws, ``0 <= k <= n``.
    n_paths : int
        Paths drawn, ``n >= 1``.
    confidence : float in (0, 1)
        Confidence level C of the one-sided bound.

    Returns
    -------
    float
        The p_U with P(Binomial(n, p_U) <= k) = 1 - C, i.e. the C quantile of
        Beta(k + 1, n - k); 1 when k = n. For k = 0 it is 1 - (1 - C)^(1/n).

    Examples
    --------
    >>> round(clopper_pearson_upper(0, 2995, 0.95), 6)
    0.001
    >>> clopper_pearson_upper(3, 3)
    1.0
    """
    k, n = n_violating, n_paths
    for name, v in (("n_violating", k), ("n_paths", n)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise InputError(f"{name}: must be an integer, got {v!r}")
    if n < 1 or not 0 <= k <= n:
        raise InputError(f"need 0 <= n_violating <= n_paths and n_paths >= 1, got "
                         f"n_violating = {k}, n_paths = {n}")
    confidence = _check_confidence(confidence)
    if k == n:
        return 1.0
    if k == 0:  # closed form (the beta quantile agrees to rounding)
        return float(-math.expm1(math.log1p(-confidence) / n))
    return float(stats.beta.ppf(confidence, k + 1, n - k))


def paths_for_guarantee(eps: float, confidence: float) -> int:
    """Smallest N such that N fresh paths without a violation show, at confidence C, that at
    most ``eps`` of the generator's paths violate: (1 - eps)^N <= 1 - C.

    >>> paths_for_guarantee(0.001, 0.95), paths_for_guarantee(0.01, 0.95)
    (2995, 299)
    """
    if isinstance(eps, bool) or not isinstance(eps, (int, float, np.floating)) \
            or not 0.0 < float(eps) < 1.0:
        raise InputError(f"eps: must be a number in (0, 1), got {eps!r}")
    confidence = _check_confidence(confidence)
    n = math.ceil(math.log1p(-confidence) / math.log1p(-float(eps)) - 1e-9)
    return max(int(n), 1)


def fresh_seed(scenario: Scenario, seed: int, batch: int = 0) -> int:
    """The trajectory seed of fresh batch ``batch`` for user seed ``seed``: a 31-bit integer
    derived by :class:`numpy.random.SeedSequence` from the scenario's own path seed, ``seed``
    and ``batch``, never equal to the scenario's own path seed."""
    for name, v in (("seed", seed), ("batch", batch)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise InputError(f"{name}: must be an integer >= 0, got {v!r}")
    own = int(scenario.trajectories.seed)
    bump = 0
    while True:
        ss = np.random.SeedSequence([_FRESH_TAG, own, int(seed), int(batch), bump])
        s = int(ss.generate_state(1, np.uint32)[0] >> 1)
        if s != own:
            return s
        bump += 1


def fresh_scenario(scenario: Scenario, count: int, seed: int) -> Scenario:
    """The scenario with ``count`` fresh paths of its own generator, drawn i.i.d. with ``seed``.

    Same building, candidates, sensors and bound; ``[trajectories]`` gets ``count``, ``seed``
    and ``sampling = "iid"`` (every path an independent draw from the generator's marginal
    distribution). A ``routes`` scenario (every room pair once) draws its fresh paths as
    ``rooms`` (a uniformly random room pair per path): the distribution the routes stand for.

    Raises
    ------
    InputError
        For ``kind = "csv"``: a file of fixed paths has no generator to draw from.
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError(f"--paths: must be an integer >= 1, got {count!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"--seed: must be an integer >= 0, got {seed!r}")
    tr = scenario.trajectories
    if tr.kind == "csv":
        raise InputError(f"scenario {scenario.name!r}: [trajectories] kind = 'csv' holds fixed "
                         f"paths; there is no generator to draw fresh paths from (use a "
                         f"'waypoints' file with jitter_m > 0, or rooms/lanes)")
    changes = {"count": int(count), "seed": int(seed), "sampling": "iid"}
    if tr.kind == "routes":
        changes["kind"] = "rooms"
    return scenario.replace(trajectories=changes)


@dataclass(frozen=True)
class FreshCheck:
    """A placement checked on a batch of fresh paths.

    Attributes
    ----------
    n_paths, n_violating : int
        Paths drawn and paths whose f(P) exceeds xi somewhere (every detection made).
    confidence : float
        Level of :attr:`upper_bound`.
    upper_bound : float
        One-sided Clopper-Pearson upper bound on the probability that a path of the
        generator (``sampling = "iid"``) violates.
    seed : int
        The ``[trajectories] seed`` of the batch.
    max_uncertainty_m : float
        Largest f(P) on the batch [m].
    runtime_s : float
        Paths built and verified [s].
    result : VerifyResult
        The per-path verification.
    scenario : Scenario
        The fresh scenario (its trajectories section says what was drawn).
    """

    n_paths: int
    n_violating: int
    confidence: float
    upper_bound: float
    seed: int
    max_uncertainty_m: float
    runtime_s: float
    result: VerifyResult = field(repr=False)
    scenario: Scenario = field(repr=False)

    def summary(self) -> dict:
        """JSON-able figures (the ``fresh_paths`` entry of ``verify --json``)."""
        tr = self.scenario.trajectories
        return {"n_paths": self.n_paths, "n_violating": self.n_violating,
                "violating_fraction": self.n_violating / self.n_paths,
                "confidence": self.confidence, "upper_bound": self.upper_bound,
                "seed": self.seed, "max_uncertainty_m": self.max_uncertainty_m,
                "runtime_s": round(self.runtime_s, 3),
                "distribution": (f"paths of [trajectories] kind = {tr.kind!r} with sampling = "
                                 f"'iid' (each path an independent draw of the scenario's "
                                 f"generator)")}

    def statement(self) -> str:
        """One line for a person."""
        return (f"{self.n_violating} of {self.n_paths} fresh paths (seed {self.seed}) above xi; "
                f"with confidence {self.confidence:g}, at most {self.upper_bound:.4g} of this "
                f"generator's paths exceed xi (one-sided Clopper-Pearson)")


def check_fresh_paths(scenario: Scenario, landmarks_xy, *, n_paths: int, seed: int,
                      confidence: float = 0.95, show_progress: bool = False) -> FreshCheck:
    """Verify a placement on ``n_paths`` fresh paths of the scenario's generator.

    Parameters
    ----------
    scenario : Scenario
        Sensors already chosen.
    landmarks_xy : (L, 2) array_like
        Marker positions [m].
    n_paths : int
        Fresh paths to draw.
    seed : int
        ``[trajectories] seed`` of the fresh batch (:func:`fresh_scenario`).
    confidence : float
        Level of the Clopper-Pearson bound.
    show_progress : bool
        Progress bar on a terminal.

    Returns
    -------
    FreshCheck
    """
    confidence = _check_confidence(confidence)
    t0 = time.perf_counter()
    fresh = fresh_scenario(scenario, n_paths, seed)
    env = build_environment(fresh)
    res = verify_placement(fresh, landmarks_xy, env=env, show_progress=show_progress)
    k = res.n_violating
    n = len(res.trajectories)
    return FreshCheck(n, k, confidence, clopper_pearson_upper(k, n, confidence), int(seed),
                      res.max_uncertainty_m, time.perf_counter() - t0, res, fresh)


def merge_coverage(a: CoverageResult, b: CoverageResult) -> CoverageResult:
    """The clauses of two coverage results on the same candidates, as one.

    ``b``'s trajectories are numbered after ``a``'s. Rows are stacked as they are (identical
    rows are merged by the reductions every placement runs).
    """
    if a.candidates.shape != b.candidates.shape or not np.array_equal(a.candidates,
                                                                      b.candidates):
        raise InputError("merge_coverage: the two coverage results have other candidates "
                         f"({a.n_candidates} and {b.n_candidates})")
    off = a.n_trajectories
    matrix = sp.vstack([a.problem.matrix, b.problem.matrix], format="csr")
    problem = CoverageProblem(matrix, name=a.problem.name)
    ptr = np.concatenate([a.clause_traj_ptr, a.clause_traj_ptr[-1] + b.clause_traj_ptr[1:]])
    return dataclasses.replace(
        a, problem=problem,
        clause_trajectory=np.concatenate([a.clause_trajectory, b.clause_trajectory + off]),
        clause_start=np.concatenate([a.clause_start, b.clause_start]),
        clause_stop=np.concatenate([a.clause_stop, b.clause_stop]),
        clause_multiplicity=np.concatenate([a.clause_multiplicity, b.clause_multiplicity]),
        n_trajectories=a.n_trajectories + b.n_trajectories,
        n_starts=a.n_starts + b.n_starts, n_clauses_raw=a.n_clauses_raw + b.n_clauses_raw,
        empty_clauses=a.empty_clauses + tuple((t + off, q, k) for t, q, k in b.empty_clauses),
        runtime_s=a.runtime_s + b.runtime_s, cache_key="",
        trajectory_weight=np.concatenate([a.trajectory_weight, b.trajectory_weight]),
        clause_traj_ptr=ptr,
        clause_traj_idx=np.concatenate([a.clause_traj_idx, b.clause_traj_idx + off]))


@dataclass(frozen=True)
class GuaranteeRound:
    """One round of :func:`place_with_guarantee`.

    Attributes
    ----------
    round : int
        1, 2, ...
    n_build_paths : int
        Paths whose clauses the round's placement satisfies (sample plus added paths).
    n_clauses : int
        Clauses of those paths (before the reductions).
    status : str
        The solver's status on them.
    n_markers, markers_added : int
        Markers of the round's placement, and the change from the previous round.
    objective, lower_bound : float or None
        The solver's objective and bound on the round's problem.
    check_seed, check_paths : int
        Seed and size of the round's fresh check batch.
    alpha : float
        The round's test level (1 - C) / 2^round.
    n_violating : int
        Violating paths of the check batch.
    check_upper_bound : float
        Clopper-Pearson upper bound of the batch at the overall confidence C.
    solve_s, check_s, clauses_s : float
        Time spent solving, checking, and generating the clauses of the violating paths
        the round adds to the build [s].
    added : tuple of int
        Indices (in the check batch) of the violating paths whose clauses were added for the
        next round (empty for the last round).
    new_markers, dropped_markers : tuple of int
        Candidate indices the round's placement added to and dropped from the previous
        round's (``augment`` never drops one).
    """

    round: int
    n_build_paths: int
    n_clauses: int
    status: str
    n_markers: int
    markers_added: int
    objective: float | None
    lower_bound: float | None
    check_seed: int
    check_paths: int
    alpha: float
    n_violating: int
    check_upper_bound: float
    solve_s: float
    check_s: float
    clauses_s: float = 0.0
    added: tuple = ()
    new_markers: tuple = ()
    dropped_markers: tuple = ()


@dataclass(frozen=True)
class GuaranteeResult:
    """What :func:`place_with_guarantee` returns.

    Attributes
    ----------
    outcome : PlaceOutcome
        The last round's placement (candidate indices of the scenario).
    certified : bool
        A check batch drawn after the placement was fixed had no violating path.
    eps, confidence : float
    rounds : tuple of GuaranteeRound
    sample_paths, sample_seed : int
        The scenario's own paths the first round was solved on.
    added_paths : int
        Violating check paths whose clauses were added.
    runtime_s : float
        Everything: solves, checks, clause generation [s].
    coverage : CoverageResult
        The clauses the last placement was solved on (sample plus added paths).
    """

    outcome: PlaceOutcome
    certified: bool
    eps: float
    confidence: float
    rounds: tuple
    sample_paths: int
    sample_seed: int
    added_paths: int
    runtime_s: float
    coverage: CoverageResult = field(repr=False, default=None)
    strategy: str = "augment"

    @property
    def status(self) -> str:
        return "CERTIFIED" if self.certified else "NOT_CERTIFIED"

    def statement(self) -> str:
        """The guarantee in one sentence, with its assumptions."""
        last = self.rounds[-1]
        if self.certified:
            return (f"at most {self.eps:g} of this generator's paths exceed xi, with confidence "
                    f"{self.confidence:g}: {last.check_paths} fresh paths (seed "
                    f"{last.check_seed}) drawn after the placement was fixed all stayed within "
                    f"xi (round {last.round}, tested at level {last.alpha:.3g}; the levels of "
                    f"all rounds sum to less than {1 - self.confidence:.3g}); paths: "
                    f"i.i.d. draws of the scenario's trajectory generator, every detection made")
        return (f"not certified: after {len(self.rounds)} rounds the last check batch "
                f"({last.check_paths} paths, seed {last.check_seed}) still had "
                f"{last.n_violating} violating paths")

    def summary(self) -> dict:
        """JSON-able (the ``guarantee`` entry of ``place --json`` and the sidecar)."""
        union = self.outcome.placement.info.get("union")
        return {"status": self.status, "certified": self.certified, "eps": self.eps,
                "strategy": self.strategy,
                "union_objective": None if union is None else union["objective"],
                "union_lower_bound": None if union is None else union["lower_bound"],
                "confidence": self.confidence, "statement": self.statement(),
                "sample_paths": self.sample_paths, "sample_seed": self.sample_seed,
                "added_paths": self.added_paths, "n_rounds": len(self.rounds),
                "runtime_s": round(self.runtime_s, 3),
                "rounds": [dataclasses.asdict(r) for r in self.rounds]}


def _landmarks(cov: CoverageResult, outcome: PlaceOutcome) -> np.ndarray:
    sel = outcome.placement.selected
    return np.zeros((0, 2)) if sel is None else np.asarray(cov.candidates)[np.asarray(sel)]


def place_with_guarantee(scenario: Scenario, cov: CoverageResult, *, eps: float,
                         confidence: float = 0.95, cover_n: int = 1, method: str = "highs",
                         time_limit=None, seed: int = 0, options=None, fixed=None,
                         env: Environment | None = None, max_rounds: int = MAX_ROUNDS,
                         workers: int = 1, show_progress: bool = False,
                         strategy: str = "augment",
                         solve=place_on_coverage) -> GuaranteeResult:
    """Constraint generation until a fresh batch shows the placement holds for the generator.

    Parameters
    ----------
    scenario : Scenario
        Sensors already chosen; its own paths are the sample.
    cov : CoverageResult
        The clauses of the scenario's own paths (:func:`lpopt.placement.coverage_for`).
    eps : float in (0, 1)
        Largest tolerated fraction of the generator's paths that exceed xi.
    confidence : float in (0, 1)
        Confidence C of the statement (for the whole procedure: see the module docstring).
    cover_n, method, time_limit, seed, options, fixed
        As :func:`lpopt.placement.place_on_coverage`; the time limit and gap hold per round.
    env : Environment, optional
        The scenario's environment (only its candidates are used, to check the fresh
        batches' candidates are the same).
    max_rounds : int
        Give up after this many rounds (the result is NOT_CERTIFIED).
    workers : int
        Processes for the added paths' clause generation.
    show_progress : bool
    strategy : {"augment", "resolve"}
        How a round after the first places: ``augment`` (default) keeps the previous
        round's markers and adds the fewest that cover the new clauses; ``resolve`` solves
        the whole problem again (warm-started from the previous placement). See Notes.
    solve : callable
        The placement function (``place_on_coverage``'s signature); a test seam.

    Returns
    -------
    GuaranteeResult
        Every round's solve, check and added markers; ``certified`` when the last check batch
        had no violating path.

    Notes
    -----
    Round r: solve on the clauses so far; draw check batch r (``paths_for_guarantee(eps,
    1 - alpha_r)`` paths, alpha_r = (1 - C) / 2^r, seed :func:`fresh_seed` ``(scenario,
    seed, r)``) and verify the placement on it with the full EKF; no violating path: stop,
    certified. Otherwise the violating paths' clauses are generated and added, and the next
    round places again. A round whose solver returns no placement ends the procedure
    (NOT_CERTIFIED, that round's status).

    ``augment`` only ever adds markers. An extra marker adds camera updates and never
    raises f(P) anywhere (the covariance recursion is monotone), so every path that stayed
    within xi in an earlier check still does and the violation probability never rises from
    round to round. ``resolve`` re-optimises over all clauses so far, which may move markers
    and open holes where earlier checks found none: on the clinic (L1, n = 1, EPS = 0.01) it
    ran 8 rounds at 18, 18, 18, 18, 20, 20, 20, 20 markers with 1-5 violating check paths in
    every round and was not certified (docs/model.md, "Holding beyond the sample"). With ``augment`` and more than one round, the returned placement's
    lower bound is that of the exact problem over every clause it was built on (a solve of
    that problem, warm-started from the placement, ``info["union"]``), so its gap says what
    keeping the earlier markers cost; its status is OPTIMAL only when that bound proves it.
    """
    cover_n, confidence = _checked_arguments(scenario, eps, confidence, cover_n, max_rounds,
                                             strategy)
    t0 = time.perf_counter()
    alpha = 1.0 - confidence
    cand = np.asarray(cov.candidates)
    if env is not None and not np.array_equal(np.asarray(env.candidates), cand):
        raise InputError("place_with_guarantee: env and cov have other candidates")
    place = functools.partial(solve, cover_n=cover_n, method=method, time_limit=time_limit,
                              seed=seed, options=options)
    rounds: list[GuaranteeRound] = []
    current, previous, added, certified = cov, None, 0, False
    for r in range(1, max_rounds + 1):
        ts = time.perf_counter()
        if previous is not None and strategy == "augment":
            keep = previous if fixed is None else np.union1d(previous, np.asarray(fixed))
            outcome = place(current, fixed=keep)
        else:
            outcome = place(current, fixed=fixed, initial=previous)
        done, check = _checked_round(scenario, current, outcome, previous, r,
                                     level=alpha / 2 ** r, eps=eps, seed=seed,
                                     confidence=confidence, solve_s=time.perf_counter() - ts,
                                     show_progress=show_progress)
        rounds.append(done)
        if check is None:  # no placement: the procedure ends with that round's status
            break
        if check.n_violating == 0:
            certified = True
            break
        if r == max_rounds:
            break
        tg = time.perf_counter()
        current, bad = _with_violating_paths(current, check, cand, workers, show_progress)
        added += len(bad)
        rounds[-1] = dataclasses.replace(rounds[-1], added=tuple(int(i) for i in bad),
                                         clauses_s=time.perf_counter() - tg)
        previous = np.asarray(outcome.placement.selected, dtype=np.int64)
    outcome = _with_union_bound(outcome, current, rounds, strategy, place, fixed=fixed)
    return GuaranteeResult(outcome, certified, float(eps), confidence, tuple(rounds),
                           cov.n_trajectories, int(scenario.trajectories.seed), added,
                           time.perf_counter() - t0, current, strategy)


def _checked_arguments(scenario, eps, confidence, cover_n, max_rounds, strategy):
    """:func:`place_with_guarantee`'s arguments checked before any work: the cover factor
    and the confidence as numbers."""
    if strategy not in ("augment", "resolve"):
        raise InputError(f"strategy: must be 'augment' or 'resolve', got {strategy!r}")
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int) or max_rounds < 1:
        raise InputError(f"max_rounds: must be an integer >= 1, got {max_rounds!r}")
    cover_n = check_cover_n(cover_n)
    confidence = _check_confidence(confidence, "--confidence")
    paths_for_guarantee(eps, confidence)  # validates eps
    if scenario.trajectories.kind == "csv":
        fresh_scenario(scenario, 1, 0)  # the clear error
    return cover_n, confidence


def _checked_round(scenario, current: CoverageResult, outcome: PlaceOutcome, previous, r: int,
                   *, level: float, eps: float, seed: int, confidence: float, solve_s: float,
                   show_progress: bool):
    """Round ``r``'s record, and its check batch (None when the round has no placement):
    ``paths_for_guarantee(eps, 1 - level)`` fresh paths verified with the placement."""
    pl = outcome.placement
    n_markers = 0 if pl.selected is None else int(len(pl.selected))
    n_prev = 0 if previous is None else int(len(previous))
    status = pl.status.name if hasattr(pl.status, "name") else str(pl.status)
    if pl.selected is None:
        return GuaranteeRound(r, current.n_trajectories, current.n_clauses, status, 0,
                              -n_prev, pl.objective, pl.lower_bound, -1, 0, level, -1, 1.0,
                              solve_s, 0.0), None
    check_seed = fresh_seed(scenario, seed, r)
    tc = time.perf_counter()
    check = check_fresh_paths(scenario, _landmarks(current, outcome),
                              n_paths=paths_for_guarantee(eps, 1.0 - level), seed=check_seed,
                              confidence=confidence, show_progress=show_progress)
    check_s = time.perf_counter() - tc
    now = np.asarray(pl.selected, dtype=np.int64)
    before = np.zeros(0, np.int64) if previous is None else previous
    done = GuaranteeRound(
        r, current.n_trajectories, current.n_clauses, status, n_markers,
        n_markers - n_prev if previous is not None else n_markers, pl.objective,
        pl.lower_bound, check_seed, check.n_paths, level, check.n_violating,
        check.upper_bound, solve_s, check_s,
        new_markers=tuple(int(i) for i in np.setdiff1d(now, before)),
        dropped_markers=tuple(int(i) for i in np.setdiff1d(before, now)))
    log.info("guarantee round %d: %d markers (%s) on %d paths; check batch of %d paths "
             "(seed %d): %d violating", r, n_markers, status, current.n_trajectories,
             check.n_paths, check_seed, check.n_violating)
    return done, check


def _with_violating_paths(current: CoverageResult, check, cand, workers: int,
                          show_progress: bool):
    """The clauses so far with those of the check batch's violating paths, and their
    indices in the batch."""
    bad = [v["trajectory"] for v in check.result.violations()]
    fenv = build_environment(check.scenario)
    if not np.array_equal(np.asarray(fenv.candidates), cand):
        raise InputError("place_with_guarantee: the fresh batch's candidates differ from "
                         "the sample's (the candidates must not depend on the paths)")
    sub = dataclasses.replace(fenv, trajectories=tuple(fenv.trajectories[i] for i in bad))
    extra = build_coverage(check.scenario, env=sub, workers=workers,
                           show_progress=show_progress)
    return merge_coverage(current, extra), bad


def _with_union_bound(outcome: PlaceOutcome, current: CoverageResult, rounds: list,
                      strategy: str, place, *, fixed) -> PlaceOutcome:
    """``augment`` after several rounds: the placement's cost over all its clauses and the
    bound of the exact problem on them (the solver's answer counts only the last round's
    additions)."""
    pl = outcome.placement
    if strategy != "augment" or len(rounds) < 2 or pl.selected is None:
        return outcome
    sel = np.asarray(pl.selected, dtype=np.int64)
    costs = np.asarray(current.problem.costs, dtype=float)
    free = np.zeros(costs.shape[0], bool)
    if fixed is not None:
        free[np.asarray(fixed, dtype=np.int64)] = True
    cost = float(costs[sel][~free[sel]].sum())
    union = place(current, fixed=fixed, initial=sel).placement
    lb = union.lower_bound
    if lb is not None:
        lb = min(float(lb), cost)
    proven = lb is not None and cost <= lb + 1e-9
    info = {**pl.info, "strategy": "augment",
            "union": {"objective": union.objective, "lower_bound": union.lower_bound,
                      "status": union.status.name, "runtime_s": round(union.runtime_s, 3),
                      "note": "the exact problem over every clause the placement was built "
                              "on; its placement is not checked on fresh paths"}}
    placement = dataclasses.replace(
        pl, objective=cost, lower_bound=lb,
        gap=None if lb is None or cost <= 0 else (cost - lb) / cost,
        status=Status.OPTIMAL if proven else Status.FEASIBLE, info=info,
        message=pl.message if proven else "markers of earlier rounds kept (augment); the "
                                          "bound is the exact problem's over the same clauses")
    return dataclasses.replace(outcome, placement=placement)
