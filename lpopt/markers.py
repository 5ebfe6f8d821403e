"""Placed markers in the building: IDs, rooms, nearest walls, Aruco IDs (for plots and exports).

A placement CSV lists marker positions; an installer needs more: a marker ID to print on the
marker, the room it goes in and how far from which wall. :func:`marker_table` computes them
from the built environment. Marker ``i`` is row ``i`` of the placement file (0-based), and
with an Aruco dictionary its Aruco ID is ``i`` too, so the dictionary must hold at least as
many markers as the placement has.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import yaml

from .errors import InputError

__all__ = ["ARUCO_DICTIONARIES", "MARKER_COLUMNS", "nearest_walls", "marker_table",
           "check_aruco_dict", "markers_csv", "markers_geojson", "markers_yaml",
           "EXPORT_CSV_HEADER", "YAML_FIRST_LINE", "is_geojson_export"]

#: Marker count of each predefined dictionary of OpenCV's aruco module (cv::aruco::
#: PREDEFINED_DICTIONARY_NAME), by its OpenCV name.
ARUCO_DICTIONARIES = {
    **{f"DICT_{b}X{b}_{n}": n for b in (4, 5, 6, 7) for n in (50, 100, 250, 1000)},
    "DICT_ARUCO_ORIGINAL": 1024,
    "DICT_APRILTAG_16h5": 30,
    "DICT_APRILTAG_25h9": 35,
    "DICT_APRILTAG_36h10": 2320,
    "DICT_APRILTAG_36h11": 587,
    "DICT_ARUCO_MIP_36h12": 250,
}

#: Columns of :func:`marker_table` (the Aruco columns only with a dictionary).
MARKER_COLUMNS = ("marker_id", "candidate", "x_m", "y_m", "room", "nearest_wall",
                  "wall_distance_m", "wall_x_m", "wall_y_m")


def check_aruco_dict(name: str | None, n_markers: int) -> int | None:
    """Size of the Aruco dictionary ``name``; an error if it is unknown or holds too few."""
    if name is None:
        return None
    if name not in ARUCO_DICTIONARIES:
        raise InputError(f"--aruco-dict: unknown dictionary {name!r}; one of "
                         f"{', '.join(ARUCO_DICTIONARIES)}")
    size = ARUCO_DICTIONARIES[name]
    if n_markers > size:
        raise InputError(f"--aruco-dict {name}: holds {size} markers (IDs 0..{size - 1}) but "
                         f"the placement has {n_markers}; choose a larger dictionary")
    return size


def nearest_walls(walls, xy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest wall segment of each point.

    Parameters
    ----------
    walls : (W, 2, 2) array_like
        Wall segments [m].
    xy : (N, 2) array_like
        Points [m].

    Returns
    -------
    index : (N,) int64
        Row of ``walls`` (-1 when there are no walls).
    distance : (N,) float
        Distance to it [m] (inf without walls).
    foot : (N, 2) float
        The closest point on that wall [m] (nan without walls).
    """
    w = np.asarray(walls, dtype=float).reshape(-1, 2, 2)
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    idx = np.full(len(p), -1, np.int64)
    dist = np.full(len(p), np.inf)
    foot = np.full((len(p), 2), np.nan)
    if not len(w) or not len(p):
        return idx, dist, foot
    a, d = w[:, 0], w[:, 1] - w[:, 0]
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    for lo in range(0, len(p), 256):  # (chunk, W) arrays: bounded memory for any plan
        q = p[lo:lo + 256]
        t = np.clip(np.einsum("nwj,wj->nw", q[:, None, :] - a[None], d) / dd, 0.0, 1.0)
        c = a[None] + t[..., None] * d[None]
        r = np.hypot(*(q[:, None, :] - c).transpose(2, 0, 1))
        j = np.argmin(r, axis=1)
        rows = np.arange(len(q))
        idx[lo:lo + 256], dist[lo:lo + 256] = j, r[rows, j]
        foot[lo:lo + 256] = c[rows, j]
    return idx, dist, foot


def marker_table(plan, xy, *, candidates=None, aruco_dict: str | None = None) -> pd.DataFrame:
    """One row per placed marker: ID, position, room, nearest wall and its distance.

    Parameters
    ----------
    plan : lpopt.geometry.FloorPlan
    xy : (L, 2) array_like
        Marker positions in the map frame [m], in placement-file order.
    candidates : (L,) array_like of int, optional
        Candidate index of each marker (-1 where unknown).
    aruco_dict : str, optional
        A key of :data:`ARUCO_DICTIONARIES`: adds ``aruco_dict`` and ``aruco_id`` (= marker_id).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`MARKER_COLUMNS` (``room`` is "" outside every room; ``nearest_wall``
        the row of ``plan.walls``), then ``aruco_dict``, ``aruco_id`` with a dictionary.
    """
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    check_aruco_dict(aruco_dict, len(p))
    cand = np.full(len(p), -1, np.int64) if candidates is None \
        else np.asarray(candidates, dtype=np.int64).reshape(-1)
    if len(cand) != len(p):
        raise InputError(f"candidates: {len(cand)} indices for {len(p)} markers")
    names = [r.name for r in plan.rooms]
    room = plan.room_of(p) if len(p) else np.zeros(0, int)
    wall, dist, foot = nearest_walls(plan.walls, p)
    df = pd.DataFrame({
        "marker_id": np.arange(len(p), dtype=np.int64), "candidate": cand,
        "x_m": p[:, 0], "y_m": p[:, 1],
        "room": [names[i] if i >= 0 else "" for i in room],
        "nearest_wall": wall, "wall_distance_m": dist,
        "wall_x_m": foot[:, 0], "wall_y_m": foot[:, 1]})
    if aruco_dict is not None:
        df["aruco_dict"] = aruco_dict
        df["aruco_id"] = df["marker_id"]
    return df


