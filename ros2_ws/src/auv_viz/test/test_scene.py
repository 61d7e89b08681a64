"""auv_viz.scene without ROS: marker geometry from plain values, formation errors, link
statistics, the stamp a scene is drawn at, and with navigation the believed hulls, the belief
ellipsoids and the USBL station (a scene without them draws as it did)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from auv_common.errors import ParameterError
from auv_common.sonarspec import SonarSpec
from auv_common.world import Obstacle, World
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
                                              marker.LINE_LIST, marker.TEXT_VIEW_FACING,
                                              marker.TRIANGLE_LIST]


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


def test_a_label_names_the_path_version_once_the_vehicle_has_re_planned(cfg):
    assert scene.label(1, cfg, 0).text == NAMES[1]
    assert scene.label(1, cfg, 3).text == f'{NAMES[1]} (path v3)'
    poses = {k: scene.Pose((0.0, 10.0 * k, 5.0), 0.0) for k in range(len(NAMES))}
    labels = [m.text for m in scene.scene_markers(cfg, poses, {}, None, versions={2: 1})
              if m.ns == 'labels']
    assert labels == [*NAMES[:2], f'{NAMES[2]} (path v1)', *NAMES[3:]]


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


#: A world of every kind: charted static (index 0), a drifter, a tracked mover, a pop-up and an
#: uncharted static sphere.
WORLD = World((
    Obstacle(40.0, center=[300.0, 300.0, 300.0]),
    Obstacle(10.0, center=[200.0, 300.0, 200.0], velocity=[0.1, -0.1, 0.0]),
    Obstacle(12.0, track=[(0.0, [400.0, 100.0, 300.0]), (1500.0, [100.0, 100.0, 300.0])]),
    Obstacle(15.0, center=[300.0, 370.0, 330.0], appear_at=300.0),
    Obstacle(25.0, center=[250.0, 240.0, 255.0], known=False)))


def world_cfg(**kw) -> scene.SceneConfig:
    return scene.SceneConfig(NAMES, OFFSETS, GOAL, safety_distance=5.0, world=WORLD, **kw)


def by_key(specs, ns):
    return {m.id: m for m in specs if m.ns == ns}


def test_moving_obstacles_are_drawn_where_they_are_at_the_scenes_time():
    cfg = world_cfg()
    early, late = (by_key(scene.scene_markers(cfg, {}, {}, None, t), 'world') for t in (0., 100.))
    # the charted static sphere comes from /obstacles, not from the world
    assert 0 not in early and 0 not in late
    np.testing.assert_allclose(early[1].position, (200.0, 300.0, 200.0))
    np.testing.assert_allclose(late[1].position, (210.0, 290.0, 200.0))      # 0.1 m/s x 100 s
    np.testing.assert_allclose(early[2].position, (400.0, 100.0, 300.0))
    np.testing.assert_allclose(late[2].position, (380.0, 100.0, 300.0))      # 0.2 m/s west
    assert late[4].position == early[4].position                            # static
    assert early[1].scale == (20.0, 20.0, 20.0)
    shells = by_key(scene.scene_markers(cfg, {}, {}, None, 100.0), 'world_safety')
    assert set(shells) == set(late)
    assert shells[2].position == late[2].position and shells[2].scale[0] == 2 * (12.0 + 5.0)


def test_a_pop_up_is_drawn_from_its_appearance_time_on():
    cfg = world_cfg()
    for t, there in ((0.0, False), (299.9, False), (300.0, True), (400.0, True)):
        whole = by_key(scene.scene_markers(cfg, {}, {}, None, t), 'world')
        between = by_key(scene.moving_markers(cfg, None, t), 'world')
        assert (3 in whole) is there and (3 in between) is there, t
    np.testing.assert_allclose(by_key(scene.moving_markers(cfg, None, 300.0), 'world')[3].position,
                               (300.0, 370.0, 330.0))


def test_uncharted_obstacles_have_their_own_colour_and_are_lighter():
    drawn = by_key(scene.scene_markers(world_cfg(), {}, {}, None, 400.0), 'world')
    uncharted = [m for i, m in drawn.items() if not WORLD.obstacles[i].known]
    charted = [m for i, m in drawn.items() if WORLD.obstacles[i].known]
    assert uncharted and all(m.rgba == scene.UNCHARTED_RGBA for m in uncharted)
    assert all(m.rgba[:3] != scene.UNCHARTED_RGBA[:3] for m in charted)
    assert scene.UNCHARTED_RGBA[3] < scene.OBSTACLE_RGBA[3]


def test_between_whole_scenes_only_what_moves_is_redrawn():
    cfg = world_cfg()
    leader = scene.Pose((50.0, 60.0, 70.0), 0.0)
    between = scene.moving_markers(cfg, leader, 400.0)
    assert {m.ns for m in between} == {'slots', 'world', 'world_safety'}
    assert set(by_key(between, 'world')) == {1, 2, 3}         # not the static uncharted one
    assert scene.moving_markers(scene.SceneConfig(NAMES, OFFSETS), leader, 400.0) == \
        scene.slots(cfg, leader)


def test_a_frozen_world_draws_as_without_a_world():
    charted = World((Obstacle(40.0, center=[300.0, 300.0, 300.0]),
                     Obstacle(6.0, center=[100.0, 50.0, 80.0])))
    poses = {k: scene.Pose(tuple(np.add((10.0, 10.0, 10.0), OFFSETS[k])), 0.5) for k in range(3)}
    spheres = charted.static_pair()
    with_world = scene.SceneConfig(NAMES, OFFSETS, GOAL, world=charted)
    without = scene.SceneConfig(NAMES, OFFSETS, GOAL)
    assert (scene.scene_markers(with_world, poses, {}, spheres, 50.0)
            == scene.scene_markers(without, poses, {}, spheres))
    assert scene.moving_markers(with_world, poses[0], 50.0) == scene.slots(without, poses[0])


def test_each_vehicle_with_a_pose_gets_its_sonar_cone_in_its_sonar_frame():
    spec = SonarSpec(range_m=120.0, fov_deg=(130.0, 20.0))
    frames = tuple(f'{n}/sonar' for n in NAMES)
    cfg = world_cfg(sonar=spec, sonar_frames=frames)
    poses = {0: scene.Pose((10.0, 10.0, 10.0), 0.0), 2: scene.Pose((1.0, 19.0, 10.0), 0.0)}
    out = scene.scene_markers(cfg, poses, {}, None)
    fans, edges = by_key(out, 'sonar'), by_key(out, 'sonar_edges')
    assert set(fans) == set(edges) == {0, 2}
    for k in (0, 2):
        assert fans[k].frame == edges[k].frame == frames[k]
        assert fans[k].frame_locked and edges[k].frame_locked
        assert fans[k].shape is scene.Shape.TRIANGLE_LIST
        assert edges[k].shape is scene.Shape.LINE_LIST
        assert fans[k].rgba[:3] == scene.colour(k)[:3] and fans[k].rgba[3] < edges[k].rgba[3]
    fan, edge = np.array(fans[0].points), np.array(edges[0].points)
    assert len(fan) % 3 == 0 and len(edge) % 2 == 0
    # the fan: triangles from the sonar to its range, across the horizontal opening, level
    np.testing.assert_allclose(fan[0::3], 0.0)
    rim = np.concatenate([fan[1::3], fan[2::3]])
    np.testing.assert_allclose(np.linalg.norm(rim, axis=1), 120.0)
    np.testing.assert_allclose(rim[:, 2], 0.0, atol=1e-9)
    az = np.degrees(np.arctan2(rim[:, 1], rim[:, 0]))
    assert az.min() == pytest.approx(-65.0) and az.max() == pytest.approx(65.0)
    # the outline reaches every corner of the cone and stays within range and opening
    far = edge[np.linalg.norm(edge, axis=1) > 1e-9]
    np.testing.assert_allclose(np.linalg.norm(far, axis=1), 120.0)
    el = np.degrees(np.arcsin(far[:, 2] / 120.0))
    assert el.min() == pytest.approx(-10.0) and el.max() == pytest.approx(10.0)
    assert np.all(np.abs(np.degrees(np.arctan2(far[:, 1], far[:, 0]))) <= 65.0 + 1e-9)
    assert not [m for m in scene.scene_markers(world_cfg(), poses, {}, None)
                if m.ns.startswith('sonar')]


def test_a_sonar_needs_a_frame_per_vehicle():
    with pytest.raises(ParameterError, match='sonar_frames'):
        world_cfg(sonar=SonarSpec(), sonar_frames=('auv0/sonar',))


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
    ({'usbl_position': (1.0, math.nan, 0.0)}, 'usbl_position'),
    ({'usbl_position': (1.0, 2.0)}, 'usbl_position'),
    ({'usbl_max_range': -1.0}, 'usbl_max_range'),
])
def test_a_bad_setting_names_its_parameter(kwargs, key):
    with pytest.raises(ParameterError) as err:
        scene.SceneConfig(NAMES, **kwargs)
    assert err.value.key == key


# --------------------------------------------------------------------------- navigation


def rotation(q) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def random_rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3, 3) proper rotations, with half turns about each axis among them (each of the
    four branches of the quaternion's extraction)."""
    q, _ = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    q[np.linalg.det(q) < 0, :, 0] *= -1
    half = [np.diag(d) for d in ((1.0, -1.0, -1.0), (-1.0, 1.0, -1.0), (-1.0, -1.0, 1.0))]
    return np.concatenate([q, np.eye(3)[None], np.array(half)])


