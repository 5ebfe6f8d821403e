"""Method ``certified``: the HiGHS MIP inside a pipeline of named stages (:data:`STAGES`).

The stages, in their order, each run when it is wanted (:attr:`Stage.wanted`):

1. ``lagrangian``: the Lagrangian method (:mod:`lpopt.solvers.lagrangian`) for
   ``lagrangian_share`` of the time limit (``lagrangian_iterations`` subgradient iterations
   without one): a placement and a certified bound. When the bound proves the placement,
   or meets the gap target, the answer is settled and HiGHS does not run.
2. ``probe``: block-sum probing (:mod:`lpopt.solvers.probe`, LPs only) when the Lagrangian
   placement is one cost unit above its bound: a proof settles the answer; without one
   the LP bound under the block rows can still raise the bound.
3. ``highs``: the MIP (:func:`lpopt.solvers.highs.run_mip`, with its watchdog) to the first
   gap (``certify_gap``, else ``mip_rel_gap``), started from the Lagrangian placement (or
   from greedy, ``warm_columns``), in the time left; the answer is the cheaper placement
   with the larger bound.
4. ``prove``: with ``certify_gap``, the MIP again, to ``mip_rel_gap`` in the time left,
   from the ``highs`` stage's placement.

A stage settles the first solve by setting the run's answer; the first-solve stages after
it are then not wanted, ``prove`` still is. Every stage that ran is reported in
``info["stages"]``: name, seconds, share of the method's time, objective, bound, status.
The other ``info`` keys are those ``highs`` wrote when it ran these stages itself
(``warm_start``, ``lagrangian_bound``, ``highs_bound``, ``highs_skipped``, ``probe``,
``probe_bound``, ``certified``, ``prove_*``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..problem import CoverageProblem
from .highs import IPM_NNZ, run_mip, start_point
from .lagrangian import lagrangian
from .params import CertifiedParams, LagrangianParams
from .probe import prove_budget
from .result import Placement, Status, integral_costs, make_placement, proven_by_bound

__all__ = ["certified", "STAGES", "Stage", "cheaper_of"]


@dataclass
class _Run:
    """One run of the pipeline: what the stages have found so far."""

    problem: CoverageProblem
    params: CertifiedParams
    t0: float
    first_gap: float                 #: the gap of the first solve (certify_gap or mip_rel_gap)
    lag: Placement | None = None     #: the Lagrangian stage's answer
    bound: float | None = None       #: the best bound before HiGHS (Lagrangian, probe)
    info: dict = field(default_factory=dict)
    result: Placement | None = None  #: the answer so far (None: the first solve is open)
    stages: list = field(default_factory=list)

    def left(self) -> float | None:
        tl = self.params.time_limit
        return None if tl is None else float(tl) - (time.perf_counter() - self.t0)


@dataclass(frozen=True)
class Stage:
    """A named step of the pipeline: when it runs, and what it does (its record fields:
    objective, bound, status; None when it did not get to run its solver)."""

    name: str
    wanted: Callable[[_Run], bool]
    run: Callable[[_Run], dict | None]


def _record(placement: Placement) -> dict:
    return {"objective": placement.objective, "bound": placement.lower_bound,
            "status": placement.status.value}


def _lagrangian_stage(run: _Run) -> dict:
    p, problem = run.params, run.problem
    # Inside the exact path the Lagrangian's main job is the bound: most of its share goes
    # to the LP dual (IPM), the subgradient and the heuristics start from it.
    opts = {"mip_rel_gap": run.first_gap, "lp_share": 0.8}
    lag_time = None
    if p.time_limit is None:
        opts.update(max_iterations=p.lagrangian_iterations, max_stall_restarts=1)
    else:
        lag_time = p.lagrangian_share * float(p.time_limit)
    lag = lagrangian(problem, time_limit=lag_time, seed=p.seed,
                     options=LagrangianParams(**opts))
    run.lag, run.bound = lag, lag.lower_bound
    run.info = {"warm_start": "lagrangian", "lagrangian_bound": lag.lower_bound,
                "lagrangian_objective": lag.objective,
                "lagrangian_s": time.perf_counter() - run.t0,
                "lagrangian_iterations": lag.info.get("iterations"), "highs_bound": None}
    if lag.objective is not None:
        run.info["warm_start_objective"] = lag.objective
    if lag.selected is not None and lag.lower_bound is not None:
        if proven_by_bound(problem, lag.objective, lag.lower_bound):
            _settle(run, lag.selected, Status.OPTIMAL, lag.lower_bound,
                    "the Lagrangian bound proves the placement optimal")
        elif run.first_gap > 0.0 and lag.gap is not None and lag.gap <= run.first_gap:
            _settle(run, lag.selected, Status.FEASIBLE, lag.lower_bound,
                    "the Lagrangian bound meets the gap tolerance")
    return _record(lag)


def _settle(run: _Run, selected, status: Status, bound, message: str) -> None:
    """The answer without HiGHS: the Lagrangian placement."""
    run.info["highs_skipped"] = True
    run.result = make_placement(run.problem, selected, status, lower_bound=bound,
                                message=message, info=run.info)


def _probe_wanted(run: _Run) -> bool:
    """Probe when every cost is an integer and one unit separates the Lagrangian placement
    from the bound (``'auto'``: and the matrix is big enough that branch and bound stalls)."""
    lag, probe, problem = run.lag, run.params.probe, run.problem
    left = run.left()
    if run.result is not None or lag is None or lag.selected is None or run.bound is None \
            or (left is not None and left <= 0) or probe is False \
            or not integral_costs(problem):
        return False
    if probe == "auto":
        return problem.nnz > IPM_NNZ and \
            lag.objective - math.ceil(run.bound - 1e-6) <= 1.0 + 1e-9
    return True


def _probe_stage(run: _Run) -> dict:
    left = run.left()
    pr = prove_budget(run.problem, run.lag.objective - 1.0,
                      block_mass=run.params.probe_block_mass,
                      time_limit=None if left is None else run.params.probe_share * left)
    run.info["probe"] = pr.summary()
    if pr.proven:
        _settle(run, run.lag.selected, Status.OPTIMAL, pr.lower_bound,
                "block-sum probing proves the Lagrangian placement optimal")
    elif pr.lower_bound is not None and pr.lower_bound > run.bound:
        # the LP under the block rows: valid, and reported beside the Lagrangian bound
        run.bound = pr.lower_bound
        run.info["probe_bound"] = run.bound
    return {"objective": None, "bound": pr.lower_bound,
            "status": "proven" if pr.proven else "not proven"}


def _highs_stage(run: _Run) -> dict | None:
    p, problem, lag = run.params, run.problem, run.lag
    if lag is None:  # no Lagrangian stage: HiGHS from greedy (or warm_columns)
        info, warm = start_point(problem, p)
        run.result = run_mip(problem, p, time_limit=p.time_limit, mip_rel_gap=run.first_gap,
                             warm=warm, write_model=p.write_model, info=info, t0=run.t0)
        return _record(run.result)
    left = run.left()
    if left is not None and left <= 0.0:
        run.info["highs_skipped"] = True
        status = Status.LIMIT_REACHED if lag.selected is not None else lag.status
        run.result = make_placement(problem, lag.selected, status, lower_bound=run.bound,
                                    message="time limit reached in the Lagrangian warm start",
                                    info=run.info)
        return None
    res = run_mip(problem, p, time_limit=left, mip_rel_gap=run.first_gap, warm=lag.selected,
                  write_model=p.write_model, info=dict(run.info), t0=time.perf_counter())
    info = {**res.info, "highs_bound": res.lower_bound}
    bounds = [b for b in (run.bound, res.lower_bound) if b is not None]
    if res.status in (Status.INFEASIBLE, Status.ERROR) and res.selected is None \
            and lag.selected is None:
        run.result = dataclasses.replace(res, info=info)
    else:
        # the cheaper of HiGHS's placement and the Lagrangian one (HiGHS keeps the start,
        # but a limit or a dropped point must never lose it)
        run.result = cheaper_of(problem, lag, res, lower=max(bounds) if bounds else None,
                                info=info, kept="kept the Lagrangian placement",
                                proven="the larger of the Lagrangian and HiGHS bounds proves "
                                       "the placement optimal")
    return _record(res)


def _prove_stage(run: _Run) -> dict | None:
    """``certify_gap``'s second solve: from the first's placement, HiGHS to ``mip_rel_gap``
    in the time left. ``info["certified"]`` holds the first solve's objective, bound, time."""
    first = run.result
    info = dict(first.info)
    info["certified"] = {"objective": first.objective, "lower_bound": first.lower_bound,
                         "status": first.status.value,
                         "time_s": round(time.perf_counter() - run.t0, 3)}
    if first.status is Status.OPTIMAL or first.selected is None:
        run.result = dataclasses.replace(first, info=info)
        return None
    left = run.left()
    if left is not None and left <= 0.0:
        run.result = dataclasses.replace(first, status=Status.LIMIT_REACHED, info=info,
                                         message="time limit reached after the certified "
                                                 "stage")
        return None
    second = run_mip(run.problem, run.params, time_limit=left,
                     mip_rel_gap=run.params.mip_rel_gap, warm=first.selected, write_model=None,
                     info={}, t0=time.perf_counter())
    info.update({f"prove_{k}": v for k, v in second.info.items()})
    bounds = [b for b in (first.lower_bound, second.lower_bound) if b is not None]
    run.result = cheaper_of(run.problem, first, second, lower=max(bounds) if bounds else None,
                            info=info, kept="kept the certified stage's placement",
                            proven="the larger of the two stages' bounds proves the placement "
                                   "optimal")
    return _record(second)


