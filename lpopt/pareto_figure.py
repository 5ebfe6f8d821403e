"""The Pareto figure of the budget mode: markers against trajectories within xi.

Drawing only (matplotlib's object API, :class:`matplotlib.figure.Figure`, as in
:mod:`lpopt.plotting`); the curve is computed by :func:`lpopt.budget.pareto_curve`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .plotting import literal_text

__all__ = ["plot_pareto"]


@literal_text
def plot_pareto(curve, *, title: str, min_cover: int | None = None) -> Figure:
    """Fraction of trajectories within xi and of clause weight against the number of markers.

    Parameters
    ----------
    curve : pandas.DataFrame
        :func:`lpopt.budget.pareto_curve` output (columns ``n_markers``,
        ``fraction_within_xi``, ``weight_fraction``, ``upper_bound_fraction``, ``status``).
    title : str
    min_cover : int, optional
        The fewest markers that keep every trajectory within xi (drawn as a vertical line).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(7.0, 4.2))
    ax = fig.subplots()
    x = np.asarray(curve["budget"], dtype=float) + np.asarray(
        curve["n_markers"] - curve["n_added"], dtype=float)  # installed markers count too
    ax.step(x, curve["fraction_within_xi"], where="post", color="tab:blue", lw=1.8,
            label="trajectories within xi")
    ax.plot(x, curve["fraction_within_xi"], "o", color="tab:blue", ms=3.5)
    ax.plot(x, curve["weight_fraction"], "s-", color="tab:orange", ms=3, lw=1.0,
            label="clause weight satisfied")
    ax.fill_between(x, curve["weight_fraction"], curve["upper_bound_fraction"],
                    color="tab:orange", alpha=0.2, step=None, label="up to the proven bound")
    limited = np.asarray(curve["status"] != "OPTIMAL")
    if limited.any():
        ax.plot(x[limited], np.asarray(curve["weight_fraction"])[limited], "x", color="k",
                ms=6, label="not proven optimal")
    if min_cover is not None:
        ax.axvline(min_cover, color="0.4", ls="--", lw=0.9,
                   label=f"minimum cover: {min_cover} markers")
    ax.set_xlabel("markers placed (budget K plus installed markers)")
    ax.set_ylabel("fraction")
    ax.set_ylim(-0.02, 1.04)
    ax.set_xlim(left=min(0.0, float(x.min(initial=0.0))) - 0.3)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(True, lw=0.4, alpha=0.6)
    ax.legend(fontsize=8, loc="upper left")  # the curves rise from lower left to upper right
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig
