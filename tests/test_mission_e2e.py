"""Whole missions through the real graph: entry points as processes, DDS on localhost.

Each flight runs ``auv-mission`` as a user would, and the tests check what it leaves behind:
its exit code and summary, and the recording, read back with two independent readers (mcap,
rosbags). Tests of one flight share it (module fixtures: ``seed7``, ``seed7_shared``,
``seed8_live``); flights whose checks do not need the mission's end stop early.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from rosbags.typesys import Stores, get_typestore
from rostools import ros_session, spin_until

from auv_bringup.graph import SCENE_PERIOD_S, GraphOptions
from auv_bringup.twin import fly
from auv_common.process import descendants
from auv_planner.mission import load_mission

pytestmark = pytest.mark.ros

DATA = Path(__file__).parent / 'data'
BIN = Path(sys.executable).parent
LOCKSTEP = ('odom', 'reference', 'thrust', 'control/error', 'comms/tx', 'comms/rx')
#: What the machine, not the run, decides: wall time, the bag's place, each process's CPU.
WALL_FIELDS = {'wall_time_s', 'real_time_factor', 'bag', 'process_cpu_s'}
#: Message types of the recordings, read back by rosbags.
TYPES = get_typestore(Stores.ROS2_JAZZY)


def mission_cmd(mission: str | Path, bag: Path, *extra: str) -> list[str]:
    return [str(BIN / 'auv-mission'), str(DATA / mission), '--bag', str(bag), '--domain',
            os.environ['ROS_DOMAIN_ID'], *extra]


def run_mission(mission: str | Path, bag: Path, *extra: str,
                timeout: float = 240) -> tuple[int, dict]:
    out = subprocess.run(mission_cmd(mission, bag, '--json', *extra), capture_output=True,
                         text=True, timeout=timeout)
    assert out.stdout.strip(), out.stderr[-3000:]
    return out.returncode, json.loads(out.stdout)


def mcap_messages(bag: Path) -> dict[str, list[bytes]]:
    """Per-topic message bytes in file order, read by the mcap library with CRC checks on."""
    from mcap.reader import make_reader

    files = sorted(bag.glob('*.mcap'))
    assert len(files) == 1, files
    out: dict[str, list[bytes]] = {}
    with open(files[0], 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            out.setdefault(channel.topic, []).append(message.data)
    return out


def stamps(bag: Path, topic: str) -> list[int]:
    """Header stamps [ns] of every message on ``topic``, deserialised by rosbags."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(m := TYPES.deserialize_cdr(raw, c.msgtype)).header.stamp.sec * 10**9
                + m.header.stamp.nanosec for c, _, raw in reader.messages(connections=conns)]


def lockstep_of(bag: Path) -> dict[str, list[bytes]]:
    msgs = mcap_messages(bag)
    return {t: b for t, b in msgs.items() if any(t.endswith('/' + s) for s in LOCKSTEP)}


@pytest.fixture(scope='module')
def seed7(tmp_path_factory) -> tuple[dict, Path, dict]:
    """The tiny mission, seed 7, flown once with the defaults (batch scheduling, vehicles
    pinned, composed) for every test below that compares against it; each child process's
    policy and CPUs were read while it flew."""
    bag = tmp_path_factory.mktemp('seed7') / 'bag'
    summary, seen = fly_watched('tiny-mission.yaml', bag, '--seed', '7', expect=6)
    return summary, bag, seen


