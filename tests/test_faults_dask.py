"""Issue 13: a clause generation interrupted on a Dask cluster leaves no partial output and
no running tasks; one on a LocalCluster it started leaves no worker process.

A LocalCluster started here stands for a real cluster: ``lpopt coverage --scheduler
ADDRESS`` runs on it in a subprocess and is interrupted (SIGTERM as batch schedulers send,
SIGINT as Ctrl-C) while its tasks run; the scheduler must then forget every task of the run
and its workers stop executing, and the output folder stays empty.
"""

from __future__ import annotations

import signal
import sys
import time

import _proc
import pytest

distributed = pytest.importorskip("distributed")

from lpopt.coverage import build_coverage  # noqa: E402
from lpopt.scenario import load_scenario, with_sensors  # noqa: E402

pytestmark = _proc.needs_proc

# 200 paths: the run is interrupted as soon as one of its tasks executes, and with 30 (a few
# seconds of work) a loaded machine could let the run finish between that check and the
# signal (seen once: SIGINT arrived after the last task, exit 0)
SCENARIO = _proc.corridor_toml("corridor200", count=200, rgbd=True)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0",
                                  scheduler_kwargs={"dashboard": False}) as cl, distributed.Client(cl) as c:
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


# slow: SIGINT (Ctrl-C) takes the same path as SIGTERM, which stays in the fast lane
@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGINT,
                                                              marks=pytest.mark.slow)],
                         ids=["SIGTERM", "SIGINT"])
def test_interrupted_cli_run_leaves_no_output_and_no_task(tmp_path, cluster, sig):
    cl, client = cluster
    scenario = tmp_path / "corridor200.toml"
    scenario.write_text(SCENARIO)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    log = tmp_path / "stderr.txt"
    cmd = [sys.executable, "-m", "lpopt", "coverage", str(scenario), "--scheduler",
           cl.scheduler_address, "--out", str(out_dir / "c.npz"), "--json"]
    proc = _proc.start(cmd, tmp_path, log)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if _n_executing(client) > 0:
                break
            time.sleep(0.1)
        assert proc.poll() is None, f"the run ended before it could be interrupted: " \
                                    f"{log.read_text()}"
        assert _n_executing(client) > 0, "no task of the run ever executed"
        masks = _proc.signal_masks(proc.pid)  # to tell, if it fails, whether the signal was ignored
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        _proc.end(proc)
    stderr = log.read_text()
    assert proc.returncode == (143 if sig == signal.SIGTERM else 1), \
        f"{stderr}\nsignal masks of the run when signalled: {masks}; output: " \
        f"{sorted(p.name for p in out_dir.iterdir())}"
    assert "Traceback" not in stderr, stderr
    assert sorted(p.name for p in out_dir.iterdir()) == [], "partial output left behind"
    assert _wait_idle(client) == (0, 0), "tasks left on the cluster after the interrupt"


# slow: a LocalCluster's 2 workers and nannies started for each signal (25-30 s of CPU);
# the fast lane interrupts a Dask run with SIGTERM (test_interrupted_cli_run_leaves_no_
# output_and_no_task) and kills lpopt's pool's parent with SIGKILL (test_faults_workers.py)
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_local_cluster_workers_end_with_the_run(tmp_path, sig, request):
    scenario = tmp_path / "corridor200.toml"
    scenario.write_text(SCENARIO)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    log = tmp_path / "stderr.txt"
    cmd = [sys.executable, "-m", "lpopt", "coverage", str(scenario), "--scheduler", "local",
           "--workers", "2", "--out", str(out_dir / "c.npz"), "--json"]
    proc = _proc.start(cmd, tmp_path, log)
    workers: list[int] = []
    request.addfinalizer(lambda: _proc.kill_all(workers))
    try:
        workers = _proc.wait_for_children(proc, 2, timeout_s=180, poll_s=0.1)
        assert len(workers) >= 2, f"no worker processes appeared: {log.read_text()}"
        time.sleep(3.0)  # let them start and take tasks
        assert proc.poll() is None, "the run ended before it could be interrupted"
        workers = _proc.children(proc.pid)  # every worker started by now
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        _proc.end(proc)
    if sig == signal.SIGTERM:
        assert proc.returncode == 143, log.read_text()
        assert "Traceback" not in log.read_text()
    left = _proc.survivors(workers, timeout_s=30, poll_s=0.1)
    assert not left, f"Dask worker processes {left} outlived the run ({sig.name})"
    assert sorted(p.name for p in out_dir.iterdir()) == [], "partial output left behind"
