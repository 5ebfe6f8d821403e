"""What every walk kind shares: the sampling modes, the repeat warning, the memory unit.

``[trajectories] sampling`` is ``"default"`` (each generator's own design) or ``"iid"``
(independent draws from its marginal distribution; docs/model.md, "Sampling").
"""

from __future__ import annotations

import logging

from ...errors import InputError

__all__ = ["SAMPLING_MODES", "check_sampling", "repeat_warning", "BYTES_PER_STEP"]

log = logging.getLogger(__name__)

#: Bytes per trajectory step while the paths are built and held (x, y, theta, v, omega and
#: the generators' temporaries; measured: about 50 B).
BYTES_PER_STEP = 64

#: Values of ``sampling`` (``[trajectories] sampling``): the generator's own design, or
#: independent draws from its marginal distribution.
SAMPLING_MODES = ("default", "iid")


def check_sampling(sampling) -> str:
    """``sampling`` checked: ``"default"`` or ``"iid"``.

    ``"default"`` is each generator's own design (evenly spread offsets, a shared pool of
    start cells, every lane route once before any repeats). ``"iid"`` makes every path an
    independent draw from the generator's marginal distribution, so that N paths are N
    independent, identically distributed samples (what a binomial confidence bound on the
    fraction of covered paths assumes); docs/model.md, "Sampling".

    Raises
    ------
    InputError
        Any other value, naming it.
    """
    if sampling not in SAMPLING_MODES:
        raise InputError(f"sampling must be one of {list(SAMPLING_MODES)}, got {sampling!r}")
    return str(sampling)


def repeat_warning(n_paths: int, n_routes: int, what: str) -> None:
    """Warn that ``n_paths`` trajectories repeat ``n_routes`` distinct routes exactly."""
    if n_routes and n_paths > n_routes:
        log.warning("%s: %d paths from %d routes (each walked %.3g times on average); "
                    "identical paths give identical clauses", what, n_paths, n_routes,
                    n_paths / n_routes)
