"""auv-plot on a synthetic two-vehicle recording written by this test (no ROS): the series it
extracts are the ones written, the formation error is the one built in and its figure marks
where the summary counts it from, the figures exist with frames and units on their axes, depth
pointing down, planned lines above flown ones, obstacles as discs in their safety shells and a
panel per link, missing topics skip figures with a note, and progress goes to stderr; a
recording whose vehicles navigate gets the navigation figure (error under its bound, the USBL
fixes, believed against true tracks) and one whose belief is the truth does not."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

import auv_bag as bag
from auv_bag import QosDurability, make_qos
from auv_common.world import Obstacle, World, world_parameters
from auv_viz import metrics, plot

TS = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(autouse=True)
def _close_figures():
    """Close what a test drew: pyplot keeps every figure open otherwise."""
    yield
    import matplotlib.pyplot as plt

    plt.close('all')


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


def odom(t, p, yaw, var=0.0):
    """Odometry at position p, heading yaw, position variance ``var`` on each axis [m^2]."""
    z6 = np.zeros(36)
    cov = np.zeros(36)
    cov[[0, 7, 14]] = var
    V = T['geometry_msgs/msg/Vector3']
    return T['nav_msgs/msg/Odometry'](
        header=header(t), child_frame_id='base_link_frd',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose(*p, yaw), covariance=cov),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](
            twist=T['geometry_msgs/msg/Twist'](linear=V(x=1.0, y=0.0, z=0.0),
                                               angular=V(x=0.0, y=0.0, z=0.0)),
            covariance=z6))


def marker(ns, i, x, diameter, y=5.0, z=3.0, t_ns=0):
    """A SPHERE marker (ADD) at (x, y, z) of the given diameter."""
    return T['visualization_msgs/msg/Marker'](
        header=header(t_ns), ns=ns, id=i, type=2, action=0,
        pose=pose(x, y, z), scale=T['geometry_msgs/msg/Vector3'](x=diameter, y=diameter,
                                                                      z=diameter),
        color=T['std_msgs/msg/ColorRGBA'](r=0.5, g=0.5, b=0.5, a=1.0),
        lifetime=T['builtin_interfaces/msg/Duration'](sec=0, nanosec=0),
        frame_locked=False, points=[], colors=[], texture_resource='',
        texture=T['sensor_msgs/msg/CompressedImage'](header=header(0), format='',
                                                     data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text='', mesh_resource='',
        mesh_file=T['visualization_msgs/msg/MeshFile'](filename='',
                                                       data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)


OBSTACLE_X = (10.0, 30.0)
RADIUS, SAFETY = 2.0, 5.0
APPROACH = np.array([0.0, -6.0, 0.0])  # the follower's first waypoint is off its slot


MDOF = 'trajectory_msgs/msg/MultiDOFJointTrajectory'


def reference(t, p, yaw):
    """A one-point reference at pose (p, yaw), zero velocity and acceleration."""
    V, Q = T['geometry_msgs/msg/Vector3'], T['geometry_msgs/msg/Quaternion']
    zero = T['geometry_msgs/msg/Twist'](linear=V(x=0.0, y=0.0, z=0.0),
                                         angular=V(x=0.0, y=0.0, z=0.0))
    point = T['trajectory_msgs/msg/MultiDOFJointTrajectoryPoint'](
        transforms=[T['geometry_msgs/msg/Transform'](
            translation=V(x=p[0], y=p[1], z=p[2]),
            rotation=Q(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))],
        velocities=[zero], accelerations=[zero],
        time_from_start=T['builtin_interfaces/msg/Duration'](sec=0, nanosec=0))
    return T[MDOF](header=header(t), joint_names=['base'], points=[point])


#: The true world of a moving-world recording: the two charted spheres of /obstacles, a sphere
#: keeping pace with the leader 20 m to starboard, and a pop-up beside its track from t = 3 s.
MOVING_WORLD = World((
    *(Obstacle(RADIUS, center=[x, 5.0, 3.0]) for x in OBSTACLE_X),
    Obstacle(2.0, center=[0.0, 20.0, 1.0], velocity=[10.0, 0.0, 0.0]),
    Obstacle(1.0, center=[32.0, -2.0, 1.0], appear_at=3.0)))
#: A world model's confirmed estimate of the pacing sphere is this far off its centre [m].
TRACK_ERROR = np.array([0.3, 0.4, 0.0])


def write_world(w, topic):
    """/scene/world and auv0's /auv0/world/tracks every 0.5 s: the pacing sphere confirmed
    (off by TRACK_ERROR), a tentative one, and a neighbour's heard one."""
    F = 'std_msgs/msg/Float64MultiArray'
    data = np.array(world_parameters(MOVING_WORLD))
    dim = T['std_msgs/msg/MultiArrayDimension'](label='world', size=len(data), stride=len(data))
    w.write(topic('/scene/world', F), 0, ser(T[F](
        layout=T['std_msgs/msg/MultiArrayLayout'](dim=[dim], data_offset=0), data=data), F))
    MA = 'visualization_msgs/msg/MarkerArray'
    ch = topic('/auv0/world/tracks', MA)
    for k in range(0, N, 5):
        t = k * DT
        c = MOVING_WORLD.obstacles[2].center_at(t * 1e-9)[0] + TRACK_ERROR
        markers = [marker('own/confirmed', 1, c[0], 4.0, c[1], c[2], t),
                   marker('own/tentative', 2, 40.0, 1.0, -30.0, 1.0, t),
                   marker('heard/auv1', 7, 40.0, 1.0, -40.0, 1.0, t)]
        w.write(ch, t, ser(T[MA](markers=markers), MA))


