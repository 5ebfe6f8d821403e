"""Benchmark of clause generation: naive reference vs compiled kernel, and absolute times.

Measured side by side in one run on the same trajectories:

1. ``ratio`` rows: the naive per-start reference and the compiled batched generator on the
   same subset of trajectories (single process), clause sets compared for equality;
2. ``identity`` rows: the two generators compared on clause sets that are not empty. At
   the scenario's own bound an RGB-D configuration may emit no clause on the subset (walls
   keep every path below xi), which would make the comparison vacuous; the bound is then
   lowered step by step towards f(P_reset) until the subset emits clauses, and the run stops
   with an error if the two differ or if no configuration could be made to emit any;
3. how close to the machine (``ratio`` rows): the (start, step) pairs the batched kernel
   answers for per second on one core (every step of a start up to its stop or the end of
   the trajectory; with RGB-D the kernel propagates fewer, setting bounded starts aside,
   docs/model.md "Early end of a start", so the rate and the flop rate then count the work
   a plain loop would do), the floating-point operations it executes per pair
   (counted from the nonzero terms of each step's F - I and measurement rows, as the kernel
   applies them) and per dense 5x5 step (F P F^T + Q and the stacked update, no
   sparsity), against this machine's measured peak: a float64 matrix product (numpy dgemm,
   1,000 x 1,000, one thread: ``OPENBLAS_NUM_THREADS=1`` is set before numpy loads) in the
   same run, a roofline-style ratio;
4. ``full`` rows: the compiled generator on every trajectory of the scenario with
   ``--workers`` processes, wall time and peak resident memory (this process and its
   workers).

Writes ``results/bench_coverage.csv`` (atomically) and prints a table. Usage::

    python experiments/bench_coverage.py [--scenarios corridor willow] [--workers 2]
        [--ratio-trajectories 10 20] [--out results/bench_coverage.csv]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

# One BLAS thread: the peak below is per core, like the kernel's single-process rate.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402  (after the thread settings)
import pandas as pd  # noqa: E402

from lpopt import _kernels  # noqa: E402
from lpopt._io import atomic_path  # noqa: E402
from lpopt.coverage import (  # noqa: E402
    build_coverage,
    setup_from_environment,
    trajectory_clauses,
    trajectory_clauses_reference,
)
from lpopt.provenance import write_meta  # noqa: E402
from lpopt.scenario import build_environment, load_scenario, with_sensors  # noqa: E402
from lpopt.sensors.ekf import reset_covariances, trajectory_states  # noqa: E402
from lpopt.sensors.linearise import linearise  # noqa: E402
from lpopt.sensors.visibility import visible_candidates  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _peak_rss_mb() -> float:
    self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(self_kb, child_kb) / 1024.0


def _time_subset(fn, trajs, setup):
    t0 = time.perf_counter()
    out = [fn(trajectory_states(t), t.ts_s, setup) for t in trajs]
    return time.perf_counter() - t0, out


def dgemm_peak_gflops(n: int = 1000, repeats: int = 5) -> float:
    """Best float64 matrix-product rate of this machine [GFLOP/s] (2 n^3 flops a product)."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    a @ b  # BLAS warm-up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n ** 3 / best / 1e9


#: Dense flops of one covariance step with m scalar measurement rows: F P F^T (two 5x5
#: products, 2 x 250), + Q (25), and m scalar updates each P h (50), h^T P h + r (10 + 1),
#: 1 / den (1) and P - k (P h)^T on the 15 upper entries (45); then lambda_max of the
#: x-y block (8 and a square root).
def dense_step_flops(m_rows: float) -> float:
    return 500 + 25 + m_rows * 107 + 8


def _kernel_inputs(traj, setup):
    """The arguments of ``_kernels.violation_steps`` for one trajectory, built the way
    ``lpopt.coverage.trajectory_clauses`` builds them (docs/model.md, "Clause generation")."""
    states = trajectory_states(traj)
    lin = linearise(states, traj.ts_s, setup.robot, setup.noise,
                    walls=setup.walls if setup.use_walls else None,
                    rgbd=setup.rgbd if setup.use_walls else None)
    vis = visible_candidates(states[:, :3], setup.candidates, setup.walls, setup.camera)
    is_start = np.asarray(vis.getnnz(axis=1) if hasattr(vis, "getnnz")
                          else (np.asarray(vis) != 0).sum(axis=1)) > 0
    is_start[0] = True
    P0 = reset_covariances(states[:, 2], setup.robot, setup.noise, setup.camera,
                           base=setup.reset_base)
    xi = float(setup.placement.xi_m)
    return (np.ascontiguousarray(lin.F, dtype=np.float64),
            np.ascontiguousarray(lin.Q, dtype=np.float64),
            np.ascontiguousarray(lin.meas_ptr, dtype=np.int64),
            np.ascontiguousarray(lin.meas_h, dtype=np.float64).reshape(-1, 5),
            np.ascontiguousarray(lin.meas_var, dtype=np.float64),
            np.ascontiguousarray(P0), is_start, xi * xi)


