"""Block-sum probing: a proof that no placement costs ``budget`` or less.

Branch and bound cannot close the last unit on long, banded instances: on the 1120 m
corridor (n = 1, 17,098 x 5,190 after reduction) the LP gives 142.78, a placement of 144 is
found in seconds, and HiGHS spends ten minutes in root cut separation without deciding
between 143 and 144. This module decides it with LPs only.

Order the columns along the band (reverse Cuthill-McKee on the row-column graph) and cut
the order into blocks of equal length, one per ``block_mass`` units of LP mass. For a block
``k`` let ``S_k`` be the number of its columns a placement selects: an integer. Suppose a
placement costs at most ``B``. Then it satisfies the LP with the extra row ``c.x <= B``, so
``min S_k`` over that LP, rounded up, is a valid lower bound on its ``S_k`` (and ``max S_k``
rounded down an upper bound). Each such bound is added as a row ``lo_k <= S_k <= hi_k`` and
tightens the next. No placement costs ``B`` or less when a block's range is empty, when
the LP under the block rows without the budget row costs more than ``B``, or when HiGHS
finds that LP infeasible and its dual ray passes a check here. The argument never
branches: every step is one LP, and every number it uses is a Lagrangian bound computed
here from HiGHS's row duals with numpy (:func:`_safe_bound`), valid whatever HiGHS's
tolerances, so the proof does not rest on HiGHS's status codes.

The blocks are probed from both ends of the band inwards, where the rows are rigid: on the
corridor the first and last sixteenth must hold exactly 24 markers within a budget of 143,
which fixes their neighbours' ranges in turn. With two workers each end has its own HiGHS
LP (HiGHS releases the GIL) and reads the other's rows before each probe. After each sweep
the LP under the rows is solved without the budget; its value ``v`` is a valid lower bound
even without a proof (a placement either costs more than ``B`` or obeys the rows, so costs
at least ``v``).
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from ..problem import CoverageProblem
from .lp import build_highs_model, highspy, lp_relaxation, new_highs
from .result import integral_costs

__all__ = ["ProbeResult", "band_order", "prove_budget"]

logger = logging.getLogger(__name__)

#: Slack below which a rounded bound is not trusted to move (float sums, IPM tolerances).
_ROUND_EPS = 1e-6

#: HiGHS's ``ipm_optimality_tolerance`` for the probes (its default is 1e-8).
_IPM_TOL = 1e-5


@dataclass(frozen=True)
class ProbeResult:
    """The outcome of :func:`prove_budget`.

    ``proven`` means no placement costs ``budget`` or less; ``lower_bound`` is then the
    least cost a placement can have by that proof (``floor(budget) + 1`` with integer costs,
    else ``budget``). Without a proof ``lower_bound`` is the best LP value under the block
    rows, which is still valid. ``probes`` counts the LPs of block sums, ``tightened`` the block
    bounds that moved, ``lps`` the LPs of the first worker (probes, LP values, rays).
    """

    proven: bool
    budget: float
    lower_bound: float | None
    probes: int
    tightened: int
    lps: int
    n_blocks: int
    seconds: float
    message: str
    blocks: list = field(default_factory=list, repr=False)

    def summary(self) -> dict:
        """The JSON-ready record put in a placement's ``info``."""
        return {"proven": self.proven, "budget": self.budget,
                "lower_bound": self.lower_bound, "probes": self.probes, "tightened": self.tightened,
                "lps": self.lps, "n_blocks": self.n_blocks,
                "seconds": round(self.seconds, 3), "message": self.message}


