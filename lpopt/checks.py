"""The one validator of each parameter that several layers take: cover factor, probability,
and the memory budget (:func:`check_memory`, overridable by ``LPOPT_MAX_MEMORY_GB``).

Every function returns the value normalised (a Python ``int`` or ``float``) or raises
:class:`~lpopt.errors.InputError` with a message naming the parameter, the requirement and
the value, so the same bad value reads the same wherever it enters.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import numbers
import os

from .errors import InputError

__all__ = ["check_cover_n", "check_probability", "MAX_COVER_N", "COVER_N_LIMIT",
           "MAX_MEMORY_ENV", "max_workers", "check_workers", "MAX_STEPS_ENV", "MAX_STEPS",
           "check_work",
           "available_memory_bytes", "check_memory", "format_bytes"]

#: The largest cover factor the command line takes (``--cover``): n = 10^6 already asks
#: every clause for a million landmarks (capped at the clause size).
MAX_COVER_N = 10**6
#: The largest count :func:`check_cover_n` accepts: 2^53, the last integer float64 holds
#: exactly; beyond it counts overflow int64 arrays. (:func:`lpopt.zeta.zeta` takes n far
#: beyond any clause size, so the library bound is not :data:`MAX_COVER_N`.)
COVER_N_LIMIT = 2**53


def check_cover_n(value, name: str = "cover_n") -> int:
    """A cover factor (or any count that must be an integer >= 1), as an ``int``.

    Integral floats (``3.0``) are accepted; booleans, fractions, NaN, infinities, values
    below 1 and values above :data:`COVER_N_LIMIT` are not.

    >>> check_cover_n(3)
    3
    >>> check_cover_n(0)
    Traceback (most recent call last):
    ...
    lpopt.errors.InputError: cover_n (the cover factor n) must be an integer >= 1; got 0
    >>> check_cover_n(10**20)
    Traceback (most recent call last):
    ...
    lpopt.errors.InputError: cover_n (the cover factor n) must be at most 9007199254740992; got 100000000000000000000
    """
    label = f"{name} (the cover factor n)" if name == "cover_n" else name
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{label} must be an integer >= 1; got {value!r}")
    if not isinstance(value, numbers.Integral):
        if not math.isfinite(float(value)) or not float(value).is_integer():
            raise InputError(f"{label} must be an integer >= 1; got {value!r}")
        value = int(value)
    if value < 1:
        raise InputError(f"{label} must be an integer >= 1; got {value!r}")
    if value > COVER_N_LIMIT:
        raise InputError(f"{label} must be at most {COVER_N_LIMIT}; got {value!r}")
    return int(value)


def check_probability(value, name: str, *, upper_open: bool = False) -> float:
    """A probability in [0, 1] (or [0, 1) with ``upper_open``), as a ``float``; NaN rejected.

    >>> check_probability(0.4, "miss_prob")
    0.4
    >>> check_probability(1.0, "confidence", upper_open=True)
    Traceback (most recent call last):
    ...
    lpopt.errors.InputError: confidence must be a probability in [0, 1); got 1.0
    """
    interval = "[0, 1)" if upper_open else "[0, 1]"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a probability in {interval}; got {value!r}")
    p = float(value)
    ok = 0.0 <= p < 1.0 if upper_open else 0.0 <= p <= 1.0  # both False for NaN
    if not ok:
        raise InputError(f"{name} must be a probability in {interval}; got {value!r}")
    return p


#: Worker processes per CPU at most (:func:`max_workers`).
WORKERS_PER_CPU = 4


def max_workers() -> int:
    """The most worker processes a run may start: 4 per CPU of this machine (at least 4).

    More processes than that only compete for the same cores, and each spawned worker holds
    its own interpreter, libraries and arrays (about 150 MB), so a typo such as
    ``--workers 1000`` would exhaust memory instead of running faster.
    """
    return WORKERS_PER_CPU * max(os.cpu_count() or 1, 1)


def check_workers(value, name: str = "--workers") -> int:
    """A number of worker processes, 1 to :func:`max_workers`, as an ``int``.

    >>> check_workers(2)
    2
    >>> check_workers(0)
    Traceback (most recent call last):
    ...
    lpopt.errors.InputError: --workers must be an integer >= 1; got 0
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise InputError(f"{name} must be an integer >= 1; got {value!r}")
    cap = max_workers()
    if value > cap:
        raise InputError(f"{name} must be at most {cap} ({WORKERS_PER_CPU} per CPU of the "
                         f"{os.cpu_count() or 1} on this machine: more only compete for them, "
                         f"and each holds its own copy of the arrays); got {value}")
    return int(value)


