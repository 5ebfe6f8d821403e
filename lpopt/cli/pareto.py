"""``lpopt place --pareto``: the budget curve as CSV, sidecar and PNG, written together.

A module of its own because it draws with matplotlib: :mod:`lpopt.cli.place` loads it only
when ``--pareto`` is given, so a plain ``place`` does not pay for the plotting stack.
"""

from __future__ import annotations

import json
from pathlib import Path

from .._io import atomic_files, first_line_is
from ..budget import PARETO_COLUMNS, pareto_curve
from ..pareto_figure import plot_pareto
from ..plotting import is_figure_file
from ..provenance import meta_dict, meta_path

__all__ = ["is_pareto_csv", "figure_path", "write_pareto", "is_figure_file"]


def is_pareto_csv(path) -> bool:
    """Whether ``path`` is a Pareto CSV lpopt wrote (its header)."""
    return first_line_is(path, ",".join(PARETO_COLUMNS))


def figure_path(csv_path) -> Path:
    """The PNG drawn next to a Pareto CSV (same name, ``.png``)."""
    return Path(csv_path).with_suffix(".png")


def write_pareto(path, cov, k_max: int, *, cover_n: int, method: str, time_limit, seed, fixed,
                 meta: dict, title: str, min_cover: int | None,
                 show_progress: bool = True):
    """Solve K = 0..k_max, then write the CSV, its sidecar and the PNG (all or none).

    Returns the curve (pandas.DataFrame).
    """
    curve = pareto_curve(cov, k_max, cover_n=cover_n, method=method, time_limit=time_limit,
                         seed=seed, fixed=fixed, show_progress=show_progress)
    fig = plot_pareto(curve, title=title, min_cover=min_cover)
    path = Path(path)
    png = figure_path(path)
    record = json.dumps(meta_dict(**meta, figure=str(png)), indent=2, sort_keys=True,
                        default=str)
    with atomic_files(path, meta_path(path), png) as (tmp_csv, tmp_meta, tmp_png):
        curve.to_csv(tmp_csv, index=False, float_format="%.6g")
        tmp_meta.write_text(record)
        fig.savefig(tmp_png, dpi=150, format="png")
    return curve
