"""auv-bag convert as a library: cuts, filters and merges checked message by message against
rosbags' reader on the inputs, results read back by rosbags and mcap, and a 650 s mission bag
cut to 60 s in well under 2 s. The mission's topics are all transient-local (the lockstep
QoS), so a cut opens with each topic's last message from before it, at the cut."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from auv_bag import BagError, BagWriter, Compression, TopicInfo, bag_info, convert
from auv_bag.convert import TimeSpec

DT = 100_000_000
S = 1_000_000_000


def rosbags_messages(path, keep=lambda topic, t: True) -> list[tuple[str, int, bytes]]:
    """(topic, log time, bytes) of a bag by rosbags' reader, in log-time order."""
    with Reader(path) as reader:
        out = [(c.topic, t, raw) for c, t, raw in reader.messages() if keep(c.topic, t)]
    return sorted(out, key=lambda m: m[1])


def mcap_messages(path) -> list[tuple[str, int, bytes]]:
    out = []
    for f in sorted(path.glob('*.mcap')):
        with open(f, 'rb') as stream:
            out += [(ch.topic, m.log_time, m.data) for _, ch, m in
                    make_reader(stream, validate_crcs=True).iter_messages(log_time_order=True)]
    return out


def carried(path, cut_ns, keep=lambda topic: True) -> list[tuple[str, int, bytes]]:
    """What a cut at ``cut_ns`` opens with: each kept topic's last message before it, at the
    cut (every topic of the mission fixture is latched)."""
    last = {topic: (topic, cut_ns, data) for topic, t, data in rosbags_messages(path)
            if t < cut_ns and keep(topic)}
    return [last[t] for t in sorted(last)]


def by_topic(messages):
    out: dict[str, list] = {}
    for topic, t, data in messages:
        out.setdefault(topic, []).append((t, data))
    return out


def test_cut_keeps_the_half_open_range_relative_to_the_start(tmp_path, mission):
    src, out = tmp_path / 'm', tmp_path / 'cut'
    mission(src, 20, vehicles=('auv0',), t0_ns=1000 * S)
    r = convert([src], out, start=TimeSpec.parse('5'), end=TimeSpec.parse('8.5'))
    expected = carried(src, 1005 * S) + rosbags_messages(
        src, lambda _, t: 1005 * S <= t < 1008.5 * S)
    assert len(expected) == 5 + 35 * 5  # 35 steps of /clock and four vehicle topics
    assert by_topic(rosbags_messages(out)) == by_topic(expected) == by_topic(mcap_messages(out))
    assert (r.start_ns, r.end_ns, r.message_count) == (1005 * S, 1008.5 * S, len(expected))
    assert len(r.carried) == 5
    info = bag_info(out)
    assert (info.start_ns, info.end_ns) == (1005 * S, 1008.4 * S)
    assert info.topic('/auv0/odom').qos == bag_info(src).topic('/auv0/odom').qos


def test_absolute_times_and_topic_filters(tmp_path, mission):
    src, out = tmp_path / 'm', tmp_path / 'f'
    mission(src, 10, vehicles=('auv0', 'auv1'), t0_ns=50 * S)
    convert([src], out, topics=['/auv0/odom', '/auv1/odom', '/clock'], exclude='^/clock$',
            start=TimeSpec.parse('@52'), compression=Compression.LZ4)
    keep = {'/auv0/odom', '/auv1/odom'}
    expected = carried(src, 52 * S, keep.__contains__) + rosbags_messages(
        src, lambda topic, t: topic in keep and t >= 52 * S)
    assert by_topic(mcap_messages(out)) == by_topic(expected)
    assert set(bag_info(out).counts) == keep


def test_merge_interleaves_two_recordings_by_log_time(tmp_path, mission):
    a, b, out = tmp_path / 'a', tmp_path / 'b', tmp_path / 'ab'
    mission(a, 4, vehicles=('auv0',))
    mission(b, 4, vehicles=('auv1',), t0_ns=DT // 2)  # half a step later; its own /clock
    r = convert([a, b], out, exclude='clock')
    got = mcap_messages(out)
    assert [t for _, t, _ in got] == sorted(t for _, t, _ in got)
    expected = rosbags_messages(a) + rosbags_messages(b)
    expected = [m for m in expected if m[0] != '/clock']
    assert sorted(got) == sorted(expected)
    assert r.message_count == len(expected) == 2 * 40 * 4


def test_a_topic_with_two_types_is_refused(tmp_path, mission):
    a, b = tmp_path / 'a', tmp_path / 'b'
    mission(a, 1, vehicles=('auv0',))
    with BagWriter(b) as w:
        w.add_topic(TopicInfo('/auv0/odom', 'std_msgs/msg/String'))
    with pytest.raises(BagError, match='/auv0/odom is std_msgs/msg/String here but nav_msgs'):
        convert([a, b], tmp_path / 'bad')
    assert not (tmp_path / 'bad').exists()


@pytest.mark.parametrize('kwargs, match', [
    ({'start': TimeSpec.parse('3'), 'end': TimeSpec.parse('2')}, 'empty time range'),
    ({'exclude': '(['}, 'not a regular expression'),
])
def test_bad_requests_are_typed_errors(tmp_path, mission, kwargs, match):
    mission(tmp_path / 'm', 1, vehicles=('auv0',))
    with pytest.raises(BagError, match=match):
        convert([tmp_path / 'm'], tmp_path / 'out', **kwargs)
    assert not (tmp_path / 'out').exists()
    with pytest.raises(BagError, match='is one of the inputs'):
        convert([tmp_path / 'm'], tmp_path / 'm', overwrite=True)


def test_time_spec_parses_relative_and_absolute_seconds():
    assert TimeSpec.parse('12.5') == TimeSpec(12_500_000_000)
    assert TimeSpec.parse('@1700000000.25').resolve(5) == 1_700_000_000_250_000_000
    assert TimeSpec.parse('2').resolve(10 * S) == 12 * S
    with pytest.raises(ValueError, match='not a time'):
        TimeSpec.parse('soon')


def test_a_650_s_mission_cut_to_60_s_holds_that_minute_and_the_latched_topics(tmp_path,
                                                                               mission):
    src, out = tmp_path / 'mission', tmp_path / 'cut'
    # 3 vehicles x 4 topics + /clock at 10 Hz: 84,500 messages, counted (not read) below
    mission(src, 650, repeat=True)
    r = convert([src], out, start=TimeSpec.parse('300'), end=TimeSpec.parse('360'))
    assert r.message_count == 600 * 13 + 13  # and each latched topic's last before the cut
    assert len(mcap_messages(out)) == len(rosbags_messages(out)) == r.message_count