def test_a_whole_mission_completes_and_its_bag_reads_back(seed7):
    """The seed 7 flight, flown to its end: every vehicle at its slot, and a recording whose
    metadata, mcap file and rosbags reading agree, a message per step."""
    summary, bag, _ = seed7
    assert summary['completed'] and summary['outcome'] == 'completed', summary
    assert [v['name'] for v in summary['vehicles']] == ['auv0', 'auv1']
    for v in summary['vehicles']:
        assert v['final_error_m'] <= 2.0
        assert v['path_length_flown_m'] >= v['path_length_planned_m'] * 0.9
    assert summary['min_clearance_m'] >= summary['safety_distance_m']
    assert summary['min_separation_m'] >= 2 * summary['safety_distance_m']
    assert summary['lost_vehicles'] == []
    # what each process cost, from the zygote's wait4 of each child and the launcher's own
    cpu = summary['process_cpu_s']
    assert {'auv0/vehicle', 'auv1/vehicle', 'recorder', 'comms', 'planner', 'clock',
            'launcher'} <= set(cpu), cpu
    assert all(0.0 < s < 300.0 for s in cpu.values()), cpu

    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    types = {t['topic_metadata']['name']: t['topic_metadata']['type']
             for t in meta['topics_with_message_count']}
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    expected = {'/clock': 'rosgraph_msgs/msg/Clock', '/obstacles':
                'visualization_msgs/msg/MarkerArray', '/comms/stats':
                'diagnostic_msgs/msg/DiagnosticArray', '/lockstep/end':
                'diagnostic_msgs/msg/DiagnosticArray', '/tf_static': 'tf2_msgs/msg/TFMessage',
                '/tf': 'tf2_msgs/msg/TFMessage', '/scene': 'visualization_msgs/msg/MarkerArray',
                '/scene/formation_error': 'std_msgs/msg/Float64MultiArray'}
    for v in ('auv0', 'auv1'):
        expected |= {f'/{v}/path': 'nav_msgs/msg/Path', f'/{v}/odom': 'nav_msgs/msg/Odometry',
                     f'/{v}/reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
                     f'/{v}/thrust': 'geometry_msgs/msg/WrenchStamped',
                     f'/{v}/control/error': 'sensor_msgs/msg/JointState',
                     f'/{v}/comms/tx': 'std_msgs/msg/UInt8MultiArray',
                     f'/{v}/comms/rx': 'std_msgs/msg/UInt8MultiArray'}
    for topic, type_ in expected.items():
        assert types.get(topic) == type_, topic
    # the scene (hosted by the launcher, fed by its monitor) once a simulated second, to the end
    scenes = summary['sim_time_s'] / SCENE_PERIOD_S
    assert scenes <= counts['/scene/formation_error'] <= scenes + 2

    # the mcap library, CRCs checked, agrees with metadata.yaml
    by_topic = mcap_messages(bag)
    assert {t: len(m) for t, m in by_topic.items()} == {t: c for t, c in counts.items() if c}
    # whole scenes (a DELETEALL first) when something joins and every 10 s; between them the
    # current slots alone, which replace their namesakes
    drawn = [TYPES.deserialize_cdr(raw, 'visualization_msgs/msg/MarkerArray').markers
             for raw in by_topic['/scene']]
    whole = [i for i, ms in enumerate(drawn) if ms and ms[0].action == 3]   # DELETEALL
    assert whole[0] == 0 and all(b - a <= 10 / SCENE_PERIOD_S + 1 for a, b in
                                 zip(whole, [*whole[1:], len(drawn)], strict=True))
    assert all({m.ns for m in drawn[i]} == {'slots'} for i in range(len(drawn))
               if i not in whole and drawn[i])
    assert len(whole) < len(drawn) / 5
    # the clock ended the run at step m = steps - 1: one odometry per vehicle per step 0..m
    m = summary['steps'] - 1
    for v in ('auv0', 'auv1'):
        assert counts[f'/{v}/path'] == 1
        assert stamps(bag, f'/{v}/odom') == [k * 100_000_000 for k in range(m + 1)]
        # every step gets its reference and thrust (m: the graph's last, once /clock stops)
        assert stamps(bag, f'/{v}/thrust') == [k * 100_000_000 for k in range(m + 1)]
        # a packet per vehicle every period (0.5 s = 5 steps)
        assert counts[f'/{v}/comms/tx'] == len(range(0, m + 1, 5))
    # the frames Foxglove needs: map -> map_ned once, a body frame per odometry: what each
    # vehicle believes and its truth
    assert counts['/tf_static'] == 1 and counts['/tf'] == 2 * 2 * (m + 1)


