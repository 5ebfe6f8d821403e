"""Child processes that import nothing from the working folder.

Python puts the current folder (or ``''``) first on ``sys.path`` of ``python -m`` and
``python -c``, so a ``scipy.py``, ``numpy.py``, ``lpopt.py`` or ``multiprocessing.py`` in the
folder a run is started from would be imported by a child process in place of the real one.
Every child lpopt starts runs isolated instead:

- the HiGHS watchdog child (:func:`child_command`) is ``python -I -c BOOT``: ``-I`` (isolated
  mode, which implies ``-P``, ``-E`` and ``-s``) leaves the working folder and ``PYTHONPATH``
  off the path, and ``BOOT`` appends the folder holding this ``lpopt`` *after* the standard
  library and site-packages, so the child imports the parent's lpopt (also when it is not
  installed) and the real numpy, scipy and highspy;
- multiprocessing's spawned processes (lpopt's own pool, Dask's ``LocalCluster`` workers and
  nannies, and multiprocessing's resource tracker) get ``-I`` on their command line and a
  ``sys.path`` without the working folder (:func:`isolate_multiprocessing`), with the folder
  holding lpopt appended last for the same reason.

:func:`isolate_multiprocessing` changes two module-level functions of the standard
library's :mod:`multiprocessing` (the only places every spawn start method, the resource
tracker and the forkserver build their command line and the child's ``sys.path``); it is
idempotent and keeps every other flag they pass on.
"""

from __future__ import annotations

import os
import sys
import threading
from multiprocessing import process, spawn, util
from pathlib import Path

__all__ = ["LPOPT_ROOT", "child_command", "clean_sys_path", "isolate_multiprocessing"]

#: The folder holding this ``lpopt`` package (the parent of its folder).
LPOPT_ROOT = str(Path(__file__).resolve().parents[1])

#: What a ``python -I -c`` child runs first: the folder holding lpopt goes last on its path.
_BOOT = "import sys; sys.path.append({root!r}); from {module} import main; sys.exit(main())"

_lock = threading.Lock()
_installed = False


def child_command(module: str, *args: str) -> list[str]:
    """The command line of a child that runs ``module.main()`` isolated from the working
    folder, with ``args`` as ``sys.argv[1:]``."""
    boot = _BOOT.format(root=LPOPT_ROOT, module=module)
    return [sys.executable, "-I", "-c", boot, *args]


def _same_dir(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


def clean_sys_path(path: list[str], *, cwd: str | None = None,
                   original_dir: str | None = None) -> list[str]:
    """``path`` without ``''`` and without the working folder (``cwd`` and the folder the
    process started in), and with :data:`LPOPT_ROOT` last when it is not already on it."""
    here = [d for d in (cwd, original_dir) if d]
    out = [p for p in path if p != "" and not any(_same_dir(p, d) for d in here)]
    if not any(_same_dir(p, LPOPT_ROOT) for p in out if p):
        out.append(LPOPT_ROOT)
    return out


def isolate_multiprocessing() -> None:
    """Make every process multiprocessing spawns from now on start isolated (see above)."""
    global _installed
    with _lock:
        if _installed:
            return
        flags = util._args_from_interpreter_flags
        preparation = spawn.get_preparation_data

        def args_from_interpreter_flags() -> list[str]:
            args = flags()
            if "-I" not in args:
                args = [a for a in args if a not in ("-E", "-s", "-P")] + ["-I"]
            return args

        def get_preparation_data(name):
            data = preparation(name)
            data["sys_path"] = clean_sys_path(list(data.get("sys_path", sys.path)),
                                              cwd=os.getcwd(),
                                              original_dir=process.ORIGINAL_DIR)
            return data

        util._args_from_interpreter_flags = args_from_interpreter_flags
        spawn.get_preparation_data = get_preparation_data
        _installed = True
