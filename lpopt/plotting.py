"""Figures of environments and placements (matplotlib, axes in metres).

Figures are made with matplotlib's object API (:class:`matplotlib.figure.Figure`), never
through pyplot, so drawing selects no GUI backend and leaves a notebook's own backend alone.
Every figure writer goes through :func:`save_figure` (atomic: a failed write leaves no
partial file). This module only draws: the data of a figure are computed by its caller.
"""

from __future__ import annotations

import functools
import os
import re
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.collections import LineCollection
from matplotlib.colors import PowerNorm
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch
from matplotlib.path import Path as MplPath
from scipy.spatial import cKDTree

from ._io import atomic_path
from .errors import InputError

#: The figure formats lpopt writes (the output path's suffix chooses).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")
_MAGIC = {".png": b"\x89PNG", ".pdf": b"%PDF", ".jpg": b"\xff\xd8", ".jpeg": b"\xff\xd8"}


def literal_text(fn):
    """Draw ``fn``'s figure with every text literal: no mathtext.

    Room names, scenario names and file names come from the user; matplotlib reads a text
    with two ``$`` as mathtext and a room named ``$\\frac{a$`` raised a parse error while the
    figure was saved. Every text created inside ``fn`` (titles, labels, legends, tables)
    gets ``parse_math = False`` (``text.parse_math``), so it prints exactly as written,
    dollars and backslashes included. lpopt draws no mathtext of its own.
    """
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context({"text.parse_math": False}):
            return fn(*args, **kwargs)
    return wrapper


def is_figure_file(path) -> bool:
    """Whether an existing file is an image of the format its suffix names (safe to redraw)."""
    path = Path(path)
    try:
        head = path.open("rb").read(512)
    except OSError:
        return False
    suffix = path.suffix.lower()
    if suffix == ".svg":
        return b"<svg" in head or b"<?xml" in head
    return head.startswith(_MAGIC.get(suffix, b"\0\0\0\0"))


__all__ = ["FIGURE_SUFFIXES", "is_figure_file", "literal_text", "plot_environment", "save_figure", "draw_plan",
           "plot_placements", "plot_zeta_boxplot", "plot_markers", "plot_trace", "plot_heatmap",
           "plot_violations", "install_sheet", "write_pages", "label_rooms", "candidate_marker_size"]


def _polys(geom):
    return list(getattr(geom, "geoms", [geom]))


def _fill(ax, geom, **kwargs) -> None:
    """Fill a (Multi)Polygon with its holes as one patch."""
    verts, codes = [], []
    for poly in _polys(geom):
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords)
            if len(xy) < 3:
                continue
            verts.extend(xy)
            codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY])
    if verts:
        ax.add_patch(PathPatch(MplPath(verts, codes), **kwargs))


@literal_text
def draw_plan(ax, plan, *, rooms: bool = True, room_labels: bool = True) -> None:
    """Draw free space (white), obstacles (grey), rooms (pastel fills, labels), keep-outs, walls."""
    x0, y0, x1, y1 = plan.bounds
    ax.set_facecolor("0.8")
    _fill(ax, plan.free, facecolor="white", edgecolor="none", zorder=0)
    if rooms and plan.rooms:
        cmap = matplotlib.colormaps["tab20"]
        for i, room in enumerate(plan.rooms):
            _fill(ax, room.polygon, facecolor=cmap(i % 20), alpha=0.35, edgecolor="none",
                  zorder=1, label=f"rooms ({len(plan.rooms)})" if i == 0 else None)
    for i, k in enumerate(plan.keepouts):
        _fill(ax, k, facecolor="none", edgecolor="tab:purple", hatch="///", lw=0.8, zorder=2,
              label="keep-out" if i == 0 else None)
    if len(plan.walls):
        ax.add_collection(LineCollection(plan.walls, colors="k", linewidths=0.8, zorder=3,
                                         label=f"walls ({len(plan.walls)})"))
    pad = 0.02 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if rooms and room_labels and plan.rooms:
        label_rooms(ax, plan)


