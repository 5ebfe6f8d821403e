"""Small I/O helpers shared by every writer: atomic files and quiet-when-piped progress."""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import IO, Iterator

from . import _lazy
from .errors import InputError

#: tqdm.auto imports asyncio and the notebook detection (about 0.3 s): only when a bar shows
_tqdm = _lazy.module("tqdm.auto")

__all__ = ["atomic_path", "atomic_open", "atomic_files", "clean_stale_temps", "TMP_TAG",
           "guard_output", "check_folder", "first_line_is",
           "progress", "progress_enabled", "set_quiet"]


#: Marks lpopt's temporary files: ``.<name>.<pid>.<random>.lpopt-tmp<suffix>`` next to the
#: result. A run killed before it renames them leaves them behind; the next write into the
#: same folder removes those whose process is gone.
TMP_TAG = ".lpopt-tmp"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def clean_stale_temps(folder: str | os.PathLike) -> list[Path]:
    """Remove lpopt temporary files in ``folder`` left by processes that no longer run."""
    removed = []
    folder = Path(folder)
    if not folder.is_dir():
        return removed
    for f in folder.glob(f".*{TMP_TAG}*"):
        parts = f.name.split(".")
        # ['', <name parts...>, <pid>, <random>, 'lpopt-tmp', ...]
        try:
            tag = parts.index(TMP_TAG[1:])
            pid = int(parts[tag - 2])
        except (ValueError, IndexError):
            continue
        if pid != os.getpid() and not _alive(pid):
            with contextlib.suppress(OSError):
                f.unlink()
                removed.append(f)
    return removed


def _umask_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_files(*paths: str | os.PathLike,
                 suffixes: tuple[str | None, ...] | None = None) -> Iterator[list[Path]]:
    """Temporary paths for several results, renamed onto ``paths`` only when all are written.

    A result and its sidecar written in one block appear together or not at all: every
    file is written in full first (a full disk or any exception fails there, and every
    temporary file is removed), then all are renamed, which takes no space. ``suffixes``
    (default: each path's own) are for writers that insist on one (``numpy.savez``).
    """
    targets = [Path(p) for p in paths]
    suffixes = suffixes or (None,) * len(targets)
    temps: list[Path] = []
    try:
        try:
            for path, suffix in zip(targets, suffixes):
                path.parent.mkdir(parents=True, exist_ok=True)
                clean_stale_temps(path.parent)
                fd, tmp = tempfile.mkstemp(
                    prefix=f".{path.name}.{os.getpid()}.",
                    suffix=f"{TMP_TAG}{path.suffix if suffix is None else suffix}",
                    dir=path.parent)
                os.close(fd)
                temps.append(Path(tmp))
            yield list(temps)
            mode = _umask_mode()  # mkstemp makes 0600 files; the mode a plain open() gives
            for tmp in temps:
                os.chmod(tmp, mode)
            for tmp, path in zip(temps, targets):
                os.replace(tmp, path)
        except OSError as exc:
            named = _naming(exc, targets, temps)
            if named is exc:
                raise
            raise named from exc
    except BaseException:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
        raise


def _naming(exc: OSError, targets: list[Path], temps: list[Path]) -> OSError:
    """``exc`` with the result it was writing as its file name.

    A full disk or a file-size limit fails inside ``write()``, whose OSError names no file
    (``[Errno 28] No space left on device``); an error on a temporary file names the
    temporary. Either way the user is told the result's path (with its sidecar when several
    files are written together), so the one-line error of the CLI says which output failed.
    """
    name = exc.filename
    if name is not None and Path(os.fsdecode(name)) in temps:
        name = str(targets[temps.index(Path(os.fsdecode(name)))])
    elif name is None:
        name = str(targets[0]) if len(targets) == 1 else \
            f"{targets[0]} (written with {', '.join(str(t) for t in targets[1:])})"
    else:
        return exc
    return OSError(exc.errno, exc.strerror or str(exc), name)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    On any exception the temporary file is removed, so a failed write never leaves a
    half-written ``path`` behind. ``suffix`` defaults to the suffix of ``path`` (some
    writers, such as ``numpy.savez``, insist on it).
    """
    with atomic_files(path, suffixes=(suffix,)) as (tmp,):
        yield tmp


def first_line_is(path, line: str) -> bool:
    """Whether the text file ``path`` starts with the line ``line`` (a CSV header)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.readline().strip() == line
    except OSError:
        return False