def test_quaternions_turn_as_their_matrices():
    R = random_rotations(500, np.random.default_rng(7))
    q = scene.quaternions_from_matrices(R)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(np.array([rotation(x) for x in q]), R, atol=1e-12)


def upper(P) -> tuple[float, ...]:
    return P[0, 0], P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 2]


def test_a_belief_ellipsoid_is_the_covariance_at_three_sigma():
    rng = np.random.default_rng(3)
    R = random_rotations(20, rng)
    sigmas = rng.uniform(0.1, 8.0, size=(len(R), 3))
    covs = np.einsum('nij,nj,nkj->nik', R, sigmas ** 2, R)             # R diag(s^2) R^T
    diameters, quats = scene.covariance_ellipsoids([upper(P) for P in covs])
    np.testing.assert_allclose(np.sort(diameters, axis=1), np.sort(6.0 * sigmas, axis=1))
    for d, q, P in zip(diameters, quats, covs, strict=True):
        # the marker's axes, turned by q and half its scale long, rebuild 9 P
        Rq = rotation(q)
        np.testing.assert_allclose(Rq @ np.diag((d / 2) ** 2) @ Rq.T, 9.0 * P, atol=1e-9)


def test_beliefs_draw_a_ghost_hull_and_an_ellipsoid_in_their_frames():
    cfg = scene.SceneConfig(NAMES, OFFSETS, GOAL, navigation=True)
    P = np.diag([4.0, 1.0, 0.25])
    beliefs = {0: scene.Belief((11.0, 9.0, 10.0), upper(P)),
               2: scene.Belief((1.0, 20.0, 10.0), upper(2 * P))}
    poses = {k: scene.Pose((10.0, 10.0, 10.0), 0.0) for k in range(3)}
    out = scene.scene_markers(cfg, poses, {}, None, 0.0, beliefs)
    ghosts, ellipsoids = by_key(out, 'belief_hulls'), by_key(out, 'belief_ellipsoids')
    assert set(ghosts) == set(ellipsoids) == {0, 2}
    for k in (0, 2):
        true = scene.hull(k, cfg)
        assert ghosts[k].frame == f'{NAMES[k]}/base_link_frd' != true.frame
        assert ghosts[k].frame_locked and ghosts[k].shape is true.shape
        assert (ghosts[k].position, ghosts[k].scale) == (true.position, true.scale)
        assert ghosts[k].rgba[:3] == true.rgba[:3] and ghosts[k].rgba[3] < true.rgba[3]
        e = ellipsoids[k]
        assert e.shape is scene.Shape.SPHERE and e.frame == '' and not e.frame_locked
        assert e.position == beliefs[k].position
        assert e.rgba[3] < 0.5
    assert sorted(ellipsoids[0].scale) == pytest.approx([3.0, 6.0, 12.0])   # 2 x 3 sigma
    assert sorted(ellipsoids[2].scale) == pytest.approx(np.sqrt(2) * np.array([3., 6., 12.]))
    # between whole scenes the ellipsoids move with the belief; the ghosts move with /tf
    between = scene.moving_markers(cfg, poses[0], 0.0, beliefs)
    assert set(by_key(between, 'belief_ellipsoids')) == {0, 2}
    assert not by_key(between, 'belief_hulls')


