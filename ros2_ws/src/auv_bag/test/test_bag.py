"""The bag library without ROS: what BagWriter writes reads back with independent readers
(rosbags' rosbag2 Reader + typestore, the mcap reader with CRC checks), metadata.yaml has every
key Jazzy writes with counts that match, split recordings list every file, and message
definitions come from rosbags' typestore (or an installed .msg file)."""

from __future__ import annotations

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import DataEnd, Footer
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from auv_bag import (
    BagError,
    BagExistsError,
    BagWriter,
    Compression,
    MsgDefError,
    QosDurability,
    Split,
    TopicInfo,
    bag_info,
    make_qos,
    message_definition,
    read_messages,
    type_hash,
)
from auv_bag.qos import from_channel_text, to_channel_text

TS = get_typestore(Stores.ROS2_JAZZY)
ODOM, ERR = 'nav_msgs/msg/Odometry', 'sensor_msgs/msg/JointState'
HASH = 'RIHS01_' + '0' * 64  # what the sample bags give their topics
DT = 100_000_000  # their step [ns]
LOCKSTEP = make_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=100)
TOP_KEYS = {'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
            'topics_with_message_count', 'compression_format', 'compression_mode',
            'relative_file_paths', 'files', 'custom_data', 'ros_distro'}


def metadata(path) -> dict:
    return yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def mcap_records(path) -> list:
    with open(path, 'rb') as f:
        return list(StreamReader(f, validate_crcs=True).records)


def test_definition_from_the_typestore_parses_back_with_its_dependencies():
    text = message_definition(ODOM)
    names = [line[5:] for line in text.splitlines() if line.startswith('MSG: ')]
    assert text.count('=' * 80 + '\n') == len(names) == len(set(names))
    assert {'std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/PoseWithCovariance',
            'geometry_msgs/Point'} <= set(names)
    assert set(get_types_from_msg(text, ODOM)) >= {ODOM, 'geometry_msgs/msg/Pose',
                                                    'std_msgs/msg/Header'}
    assert type_hash(ODOM) == TS.hash_rihs01(ODOM)


def test_type_missing_from_the_typestore_comes_from_its_msg_file():
    goals = 'nav_msgs/msg/Goals'  # in the installed nav_msgs, not in rosbags' Jazzy store
    assert goals not in TS.fielddefs
    text = message_definition(goals)
    assert text.splitlines()[:2] == ['std_msgs/Header header', 'geometry_msgs/PoseStamped[] goals']
    assert 'MSG: geometry_msgs/PoseStamped' in text
    assert type_hash(goals).startswith('RIHS01_')


@pytest.mark.parametrize('name', ['no_such_msgs/msg/Nothing', 'not a type', 'std_msgs/String'])
def test_unknown_type_is_a_typed_error(name):
    with pytest.raises(MsgDefError, match='no_such_msgs|not a message type'):
        message_definition(name)


