"""One exception hierarchy for everything lpopt raises on bad input.

Solver *outcomes* (infeasible, time limit) are never exceptions: they are statuses on
:class:`lpopt.solvers.Placement`. Exceptions are for input that cannot be used and for
missing optional software.
"""

from __future__ import annotations

__all__ = ["LpoptError", "InputError", "SolverUnavailableError", "InfeasibleBoundError"]


class LpoptError(Exception):
    """Base class of every error lpopt raises on purpose."""


class InputError(LpoptError, ValueError):
    """An input (file, parameter, array) is malformed or out of range.

    The message names the input, the requirement and the offending value.
    """


class SolverUnavailableError(LpoptError, RuntimeError):
    """A solver method or backend that was asked for is not installed."""


class InfeasibleBoundError(LpoptError):
    """The uncertainty bound cannot be met by any placement (an empty clause).

    Raised by the clause generator in strict mode; the message names the trajectory and
    the step at which the bound is first exceeded with no candidate in view.
    """
