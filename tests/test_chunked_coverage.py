"""Issue 13: clause generation in chunks, merged incrementally, on 1 process, N processes
or a Dask cluster, gives the npz of the one-shot merge array for array.

:func:`_one_shot` is the clause assembly lpopt had before chunking (every raw clause of
every trajectory concatenated, then one :func:`merge_identical_rows`), kept here as the
reference the chunked path must reproduce.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from lpopt.coverage import (
    ClauseJob,
    CoverageResult,
    build_coverage,
    chunk_bounds,
    clause_memory,
    setup_from_environment,
)
from lpopt.errors import InputError
from lpopt.problem import CoverageProblem
from lpopt.reduce import RowMerger, merge_identical_rows
from lpopt.scenario import build_environment, load_scenario, with_sensors


def _one_shot(scenario) -> CoverageResult:
    """The pre-chunking assembly: all raw clauses at once, one merge."""
    env = build_environment(scenario)
    setup = setup_from_environment(env, scenario)
    job = ClauseJob(setup)
    results = [job.run(t) for t in env.trajectories]
    n_traj = len(results)
    empty = []
    for i, r in enumerate(results):
        for j in np.flatnonzero(np.diff(r.indptr) == 0):
            empty.append((i, int(r.starts[j]), int(r.stops[j])))
    counts = [r.n_clauses for r in results]
    n_raw = int(sum(counts))
    indptr = np.zeros(n_raw + 1, np.int64)
    if n_raw:
        indptr[1:] = np.cumsum(np.concatenate([np.diff(r.indptr) for r in results]))
        indices = np.concatenate([r.indices for r in results]).astype(np.int32)
        traj_of = np.repeat(np.arange(n_traj), counts)
        start_of = np.concatenate([r.starts for r in results])
        stop_of = np.concatenate([r.stops for r in results])
    else:
        indices = np.zeros(0, np.int32)
        traj_of = start_of = stop_of = np.zeros(0, np.int64)
    keep, inverse = merge_identical_rows(indptr, indices)
    multiplicity = np.bincount(inverse, minlength=keep.shape[0]).astype(np.int64)
    sub_ptr = np.zeros(keep.shape[0] + 1, np.int64)
    sub_ptr[1:] = np.cumsum(indptr[keep + 1] - indptr[keep])
    kept_row = np.zeros(n_raw, bool)
    kept_row[keep] = True
    sub_idx = indices[np.repeat(kept_row, np.diff(indptr))]
    matrix = sp.csr_matrix((np.ones(sub_idx.shape[0], bool), sub_idx, sub_ptr),
                           shape=(keep.shape[0], int(setup.candidates.shape[0])))
    # rows x distinct trajectories, from every raw clause at once
    pairs = np.unique(np.stack([inverse.astype(np.int64), traj_of.astype(np.int64)]), axis=1)
    pair_ptr = np.zeros(keep.shape[0] + 1, np.int64)
    pair_ptr[1:] = np.cumsum(np.bincount(pairs[0], minlength=keep.shape[0]))
    pair_traj = pairs[1].astype(np.int64)
    return CoverageResult(
        problem=CoverageProblem(matrix, name=scenario.name), candidates=setup.candidates,
        clause_trajectory=traj_of[keep].astype(np.int64),
        clause_start=start_of[keep].astype(np.int64),
        clause_stop=stop_of[keep].astype(np.int64), clause_multiplicity=multiplicity,
        n_trajectories=n_traj, n_starts=int(sum(r.n_starts for r in results)),
        n_clauses_raw=n_raw, empty_clauses=tuple(empty), runtime_s=0.0,
        scenario=scenario.to_dict(),
        trajectory_weight=np.array([t.weight for t in env.trajectories], dtype=np.float64),
        clause_traj_ptr=pair_ptr, clause_traj_idx=pair_traj)


def _npz(cov: CoverageResult, path: Path) -> dict:
    cov.save(path)
    with np.load(path, allow_pickle=False) as z:
        # the digest covers the meta, whose runtime_s differs between runs: the arrays and
        # the meta without runtime_s are compared instead
        data = {k: z[k] for k in z.files if k not in ("meta", "digest")}
        assert "digest" in z.files
        meta = json.loads(str(z["meta"]))
    meta.pop("runtime_s")
    return {"arrays": data, "meta": meta}


def _assert_same_npz(a: dict, b: dict) -> None:
    assert sorted(a["arrays"]) == sorted(b["arrays"])
    for key in a["arrays"]:
        x, y = a["arrays"][key], b["arrays"][key]
        assert x.dtype == y.dtype and x.shape == y.shape, key
        np.testing.assert_array_equal(x, y, err_msg=key)
    assert a["meta"] == b["meta"]


@pytest.fixture(scope="module")
def office():
    """A small generated office with room-to-room paths: corridors shared by many paths,
    so that identical clauses come from different trajectories and chunks."""
    base = load_scenario("corridor")
    scen = base.replace(floorplan={"kind": "generated", "family": "office", "size_m2": 600.0,
                                   "seed": 3},
                        trajectories={"kind": "rooms", "count": 24, "seed": 2})
    return with_sensors(scen, False).replace(placement={"xi_m": 0.3})


@pytest.fixture(scope="module")
def corridor():
    base = load_scenario("corridor")
    scen = base.replace(floorplan={"length_m": 20.0}, trajectories={"count": 12})
    return with_sensors(scen, True).replace(placement={"xi_m": 0.12}, rgbd={"far_m": 3.5})


@pytest.mark.parametrize("chunk_steps", [1, 97, 2_000, 10**9])
def test_chunked_npz_is_the_one_shot_npz(tmp_path, office, chunk_steps):
    ref = _one_shot(office)
    assert ref.n_clauses_raw > ref.n_clauses > 0  # duplicates exist, so the merge matters
    assert ref.clause_multiplicity.max() > 1
    got = build_coverage(office, workers=1, show_progress=False, chunk_steps=chunk_steps)
    _assert_same_npz(_npz(got, tmp_path / "got.npz"), _npz(ref, tmp_path / "ref.npz"))


def test_chunked_npz_is_the_one_shot_npz_with_rgbd(tmp_path, corridor):
    ref = _one_shot(corridor)
    assert ref.n_clauses > 0
    got = build_coverage(corridor, workers=1, show_progress=False, chunk_steps=150)
    _assert_same_npz(_npz(got, tmp_path / "got.npz"), _npz(ref, tmp_path / "ref.npz"))


def test_empty_clauses_keep_their_order_across_chunks(tmp_path, office):
    # xi just above f(P_reset) on a plan whose doors are narrow: clauses with no candidate
    # appear on several trajectories; the list must be the one-shot order
    scen = office.replace(placement={"xi_m": 0.07, "wall_margin_m": 1.0})
    ref = _one_shot(scen)
    got = build_coverage(scen, workers=1, show_progress=False, chunk_steps=50)
    assert got.empty_clauses == ref.empty_clauses
    _assert_same_npz(_npz(got, tmp_path / "got.npz"), _npz(ref, tmp_path / "ref.npz"))


def test_row_merger_matches_the_one_shot_merge_for_any_batches():
    rng = np.random.default_rng(7)
    for _ in range(300):
        n, n_cols = int(rng.integers(0, 50)), int(rng.integers(1, 6))
        rows = [np.sort(rng.choice(n_cols, size=int(rng.integers(0, n_cols + 1)),
                                   replace=False)) for _ in range(n)]
        ptr = np.zeros(n + 1, np.int64)
        ptr[1:] = np.cumsum([r.size for r in rows])
        idx = np.concatenate(rows).astype(np.int32) if n else np.zeros(0, np.int32)
        keep, inverse = merge_identical_rows(ptr, idx)
        merger = RowMerger(n_cols)
        cuts = sorted({0, n, *rng.integers(0, n + 1, size=int(rng.integers(0, 6))).tolist()})
        batches = list(zip(cuts[:-1], cuts[1:]))
        rng.shuffle(batches)  # out of order, as results come from a cluster
        for lo, hi in batches:
            ids = merger.add(ptr[lo:hi + 1] - ptr[lo], idx[ptr[lo]:ptr[hi]],
                             np.arange(lo, hi), payload=np.arange(lo, hi) * 3 + 1)
            assert ids.shape == (hi - lo,)
        out_ptr, out_idx, key, count, payload = merger.finish()
        np.testing.assert_array_equal(key, keep)
        np.testing.assert_array_equal(count, np.bincount(inverse, minlength=keep.size))
        np.testing.assert_array_equal(payload, keep * 3 + 1)
        for r, k in enumerate(keep):
            np.testing.assert_array_equal(out_idx[out_ptr[r]:out_ptr[r + 1]],
                                          idx[ptr[k]:ptr[k + 1]])
        assert merger.n_rows == 0  # handed over


def test_row_merger_budget_can_refuse_growth():
    def refuse(nbytes):
        raise InputError(f"too big: {nbytes}")

    merger = RowMerger(4, budget=refuse)
    with pytest.raises(InputError, match="too big"):
        merger.add([0, 1, 3], [0, 1, 2], [0, 1])


def test_chunks_cover_every_trajectory_once_and_respect_the_step_budget():
    steps = np.array([5, 400, 3, 3, 3, 120, 1, 1, 50])
    for chunk, workers in ((10, 1), (100, 2), (10**6, 1), (10**6, 3)):
        b = chunk_bounds(steps, workers=workers, chunk_steps=chunk)
        assert b[0][0] == 0 and b[-1][1] == steps.size
        assert all(hi > lo for lo, hi in b) and all(b[i][1] == b[i + 1][0]
                                                    for i in range(len(b) - 1))
        for lo, hi in b:
            assert hi - lo == 1 or steps[lo:hi].sum() <= chunk
    assert len(chunk_bounds(steps, workers=3, chunk_steps=10**6)) >= 4


def test_memory_estimate_does_not_grow_with_the_number_of_trajectories(office):
    env = build_environment(office)
    setup = setup_from_environment(env, office)
    trajs = list(env.trajectories)
    small = sum(b for _, b in clause_memory(trajs * 100, setup, 2, chunk_steps=1000))
    large = sum(b for _, b in clause_memory(trajs * 10_000, setup, 2, chunk_steps=1000))
    assert small == large > 0


def test_memory_limit_names_the_chunks(office, monkeypatch):
    monkeypatch.setenv("LPOPT_MAX_MEMORY_GB", "0.0001")
    with pytest.raises(InputError, match="chunk of .* trajectory steps"):
        build_coverage(office, workers=1, show_progress=False)


@pytest.fixture(scope="module")
def engines_npz(tmp_path_factory, office):
    tmp = tmp_path_factory.mktemp("engines")
    one = _npz(build_coverage(office, workers=1, show_progress=False), tmp / "one.npz")
    return tmp, one


def test_two_processes_give_the_same_npz(engines_npz, office):
    tmp, one = engines_npz
    two = _npz(build_coverage(office, workers=2, show_progress=False, chunk_steps=300),
               tmp / "two.npz")
    _assert_same_npz(two, one)


def test_a_two_worker_dask_local_cluster_gives_the_same_npz(engines_npz, office):
    pytest.importorskip("distributed")
    tmp, one = engines_npz
    dask = _npz(build_coverage(office, workers=2, scheduler="local", show_progress=False,
                               chunk_steps=300), tmp / "dask.npz")
    _assert_same_npz(dask, one)


def test_a_local_cluster_binds_no_fixed_port():
    # With dashboard_address=None the scheduler's HTTP server takes port 8787
    # (dask/distributed#8136): two runs at once, or a user's own cluster, would collide.
    pytest.importorskip("distributed")
    from lpopt.cluster import dask_client

    with dask_client("local", workers=1) as a, dask_client("local", workers=1) as b:
        ports = [c.cluster.scheduler.http_server.port for c in (a, b)]
        assert 8787 not in ports and ports[0] != ports[1]


def test_bad_scheduler_is_one_clear_error(office, monkeypatch):
    with pytest.raises(InputError, match="scheduler"):
        build_coverage(office, scheduler="nonsense", show_progress=False)
    monkeypatch.setenv("LPOPT_DASK_SCHEDULER", "nonsense")
    with pytest.raises(InputError, match="LPOPT_DASK_SCHEDULER"):
        build_coverage(office, show_progress=False)
