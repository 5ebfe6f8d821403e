"""Deferred heavy imports: numba kernels compiled on first call, modules imported on first use.

A command that never runs compiled code should not pay for importing numba (about 1 s), and
one that shows no progress bar should not import tqdm's notebook machinery (about 0.3 s).

- :func:`njit` is ``numba.njit`` with the import of numba deferred to the first call of any
  kernel decorated with it. At that moment every lazy kernel becomes a real numba
  dispatcher (same Python function, same options, so ``cache=True`` finds the same cache
  entries) and replaces the placeholder wherever an ``lpopt`` module (or the kernel's own
  module) holds it: a kernel that calls another kernel finds a numba dispatcher in its
  globals, as numba requires. Kernels are module-level functions: a kernel that calls a
  lazy kernel held in a closure variable would not see the dispatcher.
- :func:`module` returns a stand-in that imports the named module on first attribute access.
"""

from __future__ import annotations

import functools
import importlib
import sys
import threading

__all__ = ["njit", "module", "numba_loaded", "run_small"]

_LOCK = threading.RLock()
_INTERPRET = threading.local()
_PENDING: list["LazyKernel"] = []
_READY = False


class LazyKernel:
    """A numba kernel that is not compiled yet: the first call turns every one into numba's."""

    def __init__(self, py_func, options: dict):
        self.py_func = py_func
        self.options = options
        self.dispatcher = None
        functools.update_wrapper(self, py_func)

    def __call__(self, *args, **kwargs):
        if getattr(_INTERPRET, "on", False):
            return self.py_func(*args, **kwargs)
        if self.dispatcher is None:
            _materialise()
        return self.dispatcher(*args, **kwargs)

    def __repr__(self) -> str:
        return f"<lazy numba kernel {self.py_func.__module__}.{self.py_func.__qualname__}>"


def _materialise() -> None:
    """Import numba, make every pending kernel a dispatcher, rebind the placeholders."""
    global _READY
    with _LOCK:
        if _READY:
            return
        import numba  # the deferred import this module exists for

        mapping = {}
        for lazy in _PENDING:
            lazy.dispatcher = numba.njit(**lazy.options)(lazy.py_func)
            mapping[id(lazy)] = lazy.dispatcher
        # Rebind in every lpopt module (the defining one and those that imported the name):
        # numba resolves the kernels a kernel calls through its module's globals.
        homes = {lazy.py_func.__module__ for lazy in _PENDING}
        for name, mod in list(sys.modules.items()):
            if mod is None or not (name == "lpopt" or name.startswith("lpopt.")
                                   or name in homes):
                continue
            namespace = getattr(mod, "__dict__", {})
            for key, value in list(namespace.items()):
                if isinstance(value, LazyKernel) and id(value) in mapping:
                    namespace[key] = mapping[id(value)]
        _PENDING.clear()
        _READY = True


def njit(**options):
    """``numba.njit(**options)`` whose numba import waits for the first kernel call.

    Only the keyword form is supported (``@njit(cache=True)``). After the first call in the
    process, the decorator returns numba's dispatcher directly.
    """

    def wrap(fn):
        with _LOCK:
            if _READY:
                return sys.modules["numba"].njit(**options)(fn)
            lazy = LazyKernel(fn, dict(options))
            _PENDING.append(lazy)
            return lazy

    return wrap


def run_small(kernel, *args, small: bool):
    """Call ``kernel``; when ``small`` and numba is not loaded yet, run its Python source
    instead (the same code, interpreted, kernels it calls too): importing numba and
    loading the compiled code from its cache takes about 1-2 s, more than the interpreter
    needs for a small input. The answer is the same either way."""
    if not small or numba_loaded() or not isinstance(kernel, LazyKernel):
        return kernel(*args)
    _INTERPRET.on = True
    try:
        return kernel.py_func(*args)
    finally:
        _INTERPRET.on = False


def numba_loaded() -> bool:
    """Whether numba has been imported in this process."""
    return "numba" in sys.modules


class _LazyModule:
    def __init__(self, name: str):
        self._name = name
        self._mod = None

    def __getattr__(self, attr):
        if self._mod is None:
            self._mod = importlib.import_module(self._name)
        return getattr(self._mod, attr)


def module(name: str):
    """A stand-in for module ``name`` that imports it on first attribute access."""
    return _LazyModule(name)
