"""The node runner's help: the parameter table of the node's module, and no ROS started."""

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
