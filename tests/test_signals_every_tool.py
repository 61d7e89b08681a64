"""Every long-running tool ends on a signal with the shell's status: 130 for SIGINT, 143 for
SIGTERM, no traceback (README "Exit codes").

Each tool is started as a user would, waited for until it says it is at work (its first line
on stderr, or a named marker), then sent one of the two signals; the two alternate down the
table, and test_exit_codes sends both to the launcher and to the node runner every node goes
through. """

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from rostools import start_until, stop_by_signal

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / 'ros2_ws' / 'src' / 'auv_bringup' / 'config' / 'example-params.yaml'


def until_line(argv: list[str], marker: str = '', timeout: float = 90.0, **kw):
    """Start ``argv`` (stdout discarded) and return it once stderr says ``marker``."""
    return start_until(argv, marker, timeout, stdout=subprocess.DEVNULL, **kw)


NODES = [
    ('auv-sim', ['--ros-args', '-r', '__ns:=/auv0'], signal.SIGINT),
    ('auv-controller', ['--ros-args', '-r', '__ns:=/auv0'], signal.SIGTERM),
    ('auv-formation', ['--ros-args', '-r', '__ns:=/auv0'], signal.SIGINT),
    ('auv-comms', ['--ros-args', '-p', 'vehicles:=[auv0,auv1]'], signal.SIGTERM),
    ('auv-scene', ['--ros-args', '-p', 'vehicles:=[auv0]'], signal.SIGINT),
    ('auv-planner', ['--ros-args', '-p', 'mission:=paper-moderate-same-source'],
     signal.SIGTERM),
    ('auv-vehicle', ['--vehicles', 'auv1', '--ros-args', '--params-file', str(PARAMS)],
     signal.SIGINT),
    ('auv-foxglove', ['--ros-args', '-p', 'port:=0'], signal.SIGTERM),
]


@pytest.mark.parametrize(('tool', 'args', 'sig'), NODES, ids=[t for t, _, _ in NODES])
def test_a_node_tool_ends_on_a_signal_with_its_status(tool, args, sig):
    proc, seen = until_line([str(BIN / tool), *args])
    stop_by_signal(proc, sig, seen)


def test_the_recorder_ends_on_sigterm_with_a_finalised_bag(tmp_path):
    from auv_bag import bag_info

    bag = tmp_path / 'bag'
    proc, seen = until_line([str(BIN / 'auv-record'), '-o', str(bag)], 'recording to')
    stop_by_signal(proc, signal.SIGTERM, seen)
    assert (bag / 'metadata.yaml').is_file() and bag_info(bag).files


def test_the_replay_ends_on_sigint(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from auv_bag import BagWriter, TopicInfo, make_qos

    bag = tmp_path / 'bag'
    with BagWriter(bag) as w:
        ch = w.add_topic(TopicInfo('/chatter', 'std_msgs/msg/String', (make_qos(),)))
        for k in range(20):
            w.write(ch, k * 100_000_000, serialize_message(String(data=f'm{k}')))
    proc, seen = until_line([str(BIN / 'auv-replay'), str(bag), '--loop'], 'replaying')
    stop_by_signal(proc, signal.SIGINT, seen)


def test_a_campaign_ends_on_sigterm(tmp_path):
    # the stand-in through an executable wrapper: git keeps the script itself without the bit
    script = ROOT / 'ros2_ws' / 'src' / 'auv_campaign' / 'test' / 'stand_in_mission.py'
    stand_in = tmp_path / 'stand-in-auv-mission'
    stand_in.write_text(f'#!/bin/sh\nexec {sys.executable} {script} "$@"\n')
    stand_in.chmod(0o755)
    spec = tmp_path / 'c.yaml'
    spec.write_text('name: signals\nmissions: [paper-moderate-same-source]\n'
                    f'seeds: {list(range(1, 41))}\nuntil: 60\n')
    env = {**os.environ, 'AUV_CAMPAIGN_MISSION': str(stand_in),
           'AUV_STAND_IN_SECONDS': '30'}
    proc, seen = until_line([str(BIN / 'auv-campaign'), str(spec), '--out', str(tmp_path / 'o'),
                             '--workers', '1'], 'run', env=env)
    err = stop_by_signal(proc, signal.SIGTERM, seen)
    assert err.count('\n') < 40
    assert 'FAILED' not in err and '0 of 40 runs finished' in err   # stopped in its first run
