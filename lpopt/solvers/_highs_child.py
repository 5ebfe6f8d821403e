"""HiGHS in a child process: the far side of :func:`lpopt.solvers.highs`'s watchdog.

HiGHS 1.16 does not check its clock in every step: on the big reduced matrices, root cut
separation (its mod-k separator, after an IPM root LP) can run for minutes past
``time_limit`` and ignores ``cancelSolve``. Only a process can be stopped there, so the
parent runs the solve here and kills this process when the limit is long past.

The child ends with its parent (``PR_SET_PDEATHSIG`` on Linux), as lpopt's pool workers do.

Protocol: the parent (its pid the one argument) writes one pickled job (a dict) on stdin;
this process writes pickled tuples on its original stdout, flushed one by one so that the
parent has every one of them when it kills the process:

- ``("incumbent", selected, dual_bound)`` for every improving solution HiGHS finds;
- ``("bound", dual_bound)`` whenever HiGHS's global dual bound rises;
- ``("done", outcome)`` at the end, ``outcome`` a dict of :class:`MipOutcome`'s fields.

HiGHS's own output (banner, logs) goes to stderr, so nothing else reaches that stream.
"""

from __future__ import annotations

import math
import os
import pickle
import sys

import numpy as np

from lpopt.cluster import set_parent_death_signal
from lpopt.solvers.highs import new_solver, outcome_of


def main() -> int:
    # end with the parent, whatever kills it: the kernel SIGKILLs this process when the
    # parent dies, and the parent may have died before that took effect
    set_parent_death_signal()
    if len(sys.argv) > 1 and os.getppid() != int(sys.argv[1]):
        return 1
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything HiGHS prints goes to stderr, never into the message stream
    job = pickle.load(sys.stdin.buffer)
    problem = job["problem"]
    best = -math.inf  # the highest dual bound sent so far

    def send(message) -> None:
        pickle.dump(message, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()

    def bound_of(event) -> float:
        value = float(event.data_out.mip_dual_bound)
        return value if math.isfinite(value) else -math.inf

    def on_improving(event) -> None:
        nonlocal best
        x = np.asarray(event.data_out.mip_solution, dtype=np.float64)
        best = max(best, bound_of(event))
        send(("incumbent", np.flatnonzero(x > 0.5), best))

    def on_interrupt_poll(event) -> None:
        nonlocal best
        b = bound_of(event)
        if b > best + 1e-9:
            best = b
            send(("bound", b))

    h = new_solver(problem, **job["settings"])
    h.cbMipImprovingSolution.subscribe(on_improving)
    h.cbMipInterrupt.subscribe(on_interrupt_poll)
    h.run()
    send(("done", outcome_of(h).__dict__))
    out.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
