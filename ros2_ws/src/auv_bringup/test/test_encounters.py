"""Encounters, near misses and collisions against the true world: entries into each band are
counted, not steps, moving and pop-up obstacles where and when they are; the summary's
clearance of a static world is the chart's."""

import numpy as np

from auv_bringup.summary import HULL_LENGTH_M, encounters, entries
from auv_common.world import Obstacle, World
from auv_viz import metrics


def test_entries_count_crossings_into_the_band_not_steps():
    gaps = np.array([30.0, 15.0, 10.0, 25.0, 18.0, 19.0, np.nan, 5.0, np.inf, 3.0])
    assert entries(gaps, 20.0) == 4      # at 1, 4 (after 25), 7 (after NaN), 9 (after inf)
    assert entries(gaps, 4.0) == 1
    assert entries(np.array([-1.0, -2.0, 5.0, -0.5]), 0.0) == 2
    assert entries(np.array([[1.0, 50.0], [50.0, 1.0]]), 20.0).tolist() == [1, 1]


def test_a_pass_through_a_static_sphere_is_one_of_each():
    w = World((Obstacle(5.0, center=[50.0, 0.0, 0.0]),
               Obstacle(5.0, center=[50.0, 100.0, 0.0])))
    t = np.arange(101.0)
    pos = np.stack([t, np.zeros_like(t), np.zeros_like(t)], axis=-1)[None]   # x = t, 1 m/s
    assert encounters(pos, t, w, ['auv0']) == [
        {'vehicle': 'auv0', 'obstacle': 0, 'encounter': 1, 'near_miss': 1, 'collision': 1}]


def test_a_moving_obstacle_crossing_twice_and_a_pop_up_count_where_and_when_they_are():
    t = np.arange(0.0, 200.0, 0.5)
    # the vehicle sits at the origin; a drifter passes 2 m from it at t = 50 s and a track
    # brings it back 10 m off at t = 150 s; a pop-up right beside it exists only from 180 s
    track = Obstacle(1.0, track=[(0.0, [-50.0, 3.0, 0.0]), (100.0, [50.0, 3.0, 0.0]),
                                 (150.0, [0.0, 11.0, 0.0]), (200.0, [-50.0, 11.0, 0.0])])
    popup = Obstacle(2.0, center=[8.0, 0.0, 0.0], appear_at=180.0)
    w = World((track, popup))
    pos = np.zeros((1, len(t), 3))
    got = encounters(pos, t, w, ['auv0'])
    assert got == [
        {'vehicle': 'auv0', 'obstacle': 0, 'encounter': 2, 'near_miss': 1, 'collision': 0},
        {'vehicle': 'auv0', 'obstacle': 1, 'encounter': 1, 'near_miss': 0, 'collision': 0}]
    # closest: the track 3 m off at t = 50 s, radius 1 m (a near miss: under one hull length)
    assert metrics.world_min_clearance(pos, t, w) == 2.0 < HULL_LENGTH_M


def test_a_lost_vehicle_leaves_no_encounter_behind():
    w = World((Obstacle(5.0, center=[0.0, 0.0, 0.0]),))
    pos = np.full((2, 4, 3), np.nan)
    pos[0, :2] = [[30.0, 0.0, 0.0], [10.0, 0.0, 0.0]]
    assert encounters(pos, np.arange(4.0), w, ['a', 'b']) == [
        {'vehicle': 'a', 'obstacle': 0, 'encounter': 1, 'near_miss': 0, 'collision': 0}]
    assert encounters(pos, np.arange(4.0), World(), ['a', 'b']) == []


def test_a_static_world_gives_the_same_clearance_as_the_chart_pair():
    rng = np.random.default_rng(2)
    w = World(tuple(Obstacle(r, center=c) for c, r in zip(rng.uniform(0, 100, (6, 3)),
                                                            rng.uniform(2, 9, 6), strict=True)))
    pos = rng.uniform(0, 100, (3, 50, 3))
    pos[1, 10:] = np.nan
    t = np.arange(50) * 0.1
    centers, radii = w.static_pair()
    assert metrics.world_min_clearance(pos, t, w) == metrics.min_clearance(pos, centers, radii)
    gaps, index = w.nearest(pos, t)
    assert np.nanmin(gaps) == metrics.min_clearance(pos, centers, radii)
    assert np.all(index[1, 10:] == -1) and np.all(np.isnan(gaps[1, 10:]))
    v, i = np.unravel_index(np.nanargmin(gaps), gaps.shape)
    d = np.linalg.norm(centers - pos[v, i], axis=1) - radii
    assert index[v, i] == np.argmin(d)
