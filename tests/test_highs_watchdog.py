"""HiGHS in a child process, stopped when it overruns its time limit (``watchdog``).

HiGHS 1.16 can spend minutes past ``time_limit`` in root cut separation on the big reduced
matrices (the 1120 m corridor: 226-301 s for a 40 s limit), where neither its clock nor
``cancelSolve`` is checked. The watchdog cannot be tested on such an instance here, so the
faults are made: the child is frozen (SIGSTOP: a solver that never returns) or killed
(SIGKILL: a crash, or the kernel's out-of-memory killer).
"""

from __future__ import annotations

import importlib
import io
import os
import pickle
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

import _proc
import numpy as np
import pytest
from _helpers import random_problem

from lpopt.errors import InputError
from lpopt.problem import check_feasible
from lpopt.solvers import Status, solve
from lpopt.solvers.greedy import greedy_order

# the module (``lpopt.solvers.highs`` the attribute is the function of that name)
highs_mod = importlib.import_module("lpopt.solvers.highs")


def _case_problem(seed: int, n: int, weighted: bool):
    return random_problem(2000 + seed, n_rows=30, n_cols=20, density=0.25, cover=n,
                          kind="integer" if weighted else "unit", name=f"wd{seed}")


#: HiGHS finds placements of this at once but does not prove one in 30 s.
HARD = dict(seed=3, n_rows=300, n_cols=120, density=0.06, cover=2, kind="unit",
            name="wd-hard")


def _hard_problem():
    return random_problem(**HARD)


@pytest.fixture
def children(monkeypatch):
    """Every child the watchdog starts, and a way to act on it as it starts."""
    started, hooks = [], []
    spawn = highs_mod._spawn_child

    def spy(stderr):
        proc = spawn(stderr)
        started.append(proc)
        for hook in hooks:
            hook(proc)
        return proc

    monkeypatch.setattr(highs_mod, "_spawn_child", spy)
    monkeypatch.setattr(highs_mod, "_grace_s", lambda time_limit: 0.5)
    return started, hooks


@pytest.mark.parametrize("seed,n,weighted", [(s, n, w) for s in range(2) for n in (1, 3)
                                              for w in (False, True)])
def test_watched_solve_gives_the_in_process_optimum(seed, n, weighted, children):
    p = _case_problem(seed, n, weighted)
    ref = solve(p, "highs", seed=0)
    got = solve(p, "highs", time_limit=60, seed=0, options={"watchdog": True})
    assert ref.status is Status.OPTIMAL and got.status is Status.OPTIMAL
    assert got.objective == pytest.approx(ref.objective)
    assert got.lower_bound == pytest.approx(ref.objective)
    assert check_feasible(p, got.selected).ok
    assert got.info["watchdog"] is True and got.info["highs_status"] == "kOptimal"
    started, _ = children
    assert len(started) == 1 and started[0].returncode == 0


def test_no_time_limit_or_watchdog_false_stays_in_process(children):
    p = _case_problem(0, 2, False)
    solve(p, "highs", seed=0, options={"watchdog": True})
    solve(p, "highs", time_limit=60, seed=0, options={"watchdog": False})
    solve(p, "highs", time_limit=60, seed=0)  # 'auto': far below 300k nonzeros
    assert children[0] == []


def test_frozen_child_is_stopped_and_the_warm_start_kept(children):
    started, hooks = children
    hooks.append(lambda proc: os.kill(proc.pid, signal.SIGSTOP))
    p = _hard_problem()
    warm, _ = greedy_order(p)
    got = solve(p, "highs", time_limit=1, seed=0, options={"watchdog": True})
    assert got.status is Status.LIMIT_REACHED
    assert got.info["highs_status"] == "watchdog" and "stopped" in got.message
    assert sorted(got.selected.tolist()) == sorted(warm.tolist())
    assert check_feasible(p, got.selected).ok
    assert got.lower_bound is None  # nothing was streamed, so no bound is claimed
    assert started[0].returncode == -signal.SIGKILL


def test_child_frozen_mid_search_keeps_what_it_streamed(children):
    started, hooks = children
    # freeze the child 3 s in: HiGHS has found placements by then, and never returns
    hooks.append(lambda proc: threading.Timer(3.0, os.kill, (proc.pid, signal.SIGSTOP)).start())
    p = _hard_problem()
    ref = solve(p, "highs", time_limit=3, seed=0, options={"watchdog": False})
    got = solve(p, "highs", time_limit=5, seed=0,
                options={"watchdog": True, "warm_start": False})
    assert got.info["highs_status"] == "watchdog"
    assert got.status is Status.LIMIT_REACHED and got.selected is not None
    assert check_feasible(p, got.selected).ok
    assert got.lower_bound is not None and got.lower_bound <= got.objective
    # the bound HiGHS streamed is a bound: never above a placement HiGHS found elsewhere
    assert got.lower_bound <= ref.objective
    assert started[0].returncode == -signal.SIGKILL