def band_order(problem: CoverageProblem) -> np.ndarray:
    """Columns in reverse Cuthill-McKee order of the bipartite row-column graph.

    On a corridor this is the order along its length (Spearman 0.99999 against the
    candidates' x on the 1120 m corridor); on any problem it keeps columns that share rows
    close, which is what makes a block's sum depend on few rows outside it.
    """
    a = sp.csr_matrix((np.ones(problem.nnz, dtype=np.int8), problem.matrix.indices,
                       problem.matrix.indptr), shape=problem.matrix.shape)
    graph = sp.bmat([[None, a], [a.T, None]], format="csr")
    perm = reverse_cuthill_mckee(graph, symmetric_mode=True)
    return (perm[perm >= problem.n_rows] - problem.n_rows).astype(np.int64)


def _blocks(order: np.ndarray, n_blocks: int) -> np.ndarray:
    """Block id per column: ``order`` cut into ``n_blocks`` runs of equal length."""
    n_blocks = max(1, min(int(n_blocks), order.size))
    ids = ((np.arange(order.size) + 0.5) * n_blocks / order.size).astype(np.int64)
    out = np.empty(order.size, dtype=np.int64)
    out[order] = np.minimum(ids, n_blocks - 1)
    return out


class _Model:
    """The LP with the budget row and one row per block, and the safe bound of a solve."""

    def __init__(self, problem: CoverageProblem, blk: np.ndarray, budget: float):
        self.p, self.blk, self.budget = problem, blk, float(budget)
        self.n_blocks = int(blk.max()) + 1
        self.size = np.bincount(blk, minlength=self.n_blocks).astype(np.float64)
        self.lo = np.zeros(self.n_blocks)
        self.hi = self.size.copy()
        self.costs = np.asarray(problem.costs, dtype=np.float64)
        m, n = problem.n_rows, problem.n_cols
        self.h = h = new_highs()
        h.passModel(build_highs_model(problem, integer=False))
        idx = np.arange(n, dtype=np.int32)
        h.addRow(-highspy.kHighsInf, highspy.kHighsInf, n, idx, self.costs)
        self.budget_row = m
        order = np.argsort(blk, kind="stable").astype(np.int32)
        starts = np.searchsorted(blk[order], np.arange(self.n_blocks)).astype(np.int32)
        h.addRows(self.n_blocks, self.lo, self.hi, n, starts, order, np.ones(n))
        self.first_block_row = m + 1
        h.setOptionValue("solver", "ipm")
        h.setOptionValue("run_crossover", "off")
        # the bounds are rounded to integers and made safe from the duals, so a loose IPM
        # tolerance loses nothing but a little slack
        h.setOptionValue("ipm_optimality_tolerance", _IPM_TOL)
        self.lps = 0

    def set_block(self, k: int) -> None:
        self.h.changeRowBounds(self.first_block_row + k, self.lo[k], self.hi[k])

    def solve(self, costs: np.ndarray, with_budget: bool, time_limit, ray: bool = False):
        """Solve ``min costs.x`` (budget row on or off); the safe bound and x, or None.
        An infeasible LP is 'certified' when ``ray`` and a dual ray checks out."""
        h = self.h
        h.changeColsCost(self.p.n_cols, np.arange(self.p.n_cols, dtype=np.int32), costs)
        h.changeRowBounds(self.budget_row, -highspy.kHighsInf,
                          self.budget if with_budget else highspy.kHighsInf)
        if time_limit is not None:
            # HiGHS's time_limit is on the object's run time summed over every run
            h.setOptionValue("time_limit", h.getRunTime() + max(1e-3, float(time_limit)))
        h.run()
        self.lps += 1
        status = h.getModelStatus()
        sol = h.getSolution()
        if status == highspy.HighsModelStatus.kInfeasible:
            return ("certified" if ray and self.farkas(with_budget) else "infeasible"), \
                None, None
        if status == highspy.HighsModelStatus.kTimeLimit:
            return "stopped", None, None
        if not sol.dual_valid:
            return "no duals", None, None
        y = np.nan_to_num(np.asarray(sol.row_dual, dtype=np.float64), nan=0.0,
                          posinf=0.0, neginf=0.0)
        x = np.clip(np.nan_to_num(np.asarray(sol.col_value, dtype=np.float64)), 0.0, 1.0)
        return "ok", self.safe_bound(costs, y, with_budget), x

    def farkas(self, with_budget: bool) -> bool:
        """Is HiGHS's infeasibility backed by a dual ray that numpy checks (``L(ray) > 0``
        with zero costs: no x in the box meets the rows)? The ray needs simplex without
        presolve: the LP is solved again so when the first solve left none."""
        h = self.h
        ray = None
        for solver in ("ipm", "simplex"):
            if solver == "simplex":
                # presolve can find the infeasibility and leave no ray: simplex without it
                h.setOptionValue("solver", "simplex")
                h.setOptionValue("presolve", "off")
                h.run()
                h.setOptionValue("solver", "ipm")
                h.setOptionValue("presolve", "choose")
                self.lps += 1
            try:
                _, has, values = h.getDualRay()
            except Exception:  # noqa: BLE001 - no ray is simply no certificate
                has, values = False, None
            if has and values is not None and len(values) == h.getNumRow():
                ray = np.nan_to_num(np.asarray(values, dtype=np.float64))
                break
        if ray is None:
            return False
        zero = np.zeros(self.p.n_cols)
        scale = max(1.0, float(np.abs(ray).max()))
        return any(self.safe_bound(zero, sign * ray, with_budget) > 1e-7 * scale
                   for sign in (1.0, -1.0))

    def safe_bound(self, costs, y, with_budget: bool) -> float:
        return _safe_bound(self.p, self.blk, costs, y, budget=self.budget if with_budget
                           else None, lo=self.lo, hi=self.hi)