def points_per_metre(ax) -> float:
    """Printed points per metre of the (equal-aspect) axes at their current size and limits."""
    ax.apply_aspect()
    fig_w, fig_h = ax.figure.get_size_inches()
    pos = ax.get_position()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return float(min(pos.width * fig_w * 72.0 / max(abs(x1 - x0), 1e-9),
                     pos.height * fig_h * 72.0 / max(abs(y1 - y0), 1e-9)))


def _abbreviate(name: str, n: int) -> str:
    """``name`` cut to ``n`` characters with a trailing dot (or itself when short enough)."""
    return name if len(name) <= n else name[:max(n - 1, 1)].rstrip(" -_") + "."


def _short_names(name: str) -> list[str]:
    """Ever shorter forms of a room name, the full name first.

    A name ending in a number keeps the number, which tells rooms apart (``office-123``:
    ``o123``, then ``123``); other names are cut (``Confer.``), down to three characters.
    """
    out = [name]
    m = re.fullmatch(r"(.*?[A-Za-z])[-_ ]*(\d+)", name)
    if m:
        prefix, num = m.groups()
        out += [prefix[0] + num, num]
    else:
        out += [_abbreviate(name, n) for n in range(len(name) - 1, 2, -1)]
    seen = set()
    return [t for t in out if not (t in seen or seen.add(t))]


@literal_text
def label_rooms(ax, plan, *, max_fontsize: float = 9.0, min_fontsize: float = 3.5) -> dict:
    """Room names sized to their rooms; long names abbreviated, colliding labels skipped.

    The font of a label is the largest (up to ``max_fontsize`` points) at which the name
    fits the room's bounding box on the printed figure; a name that fits only below
    ``min_fontsize`` is shortened (``"office-123"`` -> ``"o123"``, ``"Conference room"`` ->
    ``"Confe."``) until it fits, and left out if even the shortest form does not. Rooms are labelled largest first and a label that
    would overlap one already placed is left out, so labels stay readable on any plan size.

    Returns
    -------
    dict
        ``n_labelled``, ``n_abbreviated``, ``n_skipped``.
    """
    ppm = points_per_metre(ax)
    placed: list[tuple[float, float, float, float]] = []
    out = {"n_labelled": 0, "n_abbreviated": 0, "n_skipped": 0}
    char_w, line_h = 0.68, 1.3  # text extent per point of font size (sans-serif, padded)
    for room in sorted(plan.rooms, key=lambda r: -r.polygon.area):
        bx0, by0, bx1, by1 = room.polygon.bounds
        w_pt, h_pt = (bx1 - bx0) * ppm * 0.9, (by1 - by0) * ppm * 0.9
        # the first form that reaches a comfortable size, else the form that prints largest
        forms = [(min(max_fontsize, w_pt / (char_w * len(t)), h_pt / line_h), t)
                 for t in _short_names(room.name)]
        comfortable = min(max_fontsize, 6.0)
        size, text = next(((z, t) for z, t in forms if z >= comfortable),
                          max(forms, key=lambda f: f[0]))
        if size < min_fontsize:
            out["n_skipped"] += 1
            continue
        p = room.polygon.representative_point()
        hw = char_w * size * len(text) / ppm / 2
        hh = line_h * size / ppm / 2
        box = (p.x - hw, p.y - hh, p.x + hw, p.y + hh)
        if any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
               for b in placed):
            out["n_skipped"] += 1
            continue
        placed.append(box)
        ax.text(p.x, p.y, text, fontsize=size, ha="center", va="center", zorder=5,
                color="0.15", clip_on=True)
        out["n_labelled"] += 1
        out["n_abbreviated"] += text != room.name
    return out


