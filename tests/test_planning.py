"""Room-to-room planning on large graphs: portals and A* with landmarks against Dijkstra.

Large planning graphs (more than ``_TREE_MAX_NODES`` nodes) plan every path through portals
between rooms, or with A* where the rooms are too few (docs/model.md, "Room-to-room planning
at scale"); these tests force those planners on a small generated office by lowering the
threshold, so they stay fast.
"""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from scipy.sparse import csgraph

from lpopt.geometry import planning
from lpopt.geometry import trajectories as T
from lpopt.geometry.generate import generate_plan
from lpopt.geometry.planning import AStarPlanner, PortalPlanner, TreePlanner


@pytest.fixture(scope="module")
def plan():
    return generate_plan("office", 1500, 3, min_wall_length_m=0.3)


@pytest.fixture(scope="module")
def grid(plan):
    return T._planning_grid(plan, 0.2, 0.3, 2.0, 1.0)


@pytest.fixture(scope="module")
def astar(grid):
    return AStarPlanner(grid, planning._N_LANDMARKS)


def _cost(grid, ids):
    # length of the path in the graph's weights, edge by edge
    ids = [int(i) for i in ids]
    return sum(grid.graph[a, b] for a, b in zip(ids[:-1], ids[1:])), ids


def test_astar_paths_are_shortest(grid, astar):
    main = np.bincount(grid.component).argmax()
    cells = np.flatnonzero(grid.component == main)
    rng = np.random.default_rng(0)
    for _ in range(25):
        s, t = (int(v) for v in rng.choice(cells, 2, replace=False))
        dist = csgraph.dijkstra(grid.graph, directed=True, indices=s)[t]
        cost, ids = _cost(grid, astar.path(s, t))
        assert ids[0] == s and ids[-1] == t
        assert all(grid.graph[a, b] > 0 for a, b in zip(ids[:-1], ids[1:]))  # real edges
        assert cost == pytest.approx(dist, rel=1e-12)


def test_astar_landmark_bounds_are_admissible(grid, astar):
    # the heuristic never exceeds the true distance (else A* could return a longer path)
    rng = np.random.default_rng(1)
    main = np.bincount(grid.component).argmax()
    cells = np.flatnonzero(grid.component == main)
    land = astar.landmarks
    t = int(rng.choice(cells))
    d = csgraph.dijkstra(grid.graph, directed=True, indices=t)
    v = cells[rng.choice(len(cells), 500)]
    h_land = np.abs(land[v] - land[t]).max(axis=1)
    h_line = grid.h_scale * np.linalg.norm(grid.xy[v] - grid.xy[t], axis=1)
    assert np.all(np.maximum(h_land, h_line) <= d[v] * (1 + 1e-12))


@pytest.mark.parametrize("max_stored", [64, 0], ids=["portals", "astar"])
def test_large_graph_planner_gives_valid_seeded_paths(plan, grid, monkeypatch, max_stored):
    monkeypatch.setattr(planning, "_TREE_MAX_NODES", 1000)
    monkeypatch.setattr(planning, "_PORTAL_MAX_STORED", max_stored)
    monkeypatch.setattr(grid, "large_planner", None)
    monkeypatch.setattr(TreePlanner, "path", None)  # no tree may be built
    assert len(grid.xy) > planning._TREE_MAX_NODES
    a = T.room_trajectories(plan, count=40, seed=4)
    chosen = grid.large_planner
    assert isinstance(chosen, AStarPlanner if max_stored == 0 else PortalPlanner)
    expanded = chosen.counts()
    b = T.room_trajectories(plan, count=40, seed=4)
    assert len(a) == 40 and grid.large_planner is chosen  # made once, kept with the grid
    assert (chosen.counts() != expanded) == (max_stored == 0)  # A* searched again
    assert all(np.array_equal(x.xy, y.xy) and np.array_equal(x.omega, y.omega)
               for x, y in zip(a, b))
    T.check_in_free_space(plan, a)
    xy = np.concatenate([t.xy for t in a])
    assert plan.clearance(xy).min() >= 0.3 - 1e-9
    assert all(np.abs(t.omega).max() <= 1.0 for t in a)
    ends = plan.room_of(np.array([t.xy[[0, -1]] for t in a]).reshape(-1, 2)).reshape(-1, 2)
    assert np.array_equal(ends, [[t.start_room, t.end_room] for t in a])


