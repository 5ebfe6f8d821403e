"""The figures and exports of issue 15 on the Willow office, written into ``results/``.

Runs the CLI as a user would: an exact n = 1 placement without RGB-D (``place``), the
markers with IDs and rooms, ``verify --plot`` on the placement with every third marker left
out (so that some paths exceed xi), f(P) along the first trajectory that does, the clause
heatmap, and the install sheet. The placement is kept as ``willow_n1.csv`` (with its
``.meta.json``) beside the figures; the CLI runs from the repository's root and is given
paths relative to it where they lie inside, so the sidecars name no temporary or
machine-specific folder. Usage::

    python experiments/plot_examples.py [--out results] [--trajectory 7]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _arg(a) -> str:
    """A path inside the repository relative to its root (the CLI runs there), else as is."""
    if not isinstance(a, Path):
        return str(a)
    a = a.resolve()
    return str(a.relative_to(ROOT)) if a.is_relative_to(ROOT) else str(a)


def lpopt(*args, ok=(0,)) -> str:
    args = [_arg(a) for a in args]
    r = subprocess.run([sys.executable, "-m", "lpopt", *args], capture_output=True,
                       text=True, cwd=ROOT)
    if r.returncode not in ok:
        raise SystemExit(f"lpopt {' '.join(map(str, args))}: exit {r.returncode}\n{r.stderr}")
    print(r.stdout.strip().splitlines()[0][:200] if r.stdout.strip() else "", flush=True)
    return r.stdout


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "results"))
    ap.add_argument("--trajectory", type=int, default=None,
                    help="Trajectory of the trace (default: the first that exceeds xi).")
    args = ap.parse_args(argv)
    out = Path(args.out)
    with tempfile.TemporaryDirectory() as tmp:
        p = out / "willow_n1.csv"
        lpopt("place", "willow", "--no-rgbd", "--method", "highs", "--force", "--out", p)
        thin = Path(tmp) / "willow_thin.csv"
        pd.read_csv(p).drop(index=range(0, len(pd.read_csv(p)), 3)).to_csv(thin, index=False)
        lpopt("plot", "willow", "--placement", p, "--ids", "--rooms", "--dpi", 110,
              "--out", out / "plot_markers.png")
        v = json.loads(lpopt("verify", "willow", thin, "--no-rgbd", "--force", "--json",
                             "--plot", out / "verify_violations.png", ok=(3,)))
        k = v["violating"][0]["trajectory"] if args.trajectory is None else args.trajectory
        lpopt("plot", "willow", "--trace", thin, "--no-rgbd", "--trajectory", k, "--dpi", 90,
              "--out", out / "plot_trace.png")
        lpopt("plot", "willow", "--no-rgbd", "--heatmap", "--dpi", 110,
              "--out", out / "plot_heatmap.png")
        lpopt("export", "willow", p, "--format", "sheet", "--aruco-dict", "DICT_4X4_50",
              "--out", out / "install_sheet.pdf")


if __name__ == "__main__":
    main()
