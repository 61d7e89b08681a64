"""The true world as a flat ROS parameter: every kind of obstacle round-trips exactly, through
YAML too, and a list cut short or too long is refused."""

import numpy as np
import pytest
import yaml

from auv_common.world import Obstacle, World, world_from_parameters, world_parameters

WORLD = World((
    Obstacle(30.0, center=[100, 100, 95]),
    Obstacle(20.0, center=[250, 245, 255], known=False),
    Obstacle(15.0, center=[300, 300, 300], appear_at=200.0),
    Obstacle(10.0, center=[50, 400, 200], velocity=[1.0, -1.0, 0.0]),
    Obstacle(12.0, track=[(0.0, [0, 300, 100]), (400.0, [500, 300, 100])], appear_at=0.1,
             known=True),
    Obstacle(1.0 / 3.0, center=[0.1, 0.2, 0.3]),
))


def same(a: World, b: World) -> bool:
    t = np.linspace(-10.0, 600.0, 301)
    return (len(a) == len(b)
            and all(x.known == y.known and x.appear_at == y.appear_at and x.radius == y.radius
                    for x, y in zip(a.obstacles, b.obstacles, strict=True))
            and np.array_equal(a.centers_at(t), b.centers_at(t))
            and np.array_equal(a.present(t), b.present(t)))


def test_every_kind_round_trips_exactly_even_through_yaml():
    values = world_parameters(WORLD)
    assert all(isinstance(v, float) for v in values)
    assert same(world_from_parameters(values), WORLD)
    through = yaml.safe_load(yaml.safe_dump({'world': values}))['world']
    assert same(world_from_parameters(through), WORLD)


def test_the_empty_world_is_one_zero():
    assert world_parameters(World()) == [0.0]
    assert len(world_from_parameters([0.0])) == 0
    assert len(world_from_parameters([])) == 0


def test_a_list_cut_short_or_too_long_is_refused():
    values = world_parameters(WORLD)
    with pytest.raises(ValueError, match='cut short'):
        world_from_parameters(values[:-3])
    with pytest.raises(ValueError, match='2 numbers beyond'):
        world_from_parameters([*values, 1.0, 2.0])
    bad = list(values)
    bad[1] = -1.0                            # the first radius
    with pytest.raises(ValueError, match='radius'):
        world_from_parameters(bad)
