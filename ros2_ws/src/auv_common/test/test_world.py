"""The world model: obstacles where they are at t, present from appear_at, chart vs truth."""

import numpy as np
import pytest

from auv_common.geometry import sphere_clearance
from auv_common.world import Obstacle, World

STATIC = Obstacle(30.0, center=[100, 100, 95])
UNCHARTED = Obstacle(20.0, center=[250, 245, 255], known=False)
POPUP = Obstacle(15.0, center=[300, 300, 300], appear_at=200.0)
DRIFTER = Obstacle(10.0, center=[50, 400, 200], velocity=[1.0, -1.0, 0.0])
TRACKED = Obstacle(12.0, track=[(0.0, [0, 300, 100]), (400.0, [500, 300, 100])])
WORLD = World((STATIC, UNCHARTED, POPUP, DRIFTER, TRACKED))


def test_known_defaults_follow_the_kind():
    assert STATIC.known and STATIC.charted_static and not STATIC.moving
    assert not UNCHARTED.known and not UNCHARTED.moving
    assert not POPUP.known and not POPUP.charted_static
    assert not DRIFTER.known and DRIFTER.moving
    assert not TRACKED.known and TRACKED.moving
    told = Obstacle(15.0, center=[0, 0, 0], appear_at=5.0, known=True)
    assert told.known and not told.charted_static


def test_a_constant_velocity_moves_from_t0_and_never_stops():
    np.testing.assert_allclose(DRIFTER.center_at([-5.0, 0.0, 10.0, 1e4]),
                               [[50, 400, 200], [50, 400, 200], [60, 390, 200],
                                [50 + 1e4, 400 - 1e4, 200]])
    assert DRIFTER.max_speed == pytest.approx(np.sqrt(2))


def test_a_track_holds_its_ends_and_interpolates_between():
    c = TRACKED.center_at([-10.0, 0.0, 100.0, 400.0, 900.0])
    np.testing.assert_allclose(c[:, 0], [0, 0, 125, 500, 500])
    np.testing.assert_allclose(c[:, 1:], [[300, 100]] * 5)
    assert TRACKED.max_speed == pytest.approx(1.25)


def test_at_gives_only_what_is_present_where_it_is():
    centers, radii = WORLD.at(100.0)
    np.testing.assert_allclose(radii, [30, 20, 10, 12])          # the pop-up is not there yet
    np.testing.assert_allclose(centers[2], [150, 300, 200])
    np.testing.assert_allclose(centers[3], [125, 300, 100])
    centers, radii = WORLD.at(200.0)                              # present from appear_at on
    np.testing.assert_allclose(radii, [30, 20, 15, 10, 12])
    np.testing.assert_allclose(centers[2], [300, 300, 300])
    assert WORLD.present([199.9, 200.0])[:, 2].tolist() == [False, True]


def test_chart_is_the_known_part_with_its_motion_and_static_pair_the_planners():
    told = Obstacle(8.0, center=[0, 0, 0], velocity=[0.5, 0, 0], known=True)
    world = World((STATIC, UNCHARTED, told, POPUP))
    chart = world.chart()
    assert chart.obstacles == (STATIC, told)
    np.testing.assert_allclose(chart.at(10.0)[0], [[100, 100, 95], [5, 0, 0]])
    centers, radii = world.static_pair()
    np.testing.assert_allclose(centers, [[100, 100, 95]])
    np.testing.assert_allclose(radii, [30])
    empty = World().static_pair()
    assert empty[0].shape == (0, 3) and empty[1].shape == (0,)


def test_clearance_is_against_the_truth_at_each_time():
    t = np.array([0.0, 100.0, 250.0])
    pos = np.array([[[125, 300, 100], [125, 300, 100], [300, 300, 330]]], dtype=float)
    c = WORLD.clearance(pos, t)
    assert c.shape == (1, 3, 5)
    assert c[0, 1, 4] == pytest.approx(-12.0)                  # the track's centre at t = 100
    assert c[0, 0, 4] == pytest.approx(125.0 - 12.0)
    assert np.isinf(c[0, :2, 2]).all() and c[0, 2, 2] == pytest.approx(15.0)
    nan = WORLD.clearance(np.full((1, 3, 3), np.nan), t)
    assert np.isnan(nan).all()


