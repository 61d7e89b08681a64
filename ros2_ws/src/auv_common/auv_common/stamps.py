"""Simulated time as integer nanoseconds: the lockstep grid, and stamps read from CDR bytes.

Every stamp in the graph is ``k * step_ns(dt)`` for a step counter k, never a wall-clock
reading, so stamps compare exactly; floats in seconds are only for people and for packets.
"""

from __future__ import annotations

import struct

NS_PER_S = 1_000_000_000
_STAMP_LE = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')


def step_ns(dt: float) -> int:
    """The lockstep period ``dt`` (s) in integer nanoseconds."""
    return int(round(dt * NS_PER_S))


def seconds_to_ns(t: float) -> int:
    """A time in float seconds as integer nanoseconds (exact for lockstep stamps)."""
    return int(round(t * NS_PER_S))


def split_ns(t_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of builtin_interfaces/Time for ``t_ns`` (nanosec in [0, 1e9))."""
    sec, nsec = divmod(int(t_ns), NS_PER_S)
    return sec, nsec


class CdrError(ValueError):
    """The bytes are not the message the reader expected (too short, a length past the end);
    :mod:`auv_common.cdr`'s readers raise it too."""


def stamp_from_cdr(data: bytes) -> int:
    """The header stamp [ns] of a serialized message whose first field is a Time.

    CDR is a 4-byte encapsulation header (byte 1: 1 = little endian) then int32 sec and uint32
    nanosec; rosgraph_msgs/Clock and every message that starts with a std_msgs/Header share the
    layout, so a node that only needs the stamp skips deserialising the whole message.

    Raises
    ------
    CdrError
        On fewer than the 12 bytes that hold the stamp.
    """
    if len(data) < 12:
        raise CdrError(f'{len(data)} bytes: too short to hold a stamp (12)')
    sec, nsec = (_STAMP_LE if data[1] == 1 else _STAMP_BE).unpack_from(data, 4)
    return sec * NS_PER_S + nsec


def stamp_or_none(data: bytes) -> int | None:
    """:func:`stamp_from_cdr`, or None for bytes too short to hold a stamp (a reader with no
    bad-input log of its own, or one that reports the message's other faults first)."""
    try:
        return stamp_from_cdr(data)
    except CdrError:
        return None
