"""Pure core, thin node (STYLE.md principle 1): core modules import neither rclpy nor messages.

ROS-facing modules are named ``*_node.py`` or ``messages.py`` (the one place per package where
message types meet core types); auv_bringup is the system level and may use everything.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / 'ros2_ws' / 'src'
CORE_PACKAGES = ['auv_planner', 'auv_sim', 'auv_control', 'auv_formation']
FORBIDDEN = ('rclpy', 'rosidl', 'builtin_interfaces')


def is_ros_module(path: Path) -> bool:
    return path.stem.endswith('_node') or path.stem == 'messages'


def core_modules():
    for pkg in CORE_PACKAGES:
        for path in sorted((SRC / pkg / pkg).rglob('*.py')):
            if not is_ros_module(path):
                yield path


def imported_roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split('.')[0])
    return roots


def test_there_are_core_modules_to_check():
    assert len(list(core_modules())) >= 4


@pytest.mark.parametrize('path', list(core_modules()), ids=lambda p: f'{p.parent.name}/{p.name}')
def test_core_module_imports_no_ros(path):
    bad = {r for r in imported_roots(path)
           if r.startswith(FORBIDDEN) or r.endswith('_msgs') or r.endswith('_srvs')}
    assert not bad, f'{path} imports {sorted(bad)}'