#: Vehicle k_v believes itself (1 + k_v) k NAV_STEP off its true position at step k, with a
#: position variance of NAV_VAR (1 + k) on each axis; the USBL station of its scene; its fixes,
#: measured at FIX_T (the last one empty: out of range).
NAV_STEP = np.array([0.03, -0.04, 0.0])
NAV_VAR = 0.01
STATION = (20.0, -20.0, 0.0)
FIX_T = (1.0, 2.0, 3.0)


def nav_error(k_v: int, k) -> np.ndarray:
    """|belief - truth| [m] of vehicle ``k_v`` at steps ``k``."""
    return (1 + k_v) * np.asarray(k, float) * float(np.linalg.norm(NAV_STEP))


def fix(t, p, ok=True):
    """A USBL fix measured at t [s] of position p (covariance[0] = -1: no fix)."""
    cov = np.zeros(36)
    cov[[0, 7, 14]] = 2.0 if ok else 0.0
    if not ok:
        cov[0] = -1.0
    return T['geometry_msgs/msg/PoseWithCovarianceStamped'](
        header=header(int(round(t * 1e9))),
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose(*p), covariance=cov))


def write_mission(path, *, with_stats=True, with_obstacles=True, vehicles=('auv0', 'auv1'),
                  approach=False, lost_step=None, moving_world=False, navigation=False,
                  truth=False):
    """The synthetic recording; ``approach``: the followers' first waypoint lies off the
    leader's translate (they join at the second, t = 1 s); ``lost_step``: a planned loss of
    the last vehicle from that step, on /lockstep/lost; ``moving_world``: the scene's
    /scene/world (MOVING_WORLD) and auv0's world model tracks; ``navigation``: the truth on
    /<ns>/ground_truth/odom, a belief of its own on /<ns>/odom (NAV_STEP, NAV_VAR), USBL
    fixes and the station in the scene; ``truth``: the truth on both (the same bytes, as a
    mission without navigation records them)."""
    with bag.BagWriter(path) as w:
        def topic(name, typ, qos=LOCKSTEP):
            return w.add_topic(bag.TopicInfo(name, typ, qos))

        if moving_world:
            write_world(w, topic)

        MA = 'visualization_msgs/msg/MarkerArray'
        if with_obstacles:
            ch = topic('/obstacles', MA)
            markers = [marker('obstacles', i, x, 2 * RADIUS) for i, x in enumerate(OBSTACLE_X)]
            w.write(ch, 0, ser(T[MA](markers=markers), MA))
            # the scene: an empty one first (as before /obstacles arrives), then with shells
            ch = topic('/scene', MA)
            w.write(ch, 0, ser(T[MA](markers=[]), MA))
            markers += [marker('safety', i, x, 2 * (RADIUS + SAFETY))
                        for i, x in enumerate(OBSTACLE_X)]
            if navigation:
                markers.append(marker('usbl', 0, STATION[0], 3.0, STATION[1], STATION[2]))
            w.write(ch, 1, ser(T[MA](markers=markers), MA))
        for k_v, ns in enumerate(vehicles):
            base = OFFSET * k_v
            ch = topic(f'/{ns}/path', 'nav_msgs/msg/Path')
            poses = [T['geometry_msgs/msg/PoseStamped'](
                header=header(i * 10**9),
                pose=pose(*(base + [i * 10.0, 0, 1] + (APPROACH if approach and k_v and not i
                                                       else 0))))
                     for i in range(6)]
            w.write(ch, 0, ser(T['nav_msgs/msg/Path'](header=header(0), poses=poses),
                               'nav_msgs/msg/Path'))
            ch_r = topic(f'/{ns}/reference', MDOF)
            ch_o = topic(f'/{ns}/odom', 'nav_msgs/msg/Odometry')
            ch_e = topic(f'/{ns}/control/error', 'sensor_msgs/msg/JointState')
            if navigation or truth:
                ch_t = topic(f'/{ns}/ground_truth/odom', 'nav_msgs/msg/Odometry')
            if navigation:
                ch_f = topic(f'/{ns}/usbl/fix', 'geometry_msgs/msg/PoseWithCovarianceStamped')
                for i, at in enumerate(FIX_T):
                    w.write(ch_f, int(round(at * 1e9)) + 7 * DT, ser(
                        fix(at, base + [at * 10.0, 0.0, 1.0], ok=i < len(FIX_T) - 1),
                        'geometry_msgs/msg/PoseWithCovarianceStamped'))
            for k in range(N):
                t = k * DT
                p = base + [k * 1.0, k_v * DRIFT * k, 1.0]
                yaw = 0.01 * k
                true = ser(odom(t, p, yaw), 'nav_msgs/msg/Odometry')
                if navigation:
                    w.write(ch_t, t, true)
                    w.write(ch_o, t, ser(odom(t, p + (1 + k_v) * k * NAV_STEP, yaw,
                                              NAV_VAR * (1 + k)), 'nav_msgs/msg/Odometry'))
                else:
                    if truth:
                        w.write(ch_t, t, true)
                    w.write(ch_o, t, true)
                w.write(ch_r, t, ser(reference(t, p, yaw - 0.01), MDOF))
                err = T['sensor_msgs/msg/JointState'](
                    header=header(t), name=['x', 'y', 'z', 'yaw'],
                    position=np.array([0.1 * k_v, -0.2, 0.3, 0.01 * k]),
                    velocity=np.zeros(4), effort=np.zeros(0))
                w.write(ch_e, t, ser(err, 'sensor_msgs/msg/JointState'))
        if lost_step is not None:
            ch = topic('/lockstep/lost', 'diagnostic_msgs/msg/DiagnosticArray')
            KV, St = T['diagnostic_msgs/msg/KeyValue'], T['diagnostic_msgs/msg/DiagnosticStatus']
            st = St(level=2, name=vehicles[-1], message='planned loss', hardware_id='lockstep',
                    values=[KV(key='step', value=str(lost_step))])
            w.write(ch, lost_step * DT, ser(T['diagnostic_msgs/msg/DiagnosticArray'](
                header=header(lost_step * DT), status=[st]),
                'diagnostic_msgs/msg/DiagnosticArray'))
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