def test_crashed_child_is_an_error_and_loses_no_lagrangian_placement(children):
    started, hooks = children
    hooks.append(lambda proc: os.kill(proc.pid, signal.SIGKILL))
    p = _hard_problem()
    bare = solve(p, "highs", time_limit=5, seed=0,
                 options={"watchdog": True, "warm_start": False})
    assert bare.status is Status.ERROR and bare.selected is None
    assert "exit code -9" in bare.message
    lag = solve(p, "highs", time_limit=5, seed=0,
                options={"watchdog": True, "warm_start": "lagrangian"})
    assert lag.selected is not None and check_feasible(p, lag.selected).ok
    assert lag.status in (Status.FEASIBLE, Status.OPTIMAL, Status.LIMIT_REACHED)
    assert lag.info["lagrangian_objective"] == pytest.approx(lag.objective)


def test_child_protocol_streams_feasible_improving_placements():
    p = _hard_problem()
    settings = dict(time_limit=2.0, seed=0, mip_rel_gap=0.0, warm=None, write_model=None,
                    lp_algorithm="auto")
    with tempfile.TemporaryFile() as err:
        proc = highs_mod._spawn_child(err)
        out, _ = proc.communicate(pickle.dumps({"problem": p, "settings": settings}),
                                  timeout=120)
    assert proc.returncode == 0
    stream, messages = io.BytesIO(out), []
    while stream.tell() < len(out):
        messages.append(pickle.load(stream))
    kinds = [m[0] for m in messages]
    assert kinds[-1] == "done" and kinds.count("done") == 1
    costs = [p.costs[m[1]].sum() for m in messages if m[0] == "incumbent"]
    assert costs and all(b < a for a, b in zip(costs, costs[1:]))
    for m in messages:
        if m[0] == "incumbent":
            assert check_feasible(p, m[1]).ok
    done = messages[-1][1]
    assert done["status"] == "kTimeLimit"
    assert p.costs[np.asarray(done["col_value"]) > 0.5].sum() == costs[-1]


@pytest.mark.parametrize("bad", ["yes", 1, None, 0.5])
def test_bad_watchdog_value_is_refused(bad):
    with pytest.raises(InputError, match="watchdog"):
        solve(_case_problem(0, 1, False), "highs", options={"watchdog": bad})


_PARENT = """
import sys
sys.path.insert(0, {tests!r})
from _helpers import random_problem
from lpopt.solvers import solve
solve(random_problem(**{hard!r}), "highs", time_limit=60, seed=0, options={{"watchdog": True}})
"""


@_proc.needs_proc
def test_child_ends_with_its_parent(tmp_path):
    """A parent killed with SIGKILL (no finally runs) takes its HiGHS child with it, even
    one stuck where it writes nothing (HiGHS past its clock)."""
    script = tmp_path / "parent.py"
    script.write_text(_PARENT.format(tests=str(Path(__file__).parent), hard=HARD))
    log = tmp_path / "stderr.txt"
    parent = _proc.start([sys.executable, str(script)], tmp_path, log)
    found: list[int] = []
    try:
        found = _proc.wait_for_children(parent, 1, timeout_s=60, poll_s=0.1)
        assert len(found) == 1, f"no HiGHS child started: {log.read_text()}"
        # 2 s of CPU: far past its start (imports, the parent-death signal; under 1 s) and
        # into HiGHS. Frozen, it writes nothing, so no broken pipe can end it: only its
        # parent's death
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and _proc.cpu_s(found[0]) < 2.0:
            time.sleep(0.05)
        os.kill(found[0], signal.SIGSTOP)
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and _proc.alive(found[0]):
            time.sleep(0.1)
        assert not _proc.alive(found[0]), \
            f"the HiGHS child outlived its parent: {_proc.stat(found[0])} " \
            f"{Path(f'/proc/{found[0]}/cmdline').read_bytes()!r}"
    finally:
        _proc.end(parent)
        for pid in found:  # a child that outlived it (the failure) must not stay stopped
            if _proc.alive(pid):
                os.kill(pid, signal.SIGKILL)
