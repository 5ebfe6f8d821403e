"""Time the compiled visibility functions on the built-in scenarios (one core).

Usage: ``.venv/bin/python experiments/bench_visibility.py [--willow-trajectories N]``

Prints, per scenario, the number of poses, walls and candidates, and the wall-clock times of
:func:`lpopt.sensors.visible_candidates` and :func:`lpopt.sensors.visible_walls` on all the
poses at once (after one warm-up call that triggers numba compilation), plus the mean
number of candidates and walls seen per pose. Times are measured, never asserted.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lpopt.scenario import build_environment
from lpopt.sensors import visible_candidates, visible_walls


def bench(name: str, n_traj: int | None) -> None:
    t0 = time.perf_counter()
    env = build_environment(name)
    trajs = env.trajectories[:n_traj] if n_traj else env.trajectories
    poses = np.concatenate([t.poses for t in trajs])
    walls, cands = env.plan.walls, env.candidates
    sc = env.scenario
    t_env = time.perf_counter() - t0
    visible_candidates(poses[:10], cands, walls, sc.camera)  # compile / load cache
    visible_walls(poses[:10], walls, sc.rgbd)
    t0 = time.perf_counter()
    V = visible_candidates(poses, cands, walls, sc.camera)
    t_cand = time.perf_counter() - t0
    t0 = time.perf_counter()
    ptr, idx, _ = visible_walls(poses, walls, sc.rgbd)
    t_wall = time.perf_counter() - t0
    print(f"{name}: {len(trajs)} trajectories, {len(poses)} poses, {len(walls)} walls, "
          f"{len(cands)} candidates (environment {t_env:.1f} s)")
    print(f"  visible_candidates {t_cand:6.2f} s  ({V.nnz / len(poses):.2f} candidates/pose, "
          f"{1e6 * t_cand / len(poses):.2f} us/pose)")
    print(f"  visible_walls      {t_wall:6.2f} s  ({len(idx) / len(poses):.2f} walls/pose, "
          f"{1e6 * t_wall / len(poses):.2f} us/pose)")
    print(f"  together           {t_cand + t_wall:6.2f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--willow-trajectories", type=int, default=None,
                    help="use only the first N Willow trajectories (default: all)")
    args = ap.parse_args()
    bench("corridor", None)
    bench("willow", args.willow_trajectories)


if __name__ == "__main__":
    main()