def candidate_marker_size(ax, xy, *, fraction: float = 0.35, lo: float = 0.4,
                          hi: float = 4.0) -> float:
    """Marker size [points] for candidates: ``fraction`` of their spacing on the printed plan.

    The spacing is the median nearest-neighbour distance (of at most 2000 of them), so a
    plan with 20,000 candidates gets dots that still leave the plan visible between them.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) < 2:
        return hi
    sample = xy[np.linspace(0, len(xy) - 1, min(len(xy), 2000)).astype(int)]
    d, _ = cKDTree(xy).query(sample, k=2)
    spacing = float(np.median(d[:, 1]))
    return float(np.clip(fraction * spacing * points_per_metre(ax), lo, hi))


@literal_text
def plot_environment(env, *, n_trajectories: int | None = 50, title: str | None = None,
                     ax=None):
    """Map, walls, rooms, candidates and (up to ``n_trajectories``) trajectories.

    Rooms that room-to-room planning cannot reach (``env.unreachable_rooms``) are outlined in
    red and cross-hatched, and counted in the title and the legend.

    Parameters
    ----------
    env : lpopt.scenario.Environment
    n_trajectories : int or None
        How many trajectories to draw (evenly picked from all); None draws all, 0 none.
    title : str, optional
        Default: scenario name with the headline counts.
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    plan = env.plan
    if ax is None:
        x0, y0, x1, y1 = plan.bounds
        aspect = (y1 - y0) / max(x1 - x0, 1e-9)
        width = 12.0
        height = float(np.clip(width * aspect, 3.0, 14.0)) + 1.0
        fig = Figure(figsize=(width, height))
        ax = fig.subplots()
    else:
        fig = ax.figure
    draw_plan(ax, plan)
    unreachable = set(getattr(env, "unreachable_rooms", ()))
    for i, room in enumerate(r for r in plan.rooms if r.name in unreachable):
        _fill(ax, room.polygon, facecolor="none", edgecolor="tab:red", hatch="xxx", lw=1.0,
              zorder=2, label=f"unreachable rooms ({len(unreachable)})" if i == 0 else None)
    trajs = env.trajectories
    if n_trajectories is not None and len(trajs) > n_trajectories:
        pick = np.unique(np.linspace(0, len(trajs) - 1, n_trajectories).round().astype(int)) \
            if n_trajectories > 0 else np.zeros(0, dtype=int)
        trajs = [trajs[i] for i in pick]
    for i, t in enumerate(trajs):
        ax.plot(t.xy[:, 0], t.xy[:, 1], "-", color="tab:blue", lw=0.6, alpha=0.6, zorder=4,
                label=f"trajectories ({len(trajs)} of {len(env.trajectories)})" if i == 0 else None)
        ax.plot(t.xy[0, 0], t.xy[0, 1], ".", color="tab:green", ms=3, zorder=4)
    c = env.candidates
    if len(c):
        ms = candidate_marker_size(ax, c)
        ax.plot(c[:, 0], c[:, 1], "+", color="tab:red", ms=ms, mew=min(0.6, ms / 4), zorder=6,
                label=f"candidates ({len(c)})")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9)
    if title is None:
        title = (f"{env.scenario.name}: {plan.free_area_m2:.0f} m² free, {plan.n_rooms} rooms"
                 f"{f' ({len(unreachable)} unreachable)' if unreachable else ''}, "
                 f"{len(plan.walls)} walls, {len(env.candidates)} candidates, "
                 f"{len(env.trajectories)} trajectories")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


