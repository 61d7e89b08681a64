"""The planner node takes a mission as ``auv-mission`` does: a path, or a shipped mission's name.

Shipped missions live in auv_bringup's ``share/missions`` (or its source tree in an editable
install); auv_planner finds them with ``find_data_file`` and never imports auv_bringup
(ARCHITECTURE.md's allowed edges).
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from auv_common.errors import ParameterError

REPO = Path(__file__).resolve().parents[4]
SHIPPED = REPO / 'ros2_ws' / 'src' / 'auv_bringup' / 'missions'


@pytest.fixture
def make_node():
    """Build planner nodes on an isolated rclpy context; yields a factory(mission=...)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from auv_planner.planner_node import PlannerNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    nodes = []

    def factory(mission: str, algorithm: str = 'gwo'):
        overrides = [Parameter('mission', value=mission), Parameter('iterations', value=20),
                     Parameter('population', value=20), Parameter('algorithm', value=algorithm)]
        node = PlannerNode(context=ctx, parameter_overrides=overrides)
        nodes.append(node)
        return node

    try:
        yield factory
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('mission', ['paper-moderate-same-source',
                                     'paper-moderate-same-source.yaml',
                                     str(SHIPPED / 'paper-moderate-same-source.yaml')])
def test_a_shipped_name_or_a_path_plans_the_mission(make_node, mission):
    node = make_node(mission)
    assert node.exit_code == 0
    fleet = node.plan_and_publish()
    assert [p.name for p in fleet.paths] == ['auv0', 'auv1', 'auv2']


def test_an_unknown_name_is_a_bad_parameter_naming_it(make_node):
    with pytest.raises(ParameterError, match='no-such-mission'):
        make_node('no-such-mission')


def test_the_algorithm_parameter_takes_any_registered_name_and_refuses_others(make_node):
    node = make_node('paper-moderate-same-source', 'i-gwo')
    assert node.exit_code == 0
    assert len(node.plan_and_publish().paths) == 3
    with pytest.raises(ParameterError, match=r"algorithm: is not a registered optimizer "
                                             r"\(registered: ga, gwo, i-gwo"):
        make_node('paper-moderate-same-source', 'nope')


def test_the_planner_node_does_not_import_auv_bringup():
    probe = ('import sys; from auv_planner.scenario import find_data_file; '
             'import auv_planner.planner_node; '
             "p = find_data_file('paper-rich-same-source', 'missions', package='auv_bringup'); "
             "assert p.is_file(), p; assert 'auv_bringup' not in sys.modules, 'imported'")
    proc = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
