"""Issue 29, causes 2 and 3: no path out of the cache; cache entries checked by content.

- A scenario ``name`` enters a cache file name only as sanitised text, and every cache path
  resolves inside the cache folder (``name = "../../../outside/escaped"`` creates nothing
  outside it).
- A coverage entry carries the digest of its arrays: an entry with candidate 0 put into
  every clause (shapes kept valid, the npz rewritten) is rebuilt with a warning, and the
  answer is the true one.
- A solve entry carries its own digest and the digest of the problem it was solved on, and
  an OPTIMAL claim must be consistent: an entry relabelled with one more (unselected)
  column, still OPTIMAL, is detected (also when its digest is recomputed) and re-solved.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import numpy as np
import pytest
from _helpers import corridor_toml, random_problem

from lpopt import cache
from lpopt.errors import InputError
from lpopt.placement import coverage_for, place_on_coverage
from lpopt.problem import check_feasible
from lpopt.scenario import load_scenario, with_sensors
from lpopt.solvers import Status

def _scenario(tmp_path, name="mini"):
    (tmp_path / "s.toml").write_text(corridor_toml(name))
    return with_sensors(load_scenario(tmp_path / "s.toml"), False)


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


# ------------------------------------------------------------------ 2. no path out of the cache

def test_scenario_name_cannot_leave_the_cache(tmp_path):
    base = tmp_path / "a" / "b" / "c" / "cache"
    scen = _scenario(tmp_path, name="../../../outside/escaped")
    path = cache.coverage_path(scen, base)
    assert path.parent == base and path.resolve().is_relative_to(base.resolve())
    assert set(path.name) <= set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                 "0123456789._-") and ".." not in path.name
    before = _files(tmp_path)
    cov = coverage_for(scen, cache_dir=base, show_progress=False)
    place_on_coverage(cov, method="greedy", use_cache=True, cache_dir=base)
    new = _files(tmp_path) - before
    assert new, "nothing was cached"
    outside = [p for p in new if not p.resolve().is_relative_to(base.resolve())
               and p not in (tmp_path / "a", tmp_path / "a" / "b", tmp_path / "a" / "b" / "c")]
    assert outside == []
    assert not (tmp_path / "outside").exists() and not (tmp_path / "a" / "outside").exists()


def test_safe_name_and_entry_path(tmp_path):
    for text in ("../../../outside/escaped", "..", "a/../../b", "/etc/passwd", "x" * 500,
                 "\x00\n$é", "", ".hidden", "-rf"):
        name = cache.safe_name(text)
        assert 1 <= len(name) <= cache.NAME_CAP
        assert ".." not in name and "/" not in name and not name.startswith((".", "-"))
        assert all(c.isascii() and (c.isalnum() or c in "._-") for c in name)
    with pytest.raises(InputError, match="inside the cache folder"):
        cache.entry_path(tmp_path, "../x.npz")
    (tmp_path / "out").mkdir()
    base = tmp_path / "cache"
    base.mkdir()
    (base / "link.npz").symlink_to(tmp_path / "out" / "target.npz")
    with pytest.raises(InputError, match="inside the cache folder"):
        cache.entry_path(base, "link.npz")


# ------------------------------------------------------------------ 3. coverage entry edited

@pytest.fixture()
def cached(tmp_path):
    base = tmp_path / "cache"
    scen = _scenario(tmp_path)
    cov = coverage_for(scen, cache_dir=base, show_progress=False)
    first = place_on_coverage(cov, method="highs", use_cache=True, cache_dir=base).placement
    assert first.status is Status.OPTIMAL and first.n_selected > 1
    return scen, base, cov, first


def _every_clause_gets_candidate_0(path: Path) -> None:
    with np.load(path, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files}
    indptr, indices = data["indptr"], data["indices"]
    rows = [np.union1d(indices[a:b], [0]).astype(indices.dtype)
            for a, b in zip(indptr[:-1], indptr[1:])]
    data["indices"] = np.concatenate(rows)
    data["indptr"] = np.concatenate([[0], np.cumsum([r.size for r in rows])]).astype(
        indptr.dtype)
    np.savez_compressed(path, **data)


@pytest.mark.parametrize("drop_digest", [False, True])
def test_edited_coverage_entry_is_rebuilt(cached, caplog, drop_digest):
    scen, base, cov, first = cached
    path = cache.coverage_path(scen, base)
    _every_clause_gets_candidate_0(path)
    if drop_digest:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files if k != "digest"}
        np.savez_compressed(path, **data)
    caplog.set_level(logging.WARNING)
    again = coverage_for(scen, cache_dir=base, show_progress=False)
    assert "ignoring" in caplog.text and "digest" in caplog.text
    # the rebuilt matrix is the true one, not the edited one
    assert (again.problem.matrix != cov.problem.matrix).nnz == 0
    pl = place_on_coverage(again, method="highs", use_cache=True, cache_dir=base).placement
    assert pl.status is Status.OPTIMAL and pl.objective == first.objective > 1
    # and the entry written back is good again: read without a warning
    caplog.clear()
    coverage_for(scen, cache_dir=base, show_progress=False)
    assert "ignoring" not in caplog.text


# ------------------------------------------------------------------ 3. solve entry relabelled

def _relabel(entry_file: Path, problem, *, redigest: bool) -> None:
    entry = json.loads(entry_file.read_text())
    extra = next(j for j in range(problem.n_cols) if j not in set(entry["selected"]))
    entry["selected"] = sorted(entry["selected"] + [extra])
    entry["objective"] += float(problem.costs[extra])
    entry["n_selected"] += 1
    if redigest:  # a careful editor: digest recomputed, bound raised to match
        entry["lower_bound"] = entry["objective"]
        entry["entry_digest"] = cache._entry_digest(entry)
    assert entry["status"] == "OPTIMAL"
    entry_file.write_text(json.dumps(entry))


@pytest.mark.parametrize("method", ["highs", "ilp", "lagrangian"])
@pytest.mark.parametrize("redigest", [False, True])
def test_relabelled_solve_entry_is_solved_again(tmp_path, caplog, redigest, method):
    """The pipeline (``place_on_coverage``, ``reproduce``) reads its solves through
    :func:`lpopt.cache.load_placement` on the problem it is about to solve: an entry with one
    more column, still OPTIMAL, is refused there, and the problem is solved again."""
    from lpopt.solvers import solve

    prob = random_problem(7, n_rows=40, n_cols=25, density=0.2, cover=2, max_cost=9)
    first = solve(prob, method, seed=0)
    assert first.status is Status.OPTIMAL and first.n_selected < prob.n_cols
    path = cache.solve_path(prob, method, seed=0, time_limit=None, options=None,
                            cache_dir=tmp_path)
    cache.store_placement(path, first, prob)
    stored = json.loads(path.read_text())
    assert stored["problem_digest"] == cache.problem_digest(prob) and stored["entry_digest"]
    assert cache.load_placement(path, prob).objective == first.objective
    _relabel(path, prob, redigest=redigest)
    caplog.set_level(logging.WARNING)
    assert cache.load_placement(path, prob) is None
    assert "ignoring solve cache entry" in caplog.text
    assert ("content digest" in caplog.text) != redigest
    if redigest:
        assert "can be dropped" in caplog.text


def test_relabelled_entry_in_the_pipeline_is_solved_again(cached, caplog):
    """End to end through ``place_on_coverage``: a solve entry whose placement was changed
    (a column dropped and its label kept OPTIMAL) is re-solved to the true optimum."""
    scen, base, cov, first = cached
    (entry_file,) = (base / "solves").glob("highs-*.json")
    entry = json.loads(entry_file.read_text())
    entry["selected"], entry["objective"] = entry["selected"][:-1], entry["objective"] - 1
    entry["n_selected"] -= 1
    entry_file.write_text(json.dumps(entry))
    caplog.set_level(logging.WARNING)
    again = place_on_coverage(cov, method="highs", use_cache=True, cache_dir=base).placement
    assert "ignoring solve cache entry" in caplog.text
    assert again.status is Status.OPTIMAL and again.objective == first.objective
    assert check_feasible(cov.problem.with_cover(1)[0], again.selected).ok


def test_solve_entry_of_another_problem_is_not_used(tmp_path, caplog):
    import scipy.sparse as sp

    from lpopt.problem import CoverageProblem
    from lpopt.solvers import solve

    a = CoverageProblem(sp.csr_matrix(np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1]], bool)))
    b = CoverageProblem(sp.csr_matrix(np.array([[1, 1, 0], [0, 1, 1], [1, 1, 1]], bool)))
    path = cache.solve_path(a, "highs", seed=0, time_limit=None, options=None,
                            cache_dir=tmp_path)
    cache.store_placement(path, solve(a, "highs", seed=0), a)
    assert cache.load_placement(path, a) is not None
    caplog.set_level(logging.WARNING)
    assert cache.load_placement(path, b) is None
    assert "problem digest" in caplog.text
    assert os.path.dirname(path) == str(tmp_path / "solves")
