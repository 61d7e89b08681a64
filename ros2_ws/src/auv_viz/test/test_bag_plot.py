"""auv-plot on a synthetic two-vehicle recording written by this test (no ROS): the series it
extracts are the ones written, the formation error is the one built in, the figures exist with
units on their axes and depth pointing down, and missing topics skip figures with a note."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

import auv_bag as bag
from auv_bag import QosDurability, make_qos
from auv_viz import plot

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
LOCKSTEP = (make_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=100),)
DT = 100_000_000
N = 50
OFFSET = np.array([0.0, -10.0, 2.0])  # follower's desired offset from the leader
DRIFT = 0.05  # m per step: the follower's built-in formation error grows linearly


def header(t_ns: int):
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
        sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id='map_ned')


def pose(x, y, z, yaw=0.0):
    return T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=x, y=y, z=z),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                      w=math.cos(yaw / 2)))


def ser(msg, typ):
    return bytes(TS.serialize_cdr(msg, typ))


def odom(t, p, yaw):
    z6 = np.zeros(36)
    V = T['geometry_msgs/msg/Vector3']
    return T['nav_msgs/msg/Odometry'](
        header=header(t), child_frame_id='base_link_frd',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose(*p, yaw), covariance=z6),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](
            twist=T['geometry_msgs/msg/Twist'](linear=V(x=1.0, y=0.0, z=0.0),
                                               angular=V(x=0.0, y=0.0, z=0.0)),
            covariance=z6))


def write_mission(path, *, with_stats=True, with_obstacles=True, vehicles=('auv0', 'auv1')):
    with bag.BagWriter(path) as w:
        def topic(name, typ, qos=LOCKSTEP):
            return w.add_topic(bag.TopicInfo(name, typ, qos))

        if with_obstacles:
            ch = topic('/obstacles', 'visualization_msgs/msg/MarkerArray')
            markers = [T['visualization_msgs/msg/Marker'](
                header=header(0), ns='obstacles', id=i, type=2, action=0,
                pose=pose(x, 5.0, 3.0), scale=T['geometry_msgs/msg/Vector3'](x=4.0, y=4.0,
                                                                              z=4.0),
                color=T['std_msgs/msg/ColorRGBA'](r=0.5, g=0.5, b=0.5, a=1.0),
                lifetime=T['builtin_interfaces/msg/Duration'](sec=0, nanosec=0),
                frame_locked=False, points=[], colors=[], texture_resource='',
                texture=T['sensor_msgs/msg/CompressedImage'](header=header(0), format='',
                                                             data=np.zeros(0, np.uint8)),
                uv_coordinates=[], text='', mesh_resource='',
                mesh_file=T['visualization_msgs/msg/MeshFile'](filename='',
                                                               data=np.zeros(0, np.uint8)),
                mesh_use_embedded_materials=False) for i, x in enumerate((10.0, 30.0))]
            w.write(ch, 0, ser(T['visualization_msgs/msg/MarkerArray'](markers=markers),
                               'visualization_msgs/msg/MarkerArray'))
        for k_v, ns in enumerate(vehicles):
            base = OFFSET * k_v
            ch = topic(f'/{ns}/path', 'nav_msgs/msg/Path')
            poses = [T['geometry_msgs/msg/PoseStamped'](header=header(i * 10**9),
                                                        pose=pose(*(base + [i * 10.0, 0, 1])))
                     for i in range(6)]
            w.write(ch, 0, ser(T['nav_msgs/msg/Path'](header=header(0), poses=poses),
                               'nav_msgs/msg/Path'))
            ch_o = topic(f'/{ns}/odom', 'nav_msgs/msg/Odometry')
            ch_e = topic(f'/{ns}/control/error', 'sensor_msgs/msg/JointState')
            for k in range(N):
                t = k * DT
                p = base + [k * 1.0, k_v * DRIFT * k, 1.0]
                yaw = 0.01 * k
                w.write(ch_o, t, ser(odom(t, p, yaw), 'nav_msgs/msg/Odometry'))
                err = T['sensor_msgs/msg/JointState'](
                    header=header(t), name=['x', 'y', 'z', 'yaw'],
                    position=np.array([0.1 * k_v, -0.2, 0.3, 0.01 * k]),
                    velocity=np.zeros(4), effort=np.zeros(0))
                w.write(ch_e, t, ser(err, 'sensor_msgs/msg/JointState'))
        if with_stats:
            ch = topic('/comms/stats', 'diagnostic_msgs/msg/DiagnosticArray',
                       (make_qos(depth=10),))
            KV, St = T['diagnostic_msgs/msg/KeyValue'], T['diagnostic_msgs/msg/DiagnosticStatus']
            for s in range(1, 6):
                t = s * 10 * DT
                status = [St(level=0, name=f'comms: {a} -> {b}', message='', hardware_id='',
                             values=[KV(key='delivered', value=str(8 * s)),
                                     KV(key='dropped', value=str(2 * s)),
                                     KV(key='out_of_range', value='0')])
                          for a, b in (('auv0', 'auv1'), ('auv1', 'auv0'))]
                status.append(St(level=0, name='comms: unknown senders', message='',
                                 hardware_id='', values=[KV(key='ignored', value='0')]))
                w.write(ch, t, ser(T['diagnostic_msgs/msg/DiagnosticArray'](
                    header=header(t), status=status), 'diagnostic_msgs/msg/DiagnosticArray'))


def test_series_are_what_was_written(tmp_path):
    write_mission(tmp_path / 'm')
    s = plot.load_series(tmp_path / 'm')
    assert list(s.vehicles) == ['auv0', 'auv1'] and s.leader == 'auv0'
    v1 = s.vehicles['auv1']
    assert v1.path.shape == (6, 3)
    np.testing.assert_allclose(v1.path[-1], OFFSET + [50.0, 0, 1])
    np.testing.assert_allclose(v1.odom_t, np.arange(N) * 0.1)
    np.testing.assert_allclose(v1.odom_yaw, 0.01 * np.arange(N), atol=1e-12)
    np.testing.assert_allclose(v1.err[:, 1], -0.2)
    np.testing.assert_allclose(s.obstacles, [[10, 5, 3, 2], [30, 5, 3, 2]])
    assert set(s.links) == {'auv0 -> auv1', 'auv1 -> auv0'}  # not 'unknown senders'
    np.testing.assert_allclose(s.links['auv0 -> auv1']['dropped'], [2, 4, 6, 8, 10])


def test_formation_error_uses_final_path_points_as_offsets(tmp_path):
    write_mission(tmp_path / 'm')
    errors = plot.formation_error(plot.load_series(tmp_path / 'm'))
    t, e = errors['auv1']
    np.testing.assert_allclose(t, np.arange(N) * 0.1)
    np.testing.assert_allclose(e, DRIFT * np.arange(N), atol=1e-9)  # the built-in drift


def test_figures_written_with_units_and_depth_down(tmp_path):
    import matplotlib

    matplotlib.use('Agg')
    write_mission(tmp_path / 'm')
    report = plot.make_figures(tmp_path / 'm', tmp_path / 'fig', dpi=50)
    names = {p.stem for p in report.written}
    assert names == {'paths_3d', 'paths_top', 'tracking_error', 'yaw', 'formation_error',
                     'link_stats'}
    assert not report.skipped
    for p in report.written:
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and p.stat().st_size > 5_000
    s = plot.load_series(tmp_path / 'm')
    fig = plot.fig_paths_3d(s)
    ax = fig.axes[0]
    lo, hi = ax.get_zlim()
    assert lo > hi  # inverted: depth grows downwards
    assert '[m]' in ax.get_xlabel() and '[m]' in ax.get_zlabel()
    for f in (plot.fig_tracking_error(s), plot.fig_yaw(s), plot.fig_links(s.links)):
        for a in f.axes:
            assert '[' in a.get_ylabel(), a.get_ylabel()
        assert '[s]' in f.axes[-1].get_xlabel()


def test_missing_topics_skip_figures_with_a_note(tmp_path):
    write_mission(tmp_path / 'm', with_stats=False, with_obstacles=False, vehicles=('auv0',))
    report = plot.make_figures(tmp_path / 'm', tmp_path / 'fig', dpi=30)
    assert {p.stem for p in report.written} == {'paths_3d', 'paths_top', 'tracking_error', 'yaw'}
    assert set(report.skipped) == {'obstacles', 'formation_error', 'link_stats'}


def test_cli_exit_codes(tmp_path, capsys):
    write_mission(tmp_path / 'm', with_stats=False, with_obstacles=False, vehicles=('auv0',))
    assert plot.main([str(tmp_path / 'm'), '--out', str(tmp_path / 'f'), '--dpi', '30']) == 0
    assert (tmp_path / 'f' / 'yaw.png').exists()
    assert plot.main([str(tmp_path / 'nothing')]) == 2  # a bad bag: exit 2, as every bag tool
    assert 'auv-plot:' in capsys.readouterr().err


def test_cut_bag_is_reported_not_plotted(tmp_path):
    w = bag.BagWriter(tmp_path / 'cut')
    w.add_topic(bag.TopicInfo('/auv0/odom', 'nav_msgs/msg/Odometry'))
    w.abort()
    with pytest.raises(bag.BagError, match='recover'):
        plot.load_series(tmp_path / 'cut')
