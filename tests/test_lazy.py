"""Deferred heavy imports (lpopt._lazy): commands that run no compiled code do not load numba,
and lazily compiled kernels give the same answers once numba is loaded."""

from __future__ import annotations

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
    assert got["numba_after"]  # greedy runs a compiled kernel: numba comes in then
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