def test_both_planners_find_paths_of_the_same_cost(plan, grid, astar):
    # same draws, same cells: the tree planner and A* return shortest paths of equal cost
    # (the paths may differ only where several shortest paths tie)
    rng = np.random.default_rng(2)
    main = np.bincount(grid.component).argmax()
    cells = np.flatnonzero(grid.component == main)
    trees = TreePlanner(grid.graph)
    for _ in range(10):
        s, t = (int(v) for v in rng.choice(cells, 2, replace=False))
        tree = trees.path(s, t)
        star = astar.path(s, t)
        assert _cost(grid, tree)[0] == pytest.approx(_cost(grid, star)[0], rel=1e-12)


def test_room_of_matches_a_pass_per_room(plan):
    # few points (one box test for all rooms) and many (a sorted slice per room)
    rng = np.random.default_rng(3)
    x0, y0, x1, y1 = plan.bounds
    for n in (50, 60000):
        xy = np.column_stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)])
        xy = np.concatenate([xy, shapely.get_coordinates([r.polygon for r in plan.rooms])])
        want = np.full(len(xy), -1)
        for i in range(plan.n_rooms - 1, -1, -1):
            want[shapely.intersects_xy(plan.rooms[i].polygon, xy[:, 0], xy[:, 1])] = i
        assert np.array_equal(plan.room_of(xy), want)


def _portal_only_graph(grid, planner):
    # the planning graph without the crossing edges that are not portals
    coo = grid.graph.tocoo()
    reg = planner.region
    pe = planner.portal_edges
    key = np.minimum(coo.row, coo.col).astype(np.int64) * len(grid.xy) + np.maximum(coo.row,
                                                                                    coo.col)
    pkey = pe.min(axis=1).astype(np.int64) * len(grid.xy) + pe.max(axis=1)
    keep = (reg[coo.row] == reg[coo.col]) | np.isin(key, pkey)
    from scipy import sparse  # noqa: PLC0415 (test helper)
    return sparse.csr_matrix((coo.data[keep], (coo.row[keep], coo.col[keep])),
                             shape=grid.graph.shape)


def test_portal_paths_are_shortest_through_portals(grid):
    # the portal planner's path is a real path of the graph and exactly as long as Dijkstra's
    # on the graph whose only crossings between regions are the portals; and close to the
    # unconstrained shortest path (a door's middle instead of its best cell)
    planner = PortalPlanner(grid.graph, grid.xy, grid.room)
    assert 0 < planner.n_portals < planner.n_crossing
    g2 = _portal_only_graph(grid, planner)
    main = np.bincount(grid.component).argmax()
    cells = np.flatnonzero(grid.component == main)
    rng = np.random.default_rng(5)
    ratios = []
    for _ in range(60):
        s, t = (int(v) for v in rng.choice(cells, 2, replace=False))
        nodes = planner.path(s, t)
        assert nodes[0] == s and nodes[-1] == t
        w = np.array([grid.graph[a, b] for a, b in zip(nodes[:-1], nodes[1:])])
        assert np.all(w > 0)  # consecutive nodes are neighbours
        constrained = csgraph.dijkstra(g2, directed=True, indices=s)[t]
        assert w.sum() == pytest.approx(constrained, rel=1e-12)
        ratios.append(w.sum() / csgraph.dijkstra(grid.graph, directed=True, indices=s)[t])
    assert min(ratios) >= 1 - 1e-12 and np.median(ratios) < 1.03


def test_portals_keep_every_region_pair_connected(grid):
    # every pair of regions that touch keeps a portal, so no room is cut off
    planner = PortalPlanner(grid.graph, grid.xy, grid.room)
    coo = grid.graph.tocoo()
    reg = planner.region
    cross = reg[coo.row] != reg[coo.col]
    touching = {tuple(sorted(p)) for p in zip(reg[coo.row][cross], reg[coo.col][cross])}
    kept = {tuple(sorted(p)) for p in reg[planner.portal_edges]}
    assert touching == kept
    n_all = csgraph.connected_components(grid.graph, directed=False)[0]
    n_kept = csgraph.connected_components(_portal_only_graph(grid, planner), directed=False)[0]
    assert n_all == n_kept


def test_portal_path_inside_one_region_and_unreachable(grid):
    planner = PortalPlanner(grid.graph, grid.xy, grid.room)
    big = np.bincount(planner.region).argmax()
    cells = np.flatnonzero(planner.region == big)
    s, t = int(cells[0]), int(cells[-1])
    nodes = planner.path(s, t)
    cost = sum(grid.graph[a, b] for a, b in zip(nodes[:-1], nodes[1:]))
    assert cost == pytest.approx(csgraph.dijkstra(grid.graph, directed=True, indices=s)[t],
                                 rel=0.05)
    assert np.array_equal(planner.path(s, s), [s])
    other = np.flatnonzero(grid.component != grid.component[s])
    if len(other):
        assert planner.path(s, int(other[0])) is None
