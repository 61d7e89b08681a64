"""The cost (eqs. 33-38) against hand computations, in both modes."""

import math

import numpy as np
import pytest

from auv_planner.cost import (
    CostConfig,
    CostMode,
    PathCost,
    clearance,
    diving_angles,
    max_diving_angle,
    path_length,
    segment_sphere_distances,
)
from auv_planner.scenario import Scenario


def scenario(obstacles=(), safety=5.0):
    """An environment only (the cost needs no start/goal; some cases put them near spheres)."""
    return Scenario('t', np.full(3, -100.0), np.full(3, 100.0), safety,
                    np.array([c for c, _ in obstacles], float).reshape(-1, 3),
                    np.array([r for _, r in obstacles], float))


SEG = np.array([[[0.0, 0, 0], [10, 0, 0]]])  # one path, one segment along x


@pytest.mark.parametrize(('center', 'radius', 'expected'), [
    ((5, 3, 0), 1, 2.0),          # closest point inside the segment: 3 - 1
    ((-3, 4, 0), 1, 4.0),         # closest point is the start (the line would give 4 - 1 = 3)
    ((13, 4, 0), 2, 3.0),         # closest point is the end: 5 - 2 (the line would give 2)
    ((5, 0, 0), 2, -2.0),         # the segment passes through the centre: -radius
    ((0, 0, 1), 3, -2.0),         # the start itself is inside
])
def test_segment_sphere_distance_by_hand(center, radius, expected):
    d = segment_sphere_distances(SEG, np.array([center], float), np.array([radius], float))
    assert d.shape == (1, 1, 1)
    assert d[0, 0, 0] == pytest.approx(expected, abs=1e-9)


def test_segment_sphere_distance_zero_length_segment_is_a_point():
    w = np.array([[[1.0, 2, 3], [1, 2, 3]]])
    d = segment_sphere_distances(w, np.array([[1.0, 2, 8]]), np.array([1.0]))
    assert d[0, 0, 0] == pytest.approx(4.0)


def test_segment_sphere_distance_matches_dense_sampling():
    rng = np.random.default_rng(1)
    w = rng.uniform(-50, 50, (20, 5, 3))
    c = rng.uniform(-50, 50, (4, 3))
    r = rng.uniform(1, 10, 4)
    t = np.linspace(0, 1, 4001)[:, None, None, None]
    pts = w[:, :-1, None, :] + t[..., None] * np.diff(w, axis=1)[:, :, None, :]
    dense = (np.linalg.norm(pts - c, axis=-1) - r).min(axis=0)
    got = segment_sphere_distances(w, c, r)
    assert got.shape == (20, 4, 4)
    assert np.all(got <= dense + 1e-9)         # exact minimum is never above a sample
    assert np.allclose(got, dense, atol=0.05)


def test_length_and_diving_angle_by_hand():
    # 3-4-5 horizontal, then 12 m straight down, then climbing at 30 degrees
    w = np.array([[[0.0, 0, 0], [3, 4, 0], [3, 4, 12], [3 + math.sqrt(3), 4, 11]]])
    assert path_length(w)[0] == pytest.approx(5 + 12 + 2)
    ang = diving_angles(w)[0]
    assert ang == pytest.approx([0.0, math.pi / 2, math.pi / 6])    # climbing counts, |angle|
    assert max_diving_angle(w)[0] == pytest.approx(math.pi / 2)
    diag = np.array([[[0.0, 0, 0], [1, 0, 1]]])
    assert max_diving_angle(diag)[0] == pytest.approx(math.pi / 4)


PATH = np.array([[[0.0, 0, 0], [3, 4, 0], [3, 4, 12]]])   # L = 17, G = pi/2


def test_paper_mode_feasible_is_length_plus_dive():
    sc = scenario([((60, 60, 60), 5)])
    cost = PathCost(sc, CostConfig(mode=CostMode.PAPER, rho=0.5))
    t = cost.terms(PATH)
    assert t.feasible[0]
    assert t.cost[0] == pytest.approx(17 + math.pi / 2)    # mu = 1: L + G
    assert t.collision[0] == pytest.approx(5 - t.r_min[0])  # eq. 35 upper branch (unused)


