"""The seed's greedy (method ``seed-greedy``): weighted by multiplicity on the merged matrix it
must pick exactly what a literal greedy on the raw matrix (rows repeated) picks."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from lpopt.cache import solve_path
from lpopt.coverage import setup_from_environment, trajectory_clauses
from lpopt.errors import InputError
from lpopt.placement import place_on_coverage, prepare_cover, raw_problem
from lpopt.problem import CoverageProblem, check_feasible
from lpopt.reduce import merge_identical_rows
from lpopt.scenario import build_environment, load_scenario, with_sensors
from lpopt.sensors.ekf import trajectory_states
from lpopt.solvers import solve
from lpopt.solvers.greedy import seed_greedy_order


def literal_raw_greedy(raw: np.ndarray, n: int, rank: np.ndarray | None = None) -> list[int]:
    """The seed's rule written out on a dense raw matrix: every row a clause, duplicates
    included; a column's score is its number of ones in rows short of min(n, |row|);
    re-scored after each pick; ties to the smallest ``rank`` (default: lowest index)."""
    raw = np.asarray(raw, dtype=np.int64)
    n_cols = raw.shape[1]
    rank = np.arange(n_cols) if rank is None else rank
    need = np.minimum(n, raw.sum(axis=1))
    chosen = np.zeros(n_cols, dtype=bool)
    picks = []
    while True:
        short = raw[:, chosen].sum(axis=1) < need
        if not short.any():
            return picks
        score = raw[short].sum(axis=0)
        score[chosen] = 0
        best = score.max()
        tied = np.flatnonzero(score == best)
        j = int(tied[np.argmin(rank[tied])])
        chosen[j] = True
        picks.append(j)


def merged(raw: np.ndarray) -> CoverageProblem:
    """The merged problem of a raw matrix, with each row's multiplicity."""
    m = sp.csr_matrix(raw.astype(bool))
    keep, inverse = merge_identical_rows(m.indptr.astype(np.int64), m.indices.astype(np.int64))
    mult = np.bincount(inverse, minlength=keep.size)
    return CoverageProblem(m[keep], multiplicity=mult)