SPARSE = {'with_stats': False, 'with_obstacles': False, 'vehicles': ('auv0',)}


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """``recording(**options)``: the folder of :func:`write_mission`'s recording with those
    options, written once for the module (every test only reads it)."""
    made: dict[tuple, object] = {}

    def get(**options):
        key = tuple(sorted(options.items()))
        if key not in made:
            path = tmp_path_factory.mktemp('recording') / 'm'
            write_mission(path, **options)
            made[key] = path
        return made[key]
    return get


@pytest.fixture(scope='module')
def series(recording):
    """``series(**options)``: :func:`auv_viz.plot.load_series` of ``recording(**options)``,
    read once for the module (nothing mutates a series)."""
    made: dict[tuple, plot.MissionSeries] = {}

    def get(**options):
        key = tuple(sorted(options.items()))
        if key not in made:
            made[key] = plot.load_series(recording(**options))
        return made[key]
    return get


def drawn(plan: plot.FigurePlan) -> list[str]:
    """The names of the figures a plan draws, in order."""
    return [name for name, _ in plan.todo]


PNG = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def plain_figures(recording, tmp_path_factory):
    """What :func:`auv_viz.plot.make_figures` writes of the plain recording (dpi 50)."""
    return plot.make_figures(recording(), tmp_path_factory.mktemp('fig') / 'fig', dpi=50)


def test_series_are_what_was_written(series):
    s = series()
    assert list(s.vehicles) == ['auv0', 'auv1'] and s.leader == 'auv0'
    v1 = s.vehicles['auv1']
    assert v1.path.shape == (6, 3)
    np.testing.assert_allclose(v1.path[-1], OFFSET + [50.0, 0, 1])
    np.testing.assert_allclose(v1.odom_t, np.arange(N) * 0.1)
    np.testing.assert_allclose(v1.odom_yaw, 0.01 * np.arange(N), atol=1e-12)
    np.testing.assert_allclose(v1.err[:, 1], -0.2)
    np.testing.assert_allclose(v1.ref_yaw, 0.01 * np.arange(N) - 0.01, atol=1e-12)
    np.testing.assert_allclose(v1.path_t, np.arange(6.0))
    np.testing.assert_allclose(s.obstacles, [[10, 5, 3, 2], [30, 5, 3, 2]])
    assert set(s.links) == {'auv0 -> auv1', 'auv1 -> auv0'}  # not 'unknown senders'
    np.testing.assert_allclose(s.links['auv0 -> auv1']['dropped'], [2, 4, 6, 8, 10])


def test_formation_error_uses_final_path_points_as_offsets(series):
    errors = plot.formation_error(series())
    t, e = errors['auv1']
    np.testing.assert_allclose(t, np.arange(N) * 0.1)
    np.testing.assert_allclose(e, DRIFT * np.arange(N), atol=1e-9)  # the built-in drift