def kernel_work(trajs, setup):
    """Time the batched kernel alone on ``trajs``; count its (start, step) pairs and flops.

    Returns (seconds, pairs, kernel flops, dense-equivalent flops, mean rows per step).
    """
    inputs = [_kernel_inputs(t, setup) for t in trajs]
    _kernels.violation_steps(*inputs[0])  # compiled before timing
    t0 = time.perf_counter()
    outs = [_kernels.violation_steps(*args) for args in inputs]
    seconds = time.perf_counter() - t0
    pairs = flops = dense = rows_total = 0.0
    eye = np.eye(5)
    for (F, _Q, mptr, mh, _mv, _P0, _s, _x), (starts, stops) in zip(inputs, outs):
        K = F.shape[0]
        active = np.zeros(K + 1)
        ends = np.where(stops >= 0, stops, K - 1)
        np.add.at(active, starts + 1, 1.0)  # a start q is propagated at steps q+1..end
        np.add.at(active, ends + 1, -1.0)
        active = np.cumsum(active)[:K]
        n_terms = np.count_nonzero(F - eye, axis=(1, 2))
        nnz_row = np.count_nonzero(mh, axis=1)
        row_step = np.repeat(np.arange(K), np.diff(mptr))
        upd = np.bincount(row_step, weights=12.0 * nnz_row + 47.0, minlength=K)
        m_rows = np.diff(mptr).astype(float)
        per_step = 20.0 * n_terms + 25.0 + upd + 9.0
        pairs += active.sum()
        flops += (active * per_step).sum()
        dense += (active * dense_step_flops(m_rows)).sum()
        rows_total += (active * m_rows).sum()
    return seconds, pairs, flops, dense, rows_total / max(pairs, 1.0)


