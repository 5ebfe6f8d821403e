"""The coverage ``.npz`` format: a :class:`~lpopt.problem.CoverageProblem` with extra arrays and metadata."""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ._io import atomic_path
from .errors import InputError
from .problem import CoverageProblem

__all__ = ["LoadedProblem", "save_problem", "load_problem", "is_coverage_file", "NPZ_FORMAT",
           "arrays_digest", "has_digest"]

#: Value of the ``format`` key in every coverage ``.npz`` written by :func:`save_problem`.
NPZ_FORMAT = "lpopt-coverage-1"


@dataclass(frozen=True, eq=False)
class LoadedProblem:
    """What :func:`load_problem` returns: the problem, its extra arrays and its metadata."""

    problem: CoverageProblem
    extras: dict[str, np.ndarray]
    meta: dict


_EXTRA_PREFIX = "extra__"
#: Key of the content digest (:func:`arrays_digest` of every other key) in the ``.npz``.
_DIGEST_KEY = "digest"
_REQUIRED_KEYS = ("format", "shape", "indptr", "indices", "need", "costs", "name", "meta")


def arrays_digest(arrays: dict) -> str:
    """SHA-256 (hex) of named arrays: every name, dtype, shape and the bytes, in name order.

    The ``.npz`` files :func:`save_problem` writes carry it under ``digest``, and
    :func:`load_problem` recomputes it, so an entry whose arrays were edited (a clause
    changed, a cost rewritten, the shapes kept valid) is told from the one that was written.
    """
    h = hashlib.sha256(b"lpopt-arrays-1")
    for key in sorted(arrays):
        arr = np.ascontiguousarray(np.asarray(arrays[key]))
        h.update(json.dumps([key, arr.dtype.str, list(arr.shape)]).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def save_problem(path: str | os.PathLike, problem: CoverageProblem, *,
                 extras: dict[str, np.ndarray] | None = None, meta: dict | None = None) -> Path:
    """Write ``problem`` (and optional arrays and metadata) to a compressed ``.npz``, atomically.

    Parameters
    ----------
    path : path-like
        Destination, should end in ``.npz``.
    problem : CoverageProblem
    extras : dict of str to ndarray, keyword-only, optional
        Arrays stored alongside (e.g. candidate coordinates ``(n_cols, 2)`` in metres,
        clause-to-trajectory maps). Names must be identifiers; object arrays are refused.
    meta : dict, keyword-only, optional
        JSON-serialisable metadata (e.g. the scenario), stored as a JSON string.

    Returns
    -------
    Path
        ``path``.
    """
    if not isinstance(problem, CoverageProblem):
        raise InputError(f"problem: must be a CoverageProblem, got {type(problem).__name__}")
    arrays: dict[str, np.ndarray] = {}
    for key, value in (extras or {}).items():
        if not isinstance(key, str) or not key.isidentifier():
            raise InputError(f"extras: keys must be identifiers, got {key!r}")
        arr = np.asarray(value)
        if arr.dtype == object:
            raise InputError(f"extras[{key!r}]: object arrays cannot be stored, "
                             f"got dtype object")
        arrays[_EXTRA_PREFIX + key] = arr
    try:
        meta_json = json.dumps(meta or {}, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"meta: must be JSON-serialisable, got {exc}") from exc
    path = Path(path)
    arrays.update(
        format=np.array(NPZ_FORMAT),
        shape=np.array(problem.matrix.shape, dtype=np.int64),
        indptr=problem.matrix.indptr,
        indices=problem.matrix.indices,
        need=problem.need,
        costs=problem.costs,
        name=np.array(problem.name),
        meta=np.array(meta_json),
    )
    arrays[_DIGEST_KEY] = np.array(arrays_digest(arrays))
    with atomic_path(path, suffix=".npz") as tmp:
        np.savez_compressed(tmp, **arrays)
    return path


def load_problem(path: str | os.PathLike) -> LoadedProblem:
    """Read a coverage ``.npz`` written by :func:`save_problem`.

    Raises
    ------
    InputError
        If the file is missing or not an npz, a key is missing or has the wrong shape or
        type, or the metadata is not valid JSON; the message names the file and the key.
        If the content digest the file carries (``digest``, :func:`arrays_digest`; files
        written before it have none) is not that of its arrays.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: coverage file not found")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except Exception as exc:  # noqa: BLE001 - zip/pickle/format errors are all bad input
        raise InputError(f"{path}: not a readable lpopt .npz file ({exc})") from exc
    for key in _REQUIRED_KEYS:
        if key not in data:
            raise InputError(f"{path}: missing key {key!r} (an lpopt coverage .npz has "
                             f"{', '.join(_REQUIRED_KEYS)})")
    digest = data.pop(_DIGEST_KEY, None)
    if digest is not None:
        want = arrays_digest(data)
        if digest.shape != () or str(digest) != want:
            raise InputError(f"{path}: key 'digest' is not the content digest of the file's "
                             f"arrays (the file was edited or damaged): stored "
                             f"{str(digest)[:16]!r}..., arrays {want[:16]!r}...")
    fmt = str(data["format"])
    if fmt != NPZ_FORMAT:
        raise InputError(f"{path}: key 'format' must be {NPZ_FORMAT!r}, got {fmt!r}")
    shape = data["shape"]
    if shape.shape != (2,) or not np.issubdtype(shape.dtype, np.integer) or shape.min() < 0:
        raise InputError(f"{path}: key 'shape' must be two non-negative integers, got {shape}")
    n_rows, n_cols = (int(v) for v in shape)
    indptr, indices = data["indptr"], data["indices"]
    for key, arr in (("indptr", indptr), ("indices", indices)):
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise InputError(f"{path}: key {key!r} must be a 1-D integer array, "
                             f"got dtype {arr.dtype} shape {arr.shape}")
    if (indptr.size != n_rows + 1 or indptr[0] != 0 or indptr[-1] != indices.size
            or np.any(np.diff(indptr) < 0)):
        raise InputError(f"{path}: key 'indptr' is not a valid CSR row pointer for "
                         f"{n_rows} rows and {indices.size} entries")
    if indices.size and (indices.min() < 0 or indices.max() >= n_cols):
        raise InputError(f"{path}: key 'indices' must lie in [0, {n_cols}), "
                         f"got {indices.min()}..{indices.max()}")
    try:
        meta = json.loads(str(data["meta"]))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: key 'meta' is not valid JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise InputError(f"{path}: key 'meta' must be a JSON object, got {type(meta).__name__}")
    matrix = sp.csr_matrix((np.ones(indices.size, dtype=bool), indices, indptr),
                           shape=(n_rows, n_cols))
    try:
        problem = CoverageProblem(matrix, data["need"], data["costs"], name=str(data["name"]))
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from exc
    extras = {k[len(_EXTRA_PREFIX):]: v for k, v in data.items() if k.startswith(_EXTRA_PREFIX)}
    return LoadedProblem(problem=problem, extras=extras, meta=meta)


def has_digest(path) -> bool:
    """Whether the ``.npz`` at ``path`` carries a content digest (reads only that key)."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return _DIGEST_KEY in npz.files
    except Exception:  # noqa: BLE001 - unreadable: load_problem names the reason
        return False


def is_coverage_file(path) -> bool:
    """Whether ``path`` is an ``.npz`` written by :func:`save_problem` (its ``format`` key)."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            return "format" in npz.files and str(npz["format"]) == NPZ_FORMAT
    except Exception:  # noqa: BLE001 - any unreadable file is "not one of ours"
        return False