def _safe_bound(problem: CoverageProblem, blk, costs, y, *, budget, lo, hi) -> float:
    """A Lagrangian lower bound on ``min costs.x`` over ``A x >= need``, ``c.x <= budget``
    (when not None), ``lo_k <= S_k <= hi_k``, ``0 <= x <= 1``, from any row multipliers
    ``y`` (HiGHS's order: problem rows, budget row, block rows).

    Each multiplier is clipped to the sign its row allows (>= 0 on a cover row, <= 0 on
    the budget row, 0 when the budget is off; a block row has both sides, so any sign, and
    its term is ``y lo`` or ``y hi``), so the bound is valid for every ``y``.
    """
    m = problem.n_rows
    u = np.clip(y[:m], 0.0, None)
    yb = min(0.0, float(y[m])) if budget is not None else 0.0
    yk = np.asarray(y[m + 1:], dtype=np.float64)
    red = (np.asarray(costs, dtype=np.float64) - problem.csc.T.astype(np.float64) @ u
           - yb * np.asarray(problem.costs, dtype=np.float64) - yk[blk])
    value = float(problem.need.astype(np.float64) @ u) + np.minimum(red, 0.0).sum()
    if budget is not None:
        value += yb * float(budget)
    value += float(np.where(yk > 0, yk * lo, yk * hi).sum())
    return float(value)


