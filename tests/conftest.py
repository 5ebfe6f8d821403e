"""Fixtures shared by the test files; the plain helpers are in ``_helpers.py``.

The fast lane is ``pytest -m "not slow" -n auto`` (every module of lpopt, in under three
minutes on two cores); the README's command (``.ci/run``) runs every test. A test marked
``slow`` has a cheaper test of the same property in the fast lane (its comment says which).

Expensive builds that several files read and none changes are session fixtures here: each
xdist worker builds one once.
"""

from __future__ import annotations

import os

import pytest
from _helpers import EXAMPLE_PLAN

from lpopt.geometry import load_geojson
from lpopt.scenario import build_environment


@pytest.fixture(scope="session")
def example_plan():
    """The example office of ``experiments/example_plan.geojson`` (a FloorPlan)."""
    return load_geojson(EXAMPLE_PLAN)


@pytest.fixture(scope="session")
def willow_env():
    """The built-in ``willow`` scenario's environment (plan, candidates, trajectories)."""
    return build_environment("willow")


@pytest.fixture()
def cache_env(tmp_path) -> dict:
    """This process's environment with a cache folder of the test's own."""
    return {**os.environ, "LPOPT_CACHE_DIR": str(tmp_path / "cache")}
