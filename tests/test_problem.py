"""CoverageProblem validation, cover factor, exact reductions, checker and npz round trip."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import scipy.sparse as sp
from _helpers import brute_force

from lpopt.errors import InputError
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.problem_io import load_problem, save_problem
from lpopt.reduce import reduce_problem


def _random_needs(rng, n_rows, n_cols, density=0.35, max_need=2, weighted=True):
    """A random matrix with a random need in [0, max_need] per row (some uncoverable)."""
    dense = (rng.random((n_rows, n_cols)) < density).astype(int)
    need = rng.integers(0, max_need + 1, n_rows)
    costs = rng.integers(1, 10, n_cols).astype(float) if weighted else None
    return CoverageProblem(dense, need, costs)


# ---------------------------------------------------------------- construction

def test_defaults_shapes_and_readonly():
    p = CoverageProblem(np.array([[1, 0, 1], [0, 1, 1]]), name="x")
    assert (p.n_rows, p.n_cols, p.nnz) == (2, 3, 4)
    assert p.need.tolist() == [1, 1] and p.costs.tolist() == [1.0, 1.0, 1.0]
    assert p.row_sizes.tolist() == [2, 2] and p.col_sizes.tolist() == [1, 1, 2]
    assert sp.isspmatrix_csr(p.matrix) and p.matrix.dtype == bool
    with pytest.raises(ValueError):
        p.need[0] = 5
    with pytest.raises(ValueError):
        p.matrix.indices[0] = 2
    assert "x" in repr(p)


def test_sparse_input_is_copied_not_aliased():
    m = sp.coo_matrix(([1, 1], ([1, 0], [0, 0])), shape=(2, 2)).tocsr()
    before = m.indices.copy()
    CoverageProblem(m)
    assert np.array_equal(m.indices, before)


def test_vectors_are_copied_and_the_callers_arrays_stay_writable():
    # CoverageProblem once set the read-only flag on the caller's own cost array
    costs, need = np.array([1.0, 2.0, 3.0]), np.array([1, 2], dtype=np.int64)
    p = CoverageProblem(np.array([[1, 0, 1], [0, 1, 1]]), need=need, costs=costs)
    costs[0], need[0] = 9.0, 0          # the caller's arrays are still theirs
    assert p.costs.tolist() == [1.0, 2.0, 3.0] and p.need.tolist() == [1, 2]
    with pytest.raises(ValueError):
        p.costs[0] = 5.0


def test_empty_problems():
    for shape in [(0, 0), (0, 4), (3, 0)]:
        p = CoverageProblem(sp.csr_matrix(shape), need=np.zeros(shape[0], int))
        assert (p.n_rows, p.n_cols, p.nnz) == (shape[0], shape[1], 0)
        assert check_feasible(p, []).ok


@pytest.mark.parametrize("kwargs, match", [
    ({"matrix": np.ones(3)}, "matrix: must be 2-D"),
    ({"matrix": np.array([[0, 2]])}, "matrix: every entry must be 0 or 1"),
    ({"matrix": np.array([[0.5, 1]])}, "matrix: every entry must be 0 or 1"),
    ({"matrix": np.array([["a", "b"]])}, "matrix: must hold numbers"),
    ({"matrix": np.eye(2), "need": [1, 1, 1]}, r"need: must have shape \(2,\)"),
    ({"matrix": np.eye(2), "need": [1, -1]}, "need: must be >= 0"),
    ({"matrix": np.eye(2), "need": [1, 1.5]}, "need: must be integers"),
    ({"matrix": np.eye(2), "need": [1, np.nan]}, "need: must be finite"),
    ({"matrix": np.eye(2), "costs": [1, 0]}, "costs: must be > 0"),
    ({"matrix": np.eye(2), "costs": [1, np.inf]}, "costs: must be finite"),
    ({"matrix": np.eye(2), "costs": [1]}, r"costs: must have shape \(2,\)"),
    ({"matrix": np.eye(2), "costs": "cheap"}, "costs: must be a 1-D array"),
])
def test_bad_input(kwargs, match):
    with pytest.raises(InputError, match=match):
        CoverageProblem(**kwargs)


def test_duplicate_sparse_entries_are_rejected():
    dup = sp.coo_matrix(([1, 1], ([0, 0], [1, 1])), shape=(1, 2))
    with pytest.raises(InputError, match="duplicate entries count twice"):
        CoverageProblem(dup)


# ---------------------------------------------------------------- cover factor, costs

def test_with_cover_caps_short_rows_and_keeps_empty_rows():
    p = CoverageProblem(np.array([[1, 1, 1], [1, 0, 0], [0, 0, 0], [0, 1, 1]]))
    q, n_capped = p.with_cover(2)
    assert q.need.tolist() == [2, 1, 2, 2] and n_capped == 1
    s, n_strict = p.with_cover(2, strict=True)
    assert s.need.tolist() == [2, 2, 2, 2] and n_strict == 1
    assert s.uncoverable_rows().tolist() == [1, 2]
    assert q.uncoverable_rows().tolist() == [2]  # the empty clause never disappears


@pytest.mark.parametrize("n", [0, -1, 1.5, "2", True])
def test_with_cover_bad_n(n):
    with pytest.raises(InputError, match="cover factor n"):
        CoverageProblem(np.eye(2)).with_cover(n)


def test_unit_costs():
    p = CoverageProblem(np.eye(2), [1, 0], [3.0, 4.0], name="w")
    u = p.unit_costs()
    assert u.costs.tolist() == [1.0, 1.0] and u.need.tolist() == [1, 0] and u.name == "w"
    assert u.has_unit_costs and not p.has_unit_costs


# ---------------------------------------------------------------- reductions

def test_reduce_each_rule_on_a_hand_example():
    dense = np.array([
        [1, 1, 0, 0, 0],  # A
        [1, 1, 0, 0, 0],  # duplicate of A with larger need: merged, need 2 kept
        [1, 1, 1, 0, 0],  # superset of A with need 1 <= 2: dropped
        [0, 0, 1, 1, 0],  # B need 1
        [0, 1, 1, 1, 0],  # superset of B but need 2 > 1: kept
        [0, 0, 0, 1, 0],  # need 0: dropped
    ])
    p = CoverageProblem(dense, need=[1, 2, 1, 1, 2, 0], costs=[1, 2, 3, 4, 5])
    r = reduce_problem(p)
    assert r.n_zero_need_rows == 1 and r.n_duplicate_rows == 1 and r.n_dominated_rows == 1
    assert r.n_empty_cols == 1 and r.column_map.tolist() == [0, 1, 2, 3]
    assert sorted(r.row_map.tolist()) == [1, 3, 4]
    assert r.n_rows_before == 6 and r.n_rows_after == 3
    assert r.n_cols_before == 5 and r.n_cols_after == 4
    assert r.problem.costs.tolist() == [1, 2, 3, 4]
    assert r.counts()["n_rows_after"] == 3


def test_reduce_keeps_uncoverable_rows_and_they_drop_nothing():
    p = CoverageProblem(np.array([[1, 0, 0], [1, 1, 1]]), need=[2, 1])
    r = reduce_problem(p, columns=False)   # the row pass; tests/test_reduce.py: columns
    assert r.n_rows_after == 2 and r.problem.uncoverable_rows().tolist() == [0]


def test_reduce_empty_problem():
    r = reduce_problem(CoverageProblem(sp.csr_matrix((0, 3))))
    assert r.problem.n_rows == 0 and r.n_empty_cols == 3 and r.to_original([]).size == 0


def _naive_dominated(dense, need):
    """Rows R with a distinct coverable row S strictly inside it and need(S) >= need(R)."""
    sets = [frozenset(np.flatnonzero(row)) for row in dense]
    out = set()
    for r, R in enumerate(sets):
        for s, S in enumerate(sets):
            if s != r and S < R and need[s] >= need[r] and need[s] <= len(S):
                out.add(r)
                break
    return out


@pytest.mark.parametrize("seed", range(6))
def test_reduce_matches_naive_dominance(seed):
    rng = np.random.default_rng(seed)
    # Nested random rows make dominance frequent.
    n_cols = 12
    rows = []
    for _ in range(150):
        k = rng.integers(1, 7)
        rows.append(np.sort(rng.choice(n_cols, size=k, replace=False)))
    dense = np.zeros((len(rows), n_cols), dtype=int)
    for i, cols in enumerate(rows):
        dense[i, cols] = 1
    dense = np.unique(dense, axis=0)  # distinct rows so the naive rule is the whole story
    need = rng.integers(1, 4, dense.shape[0])
    r = reduce_problem(CoverageProblem(dense, need))
    expected_kept = set(range(dense.shape[0])) - _naive_dominated(dense, need)
    assert set(r.row_map.tolist()) == expected_kept


@pytest.mark.parametrize("seed", range(25))
def test_reduce_preserves_the_optimum_and_maps_back(seed):
    rng = np.random.default_rng(100 + seed)
    p = _random_needs(rng, int(rng.integers(1, 14)), int(rng.integers(1, 9)))
    dup = CoverageProblem(sp.vstack([p.matrix, p.matrix[: p.n_rows // 2]]),
                          np.concatenate([p.need, p.need[: p.n_rows // 2]]), p.costs)
    r = reduce_problem(dup)
    original = brute_force(dup)
    reduced = brute_force(r.problem)
    assert original == reduced
    # Every reduced-feasible placement maps to an original-feasible one.
    n = r.problem.n_cols
    for bits in itertools.product([0, 1], repeat=n):
        sel = np.flatnonzero(bits)
        if check_feasible(r.problem, sel).ok:
            assert check_feasible(dup, r.to_original(sel)).ok


def test_reduce_scales_to_many_rows():
    rng = np.random.default_rng(7)
    n_rows, n_cols = 100_000, 430
    sizes = rng.integers(5, 40, n_rows)
    starts = rng.integers(0, n_cols - 40, n_rows)
    # Interval-like rows, as consecutive clause starts along a path produce.
    indptr = np.concatenate([[0], np.cumsum(sizes)])
    indices = np.concatenate([np.arange(s, s + k) for s, k in zip(starts, sizes)])
    m = sp.csr_matrix((np.ones(indices.size), indices, indptr), shape=(n_rows, n_cols))
    r = reduce_problem(CoverageProblem(m))
    # Rows that are intervals: the kept ones contain no other kept interval.
    kept = [(starts[i], starts[i] + sizes[i]) for i in r.row_map[:300]]
    all_kept = {(starts[i], starts[i] + sizes[i]) for i in r.row_map}
    for a, b in kept:
        assert not any(c >= a and d <= b and (c, d) != (a, b) for c, d in all_kept)
    assert r.n_rows_after < n_rows


def test_to_original_bad_index():
    r = reduce_problem(CoverageProblem(np.eye(3)))
    with pytest.raises(InputError, match="reduced column indices"):
        r.to_original([5])


# ---------------------------------------------------------------- checker

@pytest.mark.parametrize("seed", range(10))
def test_check_feasible_matches_a_loop(seed):
    rng = np.random.default_rng(seed)
    p = _random_needs(rng, 20, 10, max_need=3)
    dense = p.matrix.toarray()
    for _ in range(20):
        sel = np.flatnonzero(rng.random(10) < 0.5)
        short = [max(0, p.need[i] - sum(dense[i, j] for j in sel)) for i in range(20)]
        rep = check_feasible(p, sel)
        assert rep.ok == (sum(short) == 0) and bool(rep) == rep.ok
        assert rep.shortfall == sum(short)
        assert rep.n_violated == sum(1 for s in short if s)
        assert rep.first_violated == next((i for i, s in enumerate(short) if s), None)


@pytest.mark.parametrize("sel, match", [
    ([3], r"in \[0, 3\)"), ([-1], r"in \[0, 3\)"), ([0, 0], "distinct"), ([0.5], "integer"),
])
def test_check_feasible_bad_selection(sel, match):
    with pytest.raises(InputError, match=match):
        check_feasible(CoverageProblem(np.eye(3)), sel)


# ---------------------------------------------------------------- npz format

def test_npz_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    p = CoverageProblem((rng.random((30, 12)) < 0.3).astype(int), rng.integers(0, 3, 30),
                        rng.random(12) + 0.5, name="corridor")
    xy = rng.random((12, 2))
    meta = {"scenario": {"name": "corridor", "xi_m": 0.3}, "rgbd": False}
    path = save_problem(tmp_path / "c.npz", p, extras={"candidates_xy_m": xy}, meta=meta)
    loaded = load_problem(path)
    q = loaded.problem
    assert (q.matrix != p.matrix).nnz == 0 and q.name == "corridor"
    assert np.array_equal(q.need, p.need) and np.array_equal(q.costs, p.costs)
    assert np.array_equal(loaded.extras["candidates_xy_m"], xy) and loaded.meta == meta
    assert [f.name for f in tmp_path.iterdir()] == ["c.npz"]  # no temporary left


def test_save_refuses_bad_meta_and_leaves_nothing(tmp_path):
    p = CoverageProblem(np.eye(2))
    with pytest.raises(InputError, match="meta: must be JSON-serialisable"):
        save_problem(tmp_path / "x.npz", p, meta={"a": object()})
    with pytest.raises(InputError, match="extras: keys must be identifiers"):
        save_problem(tmp_path / "x.npz", p, extras={"a b": np.ones(2)})
    with pytest.raises(InputError, match="object arrays"):
        save_problem(tmp_path / "x.npz", p, extras={"a": np.array([None, 1], dtype=object)})
    assert list(tmp_path.iterdir()) == []


def _write_npz(path, **arrays):
    np.savez(path, **arrays)
    return path


def _good_arrays():
    return dict(format=np.array("lpopt-coverage-1"), shape=np.array([2, 2]),
                indptr=np.array([0, 1, 2]), indices=np.array([0, 1]), need=np.array([1, 1]),
                costs=np.array([1.0, 1.0]), name=np.array("t"), meta=np.array("{}"))


@pytest.mark.parametrize("change, match", [
    ({"drop": "indices"}, "missing key 'indices'"),
    ({"format": np.array("other")}, "key 'format' must be"),
    ({"indices": np.array([0, 5])}, r"key 'indices' must lie in \[0, 2\)"),
    ({"indptr": np.array([0, 2, 1])}, "key 'indptr' is not a valid CSR"),
    ({"meta": np.array("{bad")}, "key 'meta' is not valid JSON"),
    ({"meta": np.array("[1]")}, "key 'meta' must be a JSON object"),
    ({"need": np.array([1])}, r"need: must have shape \(2,\)"),
    ({"shape": np.array([2.0, 2.0])}, "key 'shape' must be two non-negative integers"),
])
def test_load_bad_npz(tmp_path, change, match):
    arrays = _good_arrays()
    if "drop" in change:
        arrays.pop(change["drop"])
    else:
        arrays.update(change)
    path = _write_npz(tmp_path / "bad.npz", **arrays)
    with pytest.raises(InputError, match=match) as err:
        load_problem(path)
    assert "bad.npz" in str(err.value)


def test_load_missing_and_corrupt(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_problem(tmp_path / "none.npz")
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    with pytest.raises(InputError, match="junk.npz: not a readable"):
        load_problem(junk)
    assert json.loads(str(_good_arrays()["meta"])) == {}
