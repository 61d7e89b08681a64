"""auv_viz.scene without ROS: marker geometry from plain values, formation errors, link
statistics, and the stamp a scene is drawn at."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from auv_common.errors import ParameterError
from auv_viz import scene

NAMES = ('auv0', 'auv1', 'auv2')
OFFSETS = np.array([[0.0, 0.0, 0.0], [9.0, -9.0, 0.0], [-9.0, 9.0, 2.0]])
GOAL = (490.0, 490.0, 490.0)


@pytest.fixture
def cfg() -> scene.SceneConfig:
    return scene.SceneConfig(NAMES, OFFSETS, GOAL, safety_distance=5.0, goal_tolerance=2.0,
                             hull_length=4.215, hull_diameter=0.81)


def test_shapes_are_numbered_as_visualization_msgs_numbers_them():
    marker = get_typestore(Stores.ROS2_JAZZY).types['visualization_msgs/msg/Marker']
    assert [int(s) for s in scene.Shape] == [marker.ARROW, marker.SPHERE, marker.LINE_STRIP,
                                              marker.TEXT_VIEW_FACING]


def test_hull_is_the_vehicle_length_along_its_body_x_axis_centred_on_it(cfg):
    m = scene.hull(1, cfg)
    assert m.shape is scene.Shape.ARROW and m.frame_locked
    assert m.frame == 'auv1/ground_truth/base_link_frd'
    assert m.scale[0] == cfg.hull_length and m.scale[1] == cfg.hull_diameter
    assert m.orientation == (0.0, 0.0, 0.0, 1.0)            # along the body x axis
    tail = np.array(m.position)
    bow = tail + (cfg.hull_length, 0.0, 0.0)                # an arrow extends along its x
    np.testing.assert_allclose((tail + bow) / 2, (0.0, 0.0, 0.0), atol=1e-12)


def test_label_names_the_vehicle_above_it(cfg):
    m = scene.label(2, cfg)
    assert m.shape is scene.Shape.TEXT and m.text == NAMES[2]
    assert m.frame == 'auv2/ground_truth/base_link_frd' and m.frame_locked
    assert m.position[:2] == (0.0, 0.0)
    assert m.position[2] < -cfg.hull_diameter / 2           # body z is down: above is z < 0


def test_goal_slots_are_the_leaders_goal_plus_each_offset(cfg):
    slots = scene.goal_slots(cfg)
    assert [m.id for m in slots] == [0, 1, 2]
    for k, m in enumerate(slots):
        np.testing.assert_allclose(m.position, np.add(GOAL, OFFSETS[k]))
        assert m.scale == (2 * cfg.goal_tolerance,) * 3
    no_goal = scene.SceneConfig(NAMES, OFFSETS)
    assert scene.goal_slots(no_goal) == []


def test_current_slots_follow_the_leader(cfg):
    leader = scene.Pose((50.0, 60.0, 70.0), 1.0)
    slots = scene.slots(cfg, leader)
    assert [m.id for m in slots] == [1, 2]                   # followers only
    for m in slots:
        np.testing.assert_allclose(m.position, np.add(leader.position, OFFSETS[m.id]))
    assert scene.slots(cfg, None) == []


def test_path_line_runs_through_the_waypoints(cfg):
    points = np.array([[10.0, 10.0, 10.0], [200.0, 150.0, 90.0], [490.0, 490.0, 490.0]])
    m = scene.path_line(1, points, cfg)
    assert m.shape is scene.Shape.LINE_STRIP and m.scale[0] == cfg.line_width
    np.testing.assert_array_equal(m.points, points)


def test_every_obstacle_has_a_safety_shell_of_radius_plus_safety_distance(cfg):
    centers, radii = np.array([[300.0, 300.0, 300.0], [100.0, 50.0, 80.0]]), np.array([40., 6.])
    out = scene.obstacles(centers, radii, cfg)
    spheres = [m for m in out if m.ns == 'obstacles']
    shells = [m for m in out if m.ns == 'safety']
    assert [m.scale[0] for m in spheres] == list(2 * radii)
    assert [m.scale[0] for m in shells] == list(2 * (radii + cfg.safety_distance))
    assert [m.position for m in shells] == [m.position for m in spheres]
    assert all(m.rgba[3] < spheres[0].rgba[3] for m in shells)      # translucent
    no_shell = scene.SceneConfig(NAMES, OFFSETS, safety_distance=0.0)
    assert {m.ns for m in scene.obstacles(centers, radii, no_shell)} == {'obstacles'}


def test_scene_markers_are_unique_by_namespace_and_id(cfg):
    poses = {k: scene.Pose(tuple(np.add((10.0, 10.0, 10.0), OFFSETS[k])), 0.5)
             for k in range(3)}
    paths = {k: np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]) + OFFSETS[k] for k in range(3)}
    spheres = (np.array([[300.0, 300.0, 300.0]]), np.array([40.0]))
    out = scene.scene_markers(cfg, poses, paths, spheres)
    keys = [(m.ns, m.id) for m in out]
    assert len(keys) == len(set(keys))
    assert {m.frame for m in out} == {'', *(f'{n}/ground_truth/base_link_frd' for n in NAMES)}
    counts = {ns: sum(1 for m in out if m.ns == ns) for ns in {m.ns for m in out}}
    assert counts == {'hulls': 3, 'labels': 3, 'goal_slots': 3, 'slots': 2, 'paths': 3,
                      'obstacles': 1, 'safety': 1}
    # before any odometry: no hulls, labels or current slots
    early = scene.scene_markers(cfg, {}, paths, None)
    assert {m.ns for m in early} == {'goal_slots', 'paths'}


def test_formation_error_is_zero_in_formation_and_the_slot_error_otherwise():
    leader = np.array([120.0, 80.0, 40.0])
    translate = np.array([3.0, -2.0, 1.0])
    positions = leader + OFFSETS + translate            # a rigid translate of the formation
    np.testing.assert_allclose(scene.formation_errors(positions, OFFSETS), [0.0, 0.0],
                               atol=1e-12)
    moved = positions.copy()
    moved[2] += (0.3, 0.4, 0.0)                          # auv2 0.5 m off its slot
    np.testing.assert_allclose(scene.formation_errors(moved, OFFSETS), [0.0, 0.5])
    unknown = positions.copy()
    unknown[1] = np.nan
    errors = scene.formation_errors(unknown, OFFSETS)
    assert math.isnan(errors[0]) and errors[1] == pytest.approx(0.0)


def statuses():
    """/comms/stats as diagnostics_of gives it (auv_formation.comms_node.stats_msg names)."""
    def values(sent, delivered, dropped, loss):
        return {'sent': str(sent), 'delivered': str(delivered), 'dropped': str(dropped),
                'range': '0', 'loss': str(loss), 'burst': '0', 'silent': '2'}
    return {'comms: auv0 -> auv1': values(40, 30, 10, 10),
            'comms: auv1 -> auv0': values(40, 40, 0, 0),
            'comms: auv2 -> auv0': values(0, 0, 0, 0),
            'comms: unknown senders': {'ignored': '0'}}


def test_links_are_every_directed_pair_sender_major():
    assert scene.links(NAMES) == [('auv0', 'auv1'), ('auv0', 'auv2'), ('auv1', 'auv0'),
                                  ('auv1', 'auv2'), ('auv2', 'auv0'), ('auv2', 'auv1')]
    assert scene.link_of('comms: auv1 -> auv2') == ('auv1', 'auv2')
    assert scene.link_of('comms: unknown senders') is None


def test_link_table_lays_the_statistics_out_as_numbers():
    table = np.array(scene.link_table(NAMES, statuses()))
    rows = table.reshape(len(scene.links(NAMES)), len(scene.LINK_FIELDS))
    field = {f: i for i, f in enumerate(scene.LINK_FIELDS)}
    index = {link: i for i, link in enumerate(scene.links(NAMES))}
    a01 = rows[index[('auv0', 'auv1')]]
    assert (a01[field['sent']], a01[field['delivered']], a01[field['loss']]) == (40, 30, 10)
    assert a01[field['delivery']] == pytest.approx(30 / 40)
    assert rows[index[('auv1', 'auv0')]][field['delivery']] == 1.0
    assert math.isnan(rows[index[('auv2', 'auv0')]][field['delivery']])     # nothing sent
    assert np.all(np.isnan(rows[index[('auv0', 'auv2')]]))                # no such status


def test_history_keeps_the_newest_stamps():
    h = scene.History[int](keep=3)
    for t in (10, 20, 30, 40):
        h.add(t, t)
    assert sorted(h.values) == [20, 30, 40] and h.newest == 40


def test_newest_common_stamp_skips_a_silent_vehicle():
    a, b, c = (scene.History[int]() for _ in range(3))
    for t in range(0, 50, 10):
        a.add(t, t)
        b.add(t, t)
    a.add(50, 50)                               # b has not reported 50 yet
    c.add(0, 0)                                 # c went silent at 0
    stamp, live = scene.newest_common([a, b, c], stale_ns=20)
    assert (stamp, live) == (40, [True, True, False])
    stamp, live = scene.newest_common([a, b, c], stale_ns=100)
    assert (stamp, live) == (0, [True, True, True])
    assert scene.newest_common([scene.History[int]()], 10) == (None, [False])


@pytest.mark.parametrize('kwargs, key', [
    ({'offsets': np.zeros((2, 3))}, 'offsets'),                 # 3 vehicles, 2 offsets
    ({'offsets': np.ones((3, 3))}, 'offsets'),                  # the leader moved off zero
    ({'goal': (1.0, 2.0)}, 'goal'),
    ({'safety_distance': -1.0}, 'safety_distance'),
    ({'hull_length': 0.0}, 'hull_length'),
])
def test_a_bad_setting_names_its_parameter(kwargs, key):
    with pytest.raises(ParameterError) as err:
        scene.SceneConfig(NAMES, **kwargs)
    assert err.value.key == key
