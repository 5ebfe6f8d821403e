"""One budget for a run of the Lagrangian method: deadline, iterations and target."""

from __future__ import annotations

import math
import time

__all__ = ["Budget", "Stop"]


class Stop(Exception):
    """The budget is spent or the incumbent is proven; ``Budget.stopped_by`` says which."""


class Budget:
    """When a run ends: a deadline, a number of subgradient iterations, a target cost.

    Parameters
    ----------
    time_limit : float or None
        Seconds; the deadline keeps 2 % and 20 ms of it to build the answer.
    max_iterations : int or None
        Subgradient iterations over all phases (None: no limit).
    started : float, optional
        ``time.perf_counter()`` at the start (default: now).

    Attributes
    ----------
    iterations : int
        Iterations counted so far (:meth:`check` adds them).
    target : float
        Stop once the incumbent costs this or less (-inf: never; the layers' searches).
    stopped_by : str
        ``proof``, ``target``, ``iterations``, ``time`` or ``stall`` once stopped, else ''.
    """

    def __init__(self, time_limit=None, max_iterations=None, started=None):
        self.started = time.perf_counter() if started is None else started
        self.deadline = (None if time_limit is None
                         else self.started + max(0.0, float(time_limit) * 0.98 - 0.02))
        self.max_iterations = max_iterations
        self.iterations = 0
        self.target = -math.inf
        self.stopped_by = ""

    def stop(self, reason: str):
        """Record ``reason`` and raise :class:`Stop`."""
        self.stopped_by = reason
        raise Stop(reason)

    def check(self, incumbent, steps: int = 0, iterations: bool = True) -> None:
        """Count ``steps``; stop on a proof, the target, (``iterations``) the iteration
        limit, or the deadline, in that order. ``incumbent`` is an
        :class:`~.state.Incumbent`."""
        self.iterations += steps
        if incumbent.is_proven():
            self.stop("proof")
        if incumbent.cost <= self.target:
            self.stop("target")
        if iterations and self.max_iterations is not None \
                and self.iterations >= self.max_iterations:
            self.stop("iterations")
        if self.deadline is not None and time.perf_counter() >= self.deadline:
            self.stop("time")

    def steps_left(self, want: int) -> int:
        """``want``, or fewer when the iteration limit comes first."""
        mx = self.max_iterations
        return want if mx is None else max(0, min(want, mx - self.iterations))

    def seconds_left(self) -> float:
        """Seconds to the deadline (inf without one; negative past it)."""
        return math.inf if self.deadline is None else self.deadline - time.perf_counter()