def test_qos_roundtrip_through_channel_text():
    profiles = (LOCKSTEP, make_qos(durability=QosDurability.VOLATILE, depth=7))
    assert from_channel_text(to_channel_text(profiles)) == profiles
    first = yaml.safe_load(to_channel_text(profiles))[0]
    assert first['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert (first['durability'], first['depth']) == ('transient_local', 100)


def test_written_bag_reads_back_with_rosbags(tmp_path, sample):
    path = tmp_path / 'run'
    sample(path, 50)
    with Reader(path) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {
            '/auv0/odom': 50, '/auv0/control/error': 25}
        conn = next(c for c in reader.connections if c.topic == '/auv0/odom')
        assert (conn.msgtype, conn.digest) == (ODOM, HASH)
        assert conn.ext.offered_qos_profiles == [LOCKSTEP]
        got = [(t, TS.deserialize_cdr(raw, c.msgtype).pose.pose.position.x)
               for c, t, raw in reader.messages(connections=[conn])]
        assert got == [(k * DT, float(k)) for k in range(50)]
        assert (reader.message_count, reader.start_time) == (75, 0)


def test_written_bag_reads_back_with_mcap_and_its_crcs(tmp_path, sample, odom):
    path = tmp_path / 'run'
    sample(path, 40, flush_every=7)
    with open(path / 'run_0.mcap', 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 60
        assert summary.statistics.chunk_count == 40 // 7 + 1  # a chunk per flush, + at close
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            ODOM: 'ros2msg', ERR: 'ros2msg'}
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        odom_data = [m.data for _, ch, m in reader.iter_messages() if ch.topic == '/auv0/odom']
        assert odom_data == [odom(k) for k in range(40)]
        (meta,) = list(reader.iter_metadata())
        assert meta.name == 'rosbag2'
        inner = yaml.safe_load(meta.metadata['serialized_metadata'])
        assert inner['rosbag2_bagfile_information']['message_count'] == 60
    records = mcap_records(path / 'run_0.mcap')  # front to back, data-section CRC checked
    assert isinstance(records[-1], Footer)
    assert next(r for r in records if isinstance(r, DataEnd)).data_section_crc != 0


def test_metadata_yaml_has_every_key_and_matching_counts(tmp_path, sample):
    path = tmp_path / 'run'
    n = 30
    sample(path, n, custom_data={'mission': 'test'})
    info = metadata(path)
    assert set(info) == TOP_KEYS
    assert (info['version'], info['storage_identifier'], info['ros_distro']) == (
        9, 'mcap', 'jazzy')
    assert info['custom_data'] == {'mission': 'test'}
    assert info['relative_file_paths'] == ['run_0.mcap']
    assert info['message_count'] == n + n // 2 == sum(
        t['message_count'] for t in info['topics_with_message_count'])
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    assert info['duration']['nanoseconds'] == (n - 1) * DT  # the last odometry message
    for t in info['topics_with_message_count']:
        assert set(t['topic_metadata']) == {'name', 'type', 'serialization_format',
                                            'offered_qos_profiles', 'type_description_hash'}
        assert isinstance(t['topic_metadata']['offered_qos_profiles'], list)
    assert info['files'] == [{'path': 'run_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': 0},
                              'duration': {'nanoseconds': (n - 1) * DT},
                              'message_count': n + n // 2}]
    b = bag_info(path)
    assert dict(b.counts) == {'/auv0/odom': n, '/auv0/control/error': n // 2}
    assert (b.start_ns, b.end_ns, b.message_count) == (0, (n - 1) * DT, n + n // 2)


def test_metadata_written_at_open_and_refreshed_on_flush(tmp_path, sample):
    path = tmp_path / 'run'
    w = sample(path, 20, close=False)
    assert metadata(path)['message_count'] == 0  # written at open, before any flush
    w.flush()
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in metadata(path)['topics_with_message_count']}
    assert counts == {'/auv0/odom': 20, '/auv0/control/error': 10}
    w.close()


def test_existing_recording_is_kept_unless_overwrite(tmp_path, sample):
    path = tmp_path / 'run'
    sample(path, 5)
    with pytest.raises(BagExistsError, match='already holds a recording'):
        BagWriter(path)
    sample(path, 3, overwrite=True)
    assert bag_info(path).counts['/auv0/odom'] == 3


def test_a_topic_added_twice_is_refused(tmp_path):
    with BagWriter(tmp_path / 'b') as w:
        w.add_topic(TopicInfo('/a', ODOM))
        with pytest.raises(BagError, match='added twice'):
            w.add_topic(TopicInfo('/a', ODOM))


def test_type_hash_is_filled_from_the_typestore_when_not_given(tmp_path):
    with BagWriter(tmp_path / 'b') as w:
        w.add_topic(TopicInfo('/a', ODOM))
    assert bag_info(tmp_path / 'b').topic('/a').type_hash == TS.hash_rihs01(ODOM)


def test_read_messages_selects_topics_and_a_half_open_time_range(tmp_path, sample):
    path = tmp_path / 'run'
    sample(path, 50, flush_every=5, compression=Compression.LZ4)
    got = [(m.topic, m.type, m.log_time) for m in
           read_messages(path, topics=['/auv0/odom'], start_ns=10 * DT, end_ns=20 * DT)]
    assert got == [('/auv0/odom', ODOM, k * DT) for k in range(10, 20)]


@pytest.mark.parametrize('split, expected_files', [
    (Split(max_duration_ns=10 * DT), 5),   # 50 steps of DT: 10 per file
    (Split(max_size=20_000), None),         # about 20 kB each
])
def test_split_bag_lists_every_file_and_each_is_a_finished_mcap(tmp_path, sample, split,
                                                                  expected_files):
    path = tmp_path / 'split'
    w = sample(path, 50, flush_every=3, split=split, compression=Compression.NONE)
    info = metadata(path)
    names = info['relative_file_paths']
    assert names == [f'split_{i}.mcap' for i in range(len(names))] == [f['path'] for f in
                                                                       info['files']]
    assert len(names) == (expected_files or len(names)) and len(names) > 1
    total = 0
    for i, entry in enumerate(info['files']):
        with open(path / entry['path'], 'rb') as f:
            reader = make_reader(f, validate_crcs=True)
            times = [m.log_time for _, _, m in reader.iter_messages()]
        footer = mcap_records(path / entry['path'])[-1]
        assert isinstance(footer, Footer)
        assert entry['message_count'] == len(times)
        assert entry['starting_time']['nanoseconds_since_epoch'] == min(times)
        assert entry['duration']['nanoseconds'] == max(times) - min(times)
        if split.max_duration_ns:
            assert max(times) - min(times) < split.max_duration_ns
        elif i < len(names) - 1:  # full: the limit, then one message and the closing records
            assert split.max_size <= footer.summary_start < split.max_size + 4096
        total += len(times)
    assert total == w.message_count == 75
    with Reader(path) as reader:
        odom = [TS.deserialize_cdr(raw, c.msgtype).pose.pose.position.x
                for c, _, raw in reader.messages() if c.topic == '/auv0/odom']
    assert odom == [float(k) for k in range(50)]
    assert [m.log_time for m in read_messages(path, topics=['/auv0/odom'])] == [
        k * DT for k in range(50)]