def identity_check(env, scen, subset, n_steps: int = 12):
    """Compare the generators on non-empty clause sets: at the scenario's bound, else at
    bounds lowered geometrically towards 1.05 f(P_reset) until the subset emits clauses. In
    a corridor the walls keep an RGB-D walker below any bound >= f(P_reset); there the wall
    noise (``rgbd.sigma_rho_m``, ``sigma_angle_deg``) is then raised 4, 16, 64 times, so the
    comparison runs the wall updates on clause-emitting starts all the same.

    Returns (xi used, wall-noise factor, number of clauses, identical).
    """
    setup = setup_from_environment(env, scen)
    f_reset = float(np.sqrt(np.max(np.linalg.eigvalsh(setup.reset_base[:2, :2]))))
    xi0 = float(scen.placement.xi_m)
    lo = 1.05 * f_reset
    factors = (1, 4, 16, 64) if scen.rgbd.enabled else (1,)
    for factor in factors:
        noisy = scen if factor == 1 else scen.replace(rgbd={
            "sigma_rho_m": scen.rgbd.sigma_rho_m * factor,
            "sigma_angle_deg": scen.rgbd.sigma_angle_deg * factor})
        for i in range(n_steps + 1):
            xi = xi0 if i == 0 else xi0 * (lo / xi0) ** (i / n_steps)
            sc = noisy if i == 0 else noisy.replace(placement={"xi_m": xi})
            st = setup_from_environment(env, sc)
            fast = [trajectory_clauses(trajectory_states(t), t.ts_s, st) for t in subset]
            n = sum(r.n_clauses for r in fast)
            if n == 0:
                continue
            ref = [trajectory_clauses_reference(trajectory_states(t), t.ts_s, st)
                   for t in subset]
            same = all(set(a.as_sets()) == set(b.as_sets()) for a, b in zip(fast, ref))
            return xi, factor, n, same
    return xi0, factors[-1], 0, None

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["corridor", "willow"])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--ratio-trajectories", type=int, nargs="+", default=[10, 20],
                    help="trajectories timed with both generators (evenly spread), one number "
                         "per scenario (the last one repeats)")
    ap.add_argument("--out", default=str(ROOT / "results" / "bench_coverage.csv"))
    args = ap.parse_args(argv)

    rows, scenarios = [], {}
    peak = dgemm_peak_gflops()
    print(f"measured peak: numpy dgemm {peak:.1f} GFLOP/s on one core "
          f"(OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')})",
          file=sys.stderr, flush=True)
    for s_i, name in enumerate(args.scenarios):
        n_ratio = args.ratio_trajectories[min(s_i, len(args.ratio_trajectories) - 1)]
        base = load_scenario(name)
        scenarios[name] = base.to_dict()
        t0 = time.perf_counter()
        env = build_environment(base)
        env_s = time.perf_counter() - t0
        for rgbd in (False, True):
            scen = with_sensors(base, rgbd)
            setup = setup_from_environment(env, scen)
            trajs = list(env.trajectories)
            step = max(1, len(trajs) // n_ratio)
            subset = trajs[::step][:n_ratio]
            # Warm the compiled kernels so the ratio measures steady-state speed.
            trajectory_clauses(trajectory_states(subset[0]), subset[0].ts_s, setup)
            t_fast, fast = _time_subset(trajectory_clauses, subset, setup)
            t_ref, ref = _time_subset(trajectory_clauses_reference, subset, setup)
            same = all(set(a.as_sets()) == set(b.as_sets()) for a, b in zip(fast, ref))
            steps = sum(t.n_steps for t in subset)
            k_s, pairs, k_flops, d_flops, m_rows = kernel_work(subset, setup)
            rate = pairs / k_s
            gflops = k_flops / k_s / 1e9
            sensors = "rgbd" if rgbd else "no_rgbd"
            rows.append(dict(scenario=name, sensors=sensors, kind="ratio",
                             n_trajectories=len(subset), n_steps=steps,
                             naive_s=round(t_ref, 4), compiled_s=round(t_fast, 4),
                             ratio=round(t_ref / t_fast, 1), identical=same,
                             workers=1, wall_s=None, env_s=None, peak_rss_mb=None,
                             n_clauses_raw=sum(r.n_clauses for r in fast), n_clauses=None,
                             xi_m=float(scen.placement.xi_m),
                             kernel_s=round(k_s, 4), pairs=int(pairs),
                             pairs_per_s_core=round(rate),
                             rows_per_step=round(m_rows, 2),
                             flops_per_pair=round(k_flops / pairs, 1),
                             dense_flops_per_pair=round(d_flops / pairs, 1),
                             kernel_gflops=round(gflops, 3),
                             dense_equiv_gflops=round(d_flops / k_s / 1e9, 3),
                             peak_gflops=round(peak, 2),
                             fraction_of_peak=round(gflops / peak, 4)))
            print(f"{name:9s} {sensors:8s} kernel: {rate / 1e6:.2f} M (start, step) pairs/s "
                  f"on one core, {k_flops / pairs:.0f} flops a pair as executed "
                  f"({d_flops / pairs:.0f} dense, {m_rows:.1f} rows a step) -> "
                  f"{gflops:.2f} GFLOP/s = {100 * gflops / peak:.1f} % of dgemm "
                  f"{peak:.1f} GFLOP/s", file=sys.stderr, flush=True)
            xi_id, noise_id, n_id, same_id = identity_check(env, scen, subset)
            rows.append(dict(scenario=name, sensors=sensors, kind="identity",
                             n_trajectories=len(subset), n_steps=steps, naive_s=None,
                             compiled_s=None, ratio=None, identical=same_id,
                             workers=1, wall_s=None, env_s=None, peak_rss_mb=None,
                             n_clauses_raw=n_id, n_clauses=None, xi_m=round(xi_id, 6),
                             wall_noise_factor=noise_id))
            if not n_id:
                raise SystemExit(f"{name} {sensors}: no bound between xi and f(P_reset) and no "
                                 f"wall noise up to x64 makes the subset emit a clause; the "
                                 f"identity check would be vacuous")
            if not same_id:
                raise SystemExit(f"{name} {sensors}: compiled and naive clause sets differ "
                                 f"at xi = {xi_id:.4g} m")
            print(f"{name:9s} {sensors:8s} identity: {n_id} clauses at xi = {xi_id:.4g} m, "
                  f"wall noise x{noise_id}, compiled == naive", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            cov = build_coverage(scen, env=env, workers=args.workers, show_progress=True)
            wall = time.perf_counter() - t0
            rows.append(dict(scenario=name, sensors="rgbd" if rgbd else "no_rgbd", kind="full",
                             n_trajectories=cov.n_trajectories,
                             n_steps=sum(t.n_steps for t in trajs), naive_s=None,
                             compiled_s=None, ratio=None, identical=None,
                             workers=args.workers, wall_s=round(wall, 3),
                             env_s=round(env_s, 3), peak_rss_mb=round(_peak_rss_mb(), 1),
                             n_clauses_raw=cov.n_clauses_raw, n_clauses=cov.n_clauses))
            print(f"{name:9s} {'rgbd' if rgbd else 'no_rgbd':8s} ratio {t_ref / t_fast:7.1f}x "
                  f"({t_ref:.2f} s naive vs {t_fast:.3f} s compiled on {len(subset)} traj, "
                  f"identical={same}); full: {wall:.2f} s with {args.workers} workers, "
                  f"{cov.n_clauses_raw} clauses -> {cov.n_clauses}, "
                  f"peak RSS {_peak_rss_mb():.0f} MB", file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    with atomic_path(args.out) as tmp:
        df.to_csv(tmp, index=False)
    write_meta(args.out, script="experiments/bench_coverage.py", args=vars(args),
               scenarios=scenarios)
    print(df.to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