def test_figures_written_with_units_and_depth_down(series, plain_figures):
    import matplotlib

    matplotlib.use('Agg')
    report = plain_figures
    names = {p.stem for p in report.written}
    assert names == {'paths_3d', 'paths_top', 'tracking_error', 'yaw', 'formation_error',
                     'link_stats', 'clearance'}
    # no sonar, no world model; no belief but the truth
    assert set(report.skipped) == {'world_tracks', 'navigation'}
    for p in report.written:
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and p.stat().st_size > 5_000
    s = series()
    fig = plot.fig_paths_3d(s)
    ax = fig.axes[0]
    lo, hi = ax.get_zlim()
    assert lo > hi  # inverted: depth grows downwards
    assert '[m]' in ax.get_xlabel() and '[m]' in ax.get_zlabel()
    assert s.safety_distance == pytest.approx(SAFETY)  # read from /scene's shells


def _labels(fig):
    """Every non-empty axis label of the figure's visible axes."""
    out = []
    for a in fig.axes:
        if not a.get_visible():
            continue
        out += [lbl for lbl in (a.get_xlabel(), a.get_ylabel(),
                                getattr(a, 'get_zlabel', str)()) if lbl]
    return out


def test_every_axis_names_its_unit_and_position_axes_their_frame(series):
    import matplotlib

    matplotlib.use('Agg')
    s = series()
    errors = plot.formation_error(s)
    figs = {'paths_3d': plot.fig_paths_3d(s), 'paths_top': plot.fig_paths_top(s),
            'tracking_error': plot.fig_tracking_error(s), 'yaw': plot.fig_yaw(s),
            'formation_error': plot.fig_formation(errors, 'auv0', 2.0),
            'links': plot.fig_links(s.links),
            'clearance': plot.fig_clearance(plot.clearance_series(s, plot.true_world(s)[0]),
                                            s.safety_distance)}
    for name, fig in figs.items():
        labels = _labels(fig)
        assert labels, name
        for lbl in labels:
            assert '[' in lbl and ']' in lbl, (name, lbl)  # a unit: [m], [s], [deg], [-]
        bottom = [a for a in fig.axes if a.get_visible() and '[s]' in a.get_xlabel()]
        assert bottom or name.startswith('paths'), name  # time axes say seconds
    for name in ('paths_3d', 'paths_top', 'tracking_error', 'formation_error', 'clearance'):
        for lbl in _labels(figs[name]):
            if '[m]' in lbl:
                assert 'map_ned' in lbl, (name, lbl)  # positions and errors name their frame
    assert 'map_ned' in figs['yaw'].axes[0].get_ylabel()


def test_formation_figure_marks_where_the_error_counts_from(series):
    import matplotlib

    matplotlib.use('Agg')
    s = series(approach=True)
    formed, counted = plot.formation_start(s)
    assert formed == pytest.approx(1.0 + metrics.SETTLE_S)  # joined at waypoint 1, then settle
    assert counted == formed
    s = series(approach=True, lost_step=30)
    assert s.lost == {'auv1': (pytest.approx(3.0), 'planned loss')}
    assert plot.formation_start(s)[1] == pytest.approx(3.0)  # a fault counts from itself

    fig = plot.fig_formation(plot.formation_error(s), 'auv0', 2.0, s.lost)
    ax = fig.axes[0]
    labels = ax.get_legend_handles_labels()[1]
    assert any('counted from t = 2 s' in lbl for lbl in labels), labels
    assert any('not counted' in lbl for lbl in labels), labels
    marks = [ln for ln in ax.lines if 'counted from' in str(ln.get_label())]
    assert marks and np.allclose(marks[0].get_xdata(), 2.0)
    spans = [p for p in ax.patches if 'not counted' in str(p.get_label())]
    x0, x1 = spans[0].get_x(), spans[0].get_x() + spans[0].get_width()
    assert (x0, x1) == pytest.approx((0.0, 2.0))  # the formation phase is shaded
    assert any('auv1 lost' in lbl for lbl in labels)


def test_formation_figure_zooms_on_the_counted_part_when_the_approach_dwarfs_it():
    import matplotlib

    matplotlib.use('Agg')
    t = np.linspace(0, 100, 101)
    e = np.where(t < 40, 300 - 7 * t, 0.01)
    fig = plot.fig_formation({'auv1': (t, e)}, 'auv0', 50.0)
    assert len(fig.axes) == 2
    assert fig.axes[1].get_xlim() == pytest.approx((50.0, 100.0))
    assert fig.axes[1].get_ylim()[1] < 1.0  # at its own scale
    assert len(plot.fig_formation({'auv1': (t, np.full_like(t, 0.01))}, 'auv0', 50.0).axes) == 1


