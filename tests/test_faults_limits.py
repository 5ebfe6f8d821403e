"""Issue 11, class 6: values that pass validation and then blow up become one error line.

Each case runs where a crash would do harm in a subprocess with an address-space limit, so
that the code before the fix fails the test (a MemoryError traceback) instead of filling
the machine's memory.
"""

from __future__ import annotations

import json
import os

import pytest
from _helpers import one_error_line, run_cli, run_process

from lpopt.checks import (
    COVER_N_LIMIT,
    MAX_COVER_N,
    MAX_MEMORY_ENV,
    available_memory_bytes,
    check_cover_n,
)
from lpopt.config import CameraConfig, NoiseConfig, RgbdConfig
from lpopt.errors import InputError
from lpopt.orlib import read_orlib
from lpopt.scenario import load_scenario
from lpopt.solvers import METHODS

try:
    import resource
except ImportError:  # pragma: no cover - not on Linux
    resource = None

#: Address-space limit of the subprocesses [bytes]: far below any of the estimates.
_AS_LIMIT = 6 * 2**30


def _limit():
    if resource is not None:
        resource.setrlimit(resource.RLIMIT_AS, (_AS_LIMIT, _AS_LIMIT))


def _limited(args, tmp_path, env_extra=None):
    """``lpopt ARGS`` in a real process under the address-space limit, in ``tmp_path``."""
    env = {k: v for k, v in os.environ.items() if k != MAX_MEMORY_ENV}
    env["LPOPT_CACHE_DIR"] = str(tmp_path / "cache")
    return run_process(*args, env=env, env_extra=env_extra, cwd=tmp_path, timeout=120,
                       preexec_fn=_limit)


# --- an OR-Library header with m = 1e11 --------------------------------------------------

@pytest.mark.parametrize("name, text", [
    ("scphuge.txt", "100000000000 3\n1 1 1\n1 1\n"),
    ("railhuge.txt", "100000000000 2\n1 1 1\n1 1 2\n"),
    ("scpwide.txt", "1 100000000000\n1 1 1\n"),
])
def test_huge_orlib_header_is_one_line(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=name):
        read_orlib(tmp_path / name)
    line = one_error_line(_limited(["solve", name], tmp_path))
    assert name in line


# --- lpopt solve --cover 99999999999999999999 ---------------------------------------------

def test_huge_cover_is_one_line(tmp_path):
    line = one_error_line(_limited(["solve", "scp41", "--cover", "99999999999999999999"],
                                   tmp_path))
    assert "--cover" in line and str(MAX_COVER_N) in line


def test_check_cover_n_upper_bound():
    assert check_cover_n(COVER_N_LIMIT) == COVER_N_LIMIT
    with pytest.raises(InputError, match="cover_n .* at most"):
        check_cover_n(10**20)
    with pytest.raises(InputError, match="cover_n"):
        check_cover_n(1e300)


# --- scenarios whose arrays cannot fit ---------------------------------------------------

# values inside each key's range (issue 29: count <= 10^6, length_m <= 10 km) whose arrays
# still exceed the limit: 10^6 corridor paths are 1.2e9 steps (75 GB); 100 paths of 10 km
# are 1.7e7 steps (1.1 GB)
@pytest.mark.parametrize("section, key, value, limit_gb", [
    ("trajectories", "count", "1000000", "4"),
    ("floorplan", "length_m", "1e4", "0.5"),
    ("robot", "ts_s", "1e-6", "4"),
])
def test_scenario_too_big_for_memory_is_one_line(tmp_path, section, key, value, limit_gb):
    scen = tmp_path / "big.toml"
    scen.write_text(f'name = "big"\n[{section}]\n{key} = {value}\n')
    line = one_error_line(_limited(["coverage", scen, "--out", "c.npz"], tmp_path,
                                   env_extra={MAX_MEMORY_ENV: limit_gb}))
    assert key in line and ("GiB" in line or "MiB" in line) and MAX_MEMORY_ENV in line, line
    assert not (tmp_path / "c.npz").exists()


def test_memory_limit_variable(monkeypatch):
    monkeypatch.setenv(MAX_MEMORY_ENV, "2.5")
    assert available_memory_bytes() == int(2.5e9)
    monkeypatch.setenv(MAX_MEMORY_ENV, "lots")
    with pytest.raises(InputError, match=MAX_MEMORY_ENV):
        available_memory_bytes()
    monkeypatch.delenv(MAX_MEMORY_ENV)
    assert available_memory_bytes() is None or available_memory_bytes() > 0


# --- noise of 1e-300 or 1e300 ------------------------------------------------------------

@pytest.mark.parametrize("cls, key", [
    (NoiseConfig, "sigma_a"), (NoiseConfig, "sigma_alpha"),
    (NoiseConfig, "encoder_sigma_right_rad"), (NoiseConfig, "encoder_sigma_left_rad"),
    (CameraConfig, "sigma_x_m"), (CameraConfig, "sigma_y_m"), (CameraConfig, "sigma_theta_deg"),
    (RgbdConfig, "sigma_rho_m"), (RgbdConfig, "sigma_angle_deg"),
])
@pytest.mark.parametrize("value", [1e-300, 1e300])
def test_absurd_noise_names_the_key(cls, key, value):
    with pytest.raises(InputError, match=rf"\[{cls.SECTION}\] {key} must be"):
        cls(**{key: value})


def test_absurd_noise_in_a_scenario_file(tmp_path):
    scen = tmp_path / "noisy.toml"
    scen.write_text('name = "noisy"\n[noise]\nsigma_a = 1e-300\n')
    with pytest.raises(InputError, match=r"\[noise\] sigma_a"):
        load_scenario(scen)


# --- a failing ilp under --json ----------------------------------------------------------

def _boom(problem, **kwargs):
    raise RuntimeError("solver exploded\nsecond line of the message")


@pytest.fixture()
def exploding_ilp():
    """``METHODS["ilp"]`` raises a two-line RuntimeError while the test runs."""
    entry = METHODS["ilp"]
    func = entry.func
    object.__setattr__(entry, "func", _boom)  # a frozen registry entry, restored below
    try:
        yield
    finally:
        object.__setattr__(entry, "func", func)


@pytest.mark.parametrize("verbose", [False, True])
def test_failing_ilp_prints_no_traceback(tmp_path, verbose, exploding_ilp):
    args = (["-vv"] if verbose else []) + ["solve", "scp41", "--method", "ilp", "--json"]
    res = run_cli(*args, cwd=tmp_path)
    assert res.returncode == 1, res.stderr
    payload = json.loads(res.stdout)
    assert payload["status"].lower() == "error"
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("ERROR")]
    assert len(errors) == 1 and "solver exploded second line" in errors[0], res.stderr
    if verbose:
        assert "Traceback" in res.stderr  # the traceback is there at debug level
    else:
        assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