def test_a_covariance_that_is_zero_or_not_finite_draws_no_ellipsoid():
    cfg = scene.SceneConfig(NAMES, OFFSETS, navigation=True)
    beliefs = {0: scene.Belief((0.0, 0.0, 0.0), (0.0,) * 6),
               1: scene.Belief((0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0, 0.0, 1.0)),
               2: scene.Belief((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 1.0, 0.0, 1.0))}
    assert set(by_key(scene.belief_ellipsoids(cfg, beliefs), 'belief_ellipsoids')) == {2}


def test_the_usbl_station_and_its_range_ring_at_the_surface():
    station = (250.0, 240.0, 2.0)
    cfg = scene.SceneConfig(NAMES, OFFSETS, usbl_position=station, usbl_max_range=1000.0)
    out = scene.scene_markers(cfg, {}, {}, None)
    usbl, ring = by_key(out, 'usbl'), by_key(out, 'usbl_range')
    assert usbl[0].shape is scene.Shape.SPHERE and usbl[0].position == station
    assert usbl[1].shape is scene.Shape.TEXT and usbl[1].position[2] < station[2]   # above
    r = ring[0]
    assert r.shape is scene.Shape.LINE_STRIP and r.frame == '' and r.rgba[3] < 0.5
    pts = np.array(r.points)
    np.testing.assert_allclose(pts[:, 2], 0.0)                        # at the surface
    np.testing.assert_allclose(np.hypot(pts[:, 0] - 250.0, pts[:, 1] - 240.0), 1000.0)
    np.testing.assert_allclose(pts[0], pts[-1])                       # closed
    assert len(pts) == scene.RING_SEGMENTS + 1
    # a station without a range: no ring; no station: nothing
    bare = scene.SceneConfig(NAMES, OFFSETS, usbl_position=station)
    assert {m.ns for m in scene.usbl_station(bare)} == {'usbl'}
    assert scene.usbl_station(scene.SceneConfig(NAMES, OFFSETS, usbl_max_range=500.0)) == []
    assert not [m for m in scene.moving_markers(cfg, None, 0.0) if m.ns.startswith('usbl')]


