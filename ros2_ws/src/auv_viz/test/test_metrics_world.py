"""Clearance of a flight against a world that moves: each obstacle where it is at each step."""

import numpy as np
import pytest

from auv_common.world import Obstacle, World
from auv_viz import metrics


def test_a_frozen_world_gives_the_frozen_figure():
    rng = np.random.default_rng(4)
    centers, radii = rng.uniform(0, 500, (6, 3)), rng.uniform(5, 40, 6)
    positions = rng.uniform(0, 500, (3, 50, 3))
    positions[1, 30:] = np.nan                                 # a vehicle lost midway
    world = World(tuple(Obstacle(r, center=c) for c, r in zip(centers, radii, strict=True)))
    t = np.arange(50) * 0.1
    assert metrics.world_min_clearance(positions, t, world) == pytest.approx(
        metrics.min_clearance(positions, centers, radii))


def test_a_moving_obstacle_is_met_where_it_is_at_each_step():
    t = np.arange(0.0, 101.0)
    # the vehicle holds at x = 100 m; the obstacle crosses it at t = 50 s
    positions = np.zeros((1, len(t), 3))
    positions[0, :, 0] = 100.0
    crosser = Obstacle(10.0, track=[(0.0, [0, 0, 0]), (100.0, [200, 0, 0])])
    assert metrics.world_min_clearance(positions, t, World((crosser,))) == pytest.approx(-10.0)
    # where it starts (the frozen view at t = 0) it is 90 m off
    assert metrics.min_clearance(positions, crosser.points[:1], [10.0]) == pytest.approx(90.0)
    late = Obstacle(10.0, center=[100, 0, 0], appear_at=200.0)  # appears after the flight
    assert metrics.world_min_clearance(positions, t, World((late,))) == np.inf
    assert metrics.world_min_clearance(positions, t, World()) == np.inf
