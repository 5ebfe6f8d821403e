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
from .lp import build_highs_model, new_highs, quiet_stdout
from .params import HighsParams
from .result import (
    Placement,
    Status,
    covers_all,
    integral_costs,
    make_placement,
    proven_by_bound,
    seed_to_int,
)

#: imported on first use (about 0.1 s): greedy and the Lagrangian method do not need it
highspy = _lazy.module("highspy")
__all__ = ["highs", "run_mip", "start_point", "build_highs_model", "new_highs", "quiet_stdout",
           "IPM_NNZ"]

logger = logging.getLogger(__name__)

#: ``lp_algorithm='auto'`` switches the MIP's LP solver to IPM above this many nonzeros.
IPM_NNZ = 300_000


def _mip_lp_solver(problem: CoverageProblem, choice: str) -> str:
    if choice == "auto":
        return "ipm" if problem.nnz > IPM_NNZ else "choose"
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


def highs(problem: CoverageProblem, params: HighsParams | None = None) -> Placement:
    """Solve the multicover MIP with highspy, warm-started from the greedy placement.

    ``params`` (:class:`~lpopt.solvers.params.HighsParams`): ``write_model`` (export to
    MPS/LP, by file suffix), ``warm_start`` (greedy, or none), ``warm_columns`` (a start of
    the caller's), ``mip_rel_gap``, ``lp_algorithm`` (the MIP's LP solver), ``watchdog``
    (HiGHS in a child process that is stopped when it overruns the time limit); ``seed``
    sets HiGHS's ``random_seed``. The lower bound is HiGHS's ``mip_dual_bound`` (rounded up
    when every cost is an integer). A placement is returned only after it is checked
    against every row. The Lagrangian warm start, the probe and the two-gap solve are
    stages of method ``certified`` (:mod:`lpopt.solvers.certified`).
    """
    p = HighsParams() if params is None else params
    t0 = time.perf_counter()
    info, warm = start_point(problem, p)
    return run_mip(problem, p, time_limit=p.time_limit, mip_rel_gap=p.mip_rel_gap, warm=warm,
                   write_model=p.write_model, info=info, t0=t0)


def start_point(problem: CoverageProblem, params: HighsParams) -> tuple[dict, np.ndarray | None]:
    """The MIP's start (``warm_start``: greedy; ``warm_columns`` when cheaper), and the
    ``info`` keys that say which it is."""
    info: dict = {}
    warm = None
    if params.warm_start is True or params.warm_start == "greedy":
        picks, n_open = greedy_order(problem)
        if n_open == 0:
            warm = picks
            info["warm_start_objective"] = float(problem.costs[picks].sum())
    given = _warm_columns(problem, params.warm_columns)
    if given is not None and (warm is None or problem.costs[given].sum()
                              < problem.costs[warm].sum()):
        warm = given
        info["warm_start"] = "warm_columns"
        info["warm_start_objective"] = float(problem.costs[given].sum())
    return info, warm


def _warm_columns(problem: CoverageProblem, given) -> np.ndarray | None:
    """``warm_columns`` checked against the problem and completed greedily into a feasible
    placement (None when not given, or when no completion covers every row)."""
    if given is None:
        return None
    cols = np.unique(np.asarray(given, dtype=np.int64).reshape(-1))
    if cols.size and (cols[0] < 0 or cols[-1] >= problem.n_cols):
        raise InputError(f"options['warm_columns']: column indices must lie in "
                         f"[0, {problem.n_cols}), got {cols[0]}..{cols[-1]}")
    mask = np.zeros(problem.n_cols, dtype=bool)
    mask[cols] = True
    picks, n_open = greedy_order(problem, mask)
    if n_open:
        return None
    return np.unique(np.concatenate([cols, picks]))


def run_mip(problem: CoverageProblem, params: HighsParams, *, time_limit, mip_rel_gap, warm,
            write_model, info: dict, t0: float) -> Placement:
    """One HiGHS solve of the MIP to ``mip_rel_gap`` within ``time_limit`` (from ``t0``),
    started from ``warm``, with ``params``' seed, LP solver and watchdog; a start that
    HiGHS answers inconsistently is solved again cold in the time left."""
    return _highs_with_retry(problem, time_limit=time_limit, seed=params.seed,
                             mip_rel_gap=mip_rel_gap, warm=warm, write_model=write_model,
                             info=info, t0=t0, lp_algorithm=params.lp_algorithm,
                             watchdog=params.watchdog)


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
_WATCHDOG_NNZ = IPM_NNZ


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
