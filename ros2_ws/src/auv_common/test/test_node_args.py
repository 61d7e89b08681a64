"""The node runner's checks of ``--ros-args`` before rclpy starts, and of the overrides a
node's declared parameters do not know (after the nodes are built)."""

import pytest

from auv_common.node import Override, check_ros_arguments, ros_arguments, unknown_overrides
from auv_common.stop import StopFlag


class FakeNode:
    """What unknown_overrides asks of a node: its name and whether it declares a name."""

    def __init__(self, fqn, *declared):
        self.fqn, self.declared = fqn, {'use_sim_time', *declared}

    def get_fully_qualified_name(self):
        return self.fqn

    def has_parameter(self, name):
        return name in self.declared


def test_ros_arguments_are_those_of_every_section():
    assert ros_arguments(['prog', '-x', '--ros-args', '-p', 'a:=1', '--', 'y',
                          '--ros-args', '-r', '__ns:=/n']) == ['-p', 'a:=1', '-r', '__ns:=/n']


@pytest.mark.parametrize(('args', 'problem'), [
    (['--ros-args', '-p'], '-p: expected NAME:=VALUE'),
    (['--ros-args', '-p', 'dt'], '-p dt: expected NAME:=VALUE'),
    (['--ros-args', '--param', ':=3'], '--param :=3: expected NAME:=VALUE'),
    (['--ros-args', '--params-file'], '--params-file: expected a FILE'),
    (['--ros-args', '--params-file', '/no/such.yaml'],
     '--params-file /no/such.yaml: cannot read it (No such file or directory)'),
])
def test_bad_ros_arguments_are_one_line_naming_them(args, problem):
    assert check_ros_arguments(['prog', *args])[0] == problem


def test_a_params_file_that_is_no_mapping_is_refused(tmp_path):
    for text in ('- 1\n', 'a: [\n'):
        f = tmp_path / 'p.yaml'
        f.write_text(text)
        problem, _ = check_ros_arguments(['prog', '--ros-args', '--params-file', str(f)])
        assert problem.startswith(f'--params-file {f}: not a YAML parameter file')


def test_overrides_of_a_params_file_and_of_p(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters: {w: 1}\n'
                 'auv0:\n  sim:\n    ros__parameters: {dt: 0.1, grp: {a: 3}}\n'
                 '/clock:\n  ros__parameters: {dt: 0.1}\n')
    problem, got = check_ros_arguments(['prog', '--ros-args', '-p', 'seed:=3', '-p',
                                        'node:x:=1', '--params-file', str(f)])
    assert problem is None
    assert [(o.name, o.node) for o in got] == [
        ('seed', None), ('w', '/**'), ('dt', '/auv0/sim'), ('grp.a', '/auv0/sim'),
        ('dt', '/clock')]
    assert got[0].source == '-p seed:=3'
    assert got[2].source == f'--params-file {f} (/auv0/sim: dt)'


@pytest.mark.parametrize(('node', 'fqn', 'addressed'), [
    (None, '/auv0/sim', True), ('/**', '/sim', True), ('/**', '/auv0/sim', True),
    ('/auv0/sim', '/auv0/sim', True), ('/auv0/sim', '/auv1/sim', False),
    ('/auv0/*', '/auv0/sim', True), ('/auv0/*', '/auv0/x/sim', False),
    ('/**/sim', '/sim', True), ('/**/sim', '/auv3/sim', True), ('/**/sim', '/clock', False),
])
def test_which_nodes_an_override_addresses(node, fqn, addressed):
    assert Override('x', node, '').addresses(fqn) is addressed


def test_an_override_counts_for_the_nodes_it_addresses():
    sim, ctl = FakeNode('/auv0/sim', 'dt'), FakeNode('/auv0/controller', 'lam')
    nodes = [sim, ctl]
    ok = [Override('dt', '/auv0/sim', ''), Override('lam', '/auv0/controller', ''),
          Override('use_sim_time', '/**', ''), Override('other', '/clock', ''),
          Override('dt', None, ''),        # -p: one node of the process declares it
          Override('lam', '/**', '')]
    assert unknown_overrides(nodes, ok) == []
    bad = [Override('lam', '/auv0/sim', 'a'), Override('nope', None, 'b'),
           Override('nope', '/**', 'c')]
    assert [o.source for o in unknown_overrides(nodes, bad)] == ['a', 'b', 'c']


def test_the_stop_flag_says_the_shell_status_of_its_signal():
    import signal

    flag = StopFlag()
    assert flag.exit_code is None
    previous = flag.install()
    try:
        signal.raise_signal(signal.SIGTERM)
        assert (flag.requested, flag.exit_code) == (True, 143)
        signal.raise_signal(signal.SIGINT)
        assert flag.exit_code == 130
    finally:
        StopFlag.restore(previous)