def test_one_panel_per_link_with_shared_axes(series):
    import matplotlib

    matplotlib.use('Agg')
    s = series()
    fig = plot.fig_links(s.links)
    axes = [a for a in fig.axes if a.get_visible()]
    assert len(axes) == len(s.links) == 2
    assert sorted(a.get_title().split(':')[0] for a in axes) == sorted(s.links)
    assert all('40/50 delivered (80 %)' in a.get_title() for a in axes)
    assert axes[0].get_shared_x_axes().joined(axes[0], axes[1])
    assert axes[0].get_shared_y_axes().joined(axes[0], axes[1])
    # the delivered share over the window: 8 of 10 in each period
    delivered = [ln for ln in axes[0].lines if ln.get_color() == 'C2']
    np.testing.assert_allclose(delivered[0].get_ydata()[1:], 0.8)
    six = {f'auv{a} -> auv{b}': s.links['auv0 -> auv1'] for a in range(3) for b in range(3)
           if a != b}
    assert len([a for a in plot.fig_links(six).axes if a.get_visible()]) == 6


def test_top_view_obstacles_are_discs_in_their_shells_below_the_tracks(series):
    import matplotlib
    from matplotlib.patches import Circle

    matplotlib.use('Agg')
    s = series()
    ax = plot.fig_paths_top(s).axes[0]
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    discs = [c for c in circles if c.get_radius() == pytest.approx(RADIUS)]
    shells = [c for c in circles if c.get_radius() == pytest.approx(RADIUS + SAFETY)]
    assert len(discs) == len(shells) == len(OBSTACLE_X)
    assert all(c.get_fill() and c.get_facecolor()[3] > 0.3 for c in discs)
    assert all(c.get_linestyle() == '--' for c in shells)
    assert all(c.get_facecolor()[3] < discs[0].get_facecolor()[3] for c in shells)  # lighter
    tracks = [ln for ln in ax.lines if len(ln.get_xdata()) > 1]
    assert min(ln.get_zorder() for ln in tracks) > max(c.get_zorder() for c in circles)


def test_planned_and_reference_lines_are_drawn_above_the_flown_ones(series):
    import matplotlib

    matplotlib.use('Agg')
    s = series()
    for fig in (plot.fig_paths_3d(s), plot.fig_paths_top(s), plot.fig_yaw(s)):
        ax = fig.axes[0]
        lines = [ln for ln in ax.lines if len(np.atleast_1d(ln.get_xdata())) > 1]
        dashed = [ln for ln in lines if ln.get_linestyle() == '--']
        solid = [ln for ln in lines if ln.get_linestyle() == '-']
        assert len(dashed) == len(solid) == 2
        assert min(ln.get_zorder() for ln in dashed) > max(ln.get_zorder() for ln in solid)
        assert all((ln.get_alpha() or 1.0) < 1.0 for ln in solid)  # the flown ones let see
        assert min(ln.get_linewidth() for ln in solid) > max(ln.get_linewidth() for ln in dashed)
    assert not plot.fig_paths_3d(s).axes[0].computed_zorder  # 3D honours the zorder


def test_join_time_and_formed_at():
    lt = np.arange(5.0)
    lp = np.stack([lt * 10, np.zeros(5), np.ones(5)], axis=1)
    off = np.array([0.0, -10.0, 0.0])
    fp = lp + off
    fp[:2] += [0.0, -30.0, 0.0]  # approaching the slot until waypoint 2
    paths = {'a': (lp, lt), 'b': (fp, lt)}
    assert metrics.join_time(paths, 'a', 'a', off) == 0.0
    assert metrics.join_time(paths, 'a', 'b', off) == 2.0
    assert metrics.join_time({'a': (lp, lt), 'b': (lp + 2 * off, lt)}, 'a', 'b', off) == np.inf
    assert metrics.formed_at(paths, ['a', 'b'], [np.zeros(3), off]) == 2.0 + metrics.SETTLE_S
    assert metrics.formed_at({}, [], []) == 0.0


SPARSE_DRAWN = ['paths_3d', 'paths_top', 'tracking_error', 'yaw']
SPARSE_SKIPPED = {'obstacles', 'formation_error', 'link_stats', 'clearance', 'world_tracks',
                  'navigation'}


def test_missing_topics_skip_figures_with_a_note(series):
    # what make_figures writes of this plan: test_cli_exit_codes reads it back from auv-plot
    plan = plot.figure_plan(series(**SPARSE))
    assert drawn(plan) == SPARSE_DRAWN
    assert set(plan.skipped) == SPARSE_SKIPPED and all(plan.skipped.values())


