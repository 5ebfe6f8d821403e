"""Issue 13: a clause generation interrupted on a Dask cluster leaves no partial output and
no running tasks; one on a LocalCluster it started leaves no worker process.

A LocalCluster started here stands for a real cluster: ``lpopt coverage --scheduler
ADDRESS`` runs on it in a subprocess and is interrupted (SIGTERM as batch schedulers send,
SIGINT as Ctrl-C) while its tasks run; the scheduler must then forget every task of the run
and its workers stop executing, and the output folder stays empty.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")

from lpopt.coverage import build_coverage  # noqa: E402
from lpopt.scenario import load_scenario, with_sensors  # noqa: E402

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(),
                                reason="needs Linux /proc to find the worker processes")

SCENARIO = """\
name = "corridor30"
[floorplan]
kind = "corridor"
width_m = 4.0
length_m = 70.0
[trajectories]
kind = "straight"
count = 30
clearance_m = 0.3
[rgbd]
enabled = true
"""


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cl, distributed.Client(cl) as c:
        yield cl, c


def _n_tasks(client) -> int:
    return client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))


def _n_executing(client) -> int:
    counts = client.run(lambda dask_worker: len(dask_worker.state.executing))
    return sum(counts.values())


def _wait_idle(client, timeout_s: float = 60.0) -> tuple[int, int]:
    deadline = time.monotonic() + timeout_s
    state = (_n_tasks(client), _n_executing(client))
    while time.monotonic() < deadline and state != (0, 0):
        time.sleep(0.2)
        state = (_n_tasks(client), _n_executing(client))
    return state


def test_keyboard_interrupt_cancels_every_task(cluster, monkeypatch):
    cl, client = cluster
    scen = with_sensors(load_scenario("corridor"), True).replace(trajectories={"count": 30})
    import lpopt.coverage as coverage

    calls = []

    def interrupted(self, *args, **kwargs):
        calls.append(1)
        raise KeyboardInterrupt

    monkeypatch.setattr(coverage.RowMerger, "add", interrupted)
    with pytest.raises(KeyboardInterrupt):
        build_coverage(scen, scheduler=cl.scheduler_address, chunk_steps=200,
                       show_progress=False)
    assert calls == [1]
    assert _wait_idle(client) == (0, 0), "tasks left on the cluster after the interrupt"


def _env(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env["LPOPT_CACHE_DIR"] = str(tmp_path / "cache")
    env.pop("LPOPT_MAX_MEMORY_GB", None)
    env.pop("LPOPT_DASK_SCHEDULER", None)
    return env


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_interrupted_cli_run_leaves_no_output_and_no_task(tmp_path, cluster, sig):
    cl, client = cluster
    scenario = tmp_path / "corridor30.toml"
    scenario.write_text(SCENARIO)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    log = tmp_path / "stderr.txt"
    cmd = [sys.executable, "-m", "lpopt", "coverage", str(scenario), "--scheduler",
           cl.scheduler_address, "--out", str(out_dir / "c.npz"), "--json"]
    with open(log, "w") as err, open(os.devnull, "w") as devnull:
        proc = subprocess.Popen(cmd, env=_env(tmp_path), stdout=devnull, stderr=err)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if _n_executing(client) > 0:
                break
            time.sleep(0.1)
        assert proc.poll() is None, f"the run ended before it could be interrupted: " \
                                    f"{log.read_text()}"
        assert _n_executing(client) > 0, "no task of the run ever executed"
        os.kill(proc.pid, sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    stderr = log.read_text()
    assert proc.returncode == (143 if sig == signal.SIGTERM else 1), stderr
    assert "Traceback" not in stderr, stderr
    assert sorted(p.name for p in out_dir.iterdir()) == [], "partial output left behind"
    assert _wait_idle(client) == (0, 0), "tasks left on the cluster after the interrupt"


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                text = (entry / "stat").read_text()
            except OSError:
                continue
            fields = text[text.rindex(")") + 2:].split()
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return text[text.rindex(")") + 2:].split()[0] not in ("Z", "X")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_local_cluster_workers_end_with_the_run(tmp_path, sig, request):
    scenario = tmp_path / "corridor30.toml"
    scenario.write_text(SCENARIO)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    log = tmp_path / "stderr.txt"
    cmd = [sys.executable, "-m", "lpopt", "coverage", str(scenario), "--scheduler", "local",
           "--workers", "2", "--out", str(out_dir / "c.npz"), "--json"]
    with open(log, "w") as err, open(os.devnull, "w") as devnull:
        proc = subprocess.Popen(cmd, env=_env(tmp_path), stdout=devnull, stderr=err)
    workers: list[int] = []

    def _cleanup():
        for p in workers:
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    request.addfinalizer(_cleanup)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            workers = _children(proc.pid)
            if len(workers) >= 2:
                break
            time.sleep(0.1)
        assert len(workers) >= 2, f"no worker processes appeared: {log.read_text()}"
        time.sleep(3.0)  # let them start and take tasks
        assert proc.poll() is None, "the run ended before it could be interrupted"
        workers = _children(proc.pid)
        os.kill(proc.pid, sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if sig == signal.SIGTERM:
        assert proc.returncode == 143, log.read_text()
        assert "Traceback" not in log.read_text()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.1)
    left = [p for p in workers if _alive(p)]
    assert not left, f"Dask worker processes {left} outlived the run ({sig.name})"
    assert sorted(p.name for p in out_dir.iterdir()) == [], "partial output left behind"
