"""Exact set multicover with HiGHS through highspy directly (no modelling layer)."""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import pickle
import queue
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from .. import _lazy
from .._isolate import child_command
from ..errors import InputError
from ..problem import CoverageProblem
from .greedy import greedy_order
from .lagrangian import lagrangian
from .lp import build_highs_model, new_highs, quiet_stdout
from .probe import prove_budget
from .result import (
    Placement,
    Status,
    check_options,
    covers_all,
    float_option,
    integral_costs,
    make_placement,
    proven_by_bound,
    seed_to_int,
)

#: imported on first use (about 0.1 s): greedy and the Lagrangian method do not need it
highspy = _lazy.module("highspy")
__all__ = ["highs", "build_highs_model", "HIGHS_OPTIONS", "new_highs", "quiet_stdout"]

logger = logging.getLogger(__name__)

#: Options :func:`highs` accepts in ``options``.
HIGHS_OPTIONS = {
    "write_model": "path of an .mps or .lp file to export the model to before solving",
    "warm_start": "start from a heuristic placement: True or 'greedy' (default), "
                  "'lagrangian' (run the Lagrangian method first, pass its placement, report "
                  "its bound beside HiGHS's), or False",
    "lagrangian_share": "warm_start='lagrangian': share of time_limit given to the Lagrangian "
                        "method, in (0, 1) (default 0.2)",
    "lagrangian_iterations": "warm_start='lagrangian' without a time limit: its subgradient "
                             "iteration budget, an integer >= 1 (default 2000)",
    "mip_rel_gap": "relative gap at which HiGHS stops (default 0: prove optimality)",
    "warm_columns": "columns (0-based, of the problem solved) to start from, completed by the "
                    "greedy rule where they leave a row short; used instead of the greedy "
                    "warm start when that is cheaper (lpopt place --guarantee passes the "
                    "previous round's placement)",
    "certify_gap": "first solve to this relative gap, in (mip_rel_gap, 1) (HiGHS then prunes "
                   "every node that cannot beat the incumbent by more than it, so the gap is "
                   "certified far sooner than optimality), then go on to mip_rel_gap in the "
                   "time left, from that placement (default: no first stage)",
    "lp_algorithm": "LP solver inside the MIP (HiGHS mip_lp_solver): 'auto' (default: "
                    "'ipm' above 300k nonzeros, where dual simplex may not finish the root "
                    "LP of the big reduced matrices, HiGHS's own choice below), 'simplex', "
                    "'ipm' or 'choose'",
    "watchdog": "run HiGHS in a child process and stop it when it overruns time_limit "
                "(HiGHS 1.16 can spend minutes past it in root cut separation on big "
                "matrices): 'auto' (default: above 300k nonzeros, with a time limit), True "
                "or False",
    "probe": "warm_start='lagrangian': when the Lagrangian placement is one cost unit above "
             "its bound (integer costs), try to prove it optimal by block-sum probing "
             "(lpopt.solvers.probe: LPs only, for the long banded matrices where branch and "
             "bound stalls) before HiGHS: 'auto' (default: above 300k nonzeros), True or "
             "False",
    "probe_block_mass": "probe: LP mass per block of columns, > 0 (default 9: about 70 m of "
                        "the corridor)",
    "probe_share": "probe: share of the time left after the Lagrangian method given to the "
                   "probe, in (0, 1) (default 0.6); HiGHS gets the rest if it fails",
}

#: ``lp_algorithm='auto'`` switches the MIP's LP solver to IPM above this many nonzeros.
_IPM_NNZ = 300_000


def _mip_lp_solver(problem: CoverageProblem, choice: str) -> str:
    if choice == "auto":
        return "ipm" if problem.nnz > _IPM_NNZ else "choose"
    return choice


def set_mip_limits(h, *, time_limit, seed, mip_rel_gap, integral: bool) -> None:
    """Time limit, seed and gaps of a HiGHS MIP (``integral``: every objective value is an
    integer, so an absolute gap below 1 is a proof)."""
    if time_limit is not None:
        h.setOptionValue("time_limit", float(time_limit))
    s = seed_to_int(seed)
    if s is not None:
        h.setOptionValue("random_seed", s)
    h.setOptionValue("mip_rel_gap", float(mip_rel_gap))
    h.setOptionValue("mip_abs_gap", 1.0 - 1e-6 if integral else 1e-9)


