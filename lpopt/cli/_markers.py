"""Reading a placement for the commands that draw or export it (``plot``, ``export``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..placement import read_placement_csv
from ..provenance import meta_path
from ..scenario import load_scenario, with_sensors

__all__ = ["placement_scenario", "placement_markers"]


def _sidecar(placement) -> dict:
    """The placement's ``.meta.json`` as a dict; {} when missing or unreadable."""
    try:
        data = json.loads(Path(meta_path(placement)).read_text())
    except (OSError, ValueError, RecursionError):
        return {}
    return data if isinstance(data, dict) else {}


def placement_scenario(scenario: str, placement, rgbd: bool | None):
    """The scenario with the sensors the placement was made with, unless ``rgbd`` says.

    Returns
    -------
    (Scenario, dict)
        The scenario and the placement's sidecar ({} without one).
    """
    meta = _sidecar(placement)
    if rgbd is None:
        made = ((meta.get("scenario") or {}).get("rgbd") or {}).get("enabled")
        rgbd = made if isinstance(made, bool) else None
    return with_sensors(load_scenario(scenario), rgbd), meta


def placement_markers(placement, env) -> tuple[np.ndarray, np.ndarray]:
    """Marker positions (L, 2) [m] and candidate indices (L,) (-1 where the file has none).

    The file is checked as ``verify`` checks it (finite, no duplicates, candidate indices
    of this scenario at the rows' coordinates).
    """
    xy = read_placement_csv(placement, candidates_xy=env.candidates)
    cols = pd.read_csv(placement, comment="#", nrows=0).columns
    if "candidate" in cols and len(xy):
        # read_placement_csv checked the indices it uses; a row it does not check (an
        # installed marker's) may hold anything: no index there
        raw = pd.to_numeric(pd.read_csv(placement, comment="#")["candidate"], errors="coerce")
        ok = np.isfinite(raw.to_numpy(float)) & (raw.to_numpy(float) == np.round(raw.to_numpy(float)))
        cand = np.where(ok, np.nan_to_num(raw.to_numpy(float), nan=-1.0), -1.0).astype(np.int64)
    else:
        cand = np.full(len(xy), -1, np.int64)
    return xy, cand