#: First line of a CSV export (without the Aruco columns).
EXPORT_CSV_HEADER = ",".join(MARKER_COLUMNS)
#: First line of a YAML export.
YAML_FIRST_LINE = "# lpopt markers: landmark poses in the map frame"


def _num(v, digits: int = 6):
    """A finite float rounded for output, else None."""
    v = float(v)
    return round(v, digits) if math.isfinite(v) else None


def markers_csv(table: pd.DataFrame) -> str:
    """The marker table as CSV text (header :data:`EXPORT_CSV_HEADER` [+ aruco columns]).

    Distances and coordinates have 6 decimals [m]; a missing value (no room, no wall) is empty.
    """
    lines = [",".join(table.columns)]
    for row in table.itertuples(index=False):
        cells = []
        for col, v in zip(table.columns, row):
            if isinstance(v, (float, np.floating)):
                cells.append("" if not math.isfinite(v) else f"{v:.6f}")
            else:
                text = str(v)
                cells.append(f'"{text}"' if any(c in text for c in ',"\n') else text)
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def _props(r: dict) -> dict:
    out = {"marker_id": int(r["marker_id"]), "candidate": int(r["candidate"]),
           "room": r["room"] or None, "nearest_wall": int(r["nearest_wall"]),
           "wall_distance_m": _num(r["wall_distance_m"]),
           "wall_point_m": None if not math.isfinite(r["wall_x_m"])
           else [_num(r["wall_x_m"]), _num(r["wall_y_m"])]}
    if "aruco_id" in r:
        out.update(aruco_dict=r["aruco_dict"], aruco_id=int(r["aruco_id"]))
    return out


def markers_geojson(table: pd.DataFrame, *, info: dict) -> dict:
    """A GeoJSON FeatureCollection: one Point per marker, in the map frame [m].

    Like lpopt's floor-plan GeoJSON, coordinates are the plan's metres, not WGS84
    longitude/latitude. ``info`` (scenario, placement) goes under the top-level key
    ``"lpopt"`` with ``"kind": "markers"``.
    """
    feats = [{"type": "Feature", "id": int(r["marker_id"]),
              "geometry": {"type": "Point", "coordinates": [_num(r["x_m"]), _num(r["y_m"])]},
              "properties": _props(r)} for r in table.to_dict("records")]
    return {"type": "FeatureCollection", "lpopt": {"kind": "markers", **info},
            "features": feats}


def markers_yaml(table: pd.DataFrame, *, frame_id: str = "map", z_m: float = 0.0,
                 comment: str = "") -> str:
    """A YAML list of landmark poses a ROS node can load (``yaml.safe_load``).

    Each item: ``id`` (the Aruco ID with a dictionary, else the marker ID), ``frame_id``,
    ``position`` {x, y, z} [m] and ``orientation`` {x, y, z, w}, the identity quaternion: the
    marker lies flat on the floor, its normal along the map's z axis, its axes those of the
    map (turn it in the plane as you like: the floor camera reads any heading). Then
    ``marker_id``, ``room``, ``wall_distance_m`` and, with a dictionary, ``aruco_dict``.
    """
    items = []
    for r in table.to_dict("records"):
        item = {"id": int(r.get("aruco_id", r["marker_id"])), "frame_id": frame_id,
                "position": {"x": _num(r["x_m"]), "y": _num(r["y_m"]), "z": float(z_m)},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                "marker_id": int(r["marker_id"]), "room": r["room"] or None,
                "wall_distance_m": _num(r["wall_distance_m"])}
        if "aruco_dict" in r:
            item["aruco_dict"] = r["aruco_dict"]
        items.append(item)
    head = YAML_FIRST_LINE + "\n" + "".join(f"# {line}\n" for line in comment.splitlines())
    return head + (yaml.safe_dump(items, sort_keys=False, default_flow_style=None)
                   if items else "[]\n")


def is_geojson_export(path) -> bool:
    """Whether ``path`` holds a marker GeoJSON lpopt wrote."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and (data.get("lpopt") or {}).get("kind") == "markers"
