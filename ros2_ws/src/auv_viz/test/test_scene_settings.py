"""auv-scene's parameters as a SceneConfig, without a node: the true world and the sonar cone
arrive as the launcher encodes them, and a bad one is refused naming the parameter."""

from __future__ import annotations

import numpy as np
import pytest

from auv_common.errors import ParameterError
from auv_common.world import Obstacle, World, world_parameters
from auv_viz import scene_node

WORLD = World((Obstacle(40.0, center=[130.0, 135.0, 125.0]),
               Obstacle(10.0, center=[200.0, 300.0, 200.0], velocity=[0.1, -0.1, 0.0]),
               Obstacle(15.0, center=[300.0, 370.0, 330.0], appear_at=300.0, known=False)))


def values(**changes) -> dict:
    """The declared parameters' defaults for a fleet of two, with ``changes``."""
    v = {name: p.default for name, p in scene_node.PARAMETERS.items()}
    v['vehicles'] = ['auv0', 'auv1']
    v.update(changes)
    return v


def test_without_a_world_or_a_sonar_the_scene_is_a_frozen_worlds():
    cfg = scene_node.settings(values())
    assert len(cfg.world) == 0 and cfg.sonar is None
    assert cfg.drawn == () and cfg.changing == ()


def test_the_world_parameter_is_the_world_the_launcher_encoded():
    cfg = scene_node.settings(values(world=world_parameters(WORLD)))
    assert cfg.drawn == (1, 2) and cfg.changing == (1, 2)     # the charted static is not drawn
    for t in (0.0, 250.0, 400.0):
        np.testing.assert_array_equal(cfg.world.centers_at(t), WORLD.centers_at(t))
        np.testing.assert_array_equal(cfg.world.present(t), WORLD.present(t))
    assert [o.known for o in cfg.world.obstacles] == [o.known for o in WORLD.obstacles]


def test_the_sonar_parameters_give_the_cone_in_each_vehicles_sonar_frame():
    cfg = scene_node.settings(values(sonar_range=80.0, sonar_fov=[90.0, 15.0]))
    assert cfg.sonar is not None
    assert (cfg.sonar.range_m, cfg.sonar.fov_deg) == (80.0, (90.0, 15.0))
    assert cfg.sonar_frames == ('auv0/sonar', 'auv1/sonar')


@pytest.mark.parametrize(('changes', 'key'), [
    ({'world': [1.0, 5.0]}, 'world'),                         # cut short
    ({'world': [*world_parameters(WORLD), 3.0]}, 'world'),    # a number beyond
    ({'sonar_range': 50.0, 'sonar_fov': [400.0, 20.0]}, 'sonar_fov'),
    ({'sonar_range': 50.0, 'sonar_fov': [90.0]}, 'sonar_fov'),
])
def test_a_bad_world_or_sonar_is_refused_naming_the_parameter(changes, key):
    with pytest.raises(ParameterError) as err:
        scene_node.settings(values(**changes))
    assert err.value.key == key
    assert '\n' not in str(err.value)
