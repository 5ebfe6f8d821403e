"""Every level of the shipped open-rmf buildings: walls, floors, rooms and lane routes.

One panel per level (office L1, hotel L1-L3, clinic L1-L2): free space (white), rooms
(pastel), walls (black), the lane graph (orange) and one lane trajectory per waypoint pair
(blue, as many as there are routes, at most 120). Writes ``results/rmf_levels.png``.

Usage::

    python experiments/plot_rmf_levels.py [--out results/rmf_levels.png]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import lpopt
from lpopt._io import atomic_path
from lpopt.errors import InputError
from lpopt.geometry.rmf import load_rmf_building, rmf_levels
from lpopt.geometry.trajectories import lane_trajectories

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(lpopt.__file__).resolve().parent / "data" / "rmf"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "rmf_levels.png"))
    args = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from lpopt.plotting import draw_plan

    levels = [(b, lv) for b in ("office", "hotel", "clinic")
              for lv in rmf_levels(DATA / f"{b}.building.yaml")]
    fig, axes = plt.subplots(2, 3, figsize=(18, 11))
    for ax, (b, lv) in zip(axes.ravel(), levels):
        plan = load_rmf_building(DATA / f"{b}.building.yaml", lv)
        draw_plan(ax, plan, room_labels=False)
        lanes = plan.meta["lanes"]
        n_routes = 0
        if lanes is not None and lanes.n_lanes:
            ax.add_collection(LineCollection(lanes.xy[lanes.edges], colors="tab:orange",
                                             linewidths=1.6, alpha=0.8, zorder=4,
                                             label=f"lanes ({lanes.n_lanes})"))
            k = len(lanes.waypoints)
            try:
                trajs = lane_trajectories(plan, lanes, count=min(120, k * (k - 1)), seed=0,
                                          clearance_m=0.3, max_turn_rate_radps=math.radians(60))
            except InputError as exc:  # a level whose waypoints are not joined by lanes
                trajs = ()
                ax.text(0.02, 0.02, str(exc)[:90], transform=ax.transAxes, fontsize=6)
            for i, t in enumerate(trajs):
                ax.plot(t.xy[:, 0], t.xy[:, 1], "-", color="tab:blue", lw=0.5, alpha=0.5,
                        zorder=5, label=f"lane routes ({len(trajs)})" if i == 0 else None)
            n_routes = len(trajs)
        ax.set_title(f"{b} {lv}: {plan.free_area_m2:.0f} m² free, {plan.n_rooms} rooms, "
                     f"{len(plan.walls)} walls, {plan.meta['n_floors']} floors, "
                     f"{n_routes} routes", fontsize=9)
        ax.legend(loc="upper right", fontsize=6, framealpha=0.9)
    fig.tight_layout()
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
