"""Issue 29, cause 1: no child process imports code from the working folder.

Every child-process path is run from a folder holding hostile ``scipy.py``, ``numpy.py``,
``lpopt.py``, ``multiprocessing.py`` and ``distributed.py`` (each writes a ``PWNED-*``
marker when imported): the HiGHS watchdog child, lpopt's own process pool (with its
multiprocessing resource tracker) and a Dask ``LocalCluster``'s workers. The parent is
started as users start it (the ``lpopt`` console script), or, for the pool and Dask, as a
script that puts ``''`` (the working folder) first on its own ``sys.path`` after importing
lpopt, so that only a child that trusts that path would import the hostile files.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from lpopt import _isolate

HOSTILE = ("scipy", "numpy", "lpopt", "multiprocessing", "distributed")
LPOPT = Path(sys.executable).with_name("lpopt")


@pytest.fixture
def hostile(tmp_path, monkeypatch):
    folder = tmp_path / "hostile"
    folder.mkdir()
    for name in HOSTILE:
        (folder / f"{name}.py").write_text(
            f"open({str(folder / ('PWNED-' + name))!r}, 'w').write('x')\n")
    env = dict(os.environ, LPOPT_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("PYTHONPATH", None)
    return folder, env


def _pwned(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob("PWNED-*"))


@pytest.mark.skipif(not LPOPT.exists(), reason="needs the lpopt console script")
def test_highs_watchdog_child_is_isolated(hostile):
    folder, env = hostile
    proc = subprocess.run([str(LPOPT), "solve", "scp41", "--method", "highs", "--time-limit",
                           "60", "--option", "watchdog=true", "--json"],
                          cwd=folder, env=env, capture_output=True, text=True, timeout=120)
    assert _pwned(folder) == [], proc.stderr
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    # the answer came from the child (not a fallback): scp41's optimum is 429
    assert out["status"] == "OPTIMAL" and out["objective"] == 429


_PROBE = textwrap.dedent("""
    import sys
    CODE = ("__import__('numpy').__file__, __import__('scipy').__file__, "
            "__import__('lpopt').__file__")
    if __name__ == "__main__":
        sys.path.pop(0)                      # the probe's own folder
        import distributed                   # the parent's imports are the real ones
        from lpopt.cluster import dask_client, process_pool
        sys.path.insert(0, "")               # now the working folder is first
        if sys.argv[1] == "pool":
            with process_pool(2) as pool:
                print(repr(pool.submit(eval, CODE).result()))
        else:
            with dask_client("local", workers=1) as client:
                print(repr(client.submit(eval, CODE, pure=False).result()))
""")


@pytest.mark.parametrize("engine", ["pool", "dask"])
def test_pool_and_dask_workers_are_isolated(hostile, tmp_path, engine):
    folder, env = hostile
    probe = tmp_path / "probe.py"
    probe.write_text(_PROBE)
    proc = subprocess.run([sys.executable, str(probe), engine], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=120)
    assert _pwned(folder) == [], proc.stderr[-2000:]
    assert proc.returncode == 0, proc.stderr[-2000:]
    files = eval(proc.stdout.strip().splitlines()[-1])  # noqa: S307 - our own repr
    assert all(str(folder) not in f for f in files), files
    assert files[2] == str(Path(_isolate.LPOPT_ROOT) / "lpopt" / "__init__.py")


@pytest.mark.slow  # the pool's workers: test_pool_and_dask_workers_are_isolated[pool]
@pytest.mark.skipif(not LPOPT.exists(), reason="needs the lpopt console script")
def test_coverage_workers_are_isolated(hostile):
    folder, env = hostile
    (folder / "s.toml").write_text(
        'name = "iso"\n[floorplan]\nkind = "corridor"\nwidth_m = 4.0\nlength_m = 12.0\n'
        '[trajectories]\nkind = "straight"\ncount = 2\nclearance_m = 0.3\n')
    proc = subprocess.run([str(LPOPT), "coverage", "s.toml", "--workers", "2", "--out",
                           "c.npz"], cwd=folder, env=env, capture_output=True, text=True,
                          timeout=120)
    assert _pwned(folder) == [], proc.stderr[-2000:]
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (folder / "c.npz").exists()


def test_clean_sys_path_drops_the_working_folder(tmp_path):
    root = _isolate.LPOPT_ROOT
    path = ["", str(tmp_path), "/usr/lib/python3.11", str(tmp_path / "x")]
    out = _isolate.clean_sys_path(path, cwd=str(tmp_path), original_dir=str(tmp_path))
    assert out == ["/usr/lib/python3.11", str(tmp_path / "x"), root]
    # the folder holding lpopt stays where it was when it is on the path already
    assert _isolate.clean_sys_path([root, "/a"], cwd=str(tmp_path)) == [root, "/a"]


def test_child_command_is_isolated():
    cmd = _isolate.child_command("lpopt.solvers._highs_child", "123")
    assert cmd[0] == sys.executable and cmd[1] == "-I" and cmd[-1] == "123"
    assert "-m" not in cmd
