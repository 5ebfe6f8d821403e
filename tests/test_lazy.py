"""Deferred heavy imports (lpopt._lazy): commands that run no compiled code do not load numba,
and lazily compiled kernels give the same answers once numba is loaded."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import numpy as np

from lpopt import _lazy

CHECK = """
import json, sys
import lpopt.cli, lpopt.solvers, lpopt.solvers.greedy, lpopt.zeta, lpopt.coverage, lpopt.verify
before = sorted(m for m in ("numba", "cvxpy", "matplotlib", "tqdm", "highspy") if m in sys.modules)
from lpopt.orlib import packaged_instance_path, read_orlib
from lpopt.solvers import solve
p = solve(read_orlib(packaged_instance_path("scp41")), "greedy")
print(json.dumps({"before": before, "numba_after": "numba" in sys.modules,
                  "objective": p.objective, "cvxpy_after": "cvxpy" in sys.modules}))
"""


def test_importing_the_package_loads_no_heavy_dependency():
    out = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True,
                         check=True).stdout
    got = json.loads(out.strip().splitlines()[-1])
    assert got["before"] == []  # numba, cvxpy, matplotlib, tqdm, highspy: none yet
    assert not got["numba_after"]  # a small greedy runs interpreted (SMALL_NNZ)
    assert not got["cvxpy_after"]
    assert got["objective"] == 463  # scp41's greedy value (the CLI's answer)


@_lazy.njit(cache=False)
def _inner(x):
    return 2.0 * x


@_lazy.njit(cache=False)
def _outer(a):
    s = 0.0
    for v in a:
        s += _inner(v)
    return s


def test_lazy_kernels_that_call_kernels():
    # defined before numba was loaded (this module alone) or after (other tests ran
    # kernels): the kernel that calls a kernel must see a numba dispatcher either way
    assert _outer(np.arange(4.0)) == 12.0
    assert _inner(1.5) == 3.0
    assert _lazy.numba_loaded()


def _interpreted(kernel, *args):
    _lazy._INTERPRET.on = True
    try:
        return kernel.py_func(*args)
    finally:
        _lazy._INTERPRET.on = False


def test_interpreted_greedy_and_prune_equal_the_compiled_kernels():
    import scipy.sparse as sp

    from lpopt.problem import CoverageProblem
    g = importlib.import_module("lpopt.solvers.greedy")

    rng = np.random.default_rng(0)
    for trial in range(20):
        m, n = int(rng.integers(5, 60)), int(rng.integers(5, 80))
        a = sp.random(m, n, density=0.15, random_state=trial, format="csr") != 0
        need = rng.integers(1, 3, m)
        costs = rng.choice([1.0, 2.0, 3.5], n) if trial % 2 else np.ones(n)
        prob = CoverageProblem(a, need=need, costs=costs)
        args = g.kernel_arrays(prob)
        init = rng.random(n) < 0.1
        p1, o1 = g.greedy_kernel(*args, init.copy())
        p2, o2 = _interpreted(g.greedy_kernel, *args, init.copy())
        assert np.array_equal(p1, p2) and o1 == o2
        sel = np.zeros(n, bool)
        sel[p1] = True
        sel |= init
        order = np.flatnonzero(sel)[::-1].astype(np.int64)
        s1, s2 = sel.copy(), sel.copy()
        d1 = g.prune_kernel(*args[:5], s1, order)
        d2 = _interpreted(g.prune_kernel, *args[:5], s2, order)
        assert d1 == d2 and np.array_equal(s1, s2)
