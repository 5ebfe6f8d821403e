"""Issue 11, class 5: clause-generation workers end when their parent ends, however it ends.

``lpopt coverage SCENARIO --workers 2`` is started in a subprocess, killed (SIGTERM, as
``timeout`` and batch schedulers send, or SIGKILL) once its worker processes exist; no
worker may outlive it, no output file (and no temp file) may be left, and a re-run must
give the same arrays as an uninterrupted run.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import _proc
import numpy as np
import pytest

pytestmark = _proc.needs_proc

# The paper's corridor with 30 of its 100 paths: a few seconds of clause generation on 2
# workers, long enough to be interrupted in the middle.
SCENARIO = _proc.corridor_toml("corridor40")


def _command(scenario: Path, out: Path) -> list[str]:
    return [sys.executable, "-m", "lpopt", "coverage", str(scenario), "--workers", "2",
            "--out", str(out), "--json"]


def _arrays(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        # the digest covers the meta, whose runtime_s differs between runs: the arrays and
        # the meta without runtime_s are compared instead
        data = {k: z[k] for k in z.files if k not in ("meta", "digest")}
        assert "digest" in z.files
        meta = json.loads(str(z["meta"]))
    meta.pop("runtime_s", None)
    return {"arrays": data, "meta": meta}


def _assert_same(a: dict, b: dict) -> None:
    assert sorted(a["arrays"]) == sorted(b["arrays"])
    for key in a["arrays"]:
        np.testing.assert_array_equal(a["arrays"][key], b["arrays"][key], err_msg=key)
    assert a["meta"] == b["meta"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("workers_ref")
    scenario = tmp / "corridor40.toml"
    scenario.write_text(SCENARIO)
    out = tmp / "ref.npz"
    res = subprocess.run(_command(scenario, out), env=_proc.cli_env(tmp), capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return scenario, _arrays(out)


# slow: SIGTERM; the fast lane kills the parent with SIGKILL (no handler runs: the harder
# case), and test_faults_dask.py interrupts a run with SIGTERM
@pytest.mark.parametrize("sig", [pytest.param(signal.SIGTERM, marks=pytest.mark.slow),
                                 signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_workers_die_with_parent(tmp_path, reference, sig, request):
    scenario, ref = reference
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / "c.npz"
    log = tmp_path / "stderr.txt"
    proc = _proc.start(_command(scenario, out), tmp_path, log)
    workers: list[int] = []
    request.addfinalizer(lambda: _proc.kill_all(workers))
    try:
        workers = _proc.wait_for_children(proc, 2, timeout_s=120, poll_s=0.05)
        assert len(workers) >= 2, f"no worker processes appeared: {log.read_text()}"
        time.sleep(0.5)  # let them get into the clause work
        assert proc.poll() is None, "the run ended before it could be interrupted"
        proc.send_signal(sig)
        proc.wait(timeout=30)
    finally:
        _proc.end(proc)
    assert proc.returncode != 0
    stderr = log.read_text()
    if sig == signal.SIGTERM:
        assert "Traceback" not in stderr, stderr
    left = _proc.survivors(workers, timeout_s=5, poll_s=0.05)
    assert not left, f"worker processes {left} outlived their parent ({sig.name})"
    assert sorted(p.name for p in out_dir.iterdir()) == [], "partial output left behind"

    res = subprocess.run(_command(scenario, out), env=_proc.cli_env(tmp_path), capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    _assert_same(_arrays(out), ref)
    assert sorted(p.name for p in out_dir.iterdir()) == ["c.npz"]