def guard_output(path, *, option: str = "--out", suffixes: tuple[str, ...] = (),
                 inputs=(), same_kind=None, force: bool = False,
                 sidecar: bool = True) -> Path:
    """Check an output path before any work: never an input of the run, never another kind.

    Parameters
    ----------
    path : str or path-like
        The output the user named.
    option : str
        How the user named it, for the message (``--out``).
    suffixes : tuple of str
        Allowed suffixes (lower case, with the dot); empty allows any.
    inputs : iterable of path-like
        Every file the run reads. Writing over one is refused even with ``force``: the
        next run would read the result as its input.
    same_kind : callable(Path) -> bool, optional
        Whether an existing file at ``path`` is a result of the same kind (safe to
        replace). Another kind of file is replaced only with ``force``.
    force : bool
    sidecar : bool
        The result comes with a provenance sidecar ``<path>.meta.json``: it is guarded like
        the result (never an input; another kind of file there only with ``force``).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        Naming the option, the path and the problem.
    """
    text = os.fspath(path)
    if not text.strip():
        raise InputError(f"{option}: must be a file path, got {text!r}")
    out = Path(text)
    resolved = out.resolve()
    inputs = list(inputs)
    for f in inputs:
        if f is not None and Path(f).resolve() == resolved:
            raise InputError(f"{option} {out}: this run reads that file; writing the result "
                             f"over it would destroy an input. Choose another path")
    if suffixes and out.suffix.lower() not in suffixes:
        raise InputError(f"{option} {out}: the file must end in {', '.join(suffixes)}; "
                         f"got {out.suffix or 'no suffix'!r}")
    if out.is_dir():
        raise InputError(f"{option} {out}: is a folder, not a file")
    check_folder(out, option=option)
    if out.exists() and same_kind is not None and not force and not same_kind(out):
        raise InputError(f"{option} {out}: exists and is not a file this command writes; "
                         f"pass --force to replace it")
    if sidecar:
        side = Path(str(out) + SIDECAR_SUFFIX)
        for f in inputs:
            if f is not None and Path(f).resolve() == side.resolve():
                raise InputError(f"{option} {out}: its sidecar {side} is a file this run "
                                 f"reads; writing the result would destroy an input. Choose "
                                 f"another path")
        if side.is_dir():
            raise InputError(f"{option} {out}: its sidecar {side} is a folder, not a file")
        if side.exists() and not force and not is_sidecar(side):
            raise InputError(f"{option} {out}: its sidecar {side} exists and is not an lpopt "
                             f"sidecar; pass --force to replace it")
    return out


def check_folder(path, *, option: str = "--out", folder: bool = False) -> None:
    """Check, before any work, that ``path`` can be written: its nearest existing ancestor
    is a folder this process may write in (the folders below it are made at write time).

    ``folder``: ``path`` itself is the output folder (``reproduce --out``), so it may exist
    (as a folder) or be made.

    Raises
    ------
    InputError
        ``--out own.csv/p.csv`` where ``own.csv`` is a file, or a folder without write
        permission, naming the option, the path and the obstacle.
    """
    out = Path(os.fspath(path))
    here = out if folder else out.parent
    probe = Path(os.path.abspath(here))
    while not probe.exists():
        if probe.is_symlink():  # a dangling link: writing through it fails
            raise InputError(f"{option} {out}: {probe} is a broken symbolic link")
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"{option} {out}: {probe} is a file, not a folder; choose a path "
                         f"in a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"{option} {out}: cannot write in the folder {probe} (permission "
                         f"denied)")


#: What a result's provenance sidecar adds to its name (``lpopt.provenance.meta_path``).
SIDECAR_SUFFIX = ".meta.json"


def is_sidecar(path) -> bool:
    """Whether ``path`` is a provenance sidecar lpopt wrote: a JSON object (at most 16 MB)
    with ``lpopt_version`` and ``code_version``."""
    try:
        p = Path(path)
        if p.stat().st_size > 16 * 2**20:
            return False
        data = json.loads(p.read_bytes())
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and "lpopt_version" in data and "code_version" in data


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file for writing that replaces ``path`` only if the block succeeds."""
    with atomic_path(path) as tmp:
        with open(tmp, mode, **kwargs) as fh:
            yield fh


_QUIET = False


def set_quiet(quiet: bool) -> None:
    """Silence every progress bar (the CLI calls this for ``--json``)."""
    global _QUIET
    _QUIET = bool(quiet)


def progress_enabled() -> bool:
    """Progress bars show only on an interactive terminal and when not silenced."""
    return not _QUIET and sys.stderr.isatty()


class _NoBar:
    """What :func:`progress` returns when no bar shows: iterates, counts nothing, imports nothing."""

    def __init__(self, iterable=None):
        self._iterable = iterable

    def __iter__(self):
        return iter(self._iterable if self._iterable is not None else ())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n=1):
        pass

    def close(self):
        pass

    def set_postfix(self, *args, **kwargs):
        pass

    def set_description(self, *args, **kwargs):
        pass


def progress(iterable=None, *, enabled: bool = True, **kwargs):
    """A tqdm progress bar on stderr, shown only when ``enabled``, on a terminal, not quiet."""

    if not (enabled and progress_enabled()):
        return _NoBar(iterable)
    kwargs.setdefault("file", sys.stderr)
    kwargs.setdefault("leave", False)
    kwargs.setdefault("dynamic_ncols", True)
    return _tqdm.tqdm(iterable, **kwargs)