def test_without_navigation_the_scene_draws_as_before(cfg):
    """Beliefs handed to a scene without navigation change nothing; with navigation and a
    station every marker of before is there, in the same order, and only the new kinds are
    added after them."""
    poses = {k: scene.Pose(tuple(np.add((10.0, 10.0, 10.0), OFFSETS[k])), 0.5)
             for k in range(3)}
    paths = {k: np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]) + OFFSETS[k] for k in range(3)}
    spheres = (np.array([[300.0, 300.0, 300.0]]), np.array([40.0]))
    beliefs = {k: scene.Belief((1.0, 2.0, 3.0), (1.0, 0.0, 0.0, 1.0, 0.0, 1.0))
               for k in range(3)}
    before = scene.scene_markers(cfg, poses, paths, spheres, 5.0)
    assert scene.scene_markers(cfg, poses, paths, spheres, 5.0, beliefs) == before
    assert scene.moving_markers(cfg, poses[0], 5.0, beliefs) == scene.moving_markers(
        cfg, poses[0], 5.0) == scene.slots(cfg, poses[0])
    assert not {m.ns for m in before} & {'belief_hulls', 'belief_ellipsoids', 'usbl',
                                         'usbl_range'}
    nav = scene.SceneConfig(NAMES, OFFSETS, GOAL, safety_distance=5.0, goal_tolerance=2.0,
                            hull_length=4.215, hull_diameter=0.81, navigation=True,
                            usbl_position=(250.0, 250.0, 0.0), usbl_max_range=1000.0)
    out = scene.scene_markers(nav, poses, paths, spheres, 5.0, beliefs)
    assert out[:len(before)] == before
    assert {m.ns for m in out[len(before):]} == {'belief_hulls', 'belief_ellipsoids', 'usbl',
                                                 'usbl_range'}
    keys = [(m.ns, m.id) for m in out]
    assert len(keys) == len(set(keys))
