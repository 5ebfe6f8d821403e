"""Sensitivity of Table III's n = 1 cells to the model's parameters, one at a time.

Around the calibrated model (``lpopt/data/calibration.toml`` and the defaults of
``lpopt scenarios --defaults``), each parameter is moved on its own and the corridor's
n = 1 cells are recomputed, both sensor configurations: the seed's greedy (``seed-greedy``)
and the exact optimum (``highs``). Parameters: the bound ``xi_m``, the RGB-D depth range
``rgbd.far_m`` (RGB-D cells only), the floor camera's half-angle and far range, the encoder
noise (both wheels) and the odometry model (``[noise] odometry = "proportional"`` with every
alpha scaled; also on the Table IV buildings, RGB-D, where the seed's model needs no
landmark). For the corridor with RGB-D the script also reports the band of paths that
produce clauses (the paths too far from both walls): its lateral width ``band_m``.

Writes ``results/sensitivity.csv`` (+ ``.meta.json``) and ``results/sensitivity.png``.

Usage::

    python experiments/sensitivity.py [--out results/sensitivity.csv] [--buildings willow clinic]
        [--odometry-scales 10 100] [--time-limit 60]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from lpopt._io import atomic_path
from lpopt.placement import coverage_for, place_on_coverage, prepare_cover
from lpopt.provenance import write_meta
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.tables import paper_counts

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ["scenario", "parameter", "value", "calibrated", "sensors", "n_candidates",
           "n_clauses", "n_paths_with_clauses", "band_m", "seed_greedy", "optimum",
           "optimum_status", "optimum_bound", "coverage_s"]


def _sweeps(base) -> list[tuple[str, str, str, list, bool]]:
    """(parameter label, section, key, values, rgbd only) around the model's values."""
    xi = base.placement.xi_m
    far = base.rgbd.far_m
    cam = base.camera
    enc = base.noise.encoder_sigma_right_rad
    return [
        ("xi_m", "placement", "xi_m", sorted({round(xi * f, 4) for f in
                                              (0.8, 0.9, 0.96, 1.0, 1.04, 1.1, 1.25)}),
         False),
        ("rgbd.far_m", "rgbd", "far_m", sorted({1.5, 2.0, 2.5, 2.7, 2.75, far, 4.35, 4.6,
                                                6.0}), True),
        ("camera.half_angle_deg", "camera", "half_angle_deg",
         sorted({20.0, 25.0, cam.half_angle_deg, 40.0}), False),
        ("camera.far_m", "camera", "far_m", sorted({1.3, 1.5, cam.far_m, 2.1}), False),
        ("encoder_sigma_rad", "noise", "encoder_sigma", sorted({enc * f for f in
                                                                (0.1, 1.0, 10.0, 100.0)}),
         False),
    ]


def _apply(scen, section, key, value):
    if key == "encoder_sigma":
        return scen.replace(noise={"encoder_sigma_right_rad": value,
                                   "encoder_sigma_left_rad": value})
    return scen.replace(**{section: {key: value}})


def _odometry(scen, scale: float):
    """Scale 0: the seed's model; otherwise 'proportional' with every default alpha x scale."""
    if scale == 0:
        return scen.replace(noise={"odometry": "seed"})
    d = type(scen.noise)()
    return scen.replace(noise={"odometry": "proportional",
                               **{f"odometry_alpha{i}": getattr(d, f"odometry_alpha{i}") * scale
                                  for i in range(1, 5)}})


def _cell(scen, env, *, label, value, calibrated, time_limit, log) -> dict:
    t0 = time.perf_counter()
    cov = coverage_for(scen, env=env, workers=2, show_progress=False)
    cov_s = time.perf_counter() - t0
    pr = prepare_cover(cov, 1)
    g = place_on_coverage(cov, method="seed-greedy", prepared=pr).placement
    ex = place_on_coverage(cov, method="highs", prepared=pr, time_limit=time_limit,
                           use_cache=True).placement
    trajs = np.unique(cov.clause_trajectory)
    band = None
    if scen.name == "corridor" and scen.rgbd.enabled:
        # the lateral offsets (y) of the straight paths that emit clauses
        ys = np.array([float(np.mean(env.trajectories[i].xy[:, 1])) for i in trajs])
        band = round(float(ys.max() - ys.min()), 3) if ys.size else 0.0
    row = dict(scenario=scen.name, parameter=label, value=value, calibrated=calibrated,
               sensors="rgbd" if scen.rgbd.enabled else "no_rgbd",
               n_candidates=cov.n_candidates, n_clauses=cov.n_clauses,
               n_paths_with_clauses=int(trajs.size), band_m=band,
               seed_greedy=None if g.selected is None else len(g.selected),
               optimum=None if ex.selected is None else len(ex.selected),
               optimum_status=ex.status.name,
               optimum_bound=None if ex.lower_bound is None else round(float(ex.lower_bound), 3),
               coverage_s=round(cov_s, 2))
    log(f"  {scen.name} {row['sensors']} {label} = {value}: greedy {row['seed_greedy']}, "
        f"optimum {row['optimum']} ({row['optimum_status']}), {cov.n_clauses} clauses, "
        f"{cov_s:.1f} s")
    return row