def test_closest_approach_is_exact_on_a_segment():
    gaps, when = World((TRACKED, POPUP)).closest_approach([[250, 320, 100], [0, 0, 0]],
                                                          0.0, 1000.0)
    assert gaps[0, 0] == pytest.approx(20.0 - 12.0) and when[0, 0] == pytest.approx(200.0)
    # the pop-up counts only from t = 200 s; absent throughout a window it is +inf
    assert when[1, 1] == pytest.approx(200.0)
    gaps, when = World((POPUP,)).closest_approach([[0, 0, 0]], 0.0, 150.0)
    assert np.isinf(gaps[0, 0]) and np.isnan(when[0, 0])


@pytest.mark.parametrize('kwargs, match', [
    ({'radius': 0.0, 'center': [0, 0, 0]}, 'radius'),
    ({'radius': 1.0}, 'exactly one'),
    ({'radius': 1.0, 'center': [0, 0, 0], 'track': [(0, [0, 0, 0]), (1, [1, 0, 0])]},
     'exactly one'),
    ({'radius': 1.0, 'track': [(0, [0, 0, 0])]}, 'at least 2'),
    ({'radius': 1.0, 'track': [(5, [0, 0, 0]), (5, [1, 0, 0])]}, 'increase'),
    ({'radius': 1.0, 'track': [(0, [0, 0, 0]), (1, [1, 0, 0])], 'velocity': [1, 0, 0]},
     'velocity'),
    ({'radius': 1.0, 'center': [0, np.nan, 0]}, 'finite'),
])
def test_bad_obstacles_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Obstacle(**kwargs)


# properties over seeded random worlds (auv_common's tests take no hypothesis)
@pytest.mark.parametrize('seed', range(20))
def test_a_static_world_measures_as_the_frozen_pair(seed):
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-500, 500, (int(rng.integers(1, 6)), 3))
    radii = rng.uniform(1.0, 40.0, len(centers))
    world = World(tuple(Obstacle(r, center=c) for c, r in zip(centers, radii, strict=True)))
    pos = rng.uniform(-500, 500, (2, 7, 3))
    got = world.clearance(pos, np.arange(7.0)).min(axis=-1)
    np.testing.assert_allclose(got, sphere_clearance(pos, centers, radii))
    np.testing.assert_array_equal(world.static_pair()[0], centers)


@pytest.mark.parametrize('seed', range(20))
def test_closest_approach_is_no_farther_than_any_sampled_time(seed):
    rng = np.random.default_rng(seed)
    times = np.sort(rng.choice(np.arange(0.0, 1000.0, 7.0), int(rng.integers(2, 7)),
                               replace=False))
    track = [(t, rng.uniform(-400, 400, 3)) for t in times]
    appear = float(rng.uniform(0, 600)) if seed % 2 else None
    world = World((Obstacle(5.0, track=track, appear_at=appear),))
    target = rng.uniform(-400, 400, 3)
    t0, t1 = sorted(rng.uniform(0, 1200, 2))
    gaps, when = world.closest_approach([target], t0, t1)
    samples = np.linspace(t0, t1, 2001)
    sampled = world.clearance(np.broadcast_to(target, (2001, 3)), samples)[:, 0]
    assert gaps[0, 0] <= sampled.min() + 1e-6
    if np.isinf(gaps[0, 0]):
        assert appear is not None and appear > t1 and np.isinf(sampled).all()
        return
    assert max(t0, appear or t0) - 1e-9 <= when[0, 0] <= t1 + 1e-9
    at_when = world.clearance(np.array([target]), [when[0, 0]])[0, 0]
    assert at_when == pytest.approx(gaps[0, 0], abs=1e-6)