def _apply_common_options(h, problem: CoverageProblem, *, time_limit, seed, mip_rel_gap,
                          lp_algorithm="auto"):
    h.setOptionValue("mip_lp_solver", _mip_lp_solver(problem, lp_algorithm))
    set_mip_limits(h, time_limit=time_limit, seed=seed, mip_rel_gap=mip_rel_gap,
                   integral=integral_costs(problem))


def highs(problem: CoverageProblem, *, time_limit=None, seed=None, options=None) -> Placement:
    """Solve the multicover ILP with highspy, warm-started from the greedy placement.

    ``options``: ``write_model`` (export to MPS/LP, by file suffix), ``warm_start``
    (True or ``'greedy'``, the default; ``'lagrangian'``; False), ``lagrangian_share``
    (default 0.2), ``lagrangian_iterations`` (default 2000), ``mip_rel_gap`` (default 0),
    ``certify_gap`` (a first stage to that gap, then on to ``mip_rel_gap`` in the time
    left: :data:`HIGHS_OPTIONS`).
    ``seed`` sets HiGHS's ``random_seed``. The lower bound is HiGHS's ``mip_dual_bound``
    (rounded up when every cost is an integer); with ``warm_start='lagrangian'`` it is the
    larger of that and the Lagrangian bound (``info["highs_bound"]``,
    ``info["lagrangian_bound"]``; ``info["probe_bound"]`` when block-sum probing raised
    it), and HiGHS does not run at all when the Lagrangian bound alone, or the probe
    (``probe``), proves the Lagrangian placement. ``watchdog`` runs HiGHS in a child
    process that is stopped when it overruns the time limit. A placement is returned only
    after it is checked against every row.
    """

    opts = check_options("highs", options, HIGHS_OPTIONS)
    mip_rel_gap = float(opts.get("mip_rel_gap", 0.0))
    if not (0.0 <= mip_rel_gap < 1.0):
        raise InputError(f"options['mip_rel_gap']: must lie in [0, 1), got {mip_rel_gap}")
    write_model = opts.get("write_model")
    if write_model is not None and Path(write_model).suffix.lower() not in (".mps", ".lp"):
        raise InputError(f"options['write_model']: must end in .mps or .lp, got {write_model}")
    warm_start = opts.get("warm_start", True)
    if isinstance(warm_start, (bool, np.bool_)):
        warm_start = "greedy" if warm_start else False
    if warm_start not in ("greedy", "lagrangian", False):
        raise InputError(f"options['warm_start']: must be True, False, 'greedy' or "
                         f"'lagrangian', got {warm_start!r}")
    share = opts.get("lagrangian_share", 0.2)
    if isinstance(share, bool) or not isinstance(share, (int, float, np.number)) \
            or not (0.0 < float(share) < 1.0):
        raise InputError(f"options['lagrangian_share']: must be a number in (0, 1), "
                         f"got {share!r}")
    n_iter = opts.get("lagrangian_iterations", _LAGRANGIAN_ITERATIONS)
    if isinstance(n_iter, bool) or not isinstance(n_iter, (int, np.integer)) or n_iter < 1:
        raise InputError(f"options['lagrangian_iterations']: must be an integer >= 1, "
                         f"got {n_iter!r}")
    lp_algorithm = opts.get("lp_algorithm", "auto")
    if lp_algorithm not in ("auto", "simplex", "ipm", "choose"):
        raise InputError(f"options['lp_algorithm']: must be 'auto', 'simplex', 'ipm' or "
                         f"'choose', got {lp_algorithm!r}")
    watchdog = opts.get("watchdog", "auto")
    if not (isinstance(watchdog, (bool, np.bool_)) or watchdog == "auto"):
        raise InputError(f"options['watchdog']: must be 'auto', True or False, "
                         f"got {watchdog!r}")
    probe = opts.get("probe", "auto")
    if not (isinstance(probe, (bool, np.bool_)) or probe == "auto"):
        raise InputError(f"options['probe']: must be 'auto', True or False, got {probe!r}")
    probe_share = float_option(opts, "probe_share", 0.6, 0.0, 1.0, True, True)
    probe_mass = float_option(opts, "probe_block_mass", 9.0, 0.0, math.inf, True, True)
    certify = opts.get("certify_gap")
    if certify is not None and (isinstance(certify, bool)
                                or not isinstance(certify, (int, float, np.number))
                                or not (mip_rel_gap < float(certify) < 1.0)):
        raise InputError(f"options['certify_gap']: must be a number in (mip_rel_gap, 1) = "
                         f"({mip_rel_gap:g}, 1), got {certify!r}")
    t0 = time.perf_counter()
    first_gap = mip_rel_gap if certify is None else float(certify)
    if warm_start == "lagrangian":
        res = _highs_after_lagrangian(problem, time_limit=time_limit, seed=seed,
                                      mip_rel_gap=first_gap, write_model=write_model,
                                      share=float(share), n_iter=int(n_iter), t0=t0,
                                      lp_algorithm=lp_algorithm, watchdog=watchdog,
                                      probe=probe, probe_share=probe_share,
                                      probe_mass=probe_mass)
    else:
        info: dict = {}
        warm = None
        if warm_start == "greedy":
            picks, n_open = greedy_order(problem)
            if n_open == 0:
                warm = picks
                info["warm_start_objective"] = float(problem.costs[picks].sum())
        given = _warm_columns(problem, opts.get("warm_columns"))
        if given is not None and (warm is None or problem.costs[given].sum()
                                  < problem.costs[warm].sum()):
            warm = given
            info["warm_start"] = "warm_columns"
            info["warm_start_objective"] = float(problem.costs[given].sum())
        res = _highs_with_retry(problem, time_limit=time_limit, seed=seed,
                                mip_rel_gap=first_gap, warm=warm, write_model=write_model,
                                info=info, t0=t0, lp_algorithm=lp_algorithm,
                                watchdog=watchdog)
    if certify is None:
        return res
    return _prove_after_certify(problem, res, time_limit=time_limit, seed=seed,
                                mip_rel_gap=mip_rel_gap, t0=t0, lp_algorithm=lp_algorithm,
                                watchdog=watchdog)


