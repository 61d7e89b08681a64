"""The bag tools' exit convention: 0 done, 1 failed, 2 bad input (one line naming the option and
its value, no traceback), 130 SIGINT, 143 SIGTERM; and a cut that keeps the latched topics.

A refusal's first case runs the real console script as a process; its other cases run the
same entry point in this process, as the console script runs it (``entrypoints.run_here``).
The ``auv-replay`` and ``auv-record`` refusals come before ROS starts."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from auv_bag import BagWriter, QosDurability, TopicInfo, bag_info, make_qos
from auv_bag.convert import TimeSpec, convert
from auv_bag.errors import UsageError
from auv_common.stop import signal_status

BIN = Path(sys.executable).parent
S = 1_000_000_000
LATCHED = make_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=1)
VOLATILE = make_qos(depth=10)
ENV = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def tool(name: str, *args, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / name), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=ENV)


@pytest.fixture
def refusing(monkeypatch, capfd):
    """``refusing(real, name, *args)``: ``name args`` as a process (``real``) or in this
    process as its console script runs it; its exit status, stdout and stderr."""
    from entrypoints import run_here

    def call(real: bool, name: str, *args):
        if real:
            return tool(name, *args)
        return run_here(name, [str(a) for a in args], monkeypatch=monkeypatch, capfd=capfd,
                        env={'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    return call


def one_line(cp) -> str:
    """The one stderr line of a refused command (nothing on stdout, no traceback)."""
    lines = cp.stderr.strip().splitlines()
    assert len(lines) == 1, cp.stderr
    assert 'Traceback' not in cp.stderr and cp.stdout == ''
    return lines[0]


def scene_bag(path, t0_ns: int = 100 * S) -> None:
    """10 s of a mission as the 3D panel needs it: /tf_static, /obstacles and a path latched at
    the start, the path replanned at 2 s and 7 s, odometry (volatile) at 10 Hz; raw bytes that
    say what they are (the copy is byte for byte, nothing is deserialised)."""
    with BagWriter(path) as w:
        ch = {name: w.add_topic(TopicInfo(name, typ, (q,))) for name, typ, q in (
            ('/tf_static', 'tf2_msgs/msg/TFMessage', LATCHED),
            ('/obstacles', 'visualization_msgs/msg/MarkerArray', LATCHED),
            ('/auv0/path', 'nav_msgs/msg/Path', LATCHED),
            ('/auv0/odom', 'nav_msgs/msg/Odometry', VOLATILE))}
        w.write(ch['/tf_static'], t0_ns, b'tf@0')
        w.write(ch['/obstacles'], t0_ns, b'obstacles@0')
        w.write(ch['/auv0/path'], t0_ns, b'path@0')
        for k in range(100):
            t = t0_ns + k * S // 10
            if k in (20, 70):
                w.write(ch['/auv0/path'], t, f'path@{k // 10}'.encode())
            w.write(ch['/auv0/odom'], t, f'odom@{k}'.encode())


def read_back(path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, bytes) by mcap's reader (CRCs on), checked equal to rosbags' view."""
    out = []
    for f in sorted(Path(path).glob('*.mcap')):
        with open(f, 'rb') as stream:
            out += [(ch.topic, m.log_time, m.data) for _, ch, m in
                    make_reader(stream, validate_crcs=True).iter_messages(log_time_order=True)]
    with Reader(path) as reader:
        assert sorted(out) == sorted((c.topic, t, bytes(d)) for c, t, d in reader.messages())
    return out


def test_a_cut_keeps_each_latched_topic_stamped_at_the_cut(tmp_path):
    src, out = tmp_path / 'scene', tmp_path / 'cut'
    scene_bag(src)
    cp = tool('auv-bag', 'convert', src, '-o', out, '--start', '5')
    assert cp.returncode == 0, cp.stderr
    assert '3 latched from before the start' in cp.stdout
    got = read_back(out)
    cut = 105 * S
    head = got[:3]
    assert sorted(head) == [('/auv0/path', cut, b'path@2'), ('/obstacles', cut, b'obstacles@0'),
                            ('/tf_static', cut, b'tf@0')]  # the last before the cut, at the cut
    rest = got[3:]
    assert [m for m in rest if m[0] != '/auv0/odom'] == [('/auv0/path', 107 * S, b'path@7')]
    odom = [m for m in rest if m[0] == '/auv0/odom']
    assert odom[0] == ('/auv0/odom', cut, b'odom@50') and len(odom) == 50  # volatile: as cut
    info = bag_info(out)
    assert info.start_ns == cut
    assert info.topic('/tf_static').qos == (LATCHED,)


def test_a_cut_at_the_start_or_without_latched_topics_adds_nothing(tmp_path):
    src = tmp_path / 'scene'
    scene_bag(src)
    r = convert([src], tmp_path / 'all')
    assert r.carried == () and r.message_count == 3 + 2 + 100
    r = convert([src], tmp_path / 'odom', topics=['/auv0/odom'], start=TimeSpec.parse('5'))
    assert r.carried == () and r.counts == {'/auv0/odom': 50}
    r = convert([src], tmp_path / 'late', start=TimeSpec.parse('@108'))  # found far back too
    assert r.carried == ('/auv0/path', '/obstacles', '/tf_static')
    assert read_back(tmp_path / 'late')[0][1] == 108 * S


