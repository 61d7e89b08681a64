"""A signal ends a tool with the shell's status for it: 130 for SIGINT, 143 for SIGTERM.

``auv-mission`` (the launcher: it stops its graph, prints the summary naming the signal) and a
node entry point (``auv-clock``, through :func:`auv_common.node.run`). Degraded (3) and the
other outcomes are covered by test_mission_e2e.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import pytest
from rostools import start_until

BIN = Path(sys.executable).parent
TINY = Path(__file__).parent / 'data' / 'tiny-mission.yaml'
SIGNALS = pytest.mark.parametrize(('sig', 'code'), [(signal.SIGINT, 130),
                                                    (signal.SIGTERM, 143)],
                                  ids=['SIGINT', 'SIGTERM'])


def start_and_wait_for(argv: list[str], marker: str, timeout: float = 120.0):
    """Start ``argv``; return it once a line of its stderr holds ``marker`` (the signal
    handlers are in place by then), with the stderr lines read so far."""
    return start_until(argv, marker, timeout)


@SIGNALS
def test_a_signal_ends_a_mission_with_its_status(sig, code):
    proc, _ = start_and_wait_for(
        [str(BIN / 'auv-mission'), str(TINY), '--json', '--realtime', '--until', '60',
         '--domain', os.environ['ROS_DOMAIN_ID']], 'ROS domain')
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err[-2000:]
    summary = json.loads(out)
    assert summary['outcome'] == 'interrupted'
    assert summary['stopped_by'] == signal.Signals(sig).name


@SIGNALS
def test_a_signal_ends_a_node_with_its_status(sig, code):
    proc, _ = start_and_wait_for([str(BIN / 'auv-clock'), '--ros-args', '-p',
                                  'vehicles:=[nobody]'], 'lockstep clock for')
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code, err[-2000:]
    assert 'Traceback' not in err