@literal_text
def plot_placements(env, placements, *, title: str, n_trajectories: int | None = 0,
                    candidates: bool = True):
    """Landmark placements on the map, one colour per placement (the seed's Figs. 3 and 5).

    Parameters
    ----------
    env : lpopt.scenario.Environment
    placements : sequence of (label, xy (L, 2), colour)
        Placed landmark positions [m].
    title : str
    n_trajectories : int or None
        Trajectories drawn faintly underneath (0: none, None: all).
    candidates : bool
        Show the candidate grid as small grey dots.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plan = env.plan
    x0, y0, x1, y1 = plan.bounds
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    width = 12.0
    fig = Figure(figsize=(width, float(np.clip(width * aspect, 2.2, 14.0)) + 1.2))
    ax = fig.subplots()
    draw_plan(ax, plan, rooms=False, room_labels=False)
    trajs = env.trajectories
    if n_trajectories is None or n_trajectories > 0:
        if n_trajectories is not None and len(trajs) > n_trajectories:
            pick = np.unique(np.linspace(0, len(trajs) - 1, n_trajectories).round().astype(int))
            trajs = [trajs[i] for i in pick]
        ax.add_collection(LineCollection([t.xy for t in trajs], colors="tab:blue",
                                         linewidths=0.4, alpha=0.25, zorder=2,
                                         label=f"trajectories ({len(trajs)})"))
    if candidates and len(env.candidates):
        c = env.candidates
        ax.plot(c[:, 0], c[:, 1], ".", color="0.6", ms=min(1.5, candidate_marker_size(ax, c)),
                zorder=4, label=f"candidates ({len(c)})")
    markers = ["o", "s", "^", "D"]
    for i, (label, xy, colour) in enumerate(placements):
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        ax.plot(xy[:, 0], xy[:, 1], markers[i % len(markers)], color=colour, ms=5,
                mec="k", mew=0.4, zorder=7 + i, alpha=0.9, label=f"{label}: {len(xy)}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


@literal_text
def plot_zeta_boxplot(panels, *, miss_prob: float, confidence: float, title: str):
    """Box plots over trajectories of zeta(m_i, n) per cover factor (the seed's Fig. 4).

    Parameters
    ----------
    panels : sequence of (label, {n: (T,) array of zeta values})
    miss_prob, confidence : float
        gamma_f (in the title) and nu_d (the dashed line at 1 - nu_d).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(5.5 * len(panels), 4.2))
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)
    for ax, (label, by_n) in zip(axes[0], panels):
        ns = sorted(by_n)
        ax.boxplot([np.asarray(by_n[n], dtype=float) for n in ns], positions=ns, widths=0.6,
                   showfliers=True, flierprops={"markersize": 3})
        ax.axhline(1.0 - confidence, color="tab:red", ls="--", lw=1,
                   label=f"1 - nu_d = {1.0 - confidence:.2f}")
        ax.set_xlabel("cover factor n")
        ax.set_title(label, fontsize=10)
        ax.set_xticks(ns)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel(f"zeta(m_i, n), miss probability {miss_prob:g}")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 150) -> Path:
    """Save ``fig`` atomically (format from the suffix, one of :data:`FIGURE_SUFFIXES`)."""
    path = Path(path)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise InputError(f"figure {path}: the file must end in {', '.join(FIGURE_SUFFIXES)}; "
                         f"got {path.suffix or 'no suffix'!r}")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    return path


def write_pages(figs, path: str | os.PathLike) -> None:
    """Write figures as the pages of one PDF at ``path`` (not atomic: for a temporary file)."""
    with PdfPages(path) as pdf:
        for fig in figs:
            pdf.savefig(fig)