def _warm_columns(problem: CoverageProblem, given) -> np.ndarray | None:
    """``options['warm_columns']`` checked and completed greedily into a feasible placement
    (None when not given, or when no completion covers every row)."""
    if given is None:
        return None
    try:
        cols = np.unique(np.asarray(given, dtype=np.int64).reshape(-1))
    except (TypeError, ValueError):
        raise InputError(f"options['warm_columns']: must be a list of column indices, "
                         f"got {given!r:.80}") from None
    if cols.size and (cols[0] < 0 or cols[-1] >= problem.n_cols):
        raise InputError(f"options['warm_columns']: column indices must lie in "
                         f"[0, {problem.n_cols}), got {cols[0]}..{cols[-1]}")
    mask = np.zeros(problem.n_cols, dtype=bool)
    mask[cols] = True
    picks, n_open = greedy_order(problem, mask)
    if n_open:
        return None
    return np.unique(np.concatenate([cols, picks]))


def _prove_after_certify(problem, first: Placement, *, time_limit, seed, mip_rel_gap, t0,
                         lp_algorithm, watchdog="auto") -> Placement:
    """``certify_gap``'s second stage: from the first stage's placement, HiGHS to
    ``mip_rel_gap`` in the time left. The answer is the cheaper placement with the larger
    bound; ``info["certified"]`` holds the first stage's objective, bound and time."""
    info = dict(first.info)
    info["certified"] = {"objective": first.objective, "lower_bound": first.lower_bound,
                         "status": first.status.value,
                         "time_s": round(time.perf_counter() - t0, 3)}
    if first.status is Status.OPTIMAL or first.selected is None:
        return dataclasses.replace(first, info=info)
    left = None if time_limit is None else float(time_limit) - (time.perf_counter() - t0)
    if left is not None and left <= 0.0:
        status = Status.LIMIT_REACHED
        return dataclasses.replace(first, status=status, info=info,
                                   message="time limit reached after the certified stage")
    second = _highs_with_retry(problem, time_limit=left, seed=seed, mip_rel_gap=mip_rel_gap,
                               warm=first.selected, write_model=None, info={},
                               t0=time.perf_counter(), lp_algorithm=lp_algorithm,
                               watchdog=watchdog)
    info.update({f"prove_{k}": v for k, v in second.info.items()})
    bounds = [b for b in (first.lower_bound, second.lower_bound) if b is not None]
    return _cheaper_of(problem, first, second, lower=max(bounds) if bounds else None,
                       info=info, kept="kept the certified stage's placement",
                       proven="the larger of the two stages' bounds proves the placement "
                              "optimal")


