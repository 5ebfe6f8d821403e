"""Stronger exact reductions (multicover column dominance, iterated passes, components).

Every property is checked against brute force over all subsets, which shares no code with
the reductions or the solvers.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from lpopt.problem import CoverageProblem, check_feasible
from lpopt.reduce import components, reduce_problem
from lpopt.solvers import Status
from lpopt.solvers.components import solve_components


def brute_optimum(p: CoverageProblem):
    dense = p.matrix.toarray().astype(np.int64)
    n = p.n_cols
    masks = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(np.int64)
    ok = np.all(masks @ dense.T >= p.need, axis=1)
    if not ok.any():
        return None
    return float((masks[ok] @ p.costs).min())


def nested_problem(rng, n_rows, n_cols, max_need, weighted):
    """Random rows plus columns that are copies/subsets of others: dominance is frequent."""
    base = (rng.random((n_rows, n_cols)) < 0.4).astype(int)
    for j in range(n_cols):
        if rng.random() < 0.5:
            k = int(rng.integers(0, n_cols))
            base[:, j] = base[:, k] * (rng.random(n_rows) < 0.8)  # j (almost) inside k
    need = rng.integers(0, max_need + 1, n_rows)
    costs = rng.integers(1, 4, n_cols).astype(float) if weighted else None
    return CoverageProblem(base, need, costs)


def test_subset_column_is_not_removable_with_need_two():
    # Row {0, 1} needs 2: column 0 is inside column 1 at the same cost, yet both are needed.
    p = CoverageProblem([[1, 1, 0], [0, 1, 1]], need=[2, 1])
    r = reduce_problem(p, columns=True)
    assert brute_optimum(r.problem) == brute_optimum(p) == 2.0
    assert 0 in r.column_map.tolist() and 1 in r.column_map.tolist()


def test_need_many_dominators_remove_a_column():
    # Column 0 = {row 0}; columns 1 and 2 contain it and cost no more; row 0 needs 2.
    p = CoverageProblem([[1, 1, 1], [0, 1, 0], [0, 0, 1]], need=[2, 1, 1], costs=[1, 1, 1])
    r = reduce_problem(p, columns=True)
    assert r.n_dominated_cols == 1 and r.column_map.tolist() == [1, 2]
    assert brute_optimum(r.problem) == brute_optimum(p)


def test_a_cheaper_subset_column_stays():
    p = CoverageProblem([[1, 1], [0, 1]], need=[1, 1], costs=[1, 5])
    r = reduce_problem(p, columns=True)
    assert r.column_map.tolist() == [1]   # column 0 covers nothing once row 0 is dominated
    p2 = CoverageProblem([[1, 1], [1, 1]], need=[1, 1], costs=[1, 5])
    # the costlier of two identical columns goes
    assert reduce_problem(p2, columns=True).column_map.tolist() == [0]


def test_identical_columns_keep_enough_copies():
    # Three identical columns, every row needs 2: exactly one may go.
    p = CoverageProblem(np.ones((3, 3), dtype=int), need=[2, 2, 2])
    r = reduce_problem(p, columns=True)
    assert r.problem.n_cols == 2 and brute_optimum(r.problem) == 2.0


def test_columns_of_an_uncoverable_row_are_kept():
    # Row 0 needs 3 of its 2 columns; column 2 (row 1 only) is dominated and may go.
    p = CoverageProblem([[1, 1, 0], [1, 1, 1]], need=[3, 1])
    r = reduce_problem(p, columns=True)
    assert r.problem.uncoverable_rows().size == 1
    assert {0, 1} <= set(r.column_map.tolist())
    assert r.row_map[r.problem.uncoverable_rows()].tolist() == [0]


@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("max_need", [1, 2, 3])
@pytest.mark.parametrize("seed", range(12))
def test_reduction_keeps_the_optimum_and_maps_back(seed, max_need, weighted):
    rng = np.random.default_rng(1000 * max_need + seed + (500 if weighted else 0))
    p = nested_problem(rng, int(rng.integers(2, 12)), int(rng.integers(2, 10)), max_need,
                       weighted)
    r = reduce_problem(p, columns=True)
    assert brute_optimum(r.problem) == brute_optimum(p)
    assert r.problem.n_cols + r.n_empty_cols + r.n_dominated_cols == p.n_cols
    # every placement of the reduced problem maps to one of the original at the same cost
    for bits in itertools.product([0, 1], repeat=r.problem.n_cols):
        sel = np.flatnonzero(bits)
        if check_feasible(r.problem, sel).ok:
            orig = r.to_original(sel)
            assert check_feasible(p, orig).ok
            assert p.costs[orig].sum() == pytest.approx(r.problem.costs[sel].sum())


@pytest.mark.parametrize("seed", range(8))
def test_column_pass_never_loses_to_the_row_pass_alone(seed):
    rng = np.random.default_rng(77 + seed)
    p = nested_problem(rng, 40, 30, 3, True)
    rows_only = reduce_problem(p, columns=False)
    full = reduce_problem(p, columns=True)
    assert full.problem.n_cols <= rows_only.problem.n_cols
    assert full.problem.n_rows <= rows_only.problem.n_rows


def test_bad_max_rounds():
    from lpopt.errors import InputError
    with pytest.raises(InputError, match="max_rounds"):
        reduce_problem(CoverageProblem(np.eye(2)), max_rounds=0)


# ---------------------------------------------------------------- components

def block_problem(rng, blocks, max_need, weighted):
    mats, needs, costs = [], [], []
    for nr, nc in blocks:
        m = (rng.random((nr, nc)) < 0.5).astype(int)
        m[np.arange(nr), rng.integers(0, nc, nr)] = 1       # no empty row
        mats.append(sp.csr_matrix(m))
        needs.append(np.minimum(rng.integers(1, max_need + 1, nr), m.sum(axis=1)))
        costs.append(rng.integers(1, 5, nc).astype(float) if weighted else np.ones(nc))
    big = sp.block_diag(mats, format="csr")
    # shuffle rows and columns so the blocks are not contiguous
    pr = rng.permutation(big.shape[0])
    pc = rng.permutation(big.shape[1])
    return CoverageProblem(big[pr][:, pc], np.concatenate(needs)[pr], np.concatenate(costs)[pc])


@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("seed", range(8))
def test_components_split_exactly_and_optima_add_up(seed, weighted):
    rng = np.random.default_rng(seed)
    blocks = [(int(rng.integers(1, 5)), int(rng.integers(1, 5))) for _ in range(3)]
    p = block_problem(rng, blocks, 2, weighted)
    comps = components(p)
    assert len(comps) >= len(blocks)   # a block may split further, never merge with another
    # rows and columns partition the problem (columns of no row aside)
    rows = np.sort(np.concatenate([c.rows for c in comps]))
    assert rows.tolist() == list(range(p.n_rows))
    cols = np.concatenate([c.cols for c in comps])
    assert np.unique(cols).size == cols.size
    # no row of a component has a column outside it
    for c in comps:
        assert set(p.matrix[c.rows].indices.tolist()) <= set(c.cols.tolist())
    total = sum(brute_optimum(c.problem) for c in comps)
    assert total == brute_optimum(p)
    # the union of component optima' placements is feasible for the whole problem
    sel = []
    for c in comps:
        best = None
        for bits in itertools.product([0, 1], repeat=c.problem.n_cols):
            s = np.flatnonzero(bits)
            if check_feasible(c.problem, s).ok and (
                    best is None or c.problem.costs[s].sum() < c.problem.costs[best].sum()):
                best = s
        sel.append(c.cols[best])
    assert check_feasible(p, np.concatenate(sel)).ok


def test_components_of_a_connected_problem_is_itself():
    p = CoverageProblem([[1, 1, 0], [0, 1, 1]])
    (c,) = components(p)
    assert c.rows.tolist() == [0, 1] and c.cols.tolist() == [0, 1, 2]


def test_components_of_an_empty_problem():
    assert components(CoverageProblem(sp.csr_matrix((0, 3)))) == []


@pytest.mark.parametrize("method", ["highs", "lagrangian", "greedy"])
@pytest.mark.parametrize("seed", range(6))
def test_solve_components_recombines_placement_and_bound(seed, method):
    rng = np.random.default_rng(50 + seed)
    blocks = [(int(rng.integers(2, 6)), int(rng.integers(2, 6))) for _ in range(3)]
    p = block_problem(rng, blocks, 2, bool(seed % 2))
    best = brute_optimum(p)
    r = solve_components(p, method, seed=0)
    assert check_feasible(p, r.selected).ok
    assert r.objective >= best - 1e-9
    assert r.info["components"] == len(components(p))
    if r.lower_bound is not None:
        assert r.lower_bound <= best + 1e-9
    if method == "highs":
        assert r.status is Status.OPTIMAL and r.objective == best and r.lower_bound == best