#: Environment variable that sets the most EKF steps a run may plan (:func:`check_work`).
MAX_STEPS_ENV = "LPOPT_MAX_STEPS"
#: The default of :data:`MAX_STEPS_ENV`: 10^9 EKF steps, about an hour of one core (verify's
#: Monte Carlo measured about 4 microseconds per run and step: 2000 runs of 1314 steps in
#: 10 s); ``verify --runs 10^9`` on the corridor would have run for about 15 years.
MAX_STEPS = 10**9


def _positive_env(name: str, unit: str) -> float | None:
    """The positive finite number environment variable ``name`` holds (None when unset or
    blank); anything else is an InputError naming the variable, the unit and the text."""
    text = os.environ.get(name, "").strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"environment variable {name} must be a positive number of {unit}; "
                         f"got {text!r}")
    return value


def check_work(parts: list[tuple[str, float]], what: str) -> None:
    """Refuse a job whose EKF steps would run for hours, before starting it.

    The CPU counterpart of :func:`check_memory`, with the same stop line: ``parts`` are
    ``(description, steps)``, each described by the parameters that set it; above
    ``LPOPT_MAX_STEPS`` (default :data:`MAX_STEPS`) one InputError line names the largest
    part, its parameters and the estimate, and how to raise the limit.
    """
    total = float(sum(n for _, n in parts))
    limit = _positive_env(MAX_STEPS_ENV, "EKF steps")
    if limit is not None:
        source = f"{MAX_STEPS_ENV} = {os.environ[MAX_STEPS_ENV].strip()}"
    else:
        limit, source = float(MAX_STEPS), f"the default limit ({MAX_STEPS_ENV})"
    if total <= limit:
        return
    desc, n = max(parts, key=lambda p: p[1])
    raise InputError(f"{what} would run about {total:.3g} EKF steps, more than the {limit:.3g} "
                     f"of {source}: {desc} make about {n:.3g}; reduce them or set "
                     f"{MAX_STEPS_ENV}")


#: Environment variable that sets the memory lpopt may plan to use, in GB (10^9 bytes),
#: instead of what the machine has available.
MAX_MEMORY_ENV = "LPOPT_MAX_MEMORY_GB"


def available_memory_bytes() -> int | None:
    """The memory lpopt may use, in bytes: ``LPOPT_MAX_MEMORY_GB`` when set, else what the
    machine has available (``MemAvailable`` of ``/proc/meminfo``, else free physical pages
    from :func:`os.sysconf`); None when it cannot be told.

    Raises
    ------
    InputError
        ``LPOPT_MAX_MEMORY_GB`` is set but not a positive number.
    """
    gb = _positive_env(MAX_MEMORY_ENV, "GB")
    if gb is not None:
        return int(gb * 1e9)
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def format_bytes(n: float) -> str:
    """``n`` bytes in the largest fitting binary unit.

    >>> format_bytes(3 * 2**40)
    '3.0 TiB'
    """
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} B"


def check_memory(parts: list[tuple[str, float]], what: str) -> None:
    """Refuse a job whose big arrays would not fit in memory, before allocating them.

    Parameters
    ----------
    parts : list of (description, bytes)
        The estimated size of each big array (or working set), described by the parameters
        that set it.
    what : str
        The job ("the environment", "clause generation").

    Raises
    ------
    InputError
        The sum exceeds :func:`available_memory_bytes`; one line naming the largest part,
        its parameters and the estimate, and how to override the limit.
    """
    total = float(sum(b for _, b in parts))
    limit = available_memory_bytes()
    if limit is None or total <= limit:
        return
    desc, size = max(parts, key=lambda p: p[1])
    source = (f"{MAX_MEMORY_ENV} = {os.environ[MAX_MEMORY_ENV].strip()}"
              if os.environ.get(MAX_MEMORY_ENV, "").strip() else "available on this machine")
    raise InputError(f"{what} would need about {format_bytes(total)} of memory, more than the "
                     f"{format_bytes(limit)} {source}: {desc} take about {format_bytes(size)}; "
                     f"reduce them or set {MAX_MEMORY_ENV}")


def release_free_memory() -> None:
    """Hand the heap memory freed so far back to the operating system (glibc ``malloc_trim``).

    Building an environment allocates and frees many mid-sized arrays (a path planner's
    per-start search trees); glibc keeps the freed heap mapped, so the process's resident
    memory stays at its peak. Calling this before clause generation starts its workers
    returns it (measured: 347 MB -> 121 MB after 300 room-to-room paths on an 8k-candidate
    office). A no-op where glibc is not the allocator.
    """
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        trim = libc.malloc_trim
    except (OSError, AttributeError):
        return
    trim(0)