#: Subgradient iterations of the Lagrangian warm start when there is no time limit.
_LAGRANGIAN_ITERATIONS = 2000


def _highs_after_lagrangian(problem, *, time_limit, seed, mip_rel_gap, write_model, share,
                            n_iter, t0, lp_algorithm="auto", watchdog="auto", probe="auto",
                            probe_share=0.6, probe_mass=9.0) -> Placement:
    """``warm_start='lagrangian'``: the Lagrangian method, then HiGHS from its placement.

    The Lagrangian method runs for ``share * time_limit`` seconds (or ``n_iter``
    subgradient iterations without a time limit). When its bound proves its placement (or
    meets ``mip_rel_gap``) HiGHS does not run. Otherwise HiGHS starts from that placement
    with the time left, and the answer carries the larger of the two certified bounds.
    """
    # Inside the exact path the Lagrangian's main job is the bound: most of its share goes
    # to the LP dual (IPM), the subgradient and the heuristics start from it.
    lag_opts = {"mip_rel_gap": mip_rel_gap, "lp_share": 0.8}
    if time_limit is None:
        lag_opts.update(max_iterations=n_iter, max_stall_restarts=1)
        lag_time = None
    else:
        lag_time = share * float(time_limit)
    lag = lagrangian(problem, time_limit=lag_time, seed=seed, options=lag_opts)
    lag_s = time.perf_counter() - t0
    info = {"warm_start": "lagrangian", "lagrangian_bound": lag.lower_bound,
            "lagrangian_objective": lag.objective, "lagrangian_s": lag_s,
            "lagrangian_iterations": lag.info.get("iterations"), "highs_bound": None}
    if lag.objective is not None:
        info["warm_start_objective"] = lag.objective
    lag_bound = lag.lower_bound
    if lag.selected is not None and lag_bound is not None:
        if proven_by_bound(problem, lag.objective, lag_bound):
            info["highs_skipped"] = True
            return make_placement(problem, lag.selected, Status.OPTIMAL, lower_bound=lag_bound,
                                  message="the Lagrangian bound proves the placement optimal",
                                  info=info)
        if mip_rel_gap > 0.0 and lag.gap is not None and lag.gap <= mip_rel_gap:
            info["highs_skipped"] = True
            return make_placement(problem, lag.selected, Status.FEASIBLE, lower_bound=lag_bound,
                                  message="the Lagrangian bound meets the gap tolerance",
                                  info=info)
    left = None if time_limit is None else float(time_limit) - (time.perf_counter() - t0)
    if lag.selected is not None and lag_bound is not None and (left is None or left > 0) \
            and _probe_wanted(problem, lag.objective, lag_bound, probe):
        pr = prove_budget(problem, lag.objective - 1.0, block_mass=probe_mass,
                          time_limit=None if left is None else probe_share * left)
        info["probe"] = pr.summary()
        if pr.proven:
            info["highs_skipped"] = True
            return make_placement(problem, lag.selected, Status.OPTIMAL,
                                  lower_bound=pr.lower_bound, info=info,
                                  message="block-sum probing proves the Lagrangian "
                                          "placement optimal")
        if pr.lower_bound is not None and pr.lower_bound > lag_bound:
            # the LP under the block rows: valid, and reported beside the Lagrangian bound
            lag_bound = pr.lower_bound
            info["probe_bound"] = lag_bound
        left = None if time_limit is None else float(time_limit) - (time.perf_counter() - t0)
    if left is not None and left <= 0.0:
        info["highs_skipped"] = True
        status = Status.LIMIT_REACHED if lag.selected is not None else lag.status
        return make_placement(problem, lag.selected, status, lower_bound=lag_bound,
                              message="time limit reached in the Lagrangian warm start",
                              info=info)
    res = _highs_with_retry(problem, time_limit=left, seed=seed, mip_rel_gap=mip_rel_gap,
                            warm=lag.selected, write_model=write_model, info=dict(info),
                            t0=time.perf_counter(), lp_algorithm=lp_algorithm,
                            watchdog=watchdog)
    out_info = dict(res.info)
    out_info["highs_bound"] = res.lower_bound
    bounds = [b for b in (lag_bound, res.lower_bound) if b is not None]
    lower = max(bounds) if bounds else None
    if res.status in (Status.INFEASIBLE, Status.ERROR) and res.selected is None \
            and lag.selected is None:
        return dataclasses.replace(res, info=out_info)
    # The cheaper of HiGHS's placement and the Lagrangian one (HiGHS keeps the start, but
    # a limit or a dropped point must never lose it).
    return _cheaper_of(problem, lag, res, lower=lower, info=out_info,
                       kept="kept the Lagrangian placement",
                       proven="the larger of the Lagrangian and HiGHS bounds proves the "
                              "placement optimal")