@pytest.mark.parametrize('real, args, option, holds', [
    (True, ['--topics', '/nope'], '--topics /nope',
     '/auv0/odom, /auv0/path, /obstacles, /tf_static'),
    (False, ['--topics', '/nope', '/nada'], '--topics /nope /nada', '/tf_static'),
    (False, ['--exclude', '.'], '--exclude .', '/tf_static'),
    (False, ['--start', '9999'], '--start 9999', 'span 9.900 s'),
    (False, ['--start', '@500.5'], '--start @500.5', 'span 9.900 s'),
    (False, ['--end', '@50'], '--end @50', 'span 9.900 s'),
])
def test_convert_that_would_keep_nothing_is_bad_input(tmp_path, refusing, real, args, option,
                                                      holds):
    src, out = tmp_path / 'scene', tmp_path / 'out'
    scene_bag(src)
    cp = refusing(real, 'auv-bag', 'convert', src, '-o', out, *args)
    line = one_line(cp)
    assert cp.returncode == 2
    assert line.startswith(f'auv-bag: {option}: ') and holds in line, line
    assert not out.exists()


def test_convert_library_raises_usage_errors(tmp_path):
    src = tmp_path / 'scene'
    scene_bag(src)
    with pytest.raises(UsageError, match='--topics /x: matches no topic'):
        convert([src], tmp_path / 'o', topics=['/x'])


@pytest.mark.parametrize('real, name, args', [
    (True, 'auv-bag', ['convert', '{src}', '-o', '{dst}']),
    (False, 'auv-record', ['-o', '{dst}']),
])
def test_an_output_in_use_is_bad_input_naming_overwrite(tmp_path, refusing, real, name, args):
    src, dst = tmp_path / 'scene', tmp_path / 'used'
    scene_bag(src)
    scene_bag(dst)
    cp = refusing(real, name, *[a.format(src=src, dst=dst) for a in args])
    assert cp.returncode == 2, cp.stderr
    assert one_line(cp) == (f'{name}: {dst}: already holds a recording '
                            '(pass --overwrite to replace it)')
    assert bag_info(dst).message_count == 105  # untouched
    if name == 'auv-record':
        assert '--overwrite' in refusing(False, name, '--help').stdout


@pytest.mark.parametrize('real, args, option, holds', [
    (True, ['--start-offset', '9999'], '--start-offset 9999', 'it lasts 9.900 s'),
    (False, ['--start-offset', '9.95'], '--start-offset 9.95', 'it lasts 9.900 s'),
    (False, ['--topics', '/nope'], '--topics /nope',
     '/auv0/odom, /auv0/path, /obstacles, /tf_static'),
])
def test_replay_of_nothing_is_bad_input(tmp_path, refusing, real, args, option, holds):
    src = tmp_path / 'scene'
    scene_bag(src)
    cp = refusing(real, 'auv-replay', src, *args)
    line = one_line(cp)
    assert cp.returncode == 2
    assert line.startswith(f'auv-replay: {option}: ') and holds in line, line


def test_replay_plays_the_last_log_time_and_the_topics_it_has(tmp_path):
    """--start-offset equal to the duration, --topics naming one topic the bag has and one it
    lacks: played, exit 0."""
    src = tmp_path / 'scene'
    scene_bag(src)
    cp = tool('auv-replay', src, '--start-offset', '9.9', '--topics', '/auv0/odom', '/nope',
              '--delay', '0', '--no-clock')
    assert cp.returncode == 0, cp.stderr
    assert 'auv-replay: 1 messages on 1 topics' in cp.stderr


def test_a_signal_status_is_128_plus_the_signal():
    assert (signal_status(signal.SIGINT), signal_status(signal.SIGTERM)) == (130, 143)


def big_bag(path) -> None:
    with BagWriter(path) as w:
        ch = w.add_topic(TopicInfo('/big', 'std_msgs/msg/String', (VOLATILE,)))
        for k in range(400_000):
            w.write(ch, k * 1000, b'x' * 64)


@pytest.fixture(scope='module')
def big_recording(tmp_path_factory) -> Path:
    """A recording that takes convert a while to copy, written once (convert only reads it)."""
    src = tmp_path_factory.mktemp('big') / 'big'
    big_bag(src)
    return src


@pytest.mark.parametrize('sig, code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_convert_exits_128_plus_the_signal_and_leaves_no_output(
        tmp_path, big_recording, sig, code):
    src, out = big_recording, tmp_path / 'out'
    proc = subprocess.Popen([str(BIN / 'auv-bag'), 'convert', str(src), '-o', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert proc.poll() is None, 'convert ended before the signal'
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code, err
    assert err.strip() == (f'auv-bag convert: interrupted ({signal.Signals(sig).name}); '
                           f'{out} not written')
    assert not out.exists()


def test_an_interrupted_convert_over_a_recording_leaves_the_folder_without_one(tmp_path,
                                                                                monkeypatch):
    conv = sys.modules['auv_bag.convert']  # the package's `convert` is the function

    src, out = tmp_path / 'scene', tmp_path / 'old'
    scene_bag(src)
    scene_bag(out)
    (out / 'notes.txt').write_text('kept')

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(conv, 'read_messages', interrupted)
    with pytest.raises(KeyboardInterrupt):
        convert([src], out, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ['notes.txt']