def _count(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def _plan_figure(plan, *, width: float = 12.0, extra: float = 1.0, lo: float = 1.5,
                 hi: float = 14.0):
    x0, y0, x1, y1 = plan.bounds
    aspect = (y1 - y0) / max(x1 - x0, 1e-9)
    # the legend or colour bar on the right takes about a quarter of the width
    return Figure(figsize=(width, float(np.clip(0.75 * width * aspect, lo, hi)) + extra))


def _plan_axes(fig, *, right_in: float = 3.0):
    """One plan axes with fixed margins in inches: room for tick labels and axis labels on
    the left and bottom, the title on top, and ``right_in`` for the legend on the right.

    Fixed before anything is drawn, so that sizes derived from the printed scale
    (:func:`points_per_metre`) hold in the saved figure.
    """
    w, h = fig.get_size_inches()
    ax = fig.subplots()
    fig.subplots_adjust(left=0.75 / w, right=1.0 - right_in / w, bottom=0.55 / h,
                        top=1.0 - 0.35 / h)
    return ax


def _draw_markers(ax, table, *, ids: bool, near_wall_m: float, lo_pt: float = 2.5) -> None:
    """Placed markers (red discs), their IDs and, within ``near_wall_m`` of a wall, the offset."""
    if not len(table):
        return
    ppm = points_per_metre(ax)
    ms = float(np.clip(0.45 * ppm, lo_pt, 7.0))
    fs = float(np.clip(0.55 * ppm, 5.5, 8.0))
    x, y = table["x_m"].to_numpy(float), table["y_m"].to_numpy(float)
    ax.plot(x, y, "o", color="tab:red", ms=ms, mec="k", mew=0.4, zorder=8,
            label=f"markers ({len(table)})")
    near = table["wall_distance_m"].to_numpy(float) <= near_wall_m
    if near.any():
        segs = np.stack([np.column_stack([x[near], y[near]]),
                         table.loc[near, ["wall_x_m", "wall_y_m"]].to_numpy(float)], axis=1)
        ax.add_collection(LineCollection(segs, colors="tab:red", linewidths=0.6,
                                         linestyles=":", zorder=7,
                                         label=f"to the nearest wall (<= {near_wall_m:g} m)"))
    if not ids:
        return
    # Labels in printed points: each tries four corners around its marker, with the wall
    # distance and then without it, and takes the first box that overlaps no label placed
    # before and no marker; if none is free, the bare ID goes above right regardless.
    px, py = x * ppm, y * ppm
    r = ms / 2 + 1.0
    discs = [(a - ms / 2, b - ms / 2, a + ms / 2, b + ms / 2) for a, b in zip(px, py)]
    placed: list[tuple[float, float, float, float]] = []
    corners = ((1, 1, "left", "bottom"), (1, -1, "left", "top"), (-1, 1, "right", "bottom"),
               (-1, -1, "right", "top"))
    for i, (mid, d) in enumerate(zip(table["marker_id"], table["wall_distance_m"])):
        texts = [f"{int(mid)} ({d:.2f} m)", f"{int(mid)}"] if d <= near_wall_m \
            else [f"{int(mid)}"]
        choice = None
        for text in texts:
            w, h = 0.66 * fs * len(text) + 2, 1.3 * fs
            for sx, sy, ha, va in corners:
                x0 = px[i] + sx * r - (w if sx < 0 else 0)
                y0 = py[i] + sy * r - (h if sy < 0 else 0)
                box = (x0, y0, x0 + w, y0 + h)
                if not any(_overlap(box, b) for b in placed) and not any(
                        _overlap(box, b) for j, b in enumerate(discs) if j != i):
                    choice = (text, sx, sy, ha, va, box)
                    break
            if choice:
                break
        if choice is None:
            text = texts[-1]
            w, h = 0.66 * fs * len(text) + 2, 1.3 * fs
            choice = (text, 1, 1, "left", "bottom", (px[i] + r, py[i] + r, px[i] + r + w,
                                                      py[i] + r + h))
        text, sx, sy, ha, va, box = choice
        placed.append(box)
        ax.annotate(text, (x[i], y[i]), xytext=(sx * r, sy * r), textcoords="offset points",
                    ha=ha, va=va, fontsize=fs, zorder=9, color="k",
                    bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none",
                          "alpha": 0.7})


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@literal_text
def plot_markers(env, table, *, ids: bool = True, rooms: bool = False,
                 near_wall_m: float = 1.0, candidates: bool = True, title: str | None = None,
                 fig=None):
    """Placed markers over the plan, with IDs and, near a wall, the offset from it.

    Parameters
    ----------
    env : lpopt.scenario.Environment
    table : pandas.DataFrame
        :func:`lpopt.markers.marker_table` of the placement.
    ids : bool
        Write each marker's ID next to it (and its wall distance when within ``near_wall_m``).
    rooms : bool
        Fill and label the rooms (labels sized to fit, abbreviated or left out when they
        would collide).
    near_wall_m : float
        Markers at most this far from a wall get a dotted line to the wall's closest point.
    candidates : bool
        Show every candidate location as a small grey dot (scaled to the plan).
    fig : Figure, optional
        Draw into this (empty) figure instead of a new one.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plan = env.plan
    fig = _plan_figure(plan) if fig is None else fig
    ax = _plan_axes(fig)
    draw_plan(ax, plan, rooms=rooms, room_labels=rooms)
    c = env.candidates
    if candidates and len(c):
        ax.plot(c[:, 0], c[:, 1], ".", color="0.55", ms=candidate_marker_size(ax, c, hi=2.0),
                mew=0, zorder=4, label=f"candidates ({len(c)})")
    _draw_markers(ax, table, ids=ids, near_wall_m=near_wall_m)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9)
    if title is None:
        title = f"{env.scenario.name}: {len(table)} markers"
    ax.set_title(title, fontsize=9)
    return fig


@literal_text
def plot_trace(env, trace, landmarks_xy, *, title: str | None = None):
    """f(P) along one trajectory against xi, with the detections marked, above the path.

    Parameters
    ----------
    env : lpopt.scenario.Environment
    trace : lpopt.verify.Trace
    landmarks_xy : (L, 2) array_like
        The placed markers [m]; marker i is row i.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    plan = env.plan
    x0, y0, x1, y1 = plan.bounds
    plan_h = float(np.clip(10.0 * (y1 - y0) / max(x1 - x0, 1e-9), 2.0, 8.0))
    fig = Figure(figsize=(10.0, 3.6 + plan_h + 0.8), layout="constrained")
    ax, axm = fig.subplots(2, 1, height_ratios=[3.6, plan_h])
    t, f = trace.t_s, trace.uncertainty_m
    ax.plot(t, f, "-", color="tab:blue", lw=1.0, label="f(P)")
    xi_steps = getattr(trace, "xi_steps_m", None)
    if xi_steps is None:
        ax.axhline(trace.xi_m, color="tab:red", ls="--", lw=1.0, label=f"xi = {trace.xi_m:g} m")
        xi_top = trace.xi_m
    else:  # [[zones]]: the bound of every step
        ax.step(t, xi_steps, where="post", color="tab:red", ls="--", lw=1.0,
                label=f"xi per zone ({float(np.min(xi_steps)):g}-{float(np.max(xi_steps)):g} m)")
        xi_top = float(np.max(xi_steps))
    steps = np.unique(trace.detection_steps)
    if steps.size:
        ax.plot(t[steps], f[steps], "v", color="tab:green", ms=4, zorder=5,
                label=f"detections ({steps.size} steps, "
                      f"{_count(np.unique(trace.detection_landmarks).size, 'marker')})")
    fv = trace.first_violation
    if fv is not None:
        ax.plot(fv["t_s"], fv["uncertainty_m"], "X", color="tab:red", ms=9, mec="k", mew=0.5,
                zorder=6, label=f"first above xi: t = {fv['t_s']:.1f} s")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("f(P) [m]")
    ax.set_ylim(0, max(float(np.max(f)) if f.size else 0.0, xi_top) * 1.12)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best", framealpha=0.9)
    if title is None:
        title = (f"{env.scenario.name}: trajectory {trace.trajectory}, max f(P) = "
                 f"{float(np.max(f)):.3f} m" + (" (exceeds xi)" if fv is not None else ""))
    ax.set_title(title, fontsize=9)
    draw_plan(axm, plan, rooms=False, room_labels=False)
    lm = np.asarray(landmarks_xy, dtype=float).reshape(-1, 2)
    seen = np.unique(trace.detection_landmarks)
    if len(lm):
        axm.plot(lm[:, 0], lm[:, 1], "o", color="0.6", ms=3, mew=0, zorder=5,
                 label=f"markers ({len(lm)})")
    axm.plot(trace.xy[:, 0], trace.xy[:, 1], "-", color="tab:blue", lw=1.2, zorder=6,
             label=f"trajectory {trace.trajectory}")
    axm.plot(trace.xy[0, 0], trace.xy[0, 1], "o", color="tab:green", ms=5, zorder=7,
             label="start")
    if seen.size:
        axm.plot(lm[seen, 0], lm[seen, 1], "o", color="tab:green", ms=5, mec="k", mew=0.4,
                 zorder=8, label=f"markers seen ({seen.size})")
        for i in seen:
            axm.annotate(str(int(i)), lm[i], xytext=(3, 3), textcoords="offset points",
                         fontsize=6, zorder=9)
    if fv is not None:
        axm.plot(fv["x_m"], fv["y_m"], "X", color="tab:red", ms=9, mec="k", mew=0.5, zorder=9,
                 label="first above xi")
    axm.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9)
    return fig


