"""Process-tree helpers of the fault tests that run the CLI in a subprocess and kill it.

Linux ``/proc`` tells a process's children and whether a pid still runs; the tests start
``python -m lpopt ...`` with output to files (orphaned workers would hold a pipe open and
block the reader), wait for its worker processes, send a signal and check that no worker
outlives the run. Used by ``test_faults_workers.py`` (lpopt's own pool) and
``test_faults_dask.py`` (a Dask LocalCluster).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

#: Skip marker of the tests that find worker processes through ``/proc``.
needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(),
                                reason="needs Linux /proc to find the worker processes")


def corridor_toml(name: str, *, count: int = 30, rgbd: bool = False) -> str:
    """The paper's 4 m x 70 m corridor with ``count`` straight paths, as scenario TOML.

    30 paths take a few seconds of clause generation on 2 workers: long enough to be
    interrupted in the middle.
    """
    text = (f'name = "{name}"\n[floorplan]\nkind = "corridor"\nwidth_m = 4.0\n'
            f'length_m = 70.0\n[trajectories]\nkind = "straight"\ncount = {count}\n'
            f"clearance_m = 0.3\n")
    return text + ("[rgbd]\nenabled = true\n" if rgbd else "")


def _stat_fields(pid: int) -> list[str] | None:
    """The fields of ``/proc/PID/stat`` after the command name (state first), or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()


def stat(pid: int) -> tuple[str, int] | None:
    """(state, ppid) of a process, or None when it no longer exists."""
    fields = _stat_fields(pid)
    return None if fields is None else (fields[0], int(fields[1]))


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (0 when it is gone)."""
    fields = _stat_fields(pid)
    return 0.0 if fields is None else \
        (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def signal_masks(pid: int) -> dict:
    """SigBlk/SigIgn/SigCgt of a process, from /proc (empty when it is gone)."""
    try:
        lines = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return {}
    return {k: v.strip() for k, _, v in (ln.partition(":") for ln in lines)
            if k in ("SigBlk", "SigIgn", "SigCgt")}


def children(pid: int) -> list[int]:
    """The live (not zombie) child processes of ``pid``."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            st = stat(int(entry.name))
            if st is not None and st[1] == pid and st[0] != "Z":
                out.append(int(entry.name))
    return out


def alive(pid: int) -> bool:
    """Whether ``pid`` exists and is neither a zombie nor dead."""
    st = stat(pid)
    return st is not None and st[0] not in ("Z", "X")


def cli_env(tmp_path: Path) -> dict:
    """The environment of a CLI run under test: its own cache, no memory cap, no cluster."""
    env = dict(os.environ)
    env["LPOPT_CACHE_DIR"] = str(tmp_path / "cache")
    env.pop("LPOPT_MAX_MEMORY_GB", None)
    env.pop("LPOPT_DASK_SCHEDULER", None)
    return env


def start(cmd: list[str], tmp_path: Path, log: Path) -> subprocess.Popen:
    """Start ``cmd`` with :func:`cli_env`, stdout to /dev/null and stderr to ``log``.

    The child gets SIGINT at its default even when this process ignores it. A test run
    started in the background by a non-interactive shell (``pytest ... &``, ``nohup``)
    ignores SIGINT, exec keeps that, and Python then installs no Ctrl-C handler, so an
    interrupted run would finish with 0: right for a background job, but not the terminal
    user's Ctrl-C these tests play. Handlers (unlike SIG_IGN) reset to the default on exec.
    """
    ignored = signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    if ignored:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with open(log, "w") as err, open(os.devnull, "w") as devnull:
            return subprocess.Popen(cmd, env=cli_env(tmp_path), stdout=devnull, stderr=err)
    finally:
        if ignored:
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def wait_for_children(proc: subprocess.Popen, n: int, *, timeout_s: float,
                      poll_s: float) -> list[int]:
    """Poll until ``proc`` has ``n`` children (or ends, or ``timeout_s`` passes); its children."""
    found: list[int] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        found = children(proc.pid)
        if len(found) >= n:
            break
        time.sleep(poll_s)
    return found


def end(proc: subprocess.Popen) -> None:
    """Kill ``proc`` if it still runs and reap it (the ``finally`` of every test)."""
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def kill_all(pids) -> None:
    """SIGKILL every pid of ``pids`` still alive (a finalizer: never leave a worker behind)."""
    for p in pids:
        if alive(p):
            os.kill(p, signal.SIGKILL)


def survivors(pids, *, timeout_s: float, poll_s: float) -> list[int]:
    """The pids of ``pids`` still alive after waiting up to ``timeout_s`` for them to end."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and any(alive(p) for p in pids):
        time.sleep(poll_s)
    return [p for p in pids if alive(p)]
