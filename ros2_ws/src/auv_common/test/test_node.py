"""The node runner: its help (the parameter table of the node's module, and no ROS started),
and the exit status a late stop request leaves."""

import os
import subprocess
import sys

import pytest

from auv_common.node import run
from auv_common.params import Param

PARAMETERS = {'speed': Param(1.5, 'how fast, m/s')}


class FakeNode:
    """Never built: help comes first."""

    def __init__(self):
        raise AssertionError('the node was started')


def test_help_prints_the_parameters_and_starts_no_ros(capsys):
    assert run(FakeNode, prog='auv-fake', args=['--help']) == 0
    out = capsys.readouterr().out
    assert out.startswith('usage: auv-fake') and 'speed (1.5): how fast, m/s' in out



LATE_STOP = """
import os, signal, sys
from rclpy.task import Future
from auv_common.node import run


def done():
    # a node that is done at once: the runner spins nothing and returns its status
    from rclpy.node import Node
    node = Node('done')
    node.done = Future()
    node.done.set_result(0)
    return node


embedded = sys.argv[1] == 'embedded'
sys.argv = ['auv-done']
code = run(done, prog='auv-done', process=False if embedded else None)
os.kill(os.getpid(), signal.SIGINT)      # the launcher's stop, arriving as the process exits
sys.exit(code)
"""


@pytest.mark.parametrize('mode, status', [('entry', 0), ('embedded', -2)])
def test_a_stop_request_after_the_work_leaves_the_exit_status(mode, status):
    """A console script's runner ignores a stop that comes once its work is done; the control,
    a runner told it is embedded, hands the default SIGINT back, and the same signal kills."""
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    done = subprocess.run([sys.executable, '-c', LATE_STOP, mode], env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == status, done.stderr