def plot(df: pd.DataFrame, path: Path, paper: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("xi_m", "xi [m]", False), ("rgbd.far_m", "RGB-D depth range far_m [m]", False),
              ("camera.half_angle_deg", "floor camera half-angle [deg]", False),
              ("camera.far_m", "floor camera range R [m]", False),
              ("encoder_sigma_rad", "encoder noise std [rad]", True),
              ("odometry_scale", "odometry alphas x scale (0 = seed's model)", False)]
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    colours = {"no_rgbd": "tab:green", "rgbd": "tab:red"}
    names = {"no_rgbd": "no RGB-D", "rgbd": "RGB-D"}
    for ax, (param, xlabel, logx) in zip(axes.ravel(), panels):
        sub = df[df.parameter == param]
        for (scen, sensors), g in sub.groupby(["scenario", "sensors"], sort=False):
            g = g.sort_values("value")
            x = np.arange(len(g)) if param == "odometry_scale" else g.value.to_numpy()
            c = colours[sensors] if scen == "corridor" else \
                {"willow": "tab:blue", "clinic": "tab:purple"}.get(scen, "tab:gray")
            lab = f"{scen}, {names[sensors]}"
            ax.plot(x, g.seed_greedy, "-o", color=c, ms=4, label=f"{lab}: seed greedy")
            ax.plot(x, g.optimum, "--s", color=c, ms=3, alpha=0.7, label=f"{lab}: optimum")
            if param == "odometry_scale":
                ax.set_xticks(x, [f"{v:g}" for v in g.value])
        cal = sub[sub.calibrated]
        if len(cal) and param != "odometry_scale":
            ax.axvline(float(cal.value.iloc[0]), color="k", lw=0.8, ls=":")
        for sensors, v in paper.items():
            if param != "rgbd.far_m" or sensors == "rgbd":
                ax.axhline(v, color=colours[sensors], lw=0.8, ls=":")
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("landmarks, n = 1")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6.5, loc="best")
    fig.suptitle("Table III n = 1 cells, one parameter at a time (dotted vertical: the model's "
                 "value; dotted horizontal: the paper's 12 and 4). Last panel: the "
                 "proportional odometry model, also on Willow and the clinic (RGB-D).",
                 fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "sensitivity.csv"))
    ap.add_argument("--buildings", nargs="*", default=["willow", "clinic"])
    ap.add_argument("--odometry-scales", nargs="+", type=float, default=[10.0, 100.0])
    ap.add_argument("--time-limit", type=float, default=60.0,
                    help="time limit of each exact solve [s]")
    ap.add_argument("--plot-only", action="store_true", help="redraw the PNG from the CSV")
    args = ap.parse_args(argv)
    out = Path(args.out)
    p = paper_counts()
    paper = {s: int(p[(p.table == "III") & (p.sensors == s) & (p.cover_n == 1)].landmarks.iloc[0])
             for s in ("no_rgbd", "rgbd")}
    if args.plot_only:
        plot(pd.read_csv(out), out.with_suffix(".png"), paper)
        return 0

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    base = load_scenario("corridor")
    env = build_environment(base)
    rows = []
    kw = dict(time_limit=args.time_limit, log=log)
    for label, section, key, values, rgbd_only in _sweeps(base):
        current = (base.noise.encoder_sigma_right_rad if key == "encoder_sigma"
                   else getattr(getattr(base, section), key))
        log(f"{label} (model value {current})")
        for rgbd in ((True,) if rgbd_only else (False, True)):
            for v in values:
                scen = _apply(with_sensors(base, rgbd), section, key, v)
                # the camera sets the candidate grid: rebuild the environment for it
                e = build_environment(scen) if section == "camera" else env
                rows.append(_cell(scen, e, label=label, value=v,
                                  calibrated=bool(np.isclose(v, current)), **kw))
    scales = [0.0] + [s for s in args.odometry_scales if s > 0]
    log(f"odometry scales {scales}")
    for rgbd in (False, True):
        for s in scales:
            rows.append(_cell(_odometry(with_sensors(base, rgbd), s), env,
                              label="odometry_scale", value=s, calibrated=s == 0, **kw))
    for name in args.buildings:
        b = load_scenario(name)
        e = build_environment(b)
        for s in scales:
            rows.append(_cell(_odometry(with_sensors(b, True), s), e, label="odometry_scale",
                              value=s, calibrated=s == 0, **kw))
    df = pd.DataFrame(rows, columns=COLUMNS)
    with atomic_path(out) as tmp:
        df.to_csv(tmp, index=False)
    write_meta(out, script="experiments/sensitivity.py", args=vars(args), seed=0,
               methods={"seed_greedy": "seed-greedy", "optimum": "highs"}, cover_n=1,
               scenarios={"corridor": base.to_dict(),
                          **{n: load_scenario(n).to_dict() for n in args.buildings}})
    plot(df, out.with_suffix(".png"), paper)
    print(df.to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
