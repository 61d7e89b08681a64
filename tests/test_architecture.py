"""ARCHITECTURE.md as a test: allowed package edges, ROS only in node modules, no private names.

The package table of ARCHITECTURE.md is the source of truth: its "may import" column lists the
edges. Every module of every package's sources (not their tests) is parsed with ``ast``.
"""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'ros2_ws' / 'src'
ROS_ROOTS = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'rosidl', 'rosgraph_msgs')
COMMON_ROS_MODULES = {'qos', 'convert', 'params', 'node'}


@cache
def allowed_edges() -> dict[str, set[str]]:
    text = (ROOT / 'ARCHITECTURE.md').read_text()
    table = text.split('<!-- packages:', 1)[1].split('\n\n', 1)[0]
    edges = {}
    for row in table.splitlines():
        cells = [c.strip() for c in row.strip().strip('|').split('|')]
        if len(cells) == 3 and re.fullmatch(r'auv_\w+', cells[0]):
            edges[cells[0]] = {p.strip() for p in cells[2].split(',') if p.strip() != '-'}
    return edges


def packages() -> list[str]:
    return sorted(p.name for p in SRC.iterdir() if (p / 'package.xml').exists())


def modules():
    for pkg in packages():
        for path in sorted((SRC / pkg / pkg).rglob('*.py')):
            yield pkg, path


def imports(path: Path) -> list[tuple[str, tuple[str, ...], int]]:
    """(module, imported names, line) of every absolute import, nested ones included."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, (), node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.module, tuple(a.name for a in node.names), node.lineno))
    return out


def is_node_module(path: Path) -> bool:
    return path.stem.endswith('_node')


def is_ros(module: str) -> bool:
    root = module.split('.')[0]
    return root.startswith(ROS_ROOTS) or root.endswith(('_msgs', '_srvs'))


def rel(path: Path) -> str:
    return str(path.relative_to(SRC))


def test_the_table_names_every_package_and_only_those():
    assert set(allowed_edges()) == set(packages())
    for pkg, deps in allowed_edges().items():
        assert deps <= set(packages()) - {pkg}, pkg


@pytest.mark.parametrize('pkg', packages())
def test_imports_between_packages_follow_the_allowed_edges(pkg):
    allowed = allowed_edges()[pkg] | {pkg}
    bad = [f'{rel(path)}:{line} imports {module}'
           for p, path in modules() if p == pkg
           for module, _, line in imports(path)
           if module.startswith('auv_') and module.split('.')[0] not in allowed]
    assert not bad, '\n'.join(bad)


@pytest.mark.parametrize('pkg', packages())
def test_every_package_edge_is_declared_in_package_xml(pkg):
    used = {module.split('.')[0] for p, path in modules() if p == pkg
            for module, _, _ in imports(path) if module.startswith('auv_')} - {pkg}
    declared = {e.text for e in ET.parse(SRC / pkg / 'package.xml').getroot()
                if e.tag in ('depend', 'exec_depend')}
    assert used <= declared, f'{pkg}/package.xml lacks {sorted(used - declared)}'


def test_ros_is_imported_only_by_node_modules_and_auv_common():
    bad = []
    for pkg, path in modules():
        if pkg == 'auv_common' or is_node_module(path):
            continue
        for module, names, line in imports(path):
            common_ros = module == 'auv_common' and set(names) & COMMON_ROS_MODULES
            common_ros = common_ros or module.removeprefix('auv_common.') in COMMON_ROS_MODULES
            if is_ros(module) or common_ros:
                bad.append(f'{rel(path)}:{line} imports {module} {names or ""}')
    assert not bad, 'ROS imports outside node modules:\n' + '\n'.join(bad)


def test_auv_common_pure_modules_import_no_ros():
    bad = [f'{rel(path)}:{line} imports {module}'
           for pkg, path in modules()
           if pkg == 'auv_common' and path.stem not in COMMON_ROS_MODULES
           for module, _, line in imports(path) if is_ros(module)]
    assert not bad, '\n'.join(bad)


def test_no_private_name_is_imported_from_another_module():
    bad = [f'{rel(path)}:{line} imports {name} from {module}'
           for _, path in modules()
           for module, names, line in imports(path) if module.startswith('auv_')
           for name in names if name.startswith('_')]
    assert not bad, '\n'.join(bad)


def test_there_are_node_and_core_modules_to_check():
    kinds = {is_node_module(path) for _, path in modules()}
    assert kinds == {True, False}
