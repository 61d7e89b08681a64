"""auv-scene's parameters as a SceneConfig, without a node: the true world, the sonar cone,
navigation and the USBL station arrive as the launcher encodes them, and a bad one is refused
naming the parameter; the belief a scene draws is the one of its stamp, or the newest before."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from auv_common.errors import ParameterError
from auv_common.world import Obstacle, World, world_parameters
from auv_viz import scene, scene_node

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
    assert not cfg.navigation and cfg.usbl_position is None and cfg.ring == ()


def test_navigation_and_the_usbl_station_are_the_launchers_parameters():
    cfg = scene_node.settings(values(navigation=True, usbl_position=[250.0, 250.0, 0.0],
                                     usbl_max_range=1000.0))
    assert cfg.navigation
    assert cfg.usbl_position == (250.0, 250.0, 0.0) and cfg.usbl_max_range == 1000.0
    assert len(cfg.ring) == scene.RING_SEGMENTS + 1
    # a station at the origin is a station: [0.0] alone says none
    assert scene_node.settings(values(usbl_position=[0.0, 0.0, 0.0])).usbl_position == (
        0.0, 0.0, 0.0)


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
    ({'usbl_position': [1.0, 2.0]}, 'usbl_position'),
    ({'usbl_max_range': -5.0}, 'usbl_max_range'),
])
def test_a_bad_world_or_sonar_is_refused_naming_the_parameter(changes, key):
    with pytest.raises(ParameterError) as err:
        scene_node.settings(values(**changes))
    assert err.value.key == key
    assert '\n' not in str(err.value)


TS = get_typestore(Stores.ROS2_JAZZY)
DT = 100_000_000


def odometry(t_ns: int, x: float, var: float) -> bytes:
    """A serialized nav_msgs/Odometry at (x, 0, 5), position variance ``var`` on each axis."""
    T = TS.types
    cov = np.zeros(36)
    cov[[0, 7, 14]] = var
    V = T['geometry_msgs/msg/Vector3']
    msg = T['nav_msgs/msg/Odometry'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id='map_ned'),
        child_frame_id='auv0/base_link_frd',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=T['geometry_msgs/msg/Pose'](
            position=T['geometry_msgs/msg/Point'](x=x, y=0.0, z=5.0),
            orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=cov),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](twist=T['geometry_msgs/msg/Twist'](
            linear=V(x=0.0, y=0.0, z=0.0), angular=V(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)))
    return bytes(TS.serialize_cdr(msg, 'nav_msgs/msg/Odometry'))


def host(**changes) -> SimpleNamespace:
    """What SceneNode.on_belief and SceneNode.belief use of a node, for a fleet of two."""
    return SimpleNamespace(cfg=scene_node.settings(values(**changes)),
                           beliefs=[scene.History[bytes]() for _ in range(2)])


def test_the_belief_drawn_is_the_one_of_the_scenes_stamp_or_the_newest_before():
    node = host(navigation=True)
    for k in range(5):
        scene_node.SceneNode.on_belief(node, 1, odometry(k * DT, float(k), 0.5 * k))
    b = scene_node.SceneNode.belief(node, 1, 3 * DT)
    assert b.position == (3.0, 0.0, 5.0) and b.covariance == (1.5, 0.0, 0.0, 1.5, 0.0, 1.5)
    later = scene_node.SceneNode.belief(node, 1, 9 * DT)            # the filter trails
    assert later.position == (4.0, 0.0, 5.0)
    assert scene_node.SceneNode.belief(node, 0, 3 * DT) is None     # auv0 believes nothing yet
    node.beliefs[0].add(0, b'\x00\x01\x00\x00\x07')                  # bytes that do not read
    assert scene_node.SceneNode.belief(node, 0, 0) is None


def test_without_navigation_odometry_handed_in_as_a_belief_is_dropped():
    node = host()
    scene_node.SceneNode.on_belief(node, 0, odometry(0, 1.0, 1.0))
    assert node.beliefs[0].values == {}


def path(points):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path

    msg = Path()
    for p in points:
        ps = PoseStamped()
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = map(float, p)
        msg.poses.append(ps)
    return msg


@pytest.mark.parametrize('order', ['plan first', 'flown first'])
def test_the_path_drawn_is_the_re_planned_one_whatever_order_the_two_latched_topics_come(
        order):
    plan, flown = [[0, 0, 10], [200, 0, 10]], [[0, 0, 10], [30, 12, 10], [200, 0, 10]]
    node = SimpleNamespace(flown={}, planned={}, stamp_ns=0, drawn=[])
    node.publish_scene = lambda t_ns: node.drawn.append(
        {k: v.tolist() for k, v in scene_node.SceneNode.paths(node).items()})
    calls = [(scene_node.SceneNode.on_path, plan), (scene_node.SceneNode.on_flown, flown)]
    for on, points in (calls if order == 'plan first' else calls[::-1]):
        on(node, 1, path(points))
    assert node.drawn[-1] == {1: flown} and len(node.drawn) == 2    # a late scene's view too
    scene_node.SceneNode.on_path(node, 0, path(plan))                # another vehicle: its plan
    assert node.drawn[-1] == {1: flown, 0: plan}
