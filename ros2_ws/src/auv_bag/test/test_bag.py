"""The bag library without ROS: what BagWriter writes reads back with independent readers
(rosbags' rosbag2 Reader + typestore, the mcap reader with CRC checks), metadata.yaml has every
key Jazzy writes with counts that match, and cut recordings recover to their flushed prefix."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import DataEnd, Footer
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from auv_bringup import bag

TS = get_typestore(Stores.ROS2_JAZZY)
LOCKSTEP = bag.Qos('reliable', 'transient_local', 'keep_last', 100)
ODOM = 'nav_msgs/msg/Odometry'
ERR = 'sensor_msgs/msg/JointState'
HASH = 'RIHS01_' + '0' * 64
TOP_KEYS = {'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
            'topics_with_message_count', 'compression_format', 'compression_mode',
            'relative_file_paths', 'files', 'custom_data', 'ros_distro'}


def odom_bytes(k: int) -> bytes:
    Odometry = TS.types[ODOM]
    Header = TS.types['std_msgs/msg/Header']
    Time = TS.types['builtin_interfaces/msg/Time']
    msg = Odometry(
        header=Header(stamp=Time(sec=k // 10, nanosec=(k % 10) * 100_000_000), frame_id='map_ned'),
        child_frame_id='auv0/base_link_frd',
        pose=TS.types['geometry_msgs/msg/PoseWithCovariance'](
            pose=TS.types['geometry_msgs/msg/Pose'](
                position=TS.types['geometry_msgs/msg/Point'](x=float(k), y=2.0 * k, z=0.5),
                orientation=TS.types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0,
                                                                      w=1.0)),
            covariance=np.zeros(36)),
        twist=TS.types['geometry_msgs/msg/TwistWithCovariance'](
            twist=TS.types['geometry_msgs/msg/Twist'](
                linear=TS.types['geometry_msgs/msg/Vector3'](x=1.0, y=0.0, z=0.0),
                angular=TS.types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)))
    return bytes(TS.serialize_cdr(msg, ODOM))


def error_bytes(k: int) -> bytes:
    msg = TS.types[ERR](
        header=TS.types['std_msgs/msg/Header'](
            stamp=TS.types['builtin_interfaces/msg/Time'](sec=k, nanosec=0), frame_id=''),
        name=['x', 'y', 'z', 'yaw'], position=np.array([k, -k, 0.1 * k, 0.0]),
        velocity=np.zeros(4), effort=np.zeros(0))
    return bytes(TS.serialize_cdr(msg, ERR))


def write_sample(path, n=50, *, flush_every=0, close=True, **kw) -> bag.BagWriter:
    w = bag.BagWriter(path, **kw)
    odom = w.add_topic(bag.TopicInfo('/auv0/odom', ODOM, (LOCKSTEP,), HASH))
    err = w.add_topic(bag.TopicInfo('/auv0/control/error', ERR, (LOCKSTEP, bag.Qos()), HASH))
    for k in range(n):
        t = k * 100_000_000
        w.write(odom, t, odom_bytes(k))
        if k % 2 == 0:
            w.write(err, t + 1, error_bytes(k))
        if flush_every and (k + 1) % flush_every == 0:
            w.flush()
    if close:
        w.close()
    return w


def test_message_definition_has_dependencies_rosbags_can_parse():
    text = bag.message_definition(ODOM)
    names = [line[5:] for line in text.splitlines() if line.startswith('MSG: ')]
    assert text.count('=' * 80 + '\n') == len(names)
    assert {'std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/PoseWithCovariance',
            'geometry_msgs/Point'} <= set(names)
    assert len(names) == len(set(names))
    types = get_types_from_msg(text, ODOM)
    assert set(types) >= {ODOM, 'geometry_msgs/msg/Pose', 'std_msgs/msg/Header'}
    # same-package bare names resolve (visualization_msgs/Marker uses UVCoordinate, MeshFile)
    marker = bag.message_definition('visualization_msgs/msg/MarkerArray')
    assert 'MSG: visualization_msgs/UVCoordinate' in marker


def test_unknown_type_is_a_typed_error():
    with pytest.raises(bag.MsgDefError):
        bag.message_definition('no_such_msgs/msg/Nothing')
    with pytest.raises(bag.MsgDefError):
        bag.message_definition('not a type')


def test_qos_roundtrip_through_yaml():
    profiles = (LOCKSTEP, bag.Qos('best_effort', 'volatile', lifespan_ns=1_500_000_000))
    assert bag.qos_from_yaml(bag.qos_to_yaml(profiles)) == profiles
    d = LOCKSTEP.to_dict()
    assert d['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    with pytest.raises(bag.BagError):
        bag.Qos('sometimes')


def test_written_bag_reads_back_with_rosbags(tmp_path):
    path = tmp_path / 'run'
    write_sample(path, 50)
    with Reader(path) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {'/auv0/odom': 50, '/auv0/control/error': 25}
        conn = next(c for c in reader.connections if c.topic == '/auv0/odom')
        assert conn.msgtype == ODOM
        assert conn.digest == HASH
        assert conn.ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
        assert conn.ext.offered_qos_profiles[0].depth == 100
        xs = []
        for c, t, raw in reader.messages(connections=[conn]):
            msg = TS.deserialize_cdr(raw, c.msgtype)
            assert t == round(msg.pose.pose.position.x) * 100_000_000
            xs.append(msg.pose.pose.position.x)
        assert xs == [float(k) for k in range(50)]
        assert reader.message_count == 75
        assert reader.start_time == 0


def test_written_bag_reads_back_with_mcap_crcs(tmp_path):
    path = tmp_path / 'run'
    write_sample(path, 40, flush_every=7)
    mcap = path / 'run_0.mcap'
    with open(mcap, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 60
        assert summary.statistics.chunk_count == 6  # 5 flushes of 7 + the rest at close
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            ODOM: 'ros2msg', ERR: 'ros2msg'}
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        per_topic = {}
        for _, ch, msg in reader.iter_messages():
            per_topic.setdefault(ch.topic, []).append(msg.data)
        assert per_topic['/auv0/odom'] == [odom_bytes(k) for k in range(40)]
        meta = list(reader.iter_metadata())
        assert [m.name for m in meta] == ['rosbag2']
        inner = yaml.safe_load(meta[0].metadata['serialized_metadata'])
        assert inner['message_count'] == 60
    # the whole file, front to back, with data-section and chunk CRCs
    with open(mcap, 'rb') as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    assert isinstance(records[-1], Footer)
    assert next(r for r in records if isinstance(r, DataEnd)).data_section_crc != 0


def test_metadata_yaml_has_every_key_and_matching_counts(tmp_path):
    path = tmp_path / 'run'
    write_sample(path, 30, custom_data={'mission': 'test'})
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert set(info) == TOP_KEYS
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy' and info['custom_data'] == {'mission': 'test'}
    assert info['relative_file_paths'] == ['run_0.mcap']
    assert info['message_count'] == 45 == sum(
        t['message_count'] for t in info['topics_with_message_count'])
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    assert info['duration']['nanoseconds'] == 29 * 100_000_000  # last odom at 2.9 s
    for t in info['topics_with_message_count']:
        assert set(t['topic_metadata']) == {'name', 'type', 'serialization_format',
                                            'offered_qos_profiles', 'type_description_hash'}
        assert isinstance(t['topic_metadata']['offered_qos_profiles'], list)
    assert info['files'][0]['message_count'] == 45
    info2 = bag.bag_info(path)
    assert info2.counts == {'/auv0/odom': 30, '/auv0/control/error': 15}
    assert bag.read_metadata(path).counts == info2.counts


def test_metadata_written_early_and_refreshed_on_flush(tmp_path):
    path = tmp_path / 'run'
    w = write_sample(path, 20, close=False)
    assert bag.read_metadata(path).message_count == 0  # written at open, before any flush
    w.flush()
    assert bag.read_metadata(path).counts == {'/auv0/odom': 20, '/auv0/control/error': 10}
    w.close()


def test_existing_recording_is_not_overwritten_unless_asked(tmp_path):
    path = tmp_path / 'run'
    write_sample(path, 5)
    with pytest.raises(bag.BagExistsError):
        bag.BagWriter(path)
    write_sample(path, 3, overwrite=True)
    assert bag.bag_info(path).counts['/auv0/odom'] == 3


def test_duplicate_topic_rejected(tmp_path):
    with bag.BagWriter(tmp_path / 'b') as w:
        w.add_topic(bag.TopicInfo('/a', ODOM))
        with pytest.raises(bag.BagError):
            w.add_topic(bag.TopicInfo('/a', ODOM))


@pytest.mark.parametrize('compression', list(bag.Compression))
def test_recover_cut_recording_keeps_flushed_chunks(tmp_path, compression):
    path = tmp_path / 'cut'
    mcap = path / 'cut_0.mcap'
    w = write_sample(path, 40, flush_every=10, close=False, compression=compression)
    size40 = mcap.stat().st_size
    odom, err = w.channel('/auv0/odom'), w.channel('/auv0/control/error')
    for k in range(40, 50):
        w.write(odom, k * 100_000_000, odom_bytes(k))
    w.flush()
    size50 = mcap.stat().st_size
    w.write(odom, 10**10, odom_bytes(999))  # in memory only, never flushed
    w.write(err, 10**10, error_bytes(999))
    w.abort()
    with pytest.raises(bag.BagError):
        bag.bag_info(path)
    # chop the file in the middle of the last chunk, as a kill during its write would
    mcap.write_bytes(mcap.read_bytes()[:(size40 + size50) // 2])
    result = bag.recover(path)
    assert not result.was_finished
    assert result.counts == {'/auv0/odom': 40, '/auv0/control/error': 20}
    assert result.lost_bytes > 0
    with Reader(path) as reader:
        assert reader.message_count == 60
        got = [raw for c, _, raw in reader.messages() if c.topic == '/auv0/odom']
    assert got == [odom_bytes(k) for k in range(40)]
    with open(mcap, 'rb') as f:
        assert isinstance(list(StreamReader(f, validate_crcs=True).records)[-1], Footer)
    assert bag.read_metadata(path).counts == result.counts
    assert not list(path.glob('*.cut'))


def test_recover_keeps_a_chunk_whose_indexes_were_cut(tmp_path):
    path = tmp_path / 'cut'
    w = write_sample(path, 30, flush_every=10, close=False)
    w.abort()
    mcap = path / 'cut_0.mcap'
    mcap.write_bytes(mcap.read_bytes()[:-7])  # into the last chunk's message index records
    result = bag.recover(path, keep_original=True)
    assert result.counts == {'/auv0/odom': 30, '/auv0/control/error': 15}
    assert (path / 'cut_0.mcap.cut').exists()


def test_recover_finished_bag_only_rebuilds_metadata(tmp_path):
    path = tmp_path / 'ok'
    write_sample(path, 12)
    before = (path / 'ok_0.mcap').read_bytes()
    (path / 'metadata.yaml').unlink()
    result = bag.recover(path)
    assert result.was_finished and result.counts['/auv0/odom'] == 12
    assert (path / 'ok_0.mcap').read_bytes() == before
    assert bag.read_metadata(path).message_count == 18


def test_kill9_of_a_writing_process_loses_at_most_the_unflushed_tail(tmp_path):
    """A real process writing and flushing every 20 messages, killed with SIGKILL."""
    path = tmp_path / 'killed'
    script = textwrap.dedent(f'''
        import os, sys
        sys.path[:0] = {sys.path!r}
        from auv_bringup import bag
        w = bag.BagWriter({str(path)!r})
        ch = w.add_topic(bag.TopicInfo('/n', 'std_msgs/msg/UInt32'))
        for k in range(10**9):
            w.write(ch, k, (k).to_bytes(4, 'little'))
            if k % 20 == 19:
                w.flush(metadata=False)
                print(k, flush=True)
    ''')
    proc = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE, text=True)
    last = None
    for line in proc.stdout:
        last = int(line)
        if last >= 2000:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    result = bag.recover(path)
    n = result.counts['/n']
    assert n >= last + 1 and n % 20 == 0  # everything flushed before the last report survives
    values = [int.from_bytes(m.data, 'little') for m in bag.read_messages(path)]
    assert values == list(range(n))
