"""Navigation without GPS through the real graph: one short flight of a small navigation
mission (``tests/data/nav-short.yaml``: two vehicles, USBL fixes and acoustic ranging),
recorded, flown twice with the same seed: composed (both vehicles in one process, where each
simulator hands its readings to its filter), then a process per node (``--no-compose``: the
filters read their sensors from DDS) beside a rogue publisher of auv0's sensor topics.

The vehicles fly on their filters' estimates: the belief and the truth differ, the flying
nodes still read only the belief (the running graph is asked who reads the truth), the
sensors speak on their schedules, a USBL fix arrives late by the longest travel time and is
stamped with its measurement time, every vehicle ranges on the frames it hears and on the
station's broadcasts, a fix moves the odometry at once and the controller's error by a
fraction of it, and the same seed gives the same bytes in both layouts, beside rogue
sensor messages (stamped off the schedule, absurd, cut short), which are ignored and logged a
few times for hundreds.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from rostools import bag_messages

BIN = Path(sys.executable).parent
MISSION = Path(__file__).parent / 'data' / 'nav-short.yaml'
#: Past 20 s, where the formation error counts from; the fix measured at 20 s is delivered at
#: 20.3 s, after the run.
UNTIL = 20.2
DT = 0.1
STEPS = round(UNTIL / DT) + 1
FIX_PERIOD_S = 2.0            # navigation.usbl.period
#: Topics of each vehicle that the lockstep decides, compared between two flights.
LOCKSTEP = ('ground_truth/odom', 'odom', 'imu', 'dvl', 'depth', 'usbl/fix', 'usbl/range',
            'nav/ranges', 'reference', 'thrust', 'comms/tx', 'comms/rx')
#: The USBL station: the centre of the bounds' top face (navigation.usbl.position's default).
STATION = (60.0, 60.0, 0.0)


def fly(bag: Path) -> dict:
    """The summary of one recorded flight, both vehicles in one process (the subject is what
    they say, not the process layout)."""
    out = subprocess.run([str(BIN / 'auv-mission'), str(MISSION), '--until', str(UNTIL),
                          '--bag', str(bag), '--json', '--vehicles-per-process', '2'],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


def fly_beside_rogues(bag: Path) -> tuple[dict, str, set[bytes]]:
    """:func:`fly` with a process per node (a composed filter is handed its simulator's
    readings and hears no other publisher) and a rogue publisher on auv0's sensor topics the
    whole time: every 20 ms of wall time an absurd IMU reading, a DVL reading and a depth
    message cut short, each stamped between two steps. Returns the summary, the run's stderr
    and the rogue messages' bytes."""
    import time

    from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
    from rclpy.serialization import serialize_message
    from rostools import ros_session
    from sensor_msgs.msg import Imu

    from auv_common import qos

    sent: set[bytes] = set()
    with ros_session() as (rclpy, ctx):
        node = rclpy.create_node('rogue_sensors', context=ctx)
        imu = node.create_publisher(Imu, '/auv0/imu', qos.LOCKSTEP)
        dvl = node.create_publisher(TwistWithCovarianceStamped, '/auv0/dvl', qos.LOCKSTEP)
        depth = node.create_publisher(PoseWithCovarianceStamped, '/auv0/depth', qos.LOCKSTEP)
        proc = subprocess.Popen(
            [str(BIN / 'auv-mission'), str(MISSION), '--until', str(UNTIL), '--bag', str(bag),
             '--json', '--no-compose'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        j = 0
        try:
            while proc.poll() is None and j < 5000:
                t = divmod(j * 100_000_000 + 50_000_000, 1_000_000_000)  # between two steps
                a, v, d = Imu(), TwistWithCovarianceStamped(), PoseWithCovarianceStamped()
                a.header.stamp.sec, a.header.stamp.nanosec = t
                v.header.stamp.sec, v.header.stamp.nanosec = t
                d.header.stamp.sec, d.header.stamp.nanosec = t
                a.linear_acceleration.x = 1e6
                v.twist.twist.linear.x = 1e6
                cut = serialize_message(d)[:28]     # whole words: the middleware pads
                for pub, msg in ((imu, a), (dvl, v)):
                    pub.publish(msg)
                    sent.add(serialize_message(msg))
                depth.publish(cut)
                sent.add(cut)
                j += 1
                time.sleep(0.02)
            out, err = proc.communicate(timeout=300)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
            node.destroy_node()
    assert proc.returncode == 0, err[-2000:]
    return json.loads(out), err, sent


@pytest.fixture(scope='module')
def flights(tmp_path_factory):
    root = tmp_path_factory.mktemp('navigation')
    first = fly(root / 'a')
    second, err, rogues = fly_beside_rogues(root / 'b')
    return ((first, bag_messages(root / 'a')), (second, bag_messages(root / 'b')),
            (root / 'b', err, rogues))


@pytest.fixture(scope='module')
def first(flights):
    """The composed flight: its summary and its recorded messages by topic."""
    return flights[0]


@pytest.fixture(scope='module')
def store():
    """rosbags' Jazzy typestore, to read the recorded messages."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


@pytest.mark.ros
def test_the_vehicles_fly_on_an_estimate_that_is_not_the_truth(first):
    from auv_common import cdr

    summary, recorded = first
    assert summary['outcome'] == 'partial' and summary['steps'] == STEPS
    for v in summary['vehicles']:
        n, nav = v['name'], v['navigation']
        truth, belief = recorded[f'/{n}/ground_truth/odom'], recorded[f'/{n}/odom']
        assert len(truth) == len(belief) == STEPS
        assert sum(a != b for a, b in zip(truth, belief, strict=True)) >= STEPS - 1, n
        assert 0.0 < nav['error_rms_m'] < 10.0 and 0.0 <= nav['consistency'] <= 1.0, nav
        assert 0.0 < nav['nees'] < 30.0, nav             # finite: every covariance was usable
        # the AHRS holds the heading: a 1 deg bias, 0.5 deg noise
        assert 0.0 < nav['heading_error_rms_deg'] <= nav['heading_error_max_deg'] < 5.0, nav
        # and the filter knows it: the truth within 3 sigma of its yaw nearly every step
        assert nav['heading_consistency'] >= 0.9, nav
        for data in belief[1:]:
            _, _, (xx, _, _, yy, _, zz) = cdr.odometry_belief(data)
            assert xx > 0 and yy > 0 and zz > 0
    assert summary['formation_error_believed_rms_m'] is not None


@pytest.mark.ros
def test_nothing_that_flies_a_vehicle_reads_its_truth(first):
    summary, _ = first
    readers = set(summary['truth_readers'])
    assert readers <= {'/comms', '/recorder', '/mission_monitor'}, readers
    assert '/comms' in readers                       # the channel's physics
    assert not any(r.endswith(('/controller', '/formation', '/nav', '/clock'))
                   for r in readers), readers


@pytest.mark.ros
def test_the_sensors_speak_on_their_schedules_and_a_fix_arrives_late(first, store):
    summary, recorded = first
    for v in summary['vehicles']:
        n = v['name']
        assert len(recorded[f'/{n}/imu']) == STEPS                  # 10 Hz: every step
        assert len(recorded[f'/{n}/dvl']) == len(recorded[f'/{n}/depth']) == STEPS // 2 + 1
        dvl = [store.deserialize_cdr(d, 'geometry_msgs/msg/TwistWithCovarianceStamped')
               for d in recorded[f'/{n}/dvl']]
        assert all(d.twist.twist.angular.x == 1.0 for d in dvl)   # 70 m up: bottom lock
        fixes = [store.deserialize_cdr(d, 'geometry_msgs/msg/PoseWithCovarianceStamped')
                 for d in recorded[f'/{n}/usbl/fix']]
        # measured every 2 s from t = 2 s, delivered ceil(400 m / 1500 m/s / dt) = 3 steps
        # later: the one measured at 20 s is not yet there at 20.2 s
        stamps = [f.header.stamp.sec * 10**9 + f.header.stamp.nanosec for f in fixes]
        assert stamps == [round(FIX_PERIOD_S * i * 1e9) for i in range(1, 10)], stamps
        for f in fixes:
            assert f.pose.covariance[0] > 0                         # in range: a fix
            assert math.isclose(f.pose.covariance[0], f.pose.covariance[7])


@pytest.mark.ros
def test_every_vehicle_ranges_on_the_frames_it_hears(first, store):
    import numpy as np

    from auv_common import cdr

    summary, recorded = first
    names = [v['name'] for v in summary['vehicles']]
    truth = {n: {round(t_ns / 1e8): np.array(p[:3]) for t_ns, p in
                 map(cdr.odometry_pose, recorded[f'/{n}/ground_truth/odom'])} for n in names}
    for i, n in enumerate(names):
        other = names[1 - i]
        clouds = [store.deserialize_cdr(d, 'sensor_msgs/msg/PointCloud2')
                  for d in recorded[f'/{n}/nav/ranges']]
        assert len(clouds) == STEPS                                  # one a step, maybe empty
        # float64 sent_step, range, beacon x, y, z, sigma x, y, z per frame heard
        rows = [np.frombuffer(bytes(c.data), dtype='<f8').reshape(c.width, 8)
                for c in clouds if c.width > 0]
        # the other vehicle's frame once per TDMA cycle (2 x 1 s slots), from the first on
        assert len(rows) >= int(UNTIL / 2.0) - 1 and all(len(r) == 1 for r in rows), n
        for (sent, rng, *_, sx, sy, sz), in rows:
            # the channel's travel time, less the airtime, at the sound speed the vehicle
            # assumes (the water's): the true distance at the sending step
            d = float(np.linalg.norm(truth[other][round(sent)] - truth[n][round(sent)]))
            assert abs(rng - d) < 1e-5, (n, sent, rng, d)
            assert min(sx, sy, sz) > 0, (n, sent)


@pytest.mark.ros
def test_every_vehicle_ranges_on_the_stations_broadcasts(first, store):
    import numpy as np

    from auv_common import cdr

    summary, recorded = first
    for v in summary['vehicles']:
        n = v['name']
        truth = {round(t_ns / 1e8): np.array(p[:3]) for t_ns, p in
                 map(cdr.odometry_pose, recorded[f'/{n}/ground_truth/odom'])}
        ranges = [store.deserialize_cdr(d, 'sensor_msgs/msg/Range')
                  for d in recorded[f'/{n}/usbl/range']]
        # one per broadcast, delivered with the fix and stamped, as it is, at the sending time
        stamps = [r.header.stamp.sec * 10**9 + r.header.stamp.nanosec for r in ranges]
        assert stamps == [round(FIX_PERIOD_S * i * 1e9) for i in range(1, 10)], stamps
        for r, t in zip(ranges, stamps, strict=True):
            # the travel time at the sound speed the vehicle assumes (the water's): the true
            # distance to the station at the sending step, as float32 carries it
            d = float(np.linalg.norm(truth[round(t / 1e8)] - np.array(STATION)))
            assert abs(r.range - d) < 1e-4 * d and r.max_range == 400.0, (n, t, r.range, d)
            assert r.header.frame_id == f'{n}/base_link_frd'


@pytest.mark.ros
def test_the_recording_has_the_belief_through_its_odom_frame_and_the_truth_beside_it(first, store):
    from auv_common import cdr

    summary, recorded = first
    names = [v['name'] for v in summary['vehicles']]
    chains: dict[str, list] = {n: [] for n in names}
    truth_frames = set()
    for data in recorded['/tf']:
        ts = store.deserialize_cdr(data, 'tf2_msgs/msg/TFMessage').transforms
        pairs = [(t.header.frame_id, t.child_frame_id) for t in ts]
        if len(ts) == 1:                        # the truth's: map_ned -> its own body frame
            truth_frames.add(pairs[0])
            continue
        n = ts[1].child_frame_id.split('/')[0]
        assert pairs == [('map_ned', f'{n}/odom'), (f'{n}/odom', f'{n}/base_link_frd')]
        chains[n].append(ts)
    assert truth_frames == {('map_ned', f'{n}/ground_truth/base_link_frd') for n in names}
    for n in names:
        belief = {t_ns: p for t_ns, p in map(cdr.odometry_pose, recorded[f'/{n}/odom'])}
        assert len(chains[n]) == len(belief) == STEPS
        steps = []
        for a, b in chains[n]:
            t_ns = a.header.stamp.sec * 10**9 + a.header.stamp.nanosec
            ta, tb = a.transform.translation, b.transform.translation
            # composed, the two hops are the estimate the vehicle published
            assert (ta.x + tb.x, ta.y + tb.y, ta.z + tb.z) == pytest.approx(belief[t_ns][:3])
            steps.append(((ta.x, ta.y), (tb.x, tb.y)))
        # the fixes move map_ned -> odom; odom -> body moves only by the estimate's velocity
        # (1.5 m/s at most: 0.15 m a step), never by a correction's jump
        jumps = [math.dist(c1, c0) for (c0, _), (c1, _) in zip(steps, steps[1:], strict=False)]
        moves = [math.dist(o1, o0) for (_, o0), (_, o1) in zip(steps, steps[1:], strict=False)]
        assert max(jumps) > 0.01 and max(moves) < 0.2, (n, max(jumps), max(moves))


@pytest.mark.ros
def test_a_fix_moves_the_odometry_at_once_and_the_controllers_error_by_a_fraction(first, store):
    # odom carries the filter's estimate, each correction the step it is made; the controller
    # steers by it with the correction handed over (navigation.handover, 20 s by default), so
    # at a fix its error changes no more than at the steps around it (steered by at once,
    # this mission's largest fixes move it by 0.15-0.35 m in a step, several times the steps
    # around them)
    from auv_common import cdr

    summary, recorded = first
    for v in summary['vehicles']:
        n = v['name']
        odom = [cdr.odometry_state(d) for d in recorded[f'/{n}/odom']]
        errors = [store.deserialize_cdr(d, 'sensor_msgs/msg/JointState').position[:3]
                  for d in recorded[f'/{n}/control/error']]
        assert len(errors) == len(odom) == STEPS
        jumps = []                                 # |odom's change less its own motion|
        for (t0, a, u0), (t1, b, u1) in zip(odom, odom[1:], strict=False):
            h = 0.5 * (t1 - t0) * 1e-9
            moved = [h * (u0[0] * math.cos(a[3]) - u0[1] * math.sin(a[3])
                          + u1[0] * math.cos(b[3]) - u1[1] * math.sin(b[3])),
                     h * (u0[0] * math.sin(a[3]) + u0[1] * math.cos(a[3])
                          + u1[0] * math.sin(b[3]) + u1[1] * math.cos(b[3])),
                     h * (u0[2] + u1[2])]
            jumps.append(math.dist(b[:3], [a[i] + moved[i] for i in range(3)]))
        de = [math.dist(e1, e0) for e0, e1 in zip(errors, errors[1:], strict=False)]
        fixes = sorted(range(1, len(jumps) - 1), key=jumps.__getitem__)[-3:]
        assert min(jumps[k] for k in fixes) > 0.1, (n, [jumps[k] for k in fixes])
        for k in fixes:
            assert de[k] <= 1.5 * max(de[k - 1], de[k + 1]) + 0.005, (n, k, de[k - 1:k + 2])


@pytest.mark.ros
def test_the_same_seed_gives_the_same_bytes_composed_and_not_beside_rogue_messages(flights):
    (a, first), (b, second), (bag, err, rogues) = flights
    names = [v['name'] for v in a['vehicles']]
    # the control: the rogue messages reached the graph (the recorder has them)
    recorded = [m for t in ('imu', 'dvl', 'depth') for m in second[f'/auv0/{t}'] if m in rogues]
    assert len(recorded) > 30, len(recorded)
    def real(topic: str, m: bytes) -> bool:
        # a rogue sensor message carries an empty frame id (CDR: the stamp at 4..12, then the
        # string's length with its NUL); the simulator always names its frame
        return m not in rogues and (topic not in ('imu', 'dvl', 'depth')
                                    or int.from_bytes(m[12:16], 'little') > 1)

    for n in names:
        for topic in LOCKSTEP:
            got = second[f'/{n}/{topic}']
            kept = [m for m in got if real(topic, m)]
            odd = [(len(m), m[:24].hex()) for m in got if m not in rogues and m not in kept]
            assert first[f'/{n}/{topic}'] == kept, (n, topic, odd[:3])
    assert [v['navigation'] for v in a['vehicles']] == [v['navigation'] for v in b['vehicles']]
    assert b['steps'] == a['steps'] == STEPS
    # answered as auv-nav's "Bad input" table says (ignored, the step waits for the real
    # one), and logged with the back-off of a reason that keeps coming back: a few lines for
    # hundreds of rogue messages
    log = (bag.parent / f'.{bag.name}.logs' / 'auv0_nav.log').read_text()
    assert len(rogues) > 100
    for sensor in ('imu', 'dvl', 'depth'):
        warned = log.count(f'[auv0.nav]: {sensor}: stamp off its schedule')
        assert 1 <= warned <= 6, (sensor, warned)
    assert 'Traceback' not in err and 'Traceback' not in log