class _Proof:
    """One run of :func:`prove_budget`: the clock, the block bounds the workers share (under
    ``lock``), the counters and the LP bound so far."""

    def __init__(self, problem: CoverageProblem, budget: float, time_limit):
        self.problem, self.budget = problem, budget
        self.t0 = time.perf_counter()
        self.deadline = None if time_limit is None else self.t0 + float(time_limit)
        self.next_cost = math.floor(budget) + 1.0 if integral_costs(problem) \
            else float(budget)
        self.lock = threading.Lock()
        self.stats = {"probes": 0, "tightened": 0, "proof": None, "stop": None,
                      "infeasible": None}
        self.model = self.lo = self.hi = self.best = None

    def left(self):
        return None if self.deadline is None else self.deadline - time.perf_counter()

    def exceeds(self, value: float) -> bool:
        return value > self.budget + _ROUND_EPS * max(1.0, abs(self.budget))

    def result(self, proven, bound, msg, model=None, probes=0, tightened=0) -> ProbeResult:
        blocks = [] if model is None else [(int(k), float(model.lo[k]), float(model.hi[k]))
                                           for k in range(model.n_blocks)]
        return ProbeResult(proven=proven, budget=float(self.budget), lower_bound=bound,
                           probes=probes, tightened=tightened,
                           lps=0 if model is None else model.lps,
                           n_blocks=0 if model is None else model.n_blocks,
                           seconds=time.perf_counter() - self.t0, message=msg, blocks=blocks)

    def start(self, lp, block_mass: float) -> None:
        """The first model, its blocks cut by the LP solution's mass, and the shared rows."""
        self.best = lp.bound
        blk = _blocks(band_order(self.problem), round(float(lp.x.sum()) / block_mass))
        self.model = _Model(self.problem, blk, self.budget)
        self.model.lps = 1
        self.lo, self.hi = self.model.lo.copy(), self.model.hi.copy()

    def done(self, proven: bool, msg: str) -> ProbeResult:
        model = self.model
        model.lo[:], model.hi[:] = self.lo, self.hi
        return self.result(proven, self.next_cost if proven else self.best, msg, model,
                           self.stats["probes"], self.stats["tightened"])

    def sync(self, m: _Model) -> None:
        with self.lock:
            for k in np.flatnonzero((m.lo != self.lo) | (m.hi != self.hi)):
                m.lo[k], m.hi[k] = self.lo[k], self.hi[k]
                m.set_block(int(k))

    def probe(self, m: _Model, k: int, sense: int) -> bool:
        """min (sense 1) or max (-1) of S_k within the budget, on model ``m``; the shared
        bound tightened. False when the search is over (a proof, or out of time)."""
        stats, lo, hi = self.stats, self.lo, self.hi
        rem = self.left()
        if rem is not None and rem <= 0:
            stats["stop"] = "time limit reached"
            return False
        self.sync(m)
        c = np.zeros(self.problem.n_cols)
        c[self.model.blk == k] = sense
        status, v, _ = m.solve(c, True, rem)
        with self.lock:
            stats["probes"] += 1
            if stats["proof"] or stats["stop"] or stats["infeasible"] is not None:
                return False
            if status == "infeasible":
                # within the budget the block rows leave nothing: the LP under them without
                # the budget (solved next) costs more than it, a certificate numpy checks
                stats["infeasible"] = k
                return False
            if status != "ok":
                stats["stop"] = ("time limit reached" if status == "stopped" else
                                 f"a probe LP ended without duals (block {k})")
                return False
            if sense == 1:
                new = math.ceil(v - _ROUND_EPS)
                tighter = new > lo[k]
                lo[k] = max(lo[k], new)
            else:
                new = math.floor(-v + _ROUND_EPS)
                tighter = new < hi[k]
                hi[k] = min(hi[k], new)
            stats["tightened"] += int(tighter)
            logger.debug("probe %d: block %d %s %.4f -> [%g, %g]", stats["probes"], k,
                         "min" if sense == 1 else "max", sense * v, lo[k], hi[k])
            if lo[k] > hi[k]:
                stats["proof"] = f"block {k}: no integer sum is left ({lo[k]:g} > {hi[k]:g})"
                return False
        return True

    def worker(self, m: _Model, seq) -> None:
        for k in seq:
            for sense in (1, -1):
                if not self.probe(m, int(k), sense):
                    # a proof, an infeasible probe or the clock: the others stop after their
                    # current LP (HiGHS's IPM does not poll cancelSolve)
                    return

    def sweep(self, models: list, seqs: list) -> ProbeResult | None:
        """Every block probed once (one sequence per worker), then the LP under the block
        rows: the answer when the sweep ends the search, else None."""
        stats, model = self.stats, self.model
        before = stats["tightened"]
        threads = [threading.Thread(target=self.worker, args=(models[w], seqs[w]),
                                    daemon=True) for w in range(1, len(models))]
        for t in threads:
            t.start()
        self.worker(models[0], seqs[0])
        for t in threads:
            t.join()
        if stats["proof"]:
            return self.done(True, stats["proof"])
        if stats["stop"]:
            return self.done(False, stats["stop"])
        self.sync(model)
        status, v, _ = model.solve(model.costs, False, self.left(), ray=True)
        if status == "certified":
            return self.done(True, "no fractional placement obeys the block rows (dual ray "
                             "checked)")
        if status != "ok":
            return self.done(False, {"stopped": "time limit reached",
                                     "no duals": "the LP under the block rows ended without "
                                                 "duals"}
                             .get(status, "HiGHS finds the block rows infeasible, without a "
                                  "checked ray"))
        self.best = max(self.best, v)
        logger.info("probe: %d bounds moved in %d probes, LP under the block rows %.4f "
                    "(budget %g)", stats["tightened"], stats["probes"], v, self.budget)
        if self.exceeds(v):
            return self.done(True, f"the LP under the block rows exceeds the budget "
                             f"({v:.4f} > {self.budget:g})")
        if stats["infeasible"] is not None:
            return self.done(False, "HiGHS finds a probe infeasible, but the LP under the "
                             "block rows does not exceed the budget")
        if stats["tightened"] == before:
            return self.done(False, "no block sum left to tighten")
        return None


