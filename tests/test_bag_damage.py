"""Bad bags through every bag tool: a truncated file, a corrupted chunk, a broken or missing
metadata.yaml, a folder that is not a bag, a path that does not exist. Each tool (``auv-bag
info`` and ``convert``, ``auv-replay``, ``auv-plot``) answers with exit status 2 and one line
naming the file and the problem (no traceback) and writes nothing, and ``auv-bag recover``
saves what is sound and says how much; a closed stdout pipe ends ``auv-bag info`` quietly.

The first damage of each tool (and the damaged chunk of ``auv-replay``, which it meets while
playing) runs the real console script as a process; the others run the same entry point in
this process, as the console script runs it (``entrypoints.run_here``)."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from auv_bag import BagError, BagWriter, Compression, TopicInfo
from auv_viz import plot

BIN = Path(sys.executable).parent
N, CHUNK = 60, 10  # messages, and messages per chunk
TS = get_typestore(Stores.ROS2_JAZZY)


def write_bag(path: Path) -> Path:
    """N std_msgs/UInt32 messages (data = k) in chunks of CHUNK, uncompressed."""
    with BagWriter(path, compression=Compression.NONE) as w:
        ch = w.add_topic(TopicInfo('/n', 'std_msgs/msg/UInt32'))
        for k in range(N):
            w.write(ch, 10**9 + k * 10**7, b'\x00\x01\x00\x00' + k.to_bytes(4, 'little'))
            if k % CHUNK == CHUNK - 1:
                w.flush()
    return path / f'{path.name}_0.mcap'


def write_odom_bag(path: Path, compression: Compression = Compression.ZSTD, *, n: int = N,
                   chunk: int = CHUNK, step_m: float = 1.0) -> Path:
    """``n`` /auv0/odom messages (x = k ``step_m`` m, stamps 0.1 s apart) in chunks of
    ``chunk``: a recording auv-plot draws (paths and yaw). Returns its MCAP file."""
    T = TS.types
    zero3 = T['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    with BagWriter(path, compression=compression) as w:
        ch = w.add_topic(TopicInfo('/auv0/odom', 'nav_msgs/msg/Odometry'))
        for k in range(n):
            t = 10**9 + k * 10**8
            msg = T['nav_msgs/msg/Odometry'](
                header=T['std_msgs/msg/Header'](
                    stamp=T['builtin_interfaces/msg/Time'](sec=t // 10**9, nanosec=t % 10**9),
                    frame_id='map_ned'),
                child_frame_id='auv0/base_link_frd',
                pose=T['geometry_msgs/msg/PoseWithCovariance'](
                    pose=T['geometry_msgs/msg/Pose'](
                        position=T['geometry_msgs/msg/Point'](x=step_m * k, y=0.0, z=1.0),
                        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0,
                                                                      w=1.0)),
                    covariance=np.zeros(36)),
                twist=T['geometry_msgs/msg/TwistWithCovariance'](
                    twist=T['geometry_msgs/msg/Twist'](linear=zero3, angular=zero3),
                    covariance=np.zeros(36)))
            w.write(ch, t, bytes(TS.serialize_cdr(msg, 'nav_msgs/msg/Odometry')))
            if k % chunk == chunk - 1:
                w.flush()
    return path / f'{path.name}_0.mcap'


def damage(kind: str, path: Path) -> tuple[Path, str]:
    """A bag damaged as ``kind``; returns the file the tools must name, and a problem word."""
    if kind == 'absent':
        return path, 'no such bag'
    if kind == 'not-a-bag':
        path.mkdir()
        (path / 'notes.txt').write_text('no bag here')
        return path, 'not a rosbag2 bag'
    mcap = write_bag(path)
    data = bytearray(mcap.read_bytes())
    if kind == 'truncated':
        mcap.write_bytes(bytes(data[:len(data) * 6 // 10]))
        return mcap, 'cut short'
    if kind == 'chunk':
        at = data.find((3 * CHUNK + 5).to_bytes(4, 'little'), 200)  # a message of chunk 4
        data[at] ^= 0xFF
        mcap.write_bytes(bytes(data))
        return mcap, 'checksum'
    meta = path / 'metadata.yaml'
    if kind == 'metadata-broken':
        meta.write_text('rosbag2_bagfile_information: {version: 9, files: [')
        return meta, 'not rosbag2 metadata'
    meta.unlink()
    return meta, 'missing'


KINDS = ['truncated', 'chunk', 'metadata-broken', 'metadata-missing', 'not-a-bag', 'absent']
TOOLS = {  # tool -> its argv on a bag, writing (if it writes) to out
    'info': lambda bag, out: ['auv-bag', 'info', bag],
    'convert': lambda bag, out: ['auv-bag', 'convert', bag, '-o', out],
    'replay': lambda bag, out: ['auv-replay', bag, '--rate', '100', '--delay', '0'],
    'plot': lambda bag, out: ['auv-plot', bag, '--out', out],
}


def run(*argv) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / argv[0]), *map(str, argv[1:])], capture_output=True,
                          text=True, timeout=60)


@pytest.fixture
def tool_run(monkeypatch, capfd):
    """``tool_run(real, *argv)``: ``argv`` as a process (``real``) or in this process as its
    console script runs it; its exit status, stdout and stderr."""
    from entrypoints import run_here

    def call(real: bool, *argv):
        if real:
            return run(*argv)
        return run_here(argv[0], [str(a) for a in argv[1:]], monkeypatch=monkeypatch,
                        capfd=capfd)
    return call


@pytest.mark.parametrize('tool', list(TOOLS))
@pytest.mark.parametrize('kind', KINDS)
def test_a_bad_bag_gets_exit_2_and_one_line_naming_the_file(tmp_path, tool_run, kind, tool):
    bag = tmp_path / 'bag'
    where, problem = damage(kind, bag)
    argv = TOOLS[tool](bag, tmp_path / 'out')
    # auv-replay finds a damaged chunk while it plays, its nodes up: rcl's logging state is
    # per process, so that case is a process of its own (the others it meets reading the
    # bag's summary, before ROS starts)
    cp = tool_run(kind == KINDS[0] or (tool == 'replay' and kind == 'chunk'), *argv)
    # auv-replay says what it starts to replay (an INFO log line) before it meets the damage
    lines = [line for line in (cp.stdout + cp.stderr).strip().splitlines()
             if not (tool == 'replay' and line.startswith('[INFO]') and 'replaying' in line)]
    prog = argv[0]
    assert (cp.returncode, len(lines)) == (2, 1), cp.stdout + cp.stderr
    assert lines[0].startswith(f'{prog}: {where}: ')
    assert problem in lines[0].lower()
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('kind, kept', [
    ('truncated', None),  # the chunks before the cut: a multiple of CHUNK
    ('chunk', N - CHUNK),
    ('metadata-broken', N),
    ('metadata-missing', N),
])
def test_recover_saves_what_is_sound_and_says_how_much(tmp_path, tool_run, kind, kept):
    bag = tmp_path / 'bag'
    mcap, _ = damage(kind, bag)
    size = mcap.stat().st_size if mcap.exists() else 0
    real = kind == 'truncated'
    cp = tool_run(real, 'auv-bag', 'recover', bag)
    assert cp.returncode == 0, cp.stderr
    with Reader(bag) as reader:
        values = [int.from_bytes(raw[4:], 'little') for _, _, raw in reader.messages()]
    if kind == 'chunk':
        assert values == [*range(3 * CHUNK), *range(4 * CHUNK, N)]
    else:
        assert values == list(range(len(values))) and len(values) % CHUNK == 0
    assert len(values) == (kept or len(values)) > 0
    (line,) = cp.stdout.strip().splitlines()
    if kind.startswith('metadata'):
        assert line == f'{bag}: nothing to recover ({N} messages in 1 file); metadata.yaml rebuilt'
    else:
        assert line.startswith(f'{bag}: recovered: kept {len(values)} messages, dropped ')
        dropped = int(line.split('dropped ')[1].split()[0])
        assert 0 < dropped < size
    assert tool_run(real, 'auv-bag', 'info', bag).returncode == 0


@pytest.mark.parametrize('target', ['not-a-bag', 'missing'])
def test_recover_refuses_what_is_not_a_bag(tmp_path, tool_run, target):
    bag = tmp_path / 'bag'
    if target == 'not-a-bag':
        damage('not-a-bag', bag)
    cp = tool_run(target == 'not-a-bag', 'auv-bag', 'recover', bag)
    (line,) = cp.stderr.strip().splitlines()
    assert cp.returncode == 2 and line.startswith(f'auv-bag: {bag}: ')


def test_info_into_a_closed_pipe_ends_quietly(tmp_path):
    bag = tmp_path / 'bag'
    write_bag(bag)
    proc = subprocess.Popen([str(BIN / 'auv-bag'), 'info', str(bag)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the first write (``| head -c 0``)
    assert proc.wait(60) == 0
    assert proc.stderr.read() == b''


@pytest.mark.parametrize('compression', [Compression.ZSTD, Compression.NONE])
def test_plot_reads_a_flipped_bit_anywhere_as_sound_or_as_a_bag_error(tmp_path, compression):
    """A recording auv-plot draws, with one bit flipped at a random place (40 places): the
    series load, or a BagError names the file and the damage; nothing else escapes (rosbags'
    ReaderError on a chunk CRC used to end auv-plot in a traceback)."""
    bag = tmp_path / 'bag'
    mcap = write_odom_bag(bag, compression)
    data = mcap.read_bytes()
    rng = random.Random(11)
    refused = 0
    for _ in range(40):
        flipped = bytearray(data)
        flipped[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        mcap.write_bytes(bytes(flipped))
        try:
            series = plot.load_series(bag)
        except BagError as exc:
            refused += 1
            assert exc.where.startswith(str(bag)) and '\n' not in exc.problem
        else:
            assert set(series.vehicles) <= {'auv0'}
    # a flip in a chunk fails its CRC or its decompression; one in the summary, the indexes or
    # a schema's text may go unnoticed (zstd chunks are small: more of the file is those)
    assert 5 < refused < 40
