"""Message definitions and type hashes for MCAP schemas, from rosbags' Jazzy typestore.

A schema's data is the ``ros2msg`` text rosbag2 writes: the type's fields, then each dependency
after a line of 80 ``=`` and ``MSG: pkg/Type`` (``Typestore.generate_msgdef``); the hash is
RIHS01 (``Typestore.hash_rihs01``), as ``ros2 topic info -v`` shows it. A type the typestore
lacks (a graph's own messages, or one newer than the store) is registered from its installed
``share/<pkg>/msg/<Type>.msg`` (``AMENT_PREFIX_PATH``, then this interpreter's prefix, where the
PyPI wheels put them), with the dependencies it names, so any graph records.
"""

from __future__ import annotations

import os
import sys
from functools import cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import TypesysError
from rosbags.typesys.store import Typestore

from auv_bag.errors import MsgDefError


@cache
def typestore() -> Typestore:
    """The process's Jazzy typestore (types registered from .msg files are added to it)."""
    return get_typestore(Stores.ROS2_JAZZY)


def message_definition(msgtype: str) -> str:
    """The ``ros2msg`` schema text of ``pkg/msg/Type``, dependencies included."""
    known(msgtype)
    return typestore().generate_msgdef(msgtype, ros_version=2)[0]


def type_hash(msgtype: str) -> str:
    """The RIHS01 hash of ``pkg/msg/Type``."""
    known(msgtype)
    return typestore().hash_rihs01(msgtype)


def prefixes() -> list[Path]:
    """Prefixes searched for ``.msg`` files: ``AMENT_PREFIX_PATH``, then ``sys.prefix``."""
    out = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return [*out, Path(sys.prefix)]


def msg_file(msgtype: str) -> Path | None:
    """The installed ``.msg`` file of ``pkg/msg/Type``, or None."""
    pkg, _, name = msgtype.split('/')
    return next((f for p in prefixes()
                 if (f := p / 'share' / pkg / 'msg' / f'{name}.msg').is_file()), None)


def known(msgtype: str) -> None:
    """Make sure the typestore has ``msgtype`` and every type it uses; MsgDefError if not."""
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise MsgDefError(msgtype, 'not a message type name (expected pkg/msg/Type)')
    store = typestore()
    if msgtype in store.fielddefs:
        return
    path = msg_file(msgtype)
    if path is None:
        where = ', '.join(str(p / 'share') for p in prefixes())
        raise MsgDefError(msgtype, f'not in the Jazzy typestore and no .msg file under {where}')
    try:
        types = get_types_from_msg(path.read_text(), msgtype)
        for dep in sorted(used_types(types) - set(types)):
            known(dep)
        store.register(types)
    except (OSError, TypesysError) as exc:
        raise MsgDefError(msgtype, f'{path}: {exc}') from None


def used_types(types: dict) -> set[str]:
    """Message types the fields of ``types`` (a rosbags Typesdict) refer to."""
    out = set()
    for _, fields in types.values():
        for _, (kind, arg) in fields:
            while isinstance(arg, tuple) and isinstance(arg[0], tuple):  # array / sequence
                kind, arg = arg[0]
            if isinstance(arg, str):
                out.add(arg)
    return out
