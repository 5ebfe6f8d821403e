"""Calibrate the model's two free numbers (docs/model.md, "Calibration") on Table III's n = 1 cells.

1. Without RGB-D: the uncertainty bound ``xi_m`` (the seed's Table II value is lost) such
   that the seed's greedy (``seed-greedy``: on the raw clause matrix, lowest-index ties)
   places the paper's 12 landmarks in the corridor.
2. With RGB-D, keeping that ``xi_m``: the depth range ``rgbd.far_m`` up to which walls are
   measured, such that greedy places the paper's 4 landmarks.

The n = 1 cell fixes each parameter only to a run of values (greedy counts are steps of
the parameter), so each step is in two parts:

a. **The run.** Greedy counts are not monotone in the parameter, so a grid scan followed by
   a finer scan finds the widest run of values on which greedy gives the paper's n = 1
   count (or, when greedy jumps over it for every value, the closest count, and the record
   says so).
b. **The value inside the run.** The n = 1 cell cannot choose inside its run, but the
   choice moves the model's other predictions: without RGB-D, the seed's greedy at
   n = 4..7 varies by up to 9 landmarks across the run. So the run is scanned again, every
   ``--xi-row-step`` (``--far-row-step``), now counting the seed's greedy at every cover
   factor of Table III (n = 1..7, one clause matrix per value), and the value taken is the
   middle of the widest stretch on which that whole row stays the same: the value the
   predictions depend on least. The rule uses the paper's n = 1 count only, never its
   other cells, so every other cell of Tables III and IV stays a prediction.

``--write`` stores the values, with how they were found, in ``lpopt/data/calibration.toml``:
the one place :mod:`lpopt.config` takes the defaults of ``[placement] xi_m`` and
``[rgbd] far_m`` from, for every scenario.

Usage::

    python experiments/calibrate.py [--write] [--xi XI] [--refine 5]
                                    [--xi-row-step 0.001] [--far-row-step 0.05]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from lpopt.coverage import build_coverage
from lpopt.placement import place_on_coverage
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.tables import paper_counts

ROOT = Path(__file__).resolve().parents[1]
CALIBRATION = ROOT / "lpopt" / "data" / "calibration.toml"


TABLE_COVER = tuple(range(1, 8))  # Table III's cover factors


def grid(lo: float, hi: float, step: float) -> list[float]:
    """The scan values from ``lo`` to ``hi`` (inclusive) every ``step``, rounded to 1e-6."""
    return [float(x) for x in np.round(np.arange(lo, hi + step / 2, step), 6)]


def runs(xs, value_at, keep) -> list[list[float]]:
    """The maximal runs of consecutive ``xs`` that ``keep`` accepts and on which
    ``value_at`` stays the same."""
    out, cur = [], []
    for x in xs:
        if keep(x) and cur and value_at(x) == value_at(cur[-1]):
            cur.append(x)
            continue
        if cur:
            out.append(cur)
        cur = [x] if keep(x) else []
    if cur:
        out.append(cur)
    return out


def row_text(row) -> str:
    return ", ".join(str(v) for v in row)


class GreedyCounts:
    """The seed's greedy counts of one scenario family, one clause matrix per parameter value.

    ``scenario_at(x)`` is the scenario at parameter value ``x``. Clause matrices are kept (a
    corridor's is small), so the second part of a step, which scans the run again at every
    cover factor, rebuilds none that the first part built, and counts are computed once.
    """

    def __init__(self, scenario_at, env):
        self.scenario_at, self.env = scenario_at, env
        self._cov, self._count = {}, {}

    def count(self, x: float, n: int = 1) -> int:
        x = round(float(x), 6)
        if (x, n) not in self._count:
            if x not in self._cov:
                self._cov[x] = build_coverage(self.scenario_at(x), env=self.env, workers=2,
                                              show_progress=False)
            sel = place_on_coverage(self._cov[x], cover_n=n, method="seed-greedy")
            self._count[x, n] = len(sel.placement.selected)
        return self._count[x, n]

    def row(self, x: float, cover=TABLE_COVER) -> tuple[int, ...]:
        return tuple(self.count(x, n) for n in cover)


def widest_stable_stretch(row_at, lo: float, hi: float, step: float, count: int,
                          log) -> tuple[float, float, float, tuple[int, ...], float, float]:
    """The middle of the widest stretch of ``[lo, hi]`` on which ``row_at`` is constant.

    ``row_at(x)`` is the seed's greedy count at each cover factor (n = 1 first). The scan
    takes every ``step`` from ``lo`` to ``hi``; only values whose n = 1 count is ``count``
    (the calibrated cell's) qualify, and a stretch is a run of consecutive scan values with
    the same row. On a tie in width the lowest stretch is taken.

    Returns
    -------
    value, stretch_lo, stretch_hi : float
    row : tuple of int
        The row on that stretch.
    run_lo, run_hi : float
        The run of consecutive scan values with the n = 1 count ``count`` that holds the
        stretch: the calibrated cell's run at the resolution ``step``.
    """
    xs = grid(lo, hi, step)
    rows = {}
    for x in xs:
        t0 = time.perf_counter()
        rows[x] = tuple(row_at(x))
        log(f"  {x:.4f} -> greedy {list(rows[x])}  ({time.perf_counter() - t0:.1f} s)")
    stretches = runs(xs, rows.get, lambda x: rows[x][0] == count)
    if not stretches:
        raise ValueError(f"no value in [{lo}, {hi}] gives the count {count} at n = 1")
    best = max(stretches, key=len)  # max keeps the first of equal lengths
    i, j = xs.index(best[0]), xs.index(best[-1])
    while i > 0 and rows[xs[i - 1]][0] == count:
        i -= 1
    while j + 1 < len(xs) and rows[xs[j + 1]][0] == count:
        j += 1
    return 0.5 * (best[0] + best[-1]), best[0], best[-1], rows[best[0]], xs[i], xs[j]


def calibrate(count_at, target: int, lo: float, hi: float, step: float, log,
              refine: int = 5) -> tuple[float, float, float]:
    """The middle of the widest run of parameter values whose greedy count is ``target``.

    Greedy counts are not monotone in the parameter (a small change of the clauses can
    change a greedy pick), so a bisection can land on an isolated value. Instead: a scan on
    a grid of ``step``, then a scan ``refine`` times finer around the best run (or around the
    crossing of the target when the coarse grid misses it).

    Returns
    -------
    value, run_lo, run_hi : float
    count : int
        The greedy count on that run: ``target``, or the closest count when greedy jumps
        over the target for every value tried.
    """
    seen: dict[float, int] = {}

    def c(x):
        x = round(x, 6)
        if x not in seen:
            t0 = time.perf_counter()
            seen[x] = count_at(x)
            log(f"  {x:.4f} -> greedy {seen[x]}  ({time.perf_counter() - t0:.1f} s)")
        return seen[x]

    def runs_of(xs, value):
        return runs(xs, c, lambda x: c(x) == value)

    coarse = grid(lo, hi, step)
    found = runs_of(coarse, target)
    if found:
        best = max(found, key=len)
        a, b = best[0] - step, best[-1] + step
    else:
        # no grid value hits the target: refine between the neighbours that straddle it
        pairs = [(x, y) for x, y in zip(coarse, coarse[1:])
                 if (c(x) - target) * (c(y) - target) < 0]
        a, b = pairs[0] if pairs else (lo, hi)
    fine = grid(max(a, lo), min(b, hi), step / refine)
    found = runs_of(fine, target)
    if not found:
        # The count jumps over the target: take the count closest to it (the smaller on a
        # tie) and its widest run over every value evaluated, and say so.
        xs = sorted(seen)
        closest = min(set(seen.values()), key=lambda v: (abs(v - target), v))
        found = runs_of(xs, closest)
        jumps = [(x, y) for x, y in zip(xs, xs[1:])
                 if (seen[x] - target) * (seen[y] - target) < 0]
        where = ", ".join(f"{seen[x]} at {x:g} -> {seen[y]} at {y:g}" for x, y in jumps)
        log(f"  greedy never equals {target} (it jumps over it: {where}); using the closest "
            f"count, {closest}")
        best = max(found, key=lambda r: r[-1] - r[0])
        return 0.5 * (best[0] + best[-1]), best[0], best[-1], closest
    best = max(found, key=len)
    return 0.5 * (best[0] + best[-1]), best[0], best[-1], target


def calibrate_step(counts: GreedyCounts, name: str, target: int, grid: tuple, refine: int,
                   row_step: float, digits: int, log):
    """Both parts of one step: the run of the n = 1 count, then the stablest row inside it.

    ``grid`` is ``(lo, hi, step)`` of the first scan. Returns the value (rounded to
    ``digits``), the run (at ``row_step``), the count on it, the stretch and its row.
    """
    lo, hi, step = grid
    _, a, b, got = calibrate(counts.count, target, lo, hi, step, log, refine)
    log(f"  greedy = {got} for {name} in [{a:.{digits}f}, {b:.{digits}f}]; the stablest "
        f"Table III row on that run, every {row_step}:")
    fine = step / refine
    value, p, q, row, a, b = widest_stable_stretch(
        counts.row, max(lo, a - fine), min(hi, b + fine), row_step, got, log)
    value = round(value, digits)
    log(f"  greedy = {got} on [{a:.{digits}f}, {b:.{digits}f}] every {row_step}; row "
        f"{row_text(row)} on [{p:.{digits}f}, {q:.{digits}f}] -> {name} = {value}")
    return value, a, b, got, p, q, row


def write_calibration(path: Path, xi: float, xi_source: str, far: float,
                      far_source: str) -> None:
    """Write the calibration file atomically (the defaults of every scenario read it)."""
    def q(text: str) -> str:
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'

    body = "\n".join([
        "# The two calibrated numbers of lpopt's model (docs/model.md, \"Calibration\").",
        "# Written by `python experiments/calibrate.py --write`; lpopt/config.py reads them as the",
        "# defaults of [placement] xi_m and [rgbd] far_m, so every scenario, built-in or a user's,",
        "# runs the calibrated model unless it sets its own value.",
        "", "[placement]", f"xi_m = {xi:.4g}", f"xi_m_source = {q(xi_source)}",
        "", "[rgbd]", f"far_m = {far:.4g}", f"far_m_source = {q(far_source)}", ""])
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(body)
    tmp.replace(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="store the values in the built-ins")
    ap.add_argument("--xi", type=float, default=None,
                    help="skip step 1 and use this xi_m (a value step 1 printed before)")
    ap.add_argument("--refine", type=int, default=5,
                    help="the fine scan is this many times finer than the grid (default 5: "
                         "xi_m in steps of 0.004 m, far_m of 0.05 m)")
    ap.add_argument("--xi-row-step", type=float, default=0.001,
                    help="step of the scan of the xi_m run for the stablest Table III row "
                         "(default 0.001 m)")
    ap.add_argument("--far-row-step", type=float, default=0.05,
                    help="step of the scan of the far_m run for the stablest Table III row "
                         "(default 0.05 m)")
    args = ap.parse_args(argv)
    if args.refine < 1:
        ap.error(f"--refine: must be an integer >= 1, got {args.refine}")
    for name in ("xi_row_step", "far_row_step"):
        if not getattr(args, name) > 0:
            ap.error(f"--{name.replace('_', '-')}: must be > 0, got {getattr(args, name)}")

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    paper = paper_counts()
    target = {s: int(paper[(paper.table == "III") & (paper.sensors == s)
                           & (paper.cover_n == 1)].landmarks.iloc[0])
              for s in ("no_rgbd", "rgbd")}
    base = load_scenario("corridor")
    env = build_environment(base)

    log(f"step 1: xi_m for greedy = {target['no_rgbd']} without RGB-D")
    no = with_sensors(base, False)
    xi_counts = GreedyCounts(lambda x: no.replace(placement={"xi_m": x}), env)
    if args.xi is None:
        xi, a, b, got, p, q, xi_row = calibrate_step(
            xi_counts, "xi_m", target["no_rgbd"], (0.30, 0.60, 0.02), args.refine,
            args.xi_row_step, 4, log)
    else:
        xi = a = b = p = q = args.xi
        got = xi_counts.count(xi)
        xi_row = None
        log(f"  greedy = {got} at xi_m = {xi} (given)")

    log(f"step 2: rgbd.far_m for greedy = {target['rgbd']} with RGB-D, xi_m = {xi}")
    yes = with_sensors(base, True).replace(placement={"xi_m": xi})
    far_counts = GreedyCounts(lambda f: yes.replace(rgbd={"far_m": f}), env)
    far, a2, b2, got2, p2, q2, far_row = calibrate_step(
        far_counts, "far_m", target["rgbd"], (float(yes.rgbd.near_m) + 0.5, 6.0, 0.25),
        args.refine, args.far_row_step, 3, log)

    print(f"xi_m = {xi}   (greedy {got}, paper {target['no_rgbd']}, on [{a:.4f}, {b:.4f}]; "
          f"row n = 1..7 {row_text(xi_row) if xi_row else 'not scanned'} on "
          f"[{p:.4f}, {q:.4f}])")
    print(f"rgbd.far_m = {far}   (greedy {got2}, paper {target['rgbd']}, "
          f"on [{a2:.3f}, {b2:.3f}]; row n = 1..7 {row_text(far_row)} on "
          f"[{p2:.3f}, {q2:.3f}])")
    if args.write:
        if xi_row is None:
            xi_source = (f"given to experiments/calibrate.py --xi; the seed's greedy gives "
                         f"{got} on the Table III n = 1 cell without RGB-D")
        else:
            xi_source = (
                f"calibrated on the seed's Table III n = 1 cell without RGB-D: the paper's "
                f"greedy count ({target['no_rgbd']}) in the corridor on [{a:.4f}, {b:.4f}] m "
                f"(scanned every {args.xi_row_step:g} m); taken inside that run: the middle of "
                f"the widest stretch on which the seed's greedy gives one Table III row "
                f"(n = 1..7: {row_text(xi_row)}), [{p:.4f}, {q:.4f}] m "
                f"(experiments/calibrate.py, seed-greedy)")
        if got2 == target["rgbd"]:
            how = f"the paper's greedy count ({target['rgbd']})"
        else:
            how = (f"greedy never gives the paper's {target['rgbd']}, so the closest count, "
                   f"{got2},")
        far_source = (f"calibrated on the seed's Table III n = 1 cell with RGB-D, keeping xi_m: "
                      f"{how} on [{a2:.3f}, {b2:.3f}] m (scanned every {args.far_row_step:g} m); "
                      f"taken inside that run: the middle of the widest stretch on which the "
                      f"seed's greedy gives one Table III row (n = 1..7: {row_text(far_row)}), "
                      f"[{p2:.3f}, {q2:.3f}] m (experiments/calibrate.py, seed-greedy)")
        write_calibration(CALIBRATION, xi, xi_source, far, far_source)
        log(f"wrote {CALIBRATION}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