#: The pipeline of method ``certified``, in order.
STAGES: tuple[Stage, ...] = (
    Stage("lagrangian", lambda run: run.params.lagrangian, _lagrangian_stage),
    Stage("probe", _probe_wanted, _probe_stage),
    Stage("highs", lambda run: run.result is None, _highs_stage),
    Stage("prove", lambda run: run.params.certify_gap is not None, _prove_stage),
)


def certified(problem: CoverageProblem, params: CertifiedParams | None = None) -> Placement:
    """Run :data:`STAGES` on ``problem`` (see the module's text); ``info["stages"]`` lists
    the stages that ran with their seconds and shares of the time."""
    p = CertifiedParams() if params is None else params
    run = _Run(problem, p, time.perf_counter(),
               p.mip_rel_gap if p.certify_gap is None else p.certify_gap)
    for stage in STAGES:
        if stage.wanted(run):
            t = time.perf_counter()
            record = stage.run(run)
            if record is not None:
                run.stages.append({"name": stage.name, "seconds": time.perf_counter() - t,
                                   **record})
    total = time.perf_counter() - run.t0
    for record in run.stages:
        record["share"] = record["seconds"] / total if total > 0 else 0.0
    return dataclasses.replace(run.result, info={**run.result.info, "stages": run.stages})


def cheaper_of(problem, first: Placement, second: Placement, *, lower, info, kept: str,
               proven: str) -> Placement:
    """The cheaper placement of two solves of ``problem`` (``second`` started from
    ``first``), with the bound ``lower``: ``second``'s answer unless ``first`` is cheaper or
    ``second`` has none (then ``first``'s, FEASIBLE or ``second``'s LIMIT_REACHED, message
    ``kept`` added); OPTIMAL whenever ``lower`` proves it (message ``proven``)."""
    selected, status, message = second.selected, second.status, second.message
    if first.selected is not None and (selected is None
                                       or first.objective < second.objective - 1e-9):
        selected = first.selected
        if status in (Status.OPTIMAL, Status.FEASIBLE, Status.ERROR, Status.INFEASIBLE):
            status = Status.FEASIBLE
        message = (message + "; " if message else "") + kept
    if selected is not None and lower is not None and proven_by_bound(
            problem, float(problem.costs[np.asarray(selected, dtype=np.int64)].sum()), lower):
        if status is not Status.OPTIMAL:
            message = proven
        status = Status.OPTIMAL
    return make_placement(problem, selected, status, lower_bound=lower, message=message,
                          info=info)
