import math

import numpy as np
import pytest
import torch

from ppl_publicself.world import WorldConfig, geometry

FOV = math.radians(90)


def reference_in_cone(o, h, p, fov, rng):
    """Scalar reference: angle via atan2."""
    d = np.asarray(p, float) - np.asarray(o, float)
    dist = math.hypot(*d)
    if dist == 0:
        return True
    diff = abs(math.remainder(math.atan2(d[1], d[0]) - h, math.tau))
    return dist <= rng and diff <= fov / 2


@pytest.mark.parametrize(
    "point, expected",
    [
        ((3.0, 0.0), True),       # straight ahead
        ((5.0, 0.0), True),       # exactly at the range: inclusive
        ((5.001, 0.0), False),    # just beyond the range
        ((3.0, 3.0), True),       # exactly on the cone's left edge (45 deg)
        ((3.0, -3.0), True),      # exactly on the right edge
        ((3.0, 3.01), False),     # just outside the edge
        ((-1.0, 0.0), False),     # behind
        ((0.0, 2.0), False),      # to the side
        ((0.0, 0.0), True),       # the eye itself
    ],
)
def test_in_cone_inside_outside_and_edges(point, expected):
    assert bool(geometry.in_cone(np.zeros(2), 0.0, np.array(point), FOV, 5.0)) is expected


def test_in_cone_rotates_with_heading():
    # facing up (90 deg): a point above is seen, a point to the right is not
    assert geometry.in_cone((0, 0), math.pi / 2, (0, 3), FOV, 5.0)
    assert not geometry.in_cone((0, 0), math.pi / 2, (3, 0), FOV, 5.0)


def test_in_cone_vectorised_matches_scalar_reference():
    rng = np.random.default_rng(1)
    origins = rng.uniform(0, 25, size=(50, 1, 2))
    headings = rng.uniform(-math.pi, math.pi, size=(50, 1))
    points = rng.uniform(0, 25, size=(1, 400, 2))
    got = geometry.in_cone(origins, headings, points, FOV, 8.0)
    assert got.shape == (50, 400) and got.dtype == bool
    want = np.array([[reference_in_cone(origins[i, 0], headings[i, 0], points[0, j], FOV, 8.0)
                      for j in range(400)] for i in range(50)])
    assert (got == want).mean() == 1.0
    assert 0.02 < got.mean() < 0.5  # the test exercises both outcomes


def test_torch_in_torch_out_same_answers():
    rng = np.random.default_rng(2)
    o = rng.uniform(0, 25, size=(20, 2))
    h = rng.uniform(-3, 3, size=20)
    p = rng.uniform(0, 25, size=(20, 2))
    walls = np.array([[[12, 0], [12, 5]]], float)
    np_vis = geometry.visible(o, h, p, FOV, 10.0, walls)
    t_vis = geometry.visible(torch.tensor(o), torch.tensor(h), torch.tensor(p), FOV, 10.0, walls)
    assert isinstance(t_vis, torch.Tensor) and t_vis.dtype == torch.bool
    assert np.array_equal(t_vis.numpy(), np_vis)
    t_area = geometry.in_area(torch.tensor(p), (8, 17, 0, 7))
    assert isinstance(t_area, torch.Tensor) and np.array_equal(t_area.numpy(), geometry.in_area(p, (8, 17, 0, 7)))


def test_wall_occludes_points_behind_it():
    wall = np.array([[[2.0, -1.0], [2.0, 1.0]]])
    pts = np.array([[3.0, 0.0], [1.0, 0.0], [3.0, 3.0], [4.0, 2.0]])
    occ = geometry.occluded(np.zeros(2), pts, wall)
    # behind the wall; in front of it; beside it; sight line through the wall's end point (touching blocks)
    assert occ.tolist() == [True, False, False, True]
    vis = geometry.visible(np.zeros(2), 0.0, pts, FOV, 10.0, wall)
    assert vis.tolist() == [False, True, True, False]  # (3, 3): on the cone's edge, its sight line passes the wall
    # without walls nothing is occluded, for any batch shape
    assert geometry.occluded(np.zeros((3, 1, 2)), np.ones((1, 4, 2)), np.zeros((0, 2, 2))).shape == (3, 4)


def test_observer_area_default_is_middle_third_with_inclusive_edges():
    cfg = WorldConfig()
    assert cfg.area_bounds() == (8.0, 17.0, 0.0, 7.0)
    pts = np.array([[8.0, 3.0], [17.0, 3.0], [12.0, 0.0], [12.0, 7.0], [7.99, 3.0], [17.01, 3.0], [12.0, 7.01], [12.5, 3.5]])
    assert geometry.in_area(pts, cfg.area_bounds()).tolist() == [True, True, True, True, False, False, False, True]
    centres = cfg.cell_centers()
    inside = geometry.in_area(centres, cfg.area_bounds())
    assert inside.sum() == 9 * 7  # columns 8..16, all rows


def test_cast_rays_depth_and_kinds():
    # actor at (1, 3.5) facing right; an apple 3 cells ahead; the right border 24 cells ahead
    depth, hit = geometry.cast_rays(np.array([1.0, 3.5]), 0.0, FOV, 65, 10.0, WorldConfig().border_array(),
                                    np.array([[4.0, 3.5]]), np.array([0]), 0.25)
    mid = 32
    assert hit[mid] == geometry.HIT_APPLE and depth[mid] == pytest.approx(2.75)
    # rays at the cone's edge hit the top/bottom border (y = 7 or 0) at distance 3.5 * sqrt(2)
    assert hit[0] == geometry.HIT_WALL and depth[0] == pytest.approx(3.5 * math.sqrt(2))
    # facing left, the left border is 1 cell away
    d2, h2 = geometry.cast_rays(np.array([1.0, 3.5]), math.pi, FOV, 65, 10.0, WorldConfig().border_array(),
                                np.zeros((0, 2)), np.zeros(0), 0.25)
    assert h2[mid] == geometry.HIT_WALL and d2[mid] == pytest.approx(1.0)
    # nothing within range: depth is the range, code HIT_NONE
    d3, h3 = geometry.cast_rays(np.array([1.0, 3.5]), 0.0, math.radians(10), 5, 10.0, WorldConfig().border_array(),
                                np.zeros((0, 2)), np.zeros(0), 0.25)
    assert (h3 == geometry.HIT_NONE).all() and (d3 == 10.0).all()


def test_cast_rays_batched_over_poses():
    o = np.array([[1.0, 3.5], [20.0, 2.0]])
    h = np.array([0.0, 1.0])
    d, k = geometry.cast_rays(o, h, FOV, 16, 10.0, WorldConfig().border_array(), np.array([[4.0, 3.5]]), [1], 0.25)
    d0, k0 = geometry.cast_rays(o[1], h[1], FOV, 16, 10.0, WorldConfig().border_array(), np.array([[4.0, 3.5]]), [1], 0.25)
    assert d.shape == (2, 16) and np.array_equal(d[1], d0) and np.array_equal(k[1], k0)