@literal_text
def plot_heatmap(env, counts, *, title: str | None = None, label: str = "clauses covered"):
    """Each candidate coloured by how many clauses it covers (a column count of the matrix).

    Parameters
    ----------
    env : lpopt.scenario.Environment
    counts : (C,) array_like
        One value per candidate of ``env``.
    """
    plan = env.plan
    counts = np.asarray(counts, dtype=float).reshape(-1)
    c = env.candidates
    x0, y0, x1, y1 = plan.bounds
    wide = (y1 - y0) < 0.5 * (x1 - x0)
    fig = _plan_figure(plan, extra=1.8)
    ax = _plan_axes(fig, right_in=0.3 if wide else 1.4)
    draw_plan(ax, plan, rooms=False, room_labels=False)
    ms = candidate_marker_size(ax, c, fraction=0.7, hi=8.0)
    zero = counts == 0
    if zero.any():
        ax.scatter(c[zero, 0], c[zero, 1], s=ms ** 2, c="0.75", marker="s", linewidths=0,
                   zorder=4, label=f"covers none ({int(zero.sum())})")
    order = np.argsort(counts[~zero], kind="stable")  # the highest on top
    pts, vals = c[~zero][order], counts[~zero][order]
    sc = ax.scatter(pts[:, 0], pts[:, 1], s=ms ** 2, c=vals, marker="s", linewidths=0,
                    cmap="viridis", norm=PowerNorm(0.5, 0, max(float(vals.max()) if vals.size
                                                               else 1, 1)), zorder=5)
    fig.colorbar(sc, ax=ax, label=f"{label} (square-root scale)", orientation="horizontal" if wide else "vertical",
                 fraction=0.08 if wide else 0.04, pad=0.25 if wide else 0.02, aspect=40,
                 shrink=1.0 if wide else 0.7)
    if zero.any():
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=7, framealpha=0.9)
    if title is None:
        title = (f"{env.scenario.name}: {label} per candidate ({len(c)} candidates, "
                 f"max {int(counts.max()) if counts.size else 0})")
    ax.set_title(title, fontsize=9)
    return fig


