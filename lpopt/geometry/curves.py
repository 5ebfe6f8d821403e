"""Curves the unicycle can follow, and its samples along them.

A planned path (grid cells, lane vertices, waypoints) is a polyline; :func:`resample` makes it
dense, :func:`follow` samples the unicycle along a dense smooth curve (headings from the
curve, positions integrated with :func:`lpopt.geometry.paths.integrate`, so every step
satisfies the motion model), and :func:`polyline_samples` turns a polyline into such samples
within a turn-rate bound: its corners become circular arcs (:func:`fillet`), or where the
corners are too close for that, the polyline is smoothed with a Gaussian of growing width
(:func:`smooth`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import gaussian_filter1d

from .paths import integrate

__all__ = ["resample", "follow", "smooth", "fillet", "polyline_samples"]


def resample(poly: np.ndarray, ds: float) -> np.ndarray:
    """Points along ``poly`` at most ``ds`` apart [m], evenly spaced by arc length (both ends
    kept)."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(math.ceil(s[-1] / ds)), 1) + 1
    q = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(q, s, poly[:, 0]), np.interp(q, s, poly[:, 1])])


def follow(curve: np.ndarray, speed: float, ts: float):
    """Unicycle samples along a dense smooth curve: headings from the curve, positions
    integrated; ``(xy, theta, v, omega)`` every ``speed * ts`` of arc length, or None when
    the curve has no length."""
    seg = np.diff(curve, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    keep = seg_len > 1e-9
    seg, seg_len = seg[keep], seg_len[keep]
    if len(seg) == 0:
        return None
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    s_edges = np.concatenate([[0.0], np.cumsum(seg_len)])
    s_mid = 0.5 * (s_edges[1:] + s_edges[:-1])
    step = speed * ts
    k = int(math.floor(s_edges[-1] / step + 1e-9)) + 1
    theta = np.interp(np.arange(k) * step, s_mid, heading)
    omega = np.zeros(k)
    omega[:-1] = np.diff(theta) / ts
    v = np.full(k, speed)
    xy = integrate(curve[0].astype(float), theta, v, omega, ts)
    return xy, theta, v, omega


def smooth(curve: np.ndarray, sigma_m: float, ds: float) -> np.ndarray:
    """``curve`` (points ``ds`` apart [m]) smoothed by a Gaussian of ``sigma_m`` [m] along it,
    x and y apart; the ends are held by repeating the end points."""
    return np.column_stack([gaussian_filter1d(curve[:, i], sigma_m / ds, mode="nearest")
                            for i in range(2)])


def fillet(poly: np.ndarray, radius: float, ds: float) -> np.ndarray | None:
    """A polyline with every corner replaced by a circular arc of ``radius`` (dense points).

    None when two arcs would overlap on a segment (or a corner is a U-turn): the polyline
    has no such smoothing with that radius.
    """
    keep = np.concatenate([[True], np.linalg.norm(np.diff(poly, axis=0), axis=1) > 1e-9])
    p = poly[keep]
    if len(p) < 2:
        return None
    d = np.diff(p, axis=0)
    length = np.linalg.norm(d, axis=1)
    u = d / length[:, None]
    turn = np.arctan2(u[:-1, 0] * u[1:, 1] - u[:-1, 1] * u[1:, 0], (u[:-1] * u[1:]).sum(axis=1))
    if np.any(np.abs(turn) > math.pi - 1e-6):
        return None
    tang = radius * np.tan(np.abs(turn) / 2)  # tangent length at interior vertex i + 1
    need = np.zeros(len(length))
    need[:-1] += tang
    need[1:] += tang
    if np.any(need > length * (1 + 1e-9)):
        return None
    out = [p[:1]]
    for i in range(len(p) - 2):
        c, t, phi = p[i + 1], tang[i], turn[i]
        if abs(phi) < 1e-9:
            continue
        a = c - t * u[i]
        nrm = np.sign(phi) * np.array([-u[i, 1], u[i, 0]])
        centre = a + radius * nrm
        start = math.atan2(a[1] - centre[1], a[0] - centre[0])
        m = max(int(math.ceil(abs(phi) * radius / ds)), 2)
        ang = start + np.linspace(0.0, phi, m + 1)
        out.append(resample(np.vstack([out[-1][-1:], a[None]]), ds)[1:])
        out.append(np.column_stack([centre[0] + radius * np.cos(ang),
                                    centre[1] + radius * np.sin(ang)])[1:])
    out.append(resample(np.vstack([out[-1][-1:], p[-1:]]), ds)[1:])
    return np.concatenate(out)


def polyline_samples(poly: np.ndarray, *, speed: float, ts: float, bound: float, ds: float):
    """Unicycle samples along a polyline obeying the turn-rate bound, or None.

    Corners become arcs of radius ``1.1 speed / bound`` (:func:`fillet`); where two corners
    are too close for that, the polyline is smoothed with a Gaussian of growing width
    instead (as room paths are) until the bound holds.

    Returns
    -------
    (samples, how)
        ``samples`` = (xy, theta, v, omega) of :func:`follow` and ``how`` ``"arcs"`` or
        ``"smoothed"``; ``(None, "turn_rate")`` when no smoothing meets the bound.
    """
    radius = 1.1 * speed / bound
    curve = fillet(poly, radius, ds)
    if curve is not None:
        res = follow(curve, speed, ts)
        if res is not None and np.abs(res[3]).max(initial=0.0) <= bound:
            return res, "arcs"
    dense = resample(poly, ds)
    for sigma in (radius, 2 * radius, 4 * radius):
        curve = smooth(dense, sigma, ds)
        res = follow(curve, speed, ts)
        if res is not None and np.abs(res[3]).max(initial=0.0) <= bound:
            return res, "smoothed"
    return None, "turn_rate"
