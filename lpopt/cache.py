"""On-disk cache of coverage matrices, keyed by the scenario and the code that builds them.

The key is a SHA-256 of the scenario's resolved parameters (``Scenario.to_dict()``, which
includes the sensor choice), of the content of every file it reads (floor plan, ROS map
image, trajectory CSV) and of the source of
every module that shapes the clauses (geometry, sensors, clause generation, config). Changing
a parameter or that code gives a new key; stale entries are simply never read again.
Entries are written atomically by :meth:`lpopt.coverage.CoverageResult.save`.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path

__all__ = ["default_cache_dir", "code_version", "scenario_key", "coverage_path"]

# Modules whose source decides the clause matrix of a scenario.
_CLAUSE_CODE = ("config.py", "scenario.py", "coverage.py", "_kernels.py", "geometry", "sensors")


def default_cache_dir() -> Path:
    """``$LPOPT_CACHE_DIR``, else ``$XDG_CACHE_HOME/lpopt``, else ``~/.cache/lpopt``."""
    if os.environ.get("LPOPT_CACHE_DIR"):
        return Path(os.environ["LPOPT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or (Path.home() / ".cache")
    return Path(base) / "lpopt"


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the source files that build clauses (changes whenever that code changes)."""
    from . import __version__

    root = Path(__file__).resolve().parent
    h = hashlib.sha256(__version__.encode())
    for name in _CLAUSE_CODE:
        p = root / name
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _input_files(params: dict) -> list[Path]:
    """Files a scenario reads: its floor plan and trajectory files, and a ROS map's image."""
    files = []
    for sec in ("floorplan", "trajectories"):
        path = (params.get(sec) or {}).get("path")
        if path:
            files.append(Path(path))
    for f in list(files):
        if f.suffix.lower() in (".yaml", ".yml") and f.is_file():
            import yaml

            try:
                image = (yaml.safe_load(f.read_text()) or {}).get("image")
            except yaml.YAMLError:
                image = None
            if isinstance(image, str):
                files.append(f.parent / image)
    return files


def scenario_key(scenario) -> str:
    """Cache key of a scenario's coverage matrix: parameters, input file contents, code."""
    params = scenario.to_dict()
    h = hashlib.sha256(json.dumps(params, sort_keys=True, default=str).encode())
    for f in _input_files(params):
        h.update(str(f).encode())
        h.update(f.read_bytes() if f.is_file() else b"<missing>")
    h.update(code_version().encode())
    return h.hexdigest()[:24]


def coverage_path(scenario, cache_dir=None) -> Path:
    """Where the coverage of ``scenario`` is (or would be) cached."""
    base = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    sensors = "rgbd" if scenario.rgbd.enabled else "no_rgbd"
    return base / f"coverage-{scenario.name}-{sensors}-{scenario_key(scenario)}.npz"
