"""ROS 2 message definitions for MCAP schemas (`ros2msg` encoding, as rosbag2 writes them).

A schema's data is the type's own ``.msg`` text, then every type it depends on (recursively, each
once) after a line of 80 ``=`` and a line ``MSG: pkg/Type``. The ``.msg`` files come from the
``share/<pkg>/msg/`` folders of the install prefixes (``AMENT_PREFIX_PATH`` and the running
interpreter's prefix, where the PyPI wheels put them). When no ``.msg`` file exists, rosbags'
Jazzy typestore is asked for the definition instead (it knows the standard messages).

No rclpy here: this module only reads text files.
"""

from __future__ import annotations

import os
import re
import sys
from functools import lru_cache
from pathlib import Path

from auv_bringup.bagerrors import MsgDefError

SEPARATOR = '=' * 80
PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring',
})
_BOUND = re.compile(r'(<=\d+)?(\[[^\]]*\])?$')  # string<=N and [], [N], [<=N] suffixes


def split_type(msgtype: str) -> tuple[str, str]:
    """``'nav_msgs/msg/Odometry'`` or ``'nav_msgs/Odometry'`` -> ``('nav_msgs', 'Odometry')``."""
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise MsgDefError(f'not a message type name: {msgtype!r} (expected pkg/msg/Type)')


def prefixes() -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/msg``: AMENT_PREFIX_PATH, then sys.prefix."""
    out = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    out.append(Path(sys.prefix))
    return out


@lru_cache(maxsize=512)
def msg_text(pkg: str, name: str) -> str | None:
    """The text of ``share/<pkg>/msg/<name>.msg`` from the first prefix that has it, or None."""
    for prefix in prefixes():
        path = prefix / 'share' / pkg / 'msg' / f'{name}.msg'
        if path.is_file():
            return path.read_text()
    return None


def dependencies(pkg: str, text: str) -> list[str]:
    """Complex field types of a ``.msg`` text as ``pkg/Type``, in order of first use.

    Constants (``type NAME=value``) are primitives, so only fields can name a message type; a bare
    ``Type`` refers to the same package.
    """
    out: list[str] = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        base = _BOUND.sub('', line.split()[0])
        if base in PRIMITIVES:
            continue
        if '/' in base:
            dep_pkg, dep_name = split_type(base)
        elif base == 'Header':  # ROS 1 shorthand some .msg files still carry
            dep_pkg, dep_name = 'std_msgs', 'Header'
        else:
            dep_pkg, dep_name = pkg, base
        full = f'{dep_pkg}/{dep_name}'
        if full not in out:
            out.append(full)
    return out


@lru_cache(maxsize=256)
def message_definition(msgtype: str) -> str:
    """The ``ros2msg`` schema text of ``msgtype`` (``pkg/msg/Type``) with its dependencies.

    Raises MsgDefError when the type or one of its dependencies has no definition.
    """
    pkg, name = split_type(msgtype)
    text = msg_text(pkg, name)
    if text is None:
        return _from_typestore(f'{pkg}/msg/{name}')
    parts = [text.rstrip('\n')]
    seen = {f'{pkg}/{name}'}
    stack = list(reversed(dependencies(pkg, text)))
    while stack:  # depth-first, each dependency once, in order of first use
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        dep_pkg, dep_name = split_type(dep)
        dep_text = msg_text(dep_pkg, dep_name)
        if dep_text is None:
            raise MsgDefError(f'{msgtype}: no .msg found for dependency {dep}')
        parts.append(f'{SEPARATOR}\nMSG: {dep}\n{dep_text.rstrip(chr(10))}')
        stack.extend(reversed([d for d in dependencies(dep_pkg, dep_text) if d not in seen]))
    return '\n'.join(parts) + '\n'


def _from_typestore(msgtype: str) -> str:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    if msgtype not in store.fielddefs:
        raise MsgDefError(f'no definition found for {msgtype} (no .msg under '
                          f'{", ".join(str(p) for p in prefixes())}/share)') from None
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text
