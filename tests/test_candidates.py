"""Candidate grid: spacing rule, the paper's corridor count, and the coverage guarantee."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box

from lpopt.config import CameraConfig
from lpopt.errors import InputError
from lpopt.geometry import (
    candidate_grid,
    corridor,
    grid_spacing,
    sda_inscribed_radius,
    sda_polygon,
)


@pytest.mark.parametrize("near,far,beta", [(0.3, 1.7, 30.0), (0.0, 1.0, 20.0), (0.8, 1.2, 45.0),
                                           (0.1, 3.0, 70.0)])
def test_inscribed_radius_matches_shapely(near, far, beta):
    rho, centre = sda_inscribed_radius(near, far, beta)
    tb = math.tan(math.radians(beta))
    trap = Polygon([(near, -near * tb), (far, -far * tb), (far, far * tb), (near, near * tb)])
    ref = shapely.maximum_inscribed_circle(trap, tolerance=1e-6)
    assert rho == pytest.approx(ref.length, abs=2e-5)
    # the disc returned really fits
    assert trap.buffer(-rho + 1e-9).contains(shapely.Point(centre, 0)) or \
        trap.exterior.distance(shapely.Point(centre, 0)) == pytest.approx(rho)


def test_default_spacing_is_about_08_m():
    rho, _ = sda_inscribed_radius(0.3, 1.7, 30.0)
    assert rho == pytest.approx(1.7 / 3)
    assert grid_spacing(CameraConfig()) == pytest.approx(math.sqrt(2) * 1.7 / 3)
    assert grid_spacing(CameraConfig(), "hex") == pytest.approx(math.sqrt(3) * 1.7 / 3)


def test_corridor_count_is_the_papers():
    cands = candidate_grid(corridor(4.0, 70.0), CameraConfig(), wall_margin_m=0.2)
    assert len(cands) == 435  # paper: 430
    assert abs(len(cands) - 430) / 430 < 0.03
    xs, ys = np.unique(cands[:, 0].round(9)), np.unique(cands[:, 1].round(9))
    assert len(xs) == 87 and len(ys) == 5
    # centred grid: symmetric about the corridor centre lines
    assert xs.mean() == pytest.approx(35.0) and ys.mean() == pytest.approx(2.0)
    assert np.allclose(np.diff(xs), grid_spacing(CameraConfig()))


def test_candidates_inside_placeable_area_and_outside_keepouts():
    plan = corridor(4.0, 20.0)
    ko = box(5, 0, 9, 4)
    for grid in ("square", "hex"):
        c = candidate_grid(plan, CameraConfig(), grid=grid, wall_margin_m=0.5, keepouts=[ko])
        assert len(c)
        assert np.all(plan.clearance(c) >= 0.5 - 1e-9)
        assert not shapely.contains_xy(ko, c[:, 0], c[:, 1]).any()
    a = candidate_grid(plan, CameraConfig(), grid="hex", wall_margin_m=0.2)
    b = candidate_grid(plan, CameraConfig(), grid="hex", wall_margin_m=0.2)
    assert np.array_equal(a, b)


def test_empty_when_nothing_fits():
    c = candidate_grid(corridor(0.3, 5.0), CameraConfig(), wall_margin_m=0.2)
    assert c.shape == (0, 2)


def test_bad_inputs():
    with pytest.raises(InputError, match="grid must be"):
        candidate_grid(corridor(), CameraConfig(), grid="tri")
    with pytest.raises(InputError, match="wall_margin_m"):
        candidate_grid(corridor(), CameraConfig(), wall_margin_m=-1.0)
    with pytest.raises(InputError, match="near_m < far_m"):
        sda_inscribed_radius(2.0, 1.0, 30.0)


def test_sda_polygon_geometry():
    cam = CameraConfig(mount_x_m=0.1)
    poly = sda_polygon((1.0, 2.0, math.pi / 2), cam, n_arc=512)
    beta = math.radians(30)
    # annular sector area beta (R^2 - r^2), apex at (1, 2.1), pointing along +y
    assert poly.area == pytest.approx(beta * (1.7 ** 2 - 0.3 ** 2), rel=1e-4)
    for d, b, inside in ((1.0, 0.0, True), (1.69, 0.5, True), (1.71, 0.0, False),
                         (0.29, 0.0, False), (1.0, 0.54, False), (0.31, -0.5, True)):
        x, y = 1.0 - d * math.sin(b), 2.1 + d * math.cos(b)
        assert poly.contains(shapely.Point(x, y)) == inside, (d, b)


def _coverage_failures(plan, cands, camera, placeable, n_poses, seed):
    """Independent check: SDA sectors by hand, candidate-in-SDA exactly, line of sight by shapely.

    Returns (number of poses whose SDA lies in the placeable area, number of those poses that
    see no candidate).
    """
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = plan.bounds
    pts = rng.uniform([x0, y0], [x1, y1], size=(n_poses * 4, 2))
    pts = pts[plan.contains(pts)][:n_poses]
    theta = rng.uniform(-math.pi, math.pi, size=len(pts))
    beta = math.radians(camera.half_angle_deg)
    fwd = np.column_stack([np.cos(theta), np.sin(theta)])
    apex = pts + camera.mount_x_m * fwd
    # annular sector with outer chords pushed out so the ring contains the exact sector
    # (the SDA must lie in the placeable area: a ring inside it would be optimistic)
    n_arc = 64
    phi = np.linspace(-beta, beta, n_arc + 1)
    far = camera.far_m / math.cos(beta / n_arc)
    local = np.vstack([far * np.column_stack([np.cos(phi), np.sin(phi)]),
                       camera.near_m * np.column_stack([np.cos(phi[::-1]), np.sin(phi[::-1])])])
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    rings = np.stack([apex[:, None, 0] + c * local[:, 0] - s * local[:, 1],
                      apex[:, None, 1] + s * local[:, 0] + c * local[:, 1]], axis=-1)
    sdas = shapely.polygons(rings)
    shapely.prepare(placeable)
    ok = shapely.contains(placeable, sdas)
    sdas, apex = sdas[ok], apex[ok]
    theta = theta[ok]
    tree = shapely.STRtree(shapely.points(cands))
    pose_i, cand_i = tree.query(sdas, predicate="intersects")
    rel = cands[cand_i] - apex[pose_i]
    d = np.hypot(rel[:, 0], rel[:, 1])
    bearing = np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - theta[pose_i])))
    exact = (d >= camera.near_m) & (d <= camera.far_m) & (np.abs(bearing) <= beta)
    pose_i, cand_i = pose_i[exact], cand_i[exact]
    sight = shapely.linestrings(np.stack([apex[pose_i], cands[cand_i]], axis=1))
    wall_tree = shapely.STRtree(shapely.linestrings(plan.walls))
    blocked_line, _ = wall_tree.query(sight, predicate="intersects")
    clear = np.ones(len(pose_i), dtype=bool)
    clear[blocked_line] = False
    seen = np.zeros(len(sdas), dtype=bool)
    seen[pose_i[clear]] = True
    return int(len(sdas)), int((~seen).sum())


@pytest.mark.parametrize("grid", ["square", "hex"])
def test_guarantee_corridor(grid):
    plan, cam = corridor(4.0, 70.0), CameraConfig()
    cands = candidate_grid(plan, cam, grid=grid, wall_margin_m=0.2)
    n_ok, n_fail = _coverage_failures(plan, cands, cam, plan.placeable_area(0.2), 10_000, seed=3)
    assert n_ok >= 3000
    assert n_fail == 0


def test_guarantee_willow(willow_env):
    plan, cam = willow_env.plan, willow_env.scenario.camera
    margin = willow_env.scenario.placement.wall_margin_m
    n_ok, n_fail = _coverage_failures(plan, willow_env.candidates, cam,
                                      plan.placeable_area(margin), 12_000, seed=4)
    assert n_ok >= 1000
    assert n_fail == 0


def test_guarantee_check_can_fail():
    # a grid twice too coarse (spacing of a camera with a larger far distance) leaves holes
    plan = corridor(4.0, 70.0)
    coarse = candidate_grid(plan, CameraConfig(far_m=3.4, near_m=0.6), wall_margin_m=0.2)
    n_ok, n_fail = _coverage_failures(plan, coarse, CameraConfig(), plan.placeable_area(0.2),
                                      4000, seed=5)
    assert n_fail > 0