def _sequences(n_blocks: int, n_workers: int) -> list[list[int]]:
    """The blocks each worker probes, from both ends of the band inwards: where the band
    ends its rows are rigid, and a block fixed there narrows its neighbour's range within
    the budget. With two workers each end has its own LP (HiGHS releases the GIL); each
    reads the other's rows first."""
    ends = list(range(n_blocks)), list(range(n_blocks - 1, -1, -1))
    if n_workers == 1:
        return [list(dict.fromkeys(k for pair in zip(*ends) for k in pair))]
    half = (n_blocks + 1) // 2
    return [ends[0][:half], ends[1][:n_blocks - half]]


def prove_budget(problem: CoverageProblem, budget: float, *, time_limit=None,
                 block_mass: float = 9.0, workers: int | None = None,
                 max_sweeps: int = 3) -> ProbeResult:
    """Try to prove that no placement of ``problem`` costs ``budget`` or less.

    ``time_limit`` bounds the whole proof (seconds); there is one block of equal length per
    ``block_mass`` units of the LP solution's mass (9 fits the corridor: about 70 m of it per
    block); ``workers`` LPs run at a time (default: 2, or 1 on one core), for at most
    ``max_sweeps`` sweeps. The answer never claims a proof it does not have: see
    :class:`ProbeResult`.
    """
    if workers is None:
        workers = min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else (os.cpu_count() or 1))
    proof = _Proof(problem, budget, time_limit)
    if problem.n_rows == 0:
        return proof.result(budget < 0, 0.0 if budget >= 0 else proof.next_cost,
                            "no rows: the empty placement costs 0")
    # the LP relaxation, with its certified bound; its mass sets the number of blocks
    lp = lp_relaxation(problem, "ipm", time_limit=proof.left())
    if lp.x is None or lp.bound is None:
        return proof.result(False, None, f"the LP relaxation did not finish ({lp.status})")
    if proof.exceeds(lp.bound):
        return proof.result(True, proof.next_cost, "the LP bound alone exceeds the budget")
    proof.start(lp, block_mass)
    n_blocks = proof.model.n_blocks
    n_workers = max(1, min(int(workers), n_blocks))
    models = [proof.model] + [_Model(problem, proof.model.blk, budget)
                              for _ in range(n_workers - 1)]
    seqs = _sequences(n_blocks, n_workers)
    for _ in range(max_sweeps):
        answer = proof.sweep(models, seqs)
        if answer is not None:
            return answer
    return proof.done(False, f"no proof after {max_sweeps} sweeps")