def test_cli_exit_codes(tmp_path, recording, capsys, monkeypatch):
    monkeypatch.setattr(plot.Progress, 'AFTER_S', 0.0)   # progress from the start
    sparse = recording(**SPARSE)
    assert plot.main([str(sparse), '--out', str(tmp_path / 'f'), '--dpi', '30']) == 0
    assert (tmp_path / 'f' / 'yaw.png').exists()
    out, err = capsys.readouterr()
    assert out.splitlines() == [str(tmp_path / 'f' / f'{n}.png') for n in SPARSE_DRAWN]
    assert all((tmp_path / 'f' / f'{n}.png').read_bytes()[:8] == PNG for n in SPARSE_DRAWN)
    progress = err.splitlines()
    notes = [ln.split(':')[1].split()[-1] for ln in progress if ln.startswith('auv-plot: skip')]
    assert set(notes) == SPARSE_SKIPPED                   # a note per figure it could not draw
    assert progress[0] == f'auv-plot: reading {sparse} (151 messages)...'
    assert 'auv-plot: read 50 % (76 of 151 messages)' in progress
    assert 'auv-plot: drawing tracking_error.png (3/4)' in progress
    assert progress[-1].startswith('auv-plot: skipped')  # the notes come last, as before
    assert plot.main([str(tmp_path / 'nothing')]) == 2  # a bad bag: exit 2, as every bag tool
    assert 'auv-plot:' in capsys.readouterr().err
    monkeypatch.setattr(plot.Progress, 'AFTER_S', 1.0)   # the default: quick work says nothing
    # (a recording with nothing to draw: the figures' writing is checked above)
    bare = recording(with_stats=False, vehicles=())
    assert plot.main([str(bare), '--out', str(tmp_path / 'g'), '--dpi', '30']) == 0
    out, err = capsys.readouterr()
    assert out == '' and err.splitlines()[-1].startswith('auv-plot: skipped')
    assert plot.main([str(tmp_path / 'nothing')]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1      # the error line alone


def test_cut_bag_is_reported_not_plotted(tmp_path):
    w = bag.BagWriter(tmp_path / 'cut')
    w.add_topic(bag.TopicInfo('/auv0/odom', 'nav_msgs/msg/Odometry'))
    w.abort()
    with pytest.raises(bag.BagError, match='recover'):
        plot.load_series(tmp_path / 'cut')


def expected_clearance(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(N,) distance [m] from positions p (N, 3) at times t to the nearest MOVING_WORLD surface,
    worked out by hand: the static spheres, the pacer at (10 t, 20, 1), the pop-up from 3 s."""
    gaps = [np.linalg.norm(p - [x, 5.0, 3.0], axis=1) - RADIUS for x in OBSTACLE_X]
    gaps.append(np.linalg.norm(p - np.stack([10 * t, np.full_like(t, 20.0), np.ones_like(t)], 1),
                               axis=1) - 2.0)
    gaps.append(np.where(t >= 3.0, np.linalg.norm(p - [32.0, -2.0, 1.0], axis=1) - 1.0, np.inf))
    return np.min(gaps, axis=0)


def test_clearance_is_to_the_true_world_at_each_stamp(series):
    s = series(moving_world=True)
    world, recorded = plot.true_world(s)
    assert recorded and len(world) == 4
    np.testing.assert_array_equal(world.centers_at([0.0, 2.5]), MOVING_WORLD.centers_at([0, 2.5]))
    clear = plot.clearance_series(s, world)
    assert set(clear) == {'auv0', 'auv1'}
    for name, (t, gap, index) in clear.items():
        v = s.vehicles[name]
        np.testing.assert_array_equal(t, v.odom_t)
        np.testing.assert_allclose(gap, expected_clearance(v.odom_p, v.odom_t), atol=1e-9)
        assert np.all((index >= 0) & (index < 4))
    t, gap, index = clear['auv0']
    # at 2.9 s the pop-up would be the leader's nearest obstacle (2.6 m), but it is not there
    # yet; from 3 s it is
    before, after = np.searchsorted(t, 2.9 - 1e-9), np.searchsorted(t, 3.0 - 1e-9)
    assert index[before] == 1 and gap[before] == pytest.approx(math.sqrt(1 + 25 + 4) - RADIUS)
    assert index[after] == 3 and gap[after] == pytest.approx(math.sqrt(8.0) - 1.0)


def test_without_a_recorded_world_clearance_is_to_the_spheres_of_obstacles(series):
    s = series()
    world, recorded = plot.true_world(s)
    assert not recorded and len(world) == len(OBSTACLE_X)
    t, gap, _ = plot.clearance_series(s, world)['auv0']
    p = s.vehicles['auv0'].odom_p
    by_hand = [np.linalg.norm(p - [x, 5.0, 3.0], axis=1) - RADIUS for x in OBSTACLE_X]
    np.testing.assert_allclose(gap, np.min(by_hand, axis=0))
    fig = plot.fig_clearance(plot.clearance_series(s, world), s.safety_distance, recorded)
    assert '/obstacles' in fig.axes[0].get_title()


def test_clearance_figure_draws_l_min_contact_and_each_vehicles_minimum(series):
    import matplotlib

    matplotlib.use('Agg')
    s = series(moving_world=True)
    clear = plot.clearance_series(s, plot.true_world(s)[0])
    fig = plot.fig_clearance(clear, s.safety_distance)
    ax = fig.axes[0]
    level = {str(ln.get_label()): ln.get_ydata()[0] for ln in ax.lines if len(ln.get_ydata()) == 2}
    assert level[f'l_min = {SAFETY:g} m'] == SAFETY and level['contact (0 m)'] == 0.0
    curves = [ln for ln in ax.lines if str(ln.get_label()).split(':')[0] in clear]
    assert [str(ln.get_label()).split(':')[0] for ln in curves] == list(clear)
    for ln in curves:
        t, g, index = clear[str(ln.get_label()).split(':')[0]]
        np.testing.assert_allclose(ln.get_ydata(), g)
        j = int(np.argmin(g))
        assert f'smallest {g[j]:.1f} m' in ln.get_label()
        assert f'(obstacle {index[j]} of the world)' in ln.get_label()
    lowest = [np.ravel(c.get_offsets())[1] for c in ax.collections]
    assert sorted(lowest) == pytest.approx(sorted(float(g.min()) for _, g, _ in clear.values()))
    assert 'true world' in ax.get_title()
    # far clearances would hide l_min: a second panel shows the band near it
    t = np.linspace(0.0, 10.0, 11)
    far = {'auv0': (t, np.linspace(400.0, 3.0, 11), np.zeros(11, int))}
    zoomed = plot.fig_clearance(far, SAFETY)
    assert len(zoomed.axes) == 2 and zoomed.axes[1].get_ylim()[1] == pytest.approx(4 * SAFETY)


def test_world_tracks_are_read_and_measured_against_the_truth(series):
    s = series(moving_world=True)
    assert set(s.tracks) == {'auv0'}
    tr = s.tracks['auv0']
    assert len(tr.t) == 3 * len(range(0, N, 5))
    assert sorted(set(tr.kind)) == ['confirmed', 'heard', 'tentative']
    sel = tr.kind == 'confirmed'
    np.testing.assert_allclose(tr.center[sel] - MOVING_WORLD.obstacles[2].center_at(tr.t[sel]),
                               np.tile(TRACK_ERROR, (sel.sum(), 1)), atol=1e-9)
    np.testing.assert_allclose(tr.radius[sel], 2.0)
    np.testing.assert_allclose(plot.track_errors(tr, s.world), 0.5, atol=1e-9)


def write(plan: plot.FigurePlan, name: str, folder, dpi: int = 40):
    """Draw the plan's figure ``name``, check it, write it as make_figures does; returns the
    figure's first axes, read before the figure is closed."""
    fig = dict(plan.todo)[name]()
    ax = fig.axes[0]
    path = folder / f'{name}.png'
    plot.save_figure(fig, path, dpi)
    assert path.read_bytes()[:8] == PNG and path.stat().st_size > 2_000
    return ax


def test_moving_world_recording_draws_clearance_and_the_tracks_top_view(tmp_path, series):
    import matplotlib
    from matplotlib.patches import Circle

    matplotlib.use('Agg')
    s = series(moving_world=True)
    # make_figures draws what the plan holds (its writing: plain_figures, test_cli_exit_codes);
    # the two figures only this recording has are drawn and written here
    plan = plot.figure_plan(s)
    assert {'clearance', 'world_tracks'} <= set(drawn(plan))
    assert set(plan.skipped) == {'navigation'}            # the belief is the truth
    write(plan, 'clearance', tmp_path)
    ax = write(plan, 'world_tracks', tmp_path)
    assert 'median 0.5 m' in ax.get_title()
    uncharted = [ln for ln in ax.lines if ln.get_color() == plot.UNCHARTED_COLOR]
    assert len(uncharted) == 2                          # the pacer and the pop-up
    # the pacer's true centre from the first stamp to the last: x = 10 t; the pop-up's from
    # its appearance, where it stays
    xs = sorted(tuple(ln.get_xdata()[[0, -1]]) for ln in uncharted)
    np.testing.assert_allclose(xs, [[0.0, 10 * (N - 1) * 0.1], [32.0, 32.0]])
    ends = [c for c in ax.patches if isinstance(c, Circle)]
    assert sorted(c.get_radius() for c in ends) == [1.0, 2.0, 2.0, 2.0]
    dots = np.concatenate([c.get_offsets() for c in ax.collections if len(c.get_offsets()) > 1])
    sel = s.tracks['auv0'].kind != 'heard'
    assert len(dots) == sel.sum()                       # heard tracks are not drawn
    assert all('[m]' in lbl and 'map_ned' in lbl for lbl in (ax.get_xlabel(), ax.get_ylabel()))


# --------------------------------------------------------------------------- navigation


def test_a_belief_of_its_own_is_read_with_its_covariance_fixes_and_station(series):
    s = series(navigation=True)
    nav = plot.navigation_series(s)
    assert set(nav) == {'auv0', 'auv1'}
    k = np.arange(N)
    for k_v, name in enumerate(('auv0', 'auv1')):
        v, n = s.vehicles[name], nav[name]
        assert v.navigates
        np.testing.assert_allclose(n.t, k * 0.1)
        # the flown track is still the truth; the error is the one built in
        np.testing.assert_allclose(v.odom_p[:, 0], OFFSET[0] * k_v + k)
        np.testing.assert_allclose(n.error, nav_error(k_v, k), atol=1e-9)
        np.testing.assert_allclose(n.cov, NAV_VAR * (1 + k)[:, None, None] * np.eye(3))
        np.testing.assert_allclose(n.bound, 3.0 * np.sqrt(3 * NAV_VAR * (1 + k)))
        assert n.figures.error_max_m == pytest.approx(nav_error(k_v, N - 1))
        np.testing.assert_allclose(v.fix_t, FIX_T)
        assert v.fix_ok.tolist() == [True, True, False]
    np.testing.assert_allclose(s.usbl, STATION)


def test_the_bound_is_three_sigma_of_the_covariances_trace():
    P = np.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.0], [0.0, 0.0, 2.0]])
    assert plot.error_bound(P) == pytest.approx(3.0 * 3.0)            # trace 9
    assert plot.error_bound(np.stack([P, 4 * P])).tolist() == pytest.approx([9.0, 18.0])
    assert np.isnan(plot.error_bound(-P))