@literal_text
def plot_violations(env, landmarks_xy, violations, *, xi_m: float, title: str | None = None,
                    n_trajectories: int = 50, label_limit: int = 40):
    """Where each violating trajectory first exceeds xi, over the plan and the markers.

    Parameters
    ----------
    env : lpopt.scenario.Environment
    landmarks_xy : (L, 2) array_like
    violations : list of dict
        :meth:`lpopt.verify.VerifyResult.violations` (``trajectory``, ``step``, ``x_m``,
        ``y_m``, ``uncertainty_m``).
    xi_m : float
    n_trajectories : int
        How many of the other trajectories to draw faintly.
    label_limit : int
        Label the violation marks with the trajectory index when there are at most this many.
    """
    plan = env.plan
    fig = _plan_figure(plan)
    ax = _plan_axes(fig)
    draw_plan(ax, plan, rooms=False, room_labels=False)
    trajs = env.trajectories
    bad = {int(v["trajectory"]) for v in violations}
    others = [i for i in range(len(trajs)) if i not in bad]
    if len(others) > n_trajectories:
        others = [others[i] for i in np.unique(np.linspace(0, len(others) - 1, n_trajectories)
                                                .round().astype(int))] if n_trajectories else []
    if others:
        ax.add_collection(LineCollection([trajs[i].xy for i in others], colors="tab:blue",
                                         linewidths=0.4, alpha=0.25, zorder=2,
                                         label=f"trajectories within xi (drawn: {len(others)})"))
    if violations:
        ax.add_collection(LineCollection([trajs[int(v["trajectory"])].xy[:int(v["step"]) + 1]
                                          for v in violations], colors="tab:orange",
                                         linewidths=0.7, alpha=0.7, zorder=3,
                                         label="violating trajectories, up to the violation"))
    lm = np.asarray(landmarks_xy, dtype=float).reshape(-1, 2)
    if len(lm):
        ax.plot(lm[:, 0], lm[:, 1], "o", color="tab:green", ms=4, mec="k", mew=0.4, zorder=6,
                label=f"markers ({len(lm)})")
    if violations:
        vx = np.array([[v["x_m"], v["y_m"]] for v in violations], dtype=float)
        ax.plot(vx[:, 0], vx[:, 1], "X", color="tab:red", ms=8, mec="k", mew=0.5, zorder=8,
                label=f"first f(P) > xi ({len(violations)} trajectories)")
        if len(violations) <= label_limit:
            for v in violations:
                ax.annotate(f"{v['trajectory']}", (v["x_m"], v["y_m"]), xytext=(4, 4),
                            textcoords="offset points", fontsize=6, zorder=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9)
    if title is None:
        title = (f"{env.scenario.name}: {len(violations)} of {len(trajs)} trajectories exceed "
                 f"xi = {xi_m:g} m with {len(lm)} markers")
    ax.set_title(title, fontsize=9)
    return fig


