"""Provenance: which code produced a result, and the ``.meta.json`` sidecar that says so.

Keys that must track the code are computed from the code itself, never from a hand-kept
list: :func:`code_version` hashes every source and data file of the package, and
:func:`module_closure` finds, by reading the import statements, every lpopt module a given
module depends on (the coverage cache hashes exactly the modules clause generation uses).
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
from functools import lru_cache
from pathlib import Path

from . import __version__
from ._io import atomic_open
from .config import PlacementConfig, RgbdConfig

__all__ = ["code_version", "module_closure", "modules_version", "calibration", "meta_dict",
           "write_meta", "meta_path"]

PACKAGE_ROOT = Path(__file__).resolve().parent
# Files of the package whose content can change a result: the code and the data it reads
# (the calibrated defaults, the built-in scenarios, the shipped maps).
_TRACKED_SUFFIXES = (".py", ".toml", ".yaml", ".pgm", ".csv", ".txt")


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash (16 hex digits) of every source and data file of the installed package."""
    h = hashlib.sha256(__version__.encode())
    for f in sorted(PACKAGE_ROOT.rglob("*")):
        if f.is_file() and f.suffix in _TRACKED_SUFFIXES and "__pycache__" not in f.parts:
            h.update(str(f.relative_to(PACKAGE_ROOT)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _module_file(name: str) -> Path | None:
    parts = name.split(".")[1:]
    if not parts:
        return PACKAGE_ROOT / "__init__.py"
    rel = Path(*parts)
    for cand in (PACKAGE_ROOT / rel.with_suffix(".py"), PACKAGE_ROOT / rel / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def _imports_of(name: str, path: Path) -> set[str]:
    """lpopt modules named by the import statements of one file (top-level or local)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "lpopt")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "lpopt":
                continue
            found.add(mod)
            for a in node.names:  # "from . import x" may name a submodule
                if _module_file(f"{mod}.{a.name}") is not None:
                    found.add(f"{mod}.{a.name}")
    return found


def module_closure(name: str) -> frozenset[str]:
    """Every lpopt module that ``name`` imports, directly or not, ``name`` included.

    Found statically (every import statement, also those inside functions), so it holds
    whatever the module may load at run time. Parent packages count: importing
    ``lpopt.sensors.models`` runs ``lpopt/sensors/__init__.py``.

    >>> "lpopt.errors" in module_closure("lpopt.checks")
    True
    """
    seen: set[str] = set()
    todo = [name]
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        path = _module_file(mod)
        if path is None:
            continue
        seen.add(mod)
        parts = mod.split(".")
        todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))
        todo.extend(_imports_of(mod, path))
    return frozenset(seen)


@lru_cache(maxsize=None)
def modules_version(name: str, *extra_files: str) -> str:
    """Hash of the source of :func:`module_closure` of ``name`` and of package data files."""
    h = hashlib.sha256(__version__.encode())
    for mod in sorted(module_closure(name)):
        h.update(mod.encode())
        h.update(_module_file(mod).read_bytes())
    for rel in extra_files:
        h.update(rel.encode())
        h.update((PACKAGE_ROOT / rel).read_bytes())
    return h.hexdigest()[:16]


def meta_path(path: str | os.PathLike) -> Path:
    """The sidecar of a results file: ``<path>.meta.json``."""
    return Path(str(path) + ".meta.json")


def calibration() -> dict:
    """The calibrated defaults in force (``lpopt/data/calibration.toml``): ``xi_m``, ``far_m``.

    Recorded in every sidecar, so a result built from a scenario file that leaves them to
    the defaults still says which calibration it ran.
    """
    return {"xi_m": PlacementConfig().xi_m, "far_m": RgbdConfig().far_m}


def meta_dict(**info) -> dict:
    """The provenance record: lpopt and code versions, the calibrated defaults, then ``info``
    (scenarios, seeds, ...)."""
    return {"lpopt_version": __version__, "code_version": code_version(),
            "calibration": calibration(), **info}


def write_meta(path: str | os.PathLike, **info) -> Path:
    """Write ``<path>.meta.json`` (atomic) with :func:`meta_dict` of ``info``; return its path."""
    out = meta_path(path)
    with atomic_open(out, "w") as fh:
        json.dump(meta_dict(**info), fh, indent=2, sort_keys=True, default=str)
    return out