def _probe_wanted(problem: CoverageProblem, objective: float, bound: float, probe) -> bool:
    """Probe when every cost is an integer and one unit separates the placement from the
    bound (``'auto'``: and the matrix is big enough that branch and bound stalls)."""
    if probe is False or not integral_costs(problem):
        return False
    if probe == "auto":
        return problem.nnz > _IPM_NNZ and objective - math.ceil(bound - 1e-6) <= 1.0 + 1e-9
    return True


def _cheaper_of(problem, first: Placement, second: Placement, *, lower, info, kept: str,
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


def _highs_with_retry(problem, *, time_limit, seed, mip_rel_gap, warm, write_model, info,
                      t0, lp_algorithm="auto", watchdog="auto") -> Placement:
    result, suspect = _run(problem, time_limit=time_limit, seed=seed, mip_rel_gap=mip_rel_gap,
                           warm=warm, write_model=write_model, info=dict(info),
                           lp_algorithm=lp_algorithm, watchdog=watchdog)
    if suspect and warm is not None:
        # HiGHS 1.16 with presolve and a user solution can claim "optimal" for the start
        # point with an inconsistent objective and bound; a cold solve does not.
        logger.info("HiGHS answer after warm start is inconsistent; solving again cold")
        left = None if time_limit is None else time_limit - (time.perf_counter() - t0)
        if left is None or left > 0:
            info["warm_start_retry"] = True
            result, suspect = _run(problem, time_limit=left, seed=seed,
                                   mip_rel_gap=mip_rel_gap, warm=None, write_model=None,
                                   info=info, lp_algorithm=lp_algorithm, watchdog=watchdog)
    if suspect:
        return make_placement(problem, result.selected, Status.FEASIBLE,
                              lower_bound=result.lower_bound, info=result.info,
                              message="HiGHS reported optimal but its bound does not prove it")
    return result


def _run(problem, *, time_limit, seed, mip_rel_gap, warm, write_model, info,
         lp_algorithm="auto", watchdog="auto"):
    settings = dict(time_limit=time_limit, seed=seed, mip_rel_gap=mip_rel_gap, warm=warm,
                    write_model=write_model, lp_algorithm=lp_algorithm)
    info["mip_lp_solver"] = _mip_lp_solver(problem, lp_algorithm)
    if _watched(problem, time_limit, watchdog):
        info["watchdog"] = True
        outcome = _run_watched(problem, settings, info)
    else:
        h = new_solver(problem, **settings)
        h.run()
        outcome = outcome_of(h)
    return _read_mip_result(outcome, problem, info, mip_rel_gap)


def new_solver(problem, *, time_limit, seed, mip_rel_gap, warm, write_model,
               lp_algorithm="auto"):
    """A ``highspy.Highs`` holding the multicover MIP of ``problem``, its options set and
    ``warm`` (a placement) passed as its start; ``write_model`` is exported first."""
    h = new_highs()
    _apply_common_options(h, problem, time_limit=time_limit, seed=seed, mip_rel_gap=mip_rel_gap,
                          lp_algorithm=lp_algorithm)
    h.passModel(build_highs_model(problem))
    if write_model is not None:
        out = Path(write_model)
        out.parent.mkdir(parents=True, exist_ok=True)
        h.writeModel(str(out))
    if warm is not None:
        sol = highspy.HighsSolution()
        x = np.zeros(problem.n_cols)
        x[warm] = 1.0
        sol.col_value = x.tolist()
        sol.value_valid = True
        h.setSolution(sol)
    return h


@dataclasses.dataclass
class MipOutcome:
    """What a HiGHS MIP solve ended with, in plain values (it crosses a process boundary)."""

    status: str                      #: HighsModelStatus name ("kOptimal", ...) or "watchdog"
    col_value: np.ndarray | None     #: the primal point, when HiGHS has a feasible one
    dual_bound: float                #: HiGHS's mip_dual_bound (-inf when it has none)
    objective: float                 #: HiGHS's objective_function_value
    nodes: int                       #: branch-and-bound nodes


def outcome_of(h) -> MipOutcome:
    """The :class:`MipOutcome` of the solve ``h`` has just run."""
    hinfo = h.getInfo()
    feasible = int(hinfo.primal_solution_status) == \
        int(highspy.SolutionStatus.kSolutionStatusFeasible)
    x = np.asarray(h.getSolution().col_value, dtype=np.float64) if feasible else None
    return MipOutcome(status=h.getModelStatus().name, col_value=x,
                      dual_bound=float(hinfo.mip_dual_bound),
                      objective=float(hinfo.objective_function_value),
                      nodes=int(hinfo.mip_node_count))


#: ``watchdog='auto'`` runs HiGHS in a child process above this many nonzeros (where its
#: root node can outrun the time limit; below it the child's start, about 0.5 s, would
#: be most of a solve).
_WATCHDOG_NNZ = _IPM_NNZ


def _watched(problem: CoverageProblem, time_limit, watchdog) -> bool:
    if time_limit is None or watchdog is False:
        return False
    return watchdog is True or problem.nnz > _WATCHDOG_NNZ


def _grace_s(time_limit: float) -> float:
    """How long past ``time_limit`` the watchdog waits for HiGHS to stop on its own."""
    return max(5.0, 0.05 * float(time_limit))


def _spawn_child(stderr) -> subprocess.Popen:
    """The child process that runs :mod:`lpopt.solvers._highs_child`.

    Isolated (``python -I``, :func:`lpopt._isolate.child_command`): nothing in the working
    folder or ``PYTHONPATH`` is imported; the folder holding this lpopt goes last on the
    child's path, so it runs this lpopt with the real numpy and highspy.
    """
    return subprocess.Popen(child_command("lpopt.solvers._highs_child", str(os.getpid())),
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=stderr)


def _run_watched(problem: CoverageProblem, settings: dict, info: dict) -> MipOutcome:
    """HiGHS in a child process, killed when it overruns its time limit by the grace.

    The child streams every improving solution and every rise of its dual bound, so a
    kill loses nothing HiGHS had found: the answer is then the best streamed placement (or
    the warm start) with the best streamed bound, status ``"watchdog"``.
    """
    time_limit = float(settings["time_limit"])
    t0 = time.perf_counter()
    err_file = tempfile.TemporaryFile()
    proc = _spawn_child(err_file)
    messages: queue.Queue = queue.Queue()
    job = {"problem": problem, "settings": settings}

    def write_job():
        try:
            pickle.dump(job, proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            proc.stdin.close()
        except (BrokenPipeError, OSError):  # the child is gone: its exit code says why
            pass

    def read_messages():
        try:
            while True:
                messages.put(pickle.load(proc.stdout))
        except Exception:  # noqa: BLE001 - EOF or a cut-off message: the stream ended
            messages.put(None)

    threading.Thread(target=write_job, daemon=True).start()
    threading.Thread(target=read_messages, daemon=True).start()
    deadline = t0 + time_limit + _grace_s(time_limit)
    incumbent, bound, done, ended = None, -math.inf, None, False
    try:
        while done is None and not ended:
            left = deadline - time.perf_counter()
            if left <= 0:
                break
            try:
                message = messages.get(timeout=left)
            except queue.Empty:
                break
            if message is None:
                ended = True
            elif message[0] == "incumbent":
                bound = max(bound, message[2])
                mask = np.zeros(problem.n_cols, dtype=bool)
                mask[message[1]] = True
                if covers_all(problem, mask):
                    incumbent = message[1]
            elif message[0] == "bound":
                bound = max(bound, message[1])
            elif message[0] == "done":
                done = message[1]
    finally:
        if done is not None:  # the child is closing its stream; let it exit on its own
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=5.0)
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        err_file.seek(0)
        err = err_file.read().decode(errors="replace").strip()
        err_file.close()
    if done is not None:
        return MipOutcome(**done)
    elapsed = time.perf_counter() - t0
    if ended:  # the child died on its own: a crash, or killed from outside (memory)
        info["child_exit_code"] = proc.returncode
        info["child_stderr"] = "\n".join(err.splitlines()[-5:])
        return MipOutcome(status="child_failed", col_value=None, dual_bound=bound,
                          objective=math.nan, nodes=0)
    info["watchdog_stopped_s"] = round(elapsed, 3)
    logger.warning("HiGHS did not stop at its %.0f s time limit (a step of its root node "
                   "does not check the clock); stopped it after %.0f s", time_limit, elapsed)
    if incumbent is None and settings["warm"] is not None:
        incumbent = np.asarray(settings["warm"], dtype=np.int64)
    x = None
    if incumbent is not None:
        x = np.zeros(problem.n_cols)
        x[incumbent] = 1.0
    return MipOutcome(status="watchdog", col_value=x, dual_bound=bound, objective=math.nan,
                      nodes=0)


def _read_mip_result(outcome: MipOutcome, problem: CoverageProblem, info: dict,
                     mip_rel_gap: float) -> tuple[Placement, bool]:
    """The placement HiGHS found, and whether its claim of optimality is inconsistent."""

    status = outcome.status
    info.update({"highs_status": status, "mip_node_count": outcome.nodes})
    bound = outcome.dual_bound
    lower = None
    if math.isfinite(bound):
        lower = math.ceil(bound - 1e-6) if integral_costs(problem) else bound
    if status == "kInfeasible":
        return make_placement(problem, None, Status.INFEASIBLE, info=info,
                              message="HiGHS proved that no placement covers every row"), False
    if status == "child_failed":
        last = info.get("child_stderr", "").splitlines()[-1:]
        return make_placement(problem, None, Status.ERROR, info=info,
                              message=f"the HiGHS child process ended with exit code "
                                      f"{info.get('child_exit_code')} before its answer"
                                      + (f": {last[0]}" if last else "")), False
    selected = None
    if outcome.col_value is not None:
        mask = np.asarray(outcome.col_value) > 0.5
        if covers_all(problem, mask):
            selected = np.flatnonzero(mask)
        else:
            logger.warning("HiGHS returned a point that leaves a row uncovered; dropped")
    if status == "kOptimal" and selected is not None:
        objective = float(problem.costs[selected].sum())
        reported = outcome.objective
        consistent = abs(reported - objective) <= 1e-6 * max(1.0, abs(objective))
        if consistent and lower is not None and proven_by_bound(problem, objective, lower):
            return make_placement(problem, selected, Status.OPTIMAL, lower_bound=lower,
                                  info=info), False
        if consistent and mip_rel_gap > 0.0:
            return make_placement(problem, selected, Status.FEASIBLE, lower_bound=lower,
                                  message="HiGHS stopped at its gap tolerance", info=info), False
        info["reported_objective"] = reported
        return make_placement(problem, selected, Status.FEASIBLE, lower_bound=lower,
                              info=info), True
    limits = {"kTimeLimit", "kIterationLimit", "kSolutionLimit", "kInterrupt",
              "kObjectiveBound", "kMemoryLimit", "watchdog"}
    if status in limits:
        what = {"kTimeLimit": "time limit reached",
                "watchdog": "HiGHS overran its time limit and was stopped"}.get(
                    status, f"{status} reached")
        msg = (f"{what}; best placement found so far" if selected is not None
               else f"{what} before any feasible placement")
        return make_placement(problem, selected, Status.LIMIT_REACHED, lower_bound=lower,
                              message=msg, info=info), False
    return make_placement(problem, None, Status.ERROR, info=info,
                          message=f"HiGHS ended with model status {status}"), False