def test_the_graph_ends_where_its_in_process_twin_ends(seed7):
    """The twin wires the same cores the same way: same end step, same final positions."""
    summary, bag, _ = seed7
    twin = fly(load_mission(DATA / 'tiny-mission.yaml'), GraphOptions(seed=7))
    assert twin.end == 'arrived' and summary['steps'] - 1 == twin.end_step
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/auv1/odom']
        last = [TYPES.deserialize_cdr(raw, c.msgtype)
                for c, _, raw in reader.messages(connections=conns)][-1]
    p = last.pose.pose.position
    assert (p.x, p.y, p.z) == pytest.approx(tuple(twin.positions[1, twin.end_step]), abs=1e-9)


#: Runs that are stopped or hit mid-flight are paced (8 simulated seconds per wall second), so
#: what the test does lands mid-mission: unpaced, three vehicles fly a simulated minute in a
#: few wall seconds.
PACED = ('--realtime', '8')
#: Killed at 15 s, a process is declared gone within a few wall seconds of it (a loaded machine
#: has taken 1.3 s: 10 simulated seconds at the paced rate); e2e-trio arrives at 49 s.
KILL_NOTICED_BY_S = 40.0


def start(mission: str, bag: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(mission_cmd(mission, bag, '--json', *extra), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for_sim_time(ros_context, proc: subprocess.Popen, seconds: float = 15.0,
                      timeout: float = 90) -> None:
    """Wait until the mission's /clock reads ``seconds`` (live: the recording's metadata.yaml
    is refreshed every 2 s of wall time, 16 simulated seconds at the paced rate)."""
    from rosgraph_msgs.msg import Clock

    from auv_common import qos
    from auv_common.stamps import stamp_from_cdr

    rclpy, ctx = ros_context
    node = rclpy.create_node('e2e_clock_watch', context=ctx)
    now = [0]
    node.create_subscription(Clock, '/clock', lambda data: now.__setitem__(0, stamp_from_cdr(
        data)), qos.CLOCK, raw=True)
    executor = rclpy.executors.SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    try:
        reached = spin_until(executor, lambda: now[0] >= seconds * 1e9 or proc.poll() is not None,
                             timeout)
        assert proc.poll() is None, proc.communicate()
        assert reached, f'the mission made no progress: t = {now[0] * 1e-9:.1f} s'
    finally:
        executor.shutdown()
        node.destroy_node()


@dataclass(frozen=True)
class Stopped:
    """A flight stopped by a signal: its exit code, stdout, stderr and recording; with what a
    Foxglove client saw of it, if one watched."""

    code: int
    out: str
    err: str
    bag: Path
    channels: frozenset[str] = frozenset()    # the topics the live view advertised
    frames: tuple[tuple[int, bytes], ...] = ()  # (log time [ns], payload) of /auv0/odom


def stop_at_sim_time(ros_context, bag: Path, sig: int, *extra: str, env: dict | None = None,
                     rate: str = PACED[1],
                     watch: Callable[[Path], tuple[frozenset[str], tuple]] | None = None
                     ) -> Stopped:
    """Fly the tiny mission with ``extra``, paced at ``rate`` simulated seconds per wall
    second (and without ``--domain``: the run takes the session's ROS_DOMAIN_ID), let
    ``watch(bag)`` look at it first, send ``sig`` once the clock reads 15 s; what it left."""
    cmd = [str(BIN / 'auv-mission'), str(DATA / 'tiny-mission.yaml'), '--bag', str(bag),
           '--json', '--realtime', rate, *extra]
    out_path, err_path = bag.parent / f'{bag.name}.stdout', bag.parent / f'{bag.name}.stderr'
    # files: a full pipe cannot stall the run while the test watches it
    with open(out_path, 'w') as out_file, open(err_path, 'w') as err_file:
        proc = subprocess.Popen(cmd, stdout=out_file, stderr=err_file, text=True, env=env)
    seen: tuple[frozenset[str], tuple] = (frozenset(), ())
    try:
        if watch is not None:
            seen = watch(bag)
        wait_for_sim_time(ros_context, proc)
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:                   # the test failed mid-flight: stop the run
            proc.terminate()
            proc.wait(timeout=60)
    return Stopped(proc.returncode, out_path.read_text(), err_path.read_text(), bag, *seen)


def watch_live_view(bag: Path) -> tuple[frozenset[str], tuple]:
    """Connect to the run's live view as a Foxglove client, subscribe to the leader's
    odometry; the topics advertised and the first 10 frames received."""
    import re

    from test_foxglove_bridge import SUBPROTOCOL, Client, wait_for
    from websockets.sync.client import connect

    log = bag.parent / f'.{bag.name}.logs' / 'foxglove.log'
    found = wait_for(lambda: log.exists() and re.search(r'serving ws://127\.0\.0\.1:(\d+)',
                                                        log.read_text()), 60.0, 'the live view')
    with connect(f'ws://127.0.0.1:{found.group(1)}', subprotocols=[SUBPROTOCOL],
                 open_timeout=10) as ws:
        client = Client(ws)
        client.advertised('/auv0/odom', '/tf_static', '/scene')
        client.subscribe(1, '/auv0/odom')
        frames = client.received(1, count=10, timeout=30.0)
        return frozenset(client.channels), tuple(frames[:10])


@pytest.fixture(scope='module')
def seed8_live(tmp_path_factory, seed7) -> Stopped:
    """The tiny mission, seed 8, watched live by a Foxglove client (--foxglove, paced, so a
    person could watch) under a Fast DDS profiles file Fast DDS cannot read (which makes it
    print errors on the process's stdout), given its domain by ROS_DOMAIN_ID alone, and
    stopped by SIGINT at 15 s. Flown after ``seed7``, the flight it must differ from."""
    root = tmp_path_factory.mktemp('seed8')
    profile = root / 'broken.xml'
    profile.write_text('<?xml version="1.0"?>\n<profiles xmlns="http://www.eprosima.com/'
                       'XMLSchemas/fastRTPS_Profiles"><data_writer profile_name="w" '
                       'is_default_profile="true"><qos><no_such_setting>1</no_such_setting>'
                       '</qos></data_writer></profiles>\n')
    env = {**os.environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(profile)}
    with ros_session() as ros:
        # half the paced rate: the client's connection on a loaded host lands well before the
        # signal, and the mission's end (64 s) well after it
        return stop_at_sim_time(ros, root / 's8', signal.SIGINT, '--seed', '8', '--foxglove',
                                '0', env=env, rate='4', watch=watch_live_view)


def check_interrupted(run: Stopped, sig: int) -> None:
    """``run`` exited 128 + ``sig``, said so in its summary, and left a finalised bag and no
    process behind."""
    assert run.code == 128 + sig, run.err[-2000:]          # 130 SIGINT, 143 SIGTERM
    summary = json.loads(run.out)
    assert summary['outcome'] == 'interrupted' and not summary['completed']
    assert (run.bag / 'metadata.yaml').exists()
    by_topic = mcap_messages(run.bag)  # finished file: summary section, CRCs good
    assert len(by_topic['/auv0/odom']) > 50
    assert_no_children_left(run.bag)


def test_sigint_stops_everything_and_leaves_a_finalised_bag(seed8_live):
    check_interrupted(seed8_live, signal.SIGINT)


def test_sigterm_stops_everything_and_leaves_a_finalised_bag(tmp_path, ros_context):
    check_interrupted(stop_at_sim_time(ros_context, tmp_path / 'interrupted', signal.SIGTERM),
                      signal.SIGTERM)


def test_a_live_view_serves_the_mission_to_a_foxglove_client(seed8_live):
    """auv-mission --foxglove: a client speaking the Foxglove protocol subscribes to the
    leader's odometry while the mission flies and gets the bytes the simulator published,
    which the recording holds too."""
    assert {'/auv0/odom', '/tf_static', '/scene'} <= seed8_live.channels
    assert '/auv0/thrust' not in seed8_live.channels       # what the layout does not show
    assert len(seed8_live.frames) == 10
    recorded_odom = set(mcap_messages(seed8_live.bag)['/auv0/odom'])
    assert all(payload in recorded_odom for _, payload in seed8_live.frames)
    assert_no_children_left(seed8_live.bag)


def test_another_seed_gives_other_messages_and_fast_dds_errors_go_to_stderr(seed7, seed8_live):
    """The determinism tests below would pass for a graph ignoring its seed; this one would
    not. Fast DDS printed its errors about the profiles file: auv-mission's stdout holds its
    summary alone, and the run flew in the session's ROS_DOMAIN_ID."""
    run = seed8_live
    assert json.loads(run.out)['outcome'] == 'interrupted', run.err[-3000:]
    assert 'no_such_setting' in run.err         # Fast DDS did say it, on stderr
    assert f'ROS domain {os.environ["ROS_DOMAIN_ID"]},' in run.err
    other = mcap_messages(run.bag)['/auv0/comms/rx']
    ours = mcap_messages(seed7[1])['/auv0/comms/rx']
    assert other != ours[:len(other)]


def assert_no_children_left(bag: Path) -> None:
    ps = subprocess.run(['ps', '-eo', 'args'], capture_output=True, text=True).stdout
    params = str(bag.parent / f'.{bag.name}.logs' / 'params.yaml')
    assert params not in ps, 'a node of the mission is still running'


def kill(bag: Path, exe: str, ns: str | None) -> None:
    params = str(bag.parent / f'.{bag.name}.logs' / 'params.yaml')
    pattern = f'{exe}.*{params}' + (f'.*__ns:=/{ns}' if ns else '')
    ps = subprocess.run(['pgrep', '-f', pattern], capture_output=True, text=True).stdout.split()
    assert len(ps) == 1, ps
    os.kill(int(ps[0]), signal.SIGKILL)


def degraded_after_kills(ros_context, bag: Path, victims: list[tuple[str, str | None]],
                         *args: str) -> dict:
    """Fly the e2e-trio mission, SIGKILL the processes ``victims`` names ((executable,
    namespace)) 15 s into it; the summary of a degraded run."""
    proc = start('e2e-trio.yaml', bag, *PACED, *args)
    wait_for_sim_time(ros_context, proc)
    for exe, ns in victims:
        kill(bag, exe, ns)
    out, err = proc.communicate(timeout=120)
    summary = json.loads(out)
    assert proc.returncode == 3 and summary['outcome'] == 'degraded', (
        summary['reason'], summary['lost_vehicles'], err[-2000:])
    return summary


def check_lost(summary: dict, bag: Path, victim: str) -> list[dict]:
    """``victim`` alone lost when it was killed, the survivors at their slots with their
    tracks to the end in one finalised bag; returns the survivors."""
    lost = summary['lost_vehicles']
    assert [e['name'] for e in lost] == [victim]
    assert 15.0 <= lost[0]['at_s'] < KILL_NOTICED_BY_S, 'not lost when it was killed'
    assert 'died' in lost[0]['reason'] or 'no odometry' in lost[0]['reason']
    survivors = [v for v in summary['vehicles'] if v['name'] != victim]
    assert len(survivors) == 2 and all(v['final_error_m'] <= 2.0 for v in survivors)
    by_topic = mcap_messages(bag)
    odom = {v['name']: len(by_topic[f'/{v["name"]}/odom']) for v in summary['vehicles']}
    assert all(odom[v['name']] == summary['steps'] for v in survivors), (odom, summary['steps'])
    assert odom[victim] < summary['steps']
    assert stamps(bag, f'/{survivors[0]["name"]}/odom')[-1] == (summary['steps'] - 1) * 10**8
    assert_no_children_left(bag)
    return survivors


def test_a_killed_follower_and_a_dead_channel_degrade_the_run_and_the_rest_fly_on(
        tmp_path, ros_context):
    """A follower's composed process and the channel killed at the same step: the follower is
    lost, the channel declared gone, the others fly to their slots on what they had heard."""
    bag = tmp_path / 'killed'
    summary = degraded_after_kills(ros_context, bag, [('auv-vehicle', 'auv2'),
                                                      ('auv-comms', None)])
    survivors = check_lost(summary, bag, 'auv2')
    assert 15.0 <= summary['channel_lost_at_s'] < KILL_NOTICED_BY_S
    # nothing is said on the channel after it died; the lockstep went on to the end
    last_rx = max(stamps_rx(bag, f'/{v["name"]}/comms/rx') for v in survivors)
    assert last_rx <= summary['channel_lost_at_s'] + 1.0


def test_a_killed_leader_simulator_is_lost_and_the_followers_fly_on(tmp_path, ros_context):
    bag = tmp_path / 'killed'
    summary = degraded_after_kills(ros_context, bag, [('auv-sim', 'auv0')], '--no-compose')
    check_lost(summary, bag, 'auv0')
    assert summary['channel_lost_at_s'] is None


def stamps_rx(bag: Path, topic: str) -> float:
    """The last step of an rx message on ``topic`` (its header: u32 step), in seconds."""
    import struct

    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        steps = [struct.unpack_from('<I', bytes(TYPES.deserialize_cdr(raw, c.msgtype).data))[0]
                 for c, _, raw in reader.messages(connections=conns)]
    return max(steps) * 0.1


def test_a_bag_that_cannot_be_made_fails_in_one_line(tmp_path):
    (tmp_path / 'file').write_text('a regular file')
    out = subprocess.run(mission_cmd('trio-mission.yaml', tmp_path / 'file' / 'bag'),
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == [
        f'auv-mission: cannot write {tmp_path / "file" / ".bag.logs"}: Not a directory']


def test_a_full_disk_stops_the_mission_with_exit_1_and_a_recoverable_bag(tmp_path):
    """RLIMIT_FSIZE stands in for a disk that fills mid-run (root ignores permissions)."""
    import resource

    limit = 300_000

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    bag = tmp_path / 'full'
    out = subprocess.run(mission_cmd('tiny-mission.yaml', bag, '--json'), capture_output=True,
                         text=True, timeout=120, preexec_fn=small_files)
    assert out.returncode == 1, out.stderr[-2000:]
    # the limit also refuses Fast DDS its shared-memory segments, which it says on stdout
    # before falling back to UDP: the summary is the last line
    summary = json.loads(out.stdout.strip().splitlines()[-1])
    assert summary['outcome'] == 'failed' and 'recorder died' in summary['reason']
    assert 'File too large' in summary['reason'] and 'Traceback' not in out.stderr
    assert [f.stat().st_size for f in bag.glob('*.mcap')] == [limit]
    assert_no_children_left(bag)
    saved = subprocess.run([str(BIN / 'auv-bag'), 'recover', str(bag)], capture_output=True,
                           text=True, timeout=60)
    assert saved.returncode == 0, saved.stderr
    odom = stamps(bag, '/auv0/odom')
    assert len(odom) > 50 and odom == sorted(odom)
    assert odom == [k * 10**8 for k in range(len(odom))], 'what was saved has no holes'


def test_a_planned_loss_ends_the_vehicle_at_exactly_its_step_and_spares_its_process(
        tmp_path):
    """A planned loss in a process the two vehicles of the tiny mission share stops that
    vehicle's nodes alone, at exactly its step; the other flies to its slot."""
    mission = load_mission(DATA / 'tiny-mission.yaml')
    data = yaml.safe_load((DATA / 'tiny-mission.yaml').read_text())
    data['faults'] = [{'vehicle': 'auv1', 'at': 20.0, 'kind': 'lost'}]
    path = tmp_path / 'tiny-lost.yaml'
    path.write_text(yaml.safe_dump(data))
    code, summary = run_mission(path, tmp_path / 'lost', '--vehicles-per-process', '2')
    assert code == 3 and summary['outcome'] == 'degraded', summary
    assert summary['lost_vehicles'] == [{'name': 'auv1', 'at_s': 20.0,
                                         'reason': 'planned loss'}]
    assert summary['vehicles_per_process'] == 2
    # one process for both vehicles, then planner, channel, recorder and clock
    assert summary['processes'] == 5, summary
    assert stamps(tmp_path / 'lost', '/auv1/odom')[-1] == round(20.0 / mission.timing.dt) * 10**8
    survivors = [v for v in summary['vehicles'] if v['name'] != 'auv1']
    assert [v['name'] for v in survivors] == ['auv0']
    assert all(v['final_error_m'] <= 2.0 for v in survivors)


def fly_watched(mission: str, bag: Path, *extra: str, expect: int
                ) -> tuple[dict, dict[str, tuple[str | None, set[int]]]]:
    """Fly ``mission`` with ``--json``; while it flies, each child process's scheduling
    policy and CPUs, by label (``auv0/auv-vehicle``, ``auv-clock``, ...: the soak benchmark's
    labels), once it has exec'd. Watches until ``expect`` labels are seen."""
    from auv_bench.soak import label_of
    from auv_common.process import cpus_of, policy_of

    err_path = bag.parent / f'{bag.name}.stderr'
    with open(err_path, 'w') as err_file:      # a file: a full pipe cannot stall the run
        proc = subprocess.Popen(mission_cmd(mission, bag, '--json', *extra),
                                stdout=subprocess.PIPE, stderr=err_file, text=True)
    seen: dict[str, tuple[str | None, set[int]]] = {}
    deadline = time.monotonic() + 120
    while proc.poll() is None and len(seen) < expect and time.monotonic() < deadline:
        for pid in descendants(proc.pid):
            try:
                argv = [a.decode() for a in
                        Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')]
            except OSError:
                continue
            label, exe = label_of(argv)
            if exe != 'auv-mission':                   # else a fork that has not exec'd yet
                seen.setdefault(label, (policy_of(pid), cpus_of(pid)))
        time.sleep(0.05)
    out, _ = proc.communicate(timeout=240)
    assert proc.returncode == 0, err_path.read_text()[-3000:]
    return json.loads(out), seen


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='one CPU: nothing to pin')
def test_the_default_graph_runs_batch_with_each_vehicle_pinned_round_robin(seed7):
    """Batch scheduling and pinned vehicles (the defaults, auv_common.process): each vehicle's
    process on one CPU, consecutive vehicles on different ones, every other process where the
    kernel puts it."""
    summary, _, seen = seed7
    ours = os.sched_getaffinity(0)
    assert {policy for policy, _ in seen.values()} == {'batch'}, seen
    vehicles = [seen[f'auv{k}/auv-vehicle'][1] for k in range(2)]
    assert all(len(c) == 1 and c <= ours for c in vehicles), seen
    assert vehicles[0] != vehicles[1]
    assert all(cpus == ours for label, (_, cpus) in seen.items()
               if not label.endswith('/auv-vehicle')), seen
    assert (summary['sched'], summary['pinned']) == ('batch', True)


def test_a_process_per_node_under_normal_scheduling_unpinned_flies_the_same_messages(
        tmp_path, seed7, seed7_shared):
    """The control of the defaults, all three taken back in one flight to :data:`SHORT_S`:
    each node in a process of its own (--no-compose), the kernel's normal policy (--sched
    normal), nothing pinned (--no-pin). Layout, policy and placement change when a process
    runs, never what it says: the messages are the default flight's, and messages and summary
    those of the shared-process flight stopped at the same time."""
    ours = os.sched_getaffinity(0)
    bag = tmp_path / 'apart'
    summary, seen = fly_watched('tiny-mission.yaml', bag, '--seed', '7', '--no-compose',
                                '--sched', 'normal', '--no-pin', '--until', f'{SHORT_S:g}',
                                expect=10)
    nodes = {f'auv{k}/auv-{node}' for k in range(2) for node in ('sim', 'controller',
                                                                 'formation')}
    assert nodes <= set(seen), seen
    assert {policy for policy, _ in seen.values()} == {'normal'}, seen
    assert all(cpus == ours for _, cpus in seen.values()), seen
    assert summary['outcome'] == 'partial', summary
    assert (summary['sched'], summary['pinned']) == ('normal', False)
    assert summary['processes'] == seed7[0]['processes'] + 4       # 2 x 3 nodes, not 2
    apart = lockstep_of(bag)
    assert_prefix_of(apart, lockstep_of(seed7[1]))
    _, shared, shared_bag = seed7_shared
    assert apart == lockstep_of(shared_bag)
    assert not differences(summary, shared)


#: Summary fields that say how the graph was laid out, which the runs compared with the seed 7
#: flight change on purpose (each is checked against the flag that set it).
LAYOUT_FIELDS = {'processes', 'vehicles_per_process', 'sched', 'pinned'}
#: What the launcher saw of the DDS graph while it flew (sampled once a second, so a reader
#: discovered between two samples of a short run may be missed on a loaded host); the flight
#: in tests/test_truth_and_belief.py checks it against the list of allowed readers.
OBSERVED_FIELDS = {'truth_readers'}


def differences(a: dict, b: dict) -> dict:
    """The fields two summaries disagree on, wall clock, layout and observed graph aside:
    ``{field: (a's value, b's value)}`` (empty: the same run)."""
    skip = WALL_FIELDS | LAYOUT_FIELDS | OBSERVED_FIELDS
    return {k: (a.get(k), b.get(k)) for k in sorted(set(a) | set(b))
            if k not in skip and a.get(k) != b.get(k)}


#: Where the seed 7 flights in other layouts stop [s, simulated]: past the forming of the
#: formation (20 s) and through many of the channel's bursts, a prefix of the default flight
#: whose every lockstep message they must repeat.
SHORT_S = 25.0


@pytest.fixture(scope='module')
def seed7_shared(tmp_path_factory, seed7) -> tuple[int, dict, Path]:
    """The tiny mission, seed 7, flown again to :data:`SHORT_S` with both vehicles in one
    auv-vehicle process: exit code, summary, recording. Flown after ``seed7``, its model."""
    bag = tmp_path_factory.mktemp('seed7-shared') / 'bag'
    code, summary = run_mission('tiny-mission.yaml', bag, '--seed', '7',
                                '--vehicles-per-process', '2', '--until', f'{SHORT_S:g}')
    return code, summary, bag


def assert_prefix_of(short: dict[str, list[bytes]], whole: dict[str, list[bytes]]) -> None:
    """Each topic of ``short`` holds the first messages of the same topic of ``whole``, byte
    for byte, and as many as :data:`SHORT_S` makes (one odometry per 0.1 s step, 0 included)."""
    assert short.keys() == whole.keys()
    for topic, messages in short.items():
        assert 0 < len(messages) < len(whole[topic]), topic
        assert messages == whole[topic][:len(messages)], f'{topic} differs between two runs'
    assert len(short['/auv0/odom']) == round(SHORT_S / 0.1) + 1


def test_the_same_seed_in_a_shared_process_gives_the_same_run_byte_for_byte(seed7,
                                                                             seed7_shared):
    """The tiny mission, seed 7, flown a second time, to :data:`SHORT_S`, with both vehicles in
    one auv-vehicle process: the same lockstep messages, topic by topic, as the default layout
    (one process each) up to then; the summary says the layout the launcher started (the
    process-per-node test compares it with another layout's, stopped at the same time)."""
    a, first_bag, _ = seed7
    code, b, bag = seed7_shared
    assert code == 0 and b['outcome'] == 'partial' and not b['completed'], b
    first, second = lockstep_of(first_bag), lockstep_of(bag)
    assert len(first) == 14                                   # 7 per vehicle, truth included
    assert_prefix_of(second, first)
    assert (b['vehicles_per_process'], a['vehicles_per_process']) == (2, 1)
    assert a['processes'] - b['processes'] == 1, (a, b)