def test_a_belief_that_is_the_truth_draws_nothing_new(series, plain_figures):
    for s in (series(), series(truth=True)):
        assert not any(v.navigates for v in s.vehicles.values())
        assert plot.navigation_series(s) == {} and s.usbl is None
    truth = plot.figure_plan(series(truth=True))
    assert drawn(truth) == [p.stem for p in plain_figures.written]
    assert 'navigation' not in drawn(truth)
    assert 'belief' in truth.skipped['navigation']
    # and from the same series: the truth's figures are the plain recording's
    for name, v in series(truth=True).vehicles.items():
        w = series().vehicles[name]
        for key in ('odom_t', 'odom_p', 'odom_yaw', 'path', 'path_t', 'err', 'ref_yaw'):
            np.testing.assert_array_equal(getattr(v, key), getattr(w, key), err_msg=key)


def test_the_navigation_figure_draws_errors_under_their_bounds_fixes_and_tracks(tmp_path,
                                                                                series):
    import matplotlib
    from matplotlib.collections import PolyCollection

    matplotlib.use('Agg')
    s = series(navigation=True)
    plan = plot.figure_plan(s)
    assert 'navigation' in drawn(plan) and 'navigation' not in plan.skipped
    write(plan, 'navigation', tmp_path, dpi=30)          # the one figure only it has
    nav = plot.navigation_series(s)
    fig = plot.fig_navigation(s, nav)
    ae, at = fig.axes
    for lbl in _labels(fig):
        assert '[' in lbl and ']' in lbl, lbl
        assert '[m]' not in lbl or 'map_ned' in lbl, lbl
    assert '[s]' in ae.get_xlabel()
    errors = [ln for ln in ae.lines if ln.get_label().startswith('auv')]
    assert [ln.get_label().split(':')[0] for ln in errors] == ['auv0', 'auv1']
    for ln, name in zip(errors, ('auv0', 'auv1'), strict=True):
        np.testing.assert_allclose(ln.get_ydata(), nav[name].error)
        assert 'RMS' in ln.get_label() and '%' in ln.get_label()
    # a shaded bound per vehicle, from 0 up to 3 sqrt(trace P), in the vehicle's colour
    shades = [c for c in ae.collections if isinstance(c, PolyCollection)]
    assert len(shades) == 2
    for shade, name in zip(shades, ('auv0', 'auv1'), strict=True):
        y = shade.get_paths()[0].vertices[:, 1]
        assert y.min() == pytest.approx(0.0)
        assert y.max() == pytest.approx(nav[name].bound.max())
    # the fixes at their measurement times, on the error curve; the empty one apart
    marks = [c for c in ae.collections if not isinstance(c, PolyCollection)]
    got = sorted(np.round(c.get_offsets()[:, 0], 6).tolist() for c in marks
                 if len(c.get_offsets()))
    assert got == [[1.0, 2.0], [1.0, 2.0], [3.0], [3.0]]
    ok = [c for c in marks if len(c.get_offsets()) == 2][0]
    np.testing.assert_allclose(ok.get_offsets()[:, 1], nav_error(0, [10, 20]), atol=1e-9)
    assert any('no fix' in t.get_text() for t in ae.get_legend().get_texts())
    # the top view: each believed track dashed on top of its true one
    dashed = [ln for ln in at.lines if ln.get_linestyle() == '--']
    solid = [ln for ln in at.lines if ln.get_linestyle() == '-']
    assert len(dashed) == len(solid) == 2
    for ln, name in zip(dashed, ('auv0', 'auv1'), strict=True):
        np.testing.assert_allclose(ln.get_xdata(), nav[name].belief[:, 0])
    for ln, name in zip(solid, ('auv0', 'auv1'), strict=True):
        np.testing.assert_allclose(ln.get_ydata(), nav[name].truth[:, 1])
    assert min(ln.get_zorder() for ln in dashed) > max(ln.get_zorder() for ln in solid)
    stars = [c for c in at.collections if c.get_label() == 'USBL station']
    np.testing.assert_allclose(stars[0].get_offsets()[0], STATION[:2])