@literal_text
def install_sheet(env, table, *, title: str, rows_per_page: int = 40) -> list:
    """A printable install sheet: the plan with marker IDs, then the marker table (A4 pages).

    Parameters
    ----------
    env : lpopt.scenario.Environment
    table : pandas.DataFrame
        :func:`lpopt.markers.marker_table`.
    title : str
        Printed on every page.
    rows_per_page : int

    Returns
    -------
    list of matplotlib.figure.Figure
        One figure per page: the plan (A4 landscape), then ceil(markers / rows_per_page)
        table pages (A4 portrait).
    """
    pages = []
    plan_fig = Figure(figsize=(11.69, 8.27))
    plot_markers(env, table, ids=True, rooms=True, candidates=False,
                 title=f"{title}: {len(table)} markers (ID, and the offset where a wall is "
                       f"within 1 m)", fig=plan_fig)
    pages.append(plan_fig)
    aruco = "aruco_id" in table.columns
    header = ["ID", *(["Aruco"] if aruco else []), "room", "x [m]", "y [m]",
              "to wall [m]", "wall point [m]", "done"]
    widths = [0.07, *([0.08] if aruco else []), 0.25, 0.11, 0.11, 0.11, 0.17, 0.07]
    n_pages = max(1, -(-len(table) // rows_per_page))
    for page in range(n_pages):
        part = table.iloc[page * rows_per_page:(page + 1) * rows_per_page]
        fig = Figure(figsize=(8.27, 11.69))
        ax = fig.add_axes((0.06, 0.04, 0.88, 0.88))
        ax.axis("off")
        rows = [[str(int(r.marker_id)), *([str(int(r.aruco_id))] if aruco else []),
                 _abbreviate(str(r.room), 22) or "-", f"{r.x_m:.3f}", f"{r.y_m:.3f}",
                 f"{r.wall_distance_m:.2f}" if np.isfinite(r.wall_distance_m) else "-",
                 f"{r.wall_x_m:.2f}, {r.wall_y_m:.2f}" if np.isfinite(r.wall_x_m) else "-",
                 ""] for r in part.itertuples()]
        if rows:
            tab = ax.table(cellText=rows, colLabels=header, loc="upper center",
                           cellLoc="center", colWidths=[w / sum(widths) for w in widths])
            tab.auto_set_font_size(False)
            tab.set_fontsize(8)
            tab.scale(1.0, 1.25)
        dict_note = f", Aruco dictionary {table['aruco_dict'].iloc[0]}" if aruco and len(table) \
            else ""
        fig.suptitle(f"{title}: markers {page * rows_per_page}-"
                     f"{min((page + 1) * rows_per_page, len(table)) - 1} of {len(table)}"
                     f"{dict_note} (page {page + 2} of {n_pages + 1})", fontsize=9, y=0.97)
        pages.append(fig)
    return pages
