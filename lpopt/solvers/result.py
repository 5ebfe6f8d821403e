"""What a solve returns (:class:`Placement`, :class:`Status`) and the checks every method shares.

The solvers verify their own answers with :func:`covers_all` here; the tests use the
independent :func:`lpopt.problem.check_feasible`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..problem import CoverageProblem

__all__ = ["Status", "Placement", "make_placement", "relative_gap", "covers_all", "seed_to_int",
           "integral_costs", "proven_by_bound"]


class Status(str, enum.Enum):
    """Outcome of a solve.

    OPTIMAL: the placement is proven optimal (its cost equals a valid lower bound).
    FEASIBLE: a feasible placement without a proof of optimality (heuristics).
    LIMIT_REACHED: a time or other limit stopped the solver; ``selected`` is the best
    verified incumbent, or None when there was none.
    INFEASIBLE: no placement can satisfy every row; ``message`` names a row.
    ERROR: the solver failed; ``message`` says how.
    """

    OPTIMAL = "OPTIMAL"
    FEASIBLE = "FEASIBLE"
    LIMIT_REACHED = "LIMIT_REACHED"
    INFEASIBLE = "INFEASIBLE"
    ERROR = "ERROR"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True, eq=False)
class Placement:
    """What :func:`lpopt.solvers.solve` returns.

    Attributes
    ----------
    selected : ndarray of int, shape (k,), or None
        Sorted 0-based indices of the chosen columns; None when there is no feasible answer.
    objective : float or None
        Total cost of ``selected`` (number of landmarks for unit costs).
    status : Status
    lower_bound : float or None
        A proven lower bound on the optimum (LP value, MIP dual bound), if known.
    gap : float or None
        Relative gap ``(objective - lower_bound) / objective`` (0 when both are 0).
    runtime_s : float
        Wall-clock time of the solve in seconds, validation included.
    method : str
        Registry name of the method.
    message : str
        Human-readable detail (which row is infeasible, why a solver failed).
    info : dict
        Method-specific extras (node counts, LP value, rounding statistics).
    """

    selected: np.ndarray | None
    objective: float | None
    status: Status
    lower_bound: float | None = None
    gap: float | None = None
    runtime_s: float = 0.0
    method: str = ""
    message: str = ""
    info: dict = field(default_factory=dict)

    @property
    def n_selected(self) -> int | None:
        """Number of selected columns, or None without a placement."""
        return None if self.selected is None else int(self.selected.size)

    def to_frame(self, candidates=None, *, plan=None):
        """The selected columns as a :class:`pandas.DataFrame`, one row per landmark.

        Parameters
        ----------
        candidates : (C, 2) array_like, optional
            Coordinates of every column (``CoverageResult.candidates``) [m]: adds ``x_m``,
            ``y_m``.
        plan : lpopt.geometry.FloorPlan, optional
            With ``candidates``: adds ``room`` (name, "" outside every room) and
            ``wall_distance_m`` (:meth:`~lpopt.geometry.FloorPlan.clearance`).

        Returns
        -------
        pandas.DataFrame
            Column ``candidate`` (the column index), then the columns above; empty (with
            the columns) when there is no placement.

        >>> Placement(np.array([2, 5]), 2.0, Status.OPTIMAL).to_frame(
        ...     np.arange(12.0).reshape(6, 2)).values.tolist()
        [[2.0, 4.0, 5.0], [5.0, 10.0, 11.0]]
        """
        import pandas as pd  # a heavy import only this method needs: solvers stay light

        sel = np.zeros(0, np.int64) if self.selected is None else np.asarray(self.selected)
        df = pd.DataFrame({"candidate": sel.astype(np.int64)})
        if candidates is not None:
            xy = np.asarray(candidates, dtype=float).reshape(-1, 2)
            if sel.size and (sel.max() >= len(xy)):
                raise InputError(f"candidates: {len(xy)} coordinates, but the placement "
                                 f"selects column {int(sel.max())}")
            df["x_m"], df["y_m"] = xy[sel, 0], xy[sel, 1]
            if plan is not None:
                names = [r.name for r in plan.rooms]
                room = plan.room_of(xy[sel]) if sel.size else np.zeros(0, int)
                df["room"] = [names[i] if i >= 0 else "" for i in room]
                df["wall_distance_m"] = plan.clearance(xy[sel]) if sel.size else np.zeros(0)
        elif plan is not None:
            raise InputError("to_frame: plan needs candidates (the coordinates of the columns)")
        return df

    def to_dict(self) -> dict:
        """The JSON form (the keys of ``lpopt solve --json`` but the problem sizes).

        >>> Placement(np.array([2, 5]), 2.0, Status.OPTIMAL, 2.0, 0.0).to_dict()["selected"]
        [2, 5]
        """
        sel = self.selected
        return {"method": self.method, "status": self.status.value,
                "objective": self.objective, "lower_bound": self.lower_bound,
                "gap": self.gap, "n_selected": self.n_selected,
                "selected": None if sel is None else [int(i) for i in sel],
                "runtime_s": self.runtime_s, "message": self.message}

    @classmethod
    def from_dict(cls, d: dict, *, info: dict | None = None) -> "Placement":
        """Inverse of :meth:`to_dict` (``info`` is not stored there and is given here).

        Raises KeyError, TypeError or ValueError on a malformed dict.
        """
        sel = d["selected"]
        if sel is not None:
            sel = np.asarray(sel, dtype=np.int64)
            if sel.ndim != 1:
                raise ValueError("selected must be a list of column indices")
            sel.flags.writeable = False
        return cls(selected=sel, objective=d["objective"], status=Status(d["status"]),
                   lower_bound=d["lower_bound"], gap=d["gap"],
                   runtime_s=float(d["runtime_s"]), method=str(d["method"]),
                   message=str(d.get("message", "")), info=dict(info or {}))


def relative_gap(objective: float | None, lower_bound: float | None) -> float | None:
    if objective is None or lower_bound is None:
        return None
    if objective == 0:
        return 0.0 if lower_bound >= 0 else None
    return max(0.0, (objective - lower_bound) / abs(objective))


def make_placement(problem: CoverageProblem, selected, status: Status, *,
                   lower_bound: float | None = None, message: str = "",
                   info: dict | None = None) -> Placement:
    """Build a :class:`Placement` with objective and gap computed from ``selected``."""
    if selected is None:
        return Placement(None, None, status, lower_bound=lower_bound, gap=None,
                         message=message, info=dict(info or {}))
    sel = np.unique(np.asarray(selected, dtype=np.int64))
    sel.flags.writeable = False
    objective = float(problem.costs[sel].sum())
    info = dict(info or {})
    if lower_bound is not None:
        if status is Status.OPTIMAL and lower_bound > objective:
            # clipped to the objective (solver tolerances); what it was is kept, so that
            # :func:`lpopt.solvers.solve` can tell rounding from a bound that is no bound
            info["raw_lower_bound"] = float(lower_bound)
        lower_bound = float(min(lower_bound, objective)) if status is Status.OPTIMAL \
            else float(lower_bound)
    return Placement(sel, objective, status, lower_bound=lower_bound,
                     gap=relative_gap(objective, lower_bound), message=message,
                     info=info)


def covers_all(problem: CoverageProblem, mask: np.ndarray) -> bool:
    """True when the 0/1 column ``mask`` (shape (n_cols,)) covers every row its need."""
    cover = problem.matrix.astype(np.int64) @ np.asarray(mask, dtype=np.int64)
    return bool(np.all(cover >= problem.need))


def integral_costs(problem: CoverageProblem) -> bool:
    """True when every cost is an integer, so any objective value is an integer too."""
    return bool(np.all(problem.costs == np.round(problem.costs)))


def proven_by_bound(problem: CoverageProblem, objective: float, lower_bound: float) -> bool:
    """Does ``lower_bound`` prove ``objective`` optimal (allowing solver tolerances)?"""
    if integral_costs(problem):
        return objective <= math.ceil(lower_bound - 1e-6) + 1e-9
    return objective <= lower_bound + 1e-9 * max(1.0, abs(objective))


def seed_to_int(seed) -> int | None:
    """An int in [0, 2**31 - 1) for solvers that take a plain seed, or None for default."""
    if seed is None:
        return None
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, 2**31 - 1))
    return int(seed) % (2**31 - 1)