def random_raw(rng, n_distinct, n_cols, max_repeat):
    """Distinct random rows, each repeated 1..max_repeat times, in shuffled order."""
    rows = []
    for _ in range(n_distinct):
        size = rng.integers(1, max(2, n_cols // 2))
        r = np.zeros(n_cols, dtype=np.int64)
        r[rng.choice(n_cols, size=size, replace=False)] = 1
        rows += [r] * int(rng.integers(1, max_repeat + 1))
    raw = np.array(rows)
    return raw[rng.permutation(raw.shape[0])]


@pytest.mark.parametrize("case", range(40))
def test_equals_literal_raw_greedy(case):
    rng = np.random.default_rng(case)
    raw = random_raw(rng, int(rng.integers(3, 25)), int(rng.integers(3, 14)), 6)
    prob = merged(raw)
    assert prob.row_multiplicity.sum() == raw.shape[0]
    for n in (1, 2, 3):
        p_n, _ = prob.with_cover(n)
        picks, n_open = seed_greedy_order(p_n)
        assert n_open == 0
        assert picks.tolist() == literal_raw_greedy(raw, n)
        # random ties: the same permutation decides both
        perm = np.random.default_rng(case + 1000).permutation(prob.n_cols)
        picks_r, _ = seed_greedy_order(p_n, ties="random", seed=case + 1000)
        assert picks_r.tolist() == literal_raw_greedy(raw, n, rank=perm)
        assert check_feasible(p_n, picks).ok


def test_multiplicity_changes_the_answer():
    # rows {0,1}, {1,2}, {1} once and {2}, {0} five times each: on the merged rows column 1
    # (three rows) goes first; counted raw, columns 0 and 2 (six rows each) go first
    raw = np.array([[1, 1, 0], [0, 1, 1], [0, 1, 0]] + [[0, 0, 1]] * 5 + [[1, 0, 0]] * 5)
    prob = merged(raw)
    assert solve(prob, "seed-greedy").info["pick_order"] == [0, 2, 1]
    assert literal_raw_greedy(raw, 1) == [0, 2, 1]
    assert solve(CoverageProblem(prob.matrix), "seed-greedy").info["pick_order"] == [1, 0, 2]


def test_options_and_cache_key():
    prob = merged(np.array([[1, 0], [1, 0], [0, 1]]))
    with pytest.raises(InputError, match="ties"):
        solve(prob, "seed-greedy", options={"ties": "highest"})
    with pytest.raises(InputError, match="no option"):
        solve(prob, "seed-greedy", options={"tie": "random"})
    with pytest.raises(InputError, match="multiplicity"):
        CoverageProblem([[1, 0]], multiplicity=[0])
    plain = CoverageProblem(prob.matrix)
    kw = {"seed": 0, "time_limit": None, "options": None, "cache_dir": "/nonexistent"}
    assert solve_path(plain, "seed-greedy", **kw) != solve_path(prob, "seed-greedy", **kw)
    # with_cover and unit_costs keep the multiplicity
    assert prob.with_cover(2)[0].row_multiplicity.tolist() == prob.row_multiplicity.tolist()
    assert prob.unit_costs().row_multiplicity.tolist() == [2, 1]


@pytest.fixture(scope="module")
def short_corridor_cov():
    from lpopt.coverage import build_coverage
    scen = with_sensors(load_scenario("corridor"), False).replace(
        floorplan={"length_m": 15.0}, trajectories={"count": 8}, placement={"xi_m": 0.15})
    env = build_environment(scen)
    return scen, env, build_coverage(scen, env=env, workers=1, show_progress=False)


def test_on_clauses_of_a_scenario(short_corridor_cov):
    """The raw matrix rebuilt from every trajectory's clauses (nothing merged) gives the
    same picks as the method on the coverage result, at every cover factor."""
    scen, env, cov = short_corridor_cov
    setup = setup_from_environment(env, scen)
    rows = []
    for t in env.trajectories:
        tc = trajectory_clauses(trajectory_states(t), t.ts_s, setup)
        for k in range(tc.n_clauses):
            r = np.zeros(cov.n_candidates, dtype=np.int64)
            r[tc.indices[tc.indptr[k]:tc.indptr[k + 1]]] = 1
            rows.append(r)
    raw = np.array(rows)
    assert raw.shape[0] == cov.n_clauses_raw == cov.clause_multiplicity.sum()
    assert cov.n_clauses < cov.n_clauses_raw  # identical clauses exist, so weights matter
    for n in (1, 2, 4):
        out = place_on_coverage(cov, method="seed-greedy", prepared=prepare_cover(cov, n))
        expect = literal_raw_greedy(raw, n)
        assert out.placement.selected.tolist() == sorted(expect)
        assert check_feasible(cov.problem.with_cover(n)[0], out.placement.selected).ok
        assert out.n_rows == cov.n_clauses  # solved unreduced
    assert raw_problem(cov).row_multiplicity.sum() == cov.n_clauses_raw


def test_coverage_result_problem_carries_the_multiplicity(short_corridor_cov, tmp_path):
    """cov.problem (built or loaded from its .npz) weights rows as the pipeline does."""
    from lpopt.coverage import CoverageResult
    _, _, cov = short_corridor_cov
    assert cov.problem.row_multiplicity.tolist() == cov.clause_multiplicity.tolist()
    cov.save(tmp_path / "c.npz")
    back = CoverageResult.load(tmp_path / "c.npz")
    assert back.problem.row_multiplicity.tolist() == cov.clause_multiplicity.tolist()
    direct = solve(back.problem, "seed-greedy").selected.tolist()
    piped = place_on_coverage(cov, method="seed-greedy", cover_n=1).placement.selected.tolist()
    assert direct == piped


@pytest.mark.parametrize("case", range(20))
def test_greedy_is_the_seed_rule_with_unit_multiplicities(case):
    """``greedy`` (the reduced-matrix column) runs the seed's kernel with every row weighing
    one: on a matrix of distinct rows both pick what the literal raw greedy picks."""
    from lpopt.solvers.greedy import greedy_order

    rng = np.random.default_rng(500 + case)
    distinct = np.unique(random_raw(rng, int(rng.integers(3, 25)), int(rng.integers(3, 14)),
                                    1), axis=0)
    raw = distinct[rng.permutation(distinct.shape[0])]
    prob = CoverageProblem(sp.csr_matrix(raw.astype(bool)))
    for n in (1, 2, 3):
        p_n, _ = prob.with_cover(n)
        picks, n_open = greedy_order(p_n)
        assert n_open == 0
        assert picks.tolist() == literal_raw_greedy(raw, n) == seed_greedy_order(p_n)[0].tolist()
