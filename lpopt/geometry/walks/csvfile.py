"""Trajectories as CSV: sampled states, one row per sample.

Columns (rows of a trajectory consecutive, steps 0..K-1)::

    trajectory, step, x_m, y_m, theta_rad, v_mps, omega_radps[, weight]

``trajectory`` is the trajectory name; ``omega_radps`` of row k is the turn rate applied from
sample k to k+1 (the last row's value is unused).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import numpy as np

from ..._io import atomic_open
from ...errors import InputError
from ..csvrows import CsvRows, row_weight
from ..floorplan import FloorPlan
from ..paths import Trajectory, check_positive, first_bad_step, kinematic_residual, placed_on

__all__ = ["save_trajectories_csv", "load_trajectories_csv", "CSV_COLUMNS"]

CSV_COLUMNS = ("trajectory", "step", "x_m", "y_m", "theta_rad", "v_mps", "omega_radps")


def save_trajectories_csv(path: str | Path, trajs: Sequence[Trajectory]) -> None:
    """Write trajectories to CSV (columns in the module docstring; atomic write).

    Floats are written with ``repr`` so that a load gives back the same numbers.
    """
    with atomic_open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for t in trajs:
            for k in range(t.n_steps):
                w.writerow([t.name, k, repr(float(t.xy[k, 0])), repr(float(t.xy[k, 1])),
                            repr(float(t.theta[k])), repr(float(t.v[k])),
                            repr(float(t.omega[k]))])


def load_trajectories_csv(path: str | Path, *, ts_s: float, plan: FloorPlan | None = None,
                          tol_m: float = 0.01, tol_rad: float = 1e-3,
                          default_weight: float = 1.0) -> tuple[Trajectory, ...]:
    """Read trajectories from CSV and validate them.

    Parameters
    ----------
    path : str or Path
    ts_s : float
        Sampling period of the file [s].
    plan : FloorPlan, optional
        When given, every trajectory must stay in its free space (:func:`check_in_free_space`:
        samples and the segments between them, 1 mm tolerance); start and end rooms are set.
    tol_m, tol_rad : float
        Largest allowed one-step mismatch with the discrete unicycle (module docstring), in
        position [m] and heading [rad]: samples must be ``v ts`` apart along their heading.
    default_weight : float
        Weight of a trajectory without a value in the optional ``weight`` column (> 0).

    Returns
    -------
    tuple of Trajectory
        In the order of first appearance.

    Raises
    ------
    InputError
        Missing file or column, non-numeric or non-finite value, steps not 0..K-1 in order,
        kinematically inconsistent spacing, sample outside the free space; the message names
        the file, the trajectory and the step.
    """
    path = Path(path)
    ts_s = check_positive("ts_s", ts_s)
    where = f"trajectory CSV {str(path)!r}"
    groups, weights = _read_samples(path, where)
    out = []
    for name, rows in groups.items():
        a = np.asarray(rows, dtype=float)
        t = Trajectory(xy=a[:, 0:2], theta=a[:, 2], v=a[:, 3], omega=a[:, 4], ts_s=ts_s,
                       name=name, weight=weights.get(name, default_weight))
        pos_err, head_err = kinematic_residual(t)
        if pos_err > tol_m or head_err > tol_rad:
            k = first_bad_step(t, tol_m, tol_rad)
            raise InputError(f"{where}: trajectory {name!r} step {k} is inconsistent with the "
                             f"unicycle model at ts_s={ts_s} (mismatch {pos_err:.4g} m, "
                             f"{head_err:.4g} rad; allowed {tol_m} m, {tol_rad} rad): samples "
                             f"must be v*ts apart along their heading")
        out.append(t)
    return placed_on(plan, out, where)


def _read_samples(path: Path, where: str) -> tuple[dict, dict]:
    """The rows ``[x, y, theta, v, omega]`` of every trajectory of the file (in order of
    first appearance) and the weights the file gives."""
    rows = CsvRows(path, where, CSV_COLUMNS, ("weight",))
    groups: dict[str, list] = {}
    weights: dict[str, float] = {}
    for line_no, row in rows:
        name = row[rows.col["trajectory"]].strip()
        what = "step must be an integer and x_m..omega_radps numbers"
        try:
            step = int(row[rows.col["step"]])
        except ValueError:
            raise InputError(f"{where} line {line_no}: {what}, got {row}") from None
        vals = rows.numbers(row, line_no, CSV_COLUMNS[2:], what)
        rows.check_position(vals[0], vals[1], row, line_no)
        if rows.has("weight"):
            weights[name] = row_weight(row[rows.col["weight"]], weights.get(name), where,
                                       line_no, name)
        g = groups.setdefault(name, [])
        if step != len(g):
            raise InputError(f"{where} line {line_no}: trajectory {name!r} step must be "
                             f"{len(g)} (steps run 0..K-1 in order), got {step}")
        g.append(vals)
    if not groups:
        raise InputError(f"{where} has a header but no rows; expected one row per sample "
                         f"({','.join(CSV_COLUMNS)})")
    return groups, weights