def test_paper_mode_collision_is_exponential_and_grazing_beats_feasible():
    # sphere centred 6 m beside the first segment's midpoint, radius 3: r_min = 3 < l_min = 5
    sc = scenario([((1.5 + 4.8, 2 - 3.6, 0), 3)])
    cost = PathCost(sc, CostConfig(mode=CostMode.PAPER, rho=0.5))
    t = cost.terms(PATH)
    assert t.r_min[0] == pytest.approx(3.0)
    assert not t.feasible[0]
    assert t.collision[0] == pytest.approx(math.e)          # e^{0.5 (5 - 3)}
    assert t.cost[0] == pytest.approx(math.e + math.pi / 2)  # mu = 0: C + G
    # the ill-posedness the README describes: this colliding path is cheaper than itself made
    # feasible (the same path with the obstacle moved away costs L + G)
    far = PathCost(scenario([((60, 60, 60), 5)]), CostConfig(mode=CostMode.PAPER, rho=0.5))
    assert t.cost[0] < far(PATH)[0]


def test_default_mode_by_hand():
    sc = scenario([((1.5 + 4.8, 2 - 3.6, 0), 3)])
    cfg = CostConfig(mode=CostMode.DEFAULT, dive_weight=2.0, violation_weight=10.0)
    cost = PathCost(sc, cfg)
    t = cost.terms(PATH)
    # segment 1: r = 3, violation 2; segment 2 (vertical at (3,4)): distance from the centre
    # (6.3, -1.6, 0) to the point (3, 4, 0) = sqrt(3.3^2 + 5.6^2), minus 3
    r2 = math.hypot(3.3, 5.6) - 3
    V = (5 - 3) + max(0.0, 5 - r2)
    B = 2 * math.sqrt(3 * 200 ** 2) + 2.0 * math.pi / 2
    assert cost.feasible_bound(3) == pytest.approx(B)
    assert t.violation[0] == pytest.approx(V)
    assert t.cost[0] == pytest.approx(B + 17 + 2.0 * math.pi / 2 + 10 * V)
    free = PathCost(scenario([((60, 60, 60), 5)]), cfg)
    assert free(PATH)[0] == pytest.approx(17 + math.pi)


def test_default_mode_every_infeasible_path_costs_more_than_every_feasible_one():
    rng = np.random.default_rng(0)
    sc = scenario([((0, 30, 30), 25), ((40, -20, 10), 20), ((-50, 0, -30), 30)], safety=4)
    w = rng.uniform(-100, 100, (2000, 6, 3))
    t = PathCost(sc).terms(w)
    assert 0 < t.feasible.sum() < len(w)
    assert t.cost[t.feasible].max() < t.cost[~t.feasible].min()


def test_no_obstacles_clearance_is_infinite_and_feasible():
    sc = scenario()
    t = PathCost(sc).terms(PATH)
    assert t.feasible[0] and math.isinf(t.r_min[0])
    assert math.isinf(clearance(PATH, sc.centers, sc.radii)[0])
    assert t.cost[0] == pytest.approx(17 + math.pi / 2)


def test_one_call_for_a_population_and_shape_check():
    sc = scenario([((10, 10, 10), 3)])
    w = np.random.default_rng(2).uniform(-100, 100, (7, 4, 3))
    c = PathCost(sc)(w)
    assert c.shape == (7,)
    one = [PathCost(sc)(w[i:i + 1])[0] for i in range(7)]
    assert np.allclose(c, one)
    with pytest.raises(ValueError):
        PathCost(sc)(w[0])


@pytest.mark.parametrize('bad', [{'rho': -1.0}, {'dive_weight': float('nan')},
                                 {'mode': 'paper'}, {'violation_weight': True}])
def test_cost_config_refuses_bad_values(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        CostConfig(**bad)
