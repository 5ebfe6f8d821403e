"""What the OR-Library benchmarks share: the best-known-value reader, OR-Tools' set-cover
solver as a side-by-side method, and the CSV formatting of a number.

Imported by ``bench_orlib.py`` (every lpopt method and OR-Tools) and ``bench_lagrangian.py``
(the ``lagrangian`` method against OR-Tools), which import nothing from each other.
"""

from __future__ import annotations

import csv
import logging
import re
import time
from pathlib import Path

import numpy as np

from lpopt.problem import CoverageProblem

__all__ = ["load_best_known", "set_of", "fmt", "ortools_module", "ortools_model",
           "run_ortools"]

logger = logging.getLogger(__name__)


def load_best_known(data: Path) -> dict[tuple[str, str], float]:
    """Best known values by (instance, "file" | "unit") from ``data/optima.csv`` ({} if none)."""
    path = data / "optima.csv"
    if not path.is_file():
        logger.warning("no optima.csv in %s: gaps to best known are left empty", data)
        return {}
    with open(path, newline="") as fh:
        return {(r["instance"], r["costs"]): float(r["best_known"]) for r in csv.DictReader(fh)}


def set_of(name: str) -> str:
    """The OR-Library set of an instance name: "4" for scp41, "cyc" for scpcyc06, "rail"."""
    if name.startswith("rail"):
        return "rail"
    m = re.match(r"scp(cyc|[a-z]|\d)", name)
    return m.group(1) if m else name


def fmt(v) -> str:
    """A CSV cell: "" for None, integral floats without a decimal point, else 6 digits."""
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{int(v)}" if v.is_integer() else f"{v:.6g}"
    return str(v)


# ------------------------------------------------------------------ OR-Tools

def ortools_module():
    """OR-Tools' ``set_cover`` Python module, or None when OR-Tools is not installed."""
    try:
        from ortools.set_cover.python import set_cover
    except ImportError:
        return None
    return set_cover


def ortools_model(sc, problem: CoverageProblem):
    """``problem`` as an OR-Tools ``SetCoverModel`` (needs of 1: OR-Tools covers once)."""
    model = sc.SetCoverModel()
    csc = problem.csc
    ind, ptr = csc.indices, csc.indptr
    for j in range(problem.n_cols):
        model.add_empty_subset(float(problem.costs[j]))
        for i in ind[ptr[j]:ptr[j + 1]].tolist():
            model.add_element_to_last_subset(i)
    return model


def _ortools_selected(inv) -> np.ndarray:
    return np.flatnonzero(np.asarray(inv.is_selected(), dtype=bool))


def run_ortools(sc, model, problem: CoverageProblem, time_limit: float) -> list[dict]:
    """OR-Tools greedy, then GLS for the rest of ``time_limit`` (one call, see
    ``bench_lagrangian.py``'s docstring): a result dict per method."""
    out = []
    t0 = time.perf_counter()
    inv = sc.SetCoverInvariant(model)
    sc.GreedySolutionGenerator(inv).next_solution()
    t_greedy = time.perf_counter() - t0
    sel = _ortools_selected(inv)
    out.append({"method": "ortools-greedy", "selected": sel, "runtime_s": t_greedy,
                "time_to_best_s": t_greedy, "note": ""})
    # calibration: GLS iterations per second on this instance, from a fresh greedy start
    cal_inv = sc.SetCoverInvariant(model)
    sc.GreedySolutionGenerator(cal_inv).next_solution()
    cal = sc.GuidedLocalSearch(cal_inv)
    cal.initialize()
    n_cal = 2000
    while True:
        cal.set_max_iterations(n_cal)
        tc = time.perf_counter()
        cal.next_solution()
        dt = time.perf_counter() - tc
        if dt >= 0.05 or n_cal >= 10**7:
            break
        n_cal *= 4
        cal = sc.GuidedLocalSearch(cal_inv)   # fresh object: repeated calls are unsafe
        cal.initialize()
    rate = n_cal / max(dt, 1e-6)
    left = max(0.0, time_limit - t_greedy)
    n_iter = max(1, int(rate * left))
    t1 = time.perf_counter()
    gls = sc.GuidedLocalSearch(inv)
    gls.initialize()
    gls.set_max_iterations(n_iter)
    gls.next_solution()
    t_gls = t_greedy + (time.perf_counter() - t1)
    sel = _ortools_selected(inv)
    out.append({"method": "ortools-gls", "selected": sel, "runtime_s": t_gls,
                "time_to_best_s": None, "note": f"{n_iter} GLS iterations"})
    return out
