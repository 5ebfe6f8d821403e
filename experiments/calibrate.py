"""Calibrate the model's two free numbers (docs/model.md, "Calibration") on Table III's n = 1 cells.

1. Without RGB-D: the uncertainty bound ``xi_m`` (the seed's Table II value is lost) such
   that the seed's greedy (``seed-greedy``: on the raw clause matrix, lowest-index ties)
   places the paper's 12 landmarks in the corridor.
2. With RGB-D, keeping that ``xi_m``: the depth range ``rgbd.far_m`` up to which walls are
   measured, such that greedy places the paper's 4 landmarks.

Greedy counts are not monotone in either parameter, so each is a grid scan followed by a
finer scan; the value reported is the middle of the widest run of grid values that give the
paper's count (values near the edge of a run would make the count fragile). Every other cell
of Tables III and IV is then a prediction. ``--write`` stores the values, with how they were
found, in ``lpopt/data/calibration.toml``: the one place :mod:`lpopt.config` takes the
defaults of ``[placement] xi_m`` and ``[rgbd] far_m`` from, for every scenario.

Usage::

    python experiments/calibrate.py [--write] [--xi XI] [--refine 5]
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


def greedy_count(scenario, env) -> int:
    cov = build_coverage(scenario, env=env, workers=2, show_progress=False)
    sel = place_on_coverage(cov, cover_n=1, method="seed-greedy").placement.selected
    return len(sel)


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

    def runs(xs, value=target):
        out, cur = [], []
        for x in xs:
            if c(x) == value:
                cur.append(x)
            elif cur:
                out.append(cur)
                cur = []
        if cur:
            out.append(cur)
        return out

    coarse = list(np.round(np.arange(lo, hi + step / 2, step), 6))
    found = runs(coarse, target)
    if found:
        best = max(found, key=len)
        a, b = best[0] - step, best[-1] + step
    else:
        # no grid value hits the target: refine between the neighbours that straddle it
        pairs = [(x, y) for x, y in zip(coarse, coarse[1:])
                 if (c(x) - target) * (c(y) - target) < 0]
        a, b = pairs[0] if pairs else (lo, hi)
    fine = list(np.round(np.arange(max(a, lo), min(b, hi) + step / refine / 2,
                                   step / refine), 6))
    found = runs(fine, target)
    if not found:
        # The count jumps over the target: take the count closest to it (the smaller on a
        # tie) and its widest run over every value evaluated, and say so.
        xs = sorted(seen)
        closest = min(set(seen.values()), key=lambda v: (abs(v - target), v))
        found = runs(xs, closest)
        jumps = [(x, y) for x, y in zip(xs, xs[1:])
                 if (seen[x] - target) * (seen[y] - target) < 0]
        where = ", ".join(f"{seen[x]} at {x:g} -> {seen[y]} at {y:g}" for x, y in jumps)
        log(f"  greedy never equals {target} (it jumps over it: {where}); using the closest "
            f"count, {closest}")
        best = max(found, key=lambda r: r[-1] - r[0])
        return 0.5 * (best[0] + best[-1]), best[0], best[-1], closest
    best = max(found, key=len)
    return 0.5 * (best[0] + best[-1]), best[0], best[-1], target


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
    args = ap.parse_args(argv)
    if args.refine < 1:
        ap.error(f"--refine: must be an integer >= 1, got {args.refine}")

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
    if args.xi is None:
        xi, a, b, got = calibrate(lambda x: greedy_count(no.replace(placement={"xi_m": x}), env),
                                  target["no_rgbd"], 0.30, 0.60, 0.02, log, args.refine)
        xi = round(xi, 4)
    else:
        xi = a = b = args.xi
        got = greedy_count(no.replace(placement={"xi_m": xi}), env)
    log(f"  greedy = {got} for xi_m in [{a:.4f}, {b:.4f}] -> xi_m = {xi}")

    log(f"step 2: rgbd.far_m for greedy = {target['rgbd']} with RGB-D, xi_m = {xi}")
    yes = with_sensors(base, True).replace(placement={"xi_m": xi})
    lo_far = float(yes.rgbd.near_m) + 0.5
    far, a2, b2, got2 = calibrate(lambda f: greedy_count(yes.replace(rgbd={"far_m": f}), env),
                                  target["rgbd"], lo_far, 6.0, 0.25, log, args.refine)
    far = round(far, 3)
    log(f"  greedy = {got2} for far_m in [{a2:.3f}, {b2:.3f}] -> far_m = {far}")

    print(f"xi_m = {xi}   (greedy {got}, paper {target['no_rgbd']}, on [{a:.4f}, {b:.4f}])")
    print(f"rgbd.far_m = {far}   (greedy {got2}, paper {target['rgbd']}, "
          f"on [{a2:.3f}, {b2:.3f}])")
    if args.write:
        xi_source = (f"calibrated on the seed's Table III n = 1 cell without RGB-D: the paper's "
                     f"greedy count ({target['no_rgbd']}) in the corridor on [{a:.4f}, {b:.4f}]"
                     f" m, the middle of the widest run of such values on the scan grid "
                     f"(experiments/calibrate.py, seed-greedy)")
        if got2 == target["rgbd"]:
            how = f"the paper's greedy count ({target['rgbd']})"
        else:
            how = (f"greedy never gives the paper's {target['rgbd']}, so the closest count, "
                   f"{got2},")
        far_source = (f"calibrated on the seed's Table III n = 1 cell with RGB-D, keeping xi_m: "
                      f"{how} on [{a2:.3f}, {b2:.3f}] m, the middle of the widest run "
                      f"(experiments/calibrate.py, seed-greedy)")
        write_calibration(CALIBRATION, xi, xi_source, far, far_source)
        log(f"wrote {CALIBRATION}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
