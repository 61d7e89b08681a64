"""Recovery and damage without ROS: a cut recording recovers to its flushed prefix, a damaged
chunk costs only that chunk, a sound bag is left as it is, and no damage anywhere in a file
makes the reader or recovery raise anything but a BagError."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
from collections import Counter

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader

from auv_bag import BagError, BagWriter, Compression, TopicInfo, bag_info, read_messages, recover

DT = 100_000_000


def mcap_topics(path) -> dict[str, int]:
    """Messages per topic by mcap's stream reader (every CRC checked; a Footer at the end), and
    the same count from each file's summary (indexed readers use it)."""
    counts: Counter[str] = Counter()
    for f in sorted(path.glob('*.mcap')):
        with open(f, 'rb') as stream:
            records = list(StreamReader(stream, validate_crcs=True).records)
        assert isinstance(records[-1], Footer)
        topics = {r.id: r.topic for r in records if isinstance(r, Channel)}
        counts.update(topics[r.channel_id] for r in records if isinstance(r, Message))
        with open(f, 'rb') as stream:
            summary = make_reader(stream).get_summary()
        assert summary.statistics.message_count == sum(isinstance(r, Message) for r in records)
    return dict(counts)


def rosbags_odom(path) -> list[bytes]:
    with Reader(path) as reader:
        return [raw for c, _, raw in reader.messages() if c.topic == '/auv0/odom']


@pytest.mark.parametrize('compression', list(Compression))
def test_cut_recording_recovers_its_flushed_chunks(tmp_path, sample, odom, compression):
    path = tmp_path / 'cut'
    mcap = path / 'cut_0.mcap'
    w = sample(path, 40, flush_every=10, close=False, compression=compression)
    size40 = mcap.stat().st_size
    for k in range(40, 50):
        w.write(w.channel('/auv0/odom'), k * DT, odom(k))
    w.flush()
    size50 = mcap.stat().st_size
    w.write(w.channel('/auv0/odom'), 10**10, odom(999))  # in memory only, never flushed
    w.abort()
    with pytest.raises(BagError, match='cut short'):
        bag_info(path)
    cut_at = (size40 + size50) // 2  # in the middle of the last chunk, as a kill during its write
    mcap.write_bytes(mcap.read_bytes()[:cut_at])
    result = recover(path)
    assert not result.sound
    assert result.counts == {'/auv0/odom': 40, '/auv0/control/error': 20}
    assert result.dropped_bytes == cut_at - size40
    assert rosbags_odom(path) == [odom(k) for k in range(40)]
    assert mcap_topics(path) == result.counts
    assert dict(bag_info(path).counts) == result.counts
    assert not list(path.glob('*.cut')) and not list(path.glob('.recover-*'))


def test_a_chunk_whose_indexes_were_cut_is_kept(tmp_path, sample):
    path = tmp_path / 'cut'
    w = sample(path, 30, flush_every=10, close=False)
    w.abort()
    mcap = path / 'cut_0.mcap'
    mcap.write_bytes(mcap.read_bytes()[:-7])  # into the last chunk's message index records
    result = recover(path, keep_original=True)
    assert result.counts == mcap_topics(path) == {'/auv0/odom': 30, '/auv0/control/error': 15}
    assert (path / 'cut_0.mcap.cut').exists()


def test_a_damaged_chunk_costs_that_chunk_only(tmp_path, sample, odom):
    path = tmp_path / 'flipped'
    sample(path, 30, flush_every=10, compression=Compression.NONE)  # 3 chunks of 10 odometry
    mcap = path / 'flipped_0.mcap'
    data = bytearray(mcap.read_bytes())
    at = data.find(odom(15))  # inside the second chunk
    data[at + 100] ^= 0xFF
    mcap.write_bytes(bytes(data))
    with pytest.raises(BagError, match='flipped_0.mcap: .*[Cc]hecksum'):
        list(read_messages(path))
    result = recover(path)
    assert result.counts == {'/auv0/odom': 20, '/auv0/control/error': 10}
    assert [f.dropped_chunks for f in result.files] == [1]
    assert rosbags_odom(path) == [odom(k) for k in [*range(10), *range(20, 30)]]


def test_a_sound_bag_is_left_alone_and_its_metadata_rebuilt(tmp_path, sample):
    path = tmp_path / 'ok'
    sample(path, 12, custom_data={'mission': 'm'})
    before = (path / 'ok_0.mcap').read_bytes()
    (path / 'metadata.yaml').write_text('rosbag2_bagfile_information: [broken')
    with pytest.raises(BagError, match='metadata.yaml'):
        bag_info(path)
    result = recover(path)
    assert result.sound and result.counts['/auv0/odom'] == 12
    assert (path / 'ok_0.mcap').read_bytes() == before
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == 18
    with Reader(path) as reader:
        assert reader.message_count == 18


def test_a_folder_without_mcap_files_is_refused(tmp_path):
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='no .mcap file'):
        recover(tmp_path / 'empty')


def flipped_copies(tmp_path, sample, count: int):
    """A sound bag, then ``count`` copies with one byte flipped at random places."""
    src = tmp_path / 'src'
    sample(src, 40, flush_every=8)
    data = (src / 'src_0.mcap').read_bytes()
    rng = random.Random(7)
    for i in range(count):
        dst = tmp_path / f'bad{i}'
        dst.mkdir()
        bad = bytearray(data)
        bad[rng.randrange(len(bad))] ^= 1 << rng.randrange(8)
        (dst / 'src_0.mcap').write_bytes(bytes(bad))
        (dst / 'metadata.yaml').write_text((src / 'metadata.yaml').read_text())
        yield dst


def test_a_flipped_byte_anywhere_gives_a_bag_error_or_sound_data(tmp_path, sample):
    outcomes = set()
    for bag in flipped_copies(tmp_path, sample, 60):
        try:
            outcomes.add(sum(1 for _ in read_messages(bag)))
        except BagError as exc:
            assert '\n' not in str(exc)
            outcomes.add('error')
        result = recover(bag)  # whatever the damage, recovery leaves a readable bag
        assert bag_info(bag).message_count == result.message_count == sum(
            mcap_topics(bag).values())
    assert 'error' in outcomes


def test_kill9_of_a_writing_process_loses_at_most_the_unflushed_tail(tmp_path):
    """A real process writing and flushing every 20 messages, killed with SIGKILL."""
    path = tmp_path / 'killed'
    script = textwrap.dedent(f'''
        import sys
        from auv_bag import BagWriter, TopicInfo
        w = BagWriter({str(path)!r})
        ch = w.add_topic(TopicInfo('/n', 'std_msgs/msg/UInt32'))
        for k in range(10**9):
            w.write(ch, k, (k).to_bytes(4, 'little'))
            if k % 20 == 19:
                w.flush(metadata=False)
                print(k, flush=True)
    ''')
    proc = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE, text=True)
    for line in proc.stdout:
        last = int(line)
        if last >= 2000:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    result = recover(path)
    n = result.counts['/n']
    assert n >= last + 1 and n % 20 == 0  # everything flushed before the last report survives
    values = [int.from_bytes(m.data, 'little') for m in read_messages(path)]
    assert values == list(range(n))
    assert BagWriter and TopicInfo  # the script's imports, checked importable here too
