"""What travels on ``comms/tx`` and ``comms/rx`` (std_msgs/UInt8MultiArray, raw bytes).

``comms/tx`` carries one packet exactly as a vehicle's modem would send it: the 24 bytes of
:data:`auv_common.comms.PACKET` (sender index, flags, the step it was sent at, theta as float32,
theta_dot as int16 x 1e-4, position as 3 x float32). That is all a vehicle tells the others:
its progress (theta, its rate) and where it is; a receiver computes the sender's reference from
theta on the sender's path, which every formation node has.

``comms/rx`` is the channel's word to one receiver at one step (ARCHITECTURE.md): a header
(u32 step) and records, each ``<BBIIBB`` = verdict, sender, sent step, due step, reason,
payload length, then the payload (a packet, for the verdict PACKET).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass

from auv_common.comms import PACKET, PACKET_BYTES, THETA_DOT_SCALE
from auv_common.errors import InputError
from auv_formation.channel import Reason, Record, Verdict

_HEADER = struct.Struct('<I')
_RECORD = struct.Struct('<BBIIBB')


@dataclass(frozen=True)
class Packet:
    """One vehicle's report. theta [s], theta_dot [-], position [m] in map_ned."""

    sender: int
    sent_step: int
    theta: float
    theta_dot: float
    position: tuple[float, float, float]
    flags: int = 0


def encode(p: Packet) -> bytes:
    """The 24 bytes of :data:`auv_common.comms.PACKET` for ``p``.

    theta_dot is sent as an int16 of theta_dot x 1e4, saturated to [-3.2768, 3.2767].
    """
    rate = max(-32768, min(32767, round(p.theta_dot * THETA_DOT_SCALE)))
    return PACKET.pack(p.sender, p.flags, p.sent_step, p.theta, rate, *p.position)


def decode(data: bytes) -> Packet:
    """A packet from its bytes; InputError if they are not one, or not finite."""
    if len(data) != PACKET_BYTES:
        raise InputError(f'a packet is {PACKET_BYTES} bytes (got {len(data)})')
    sender, flags, step, theta, rate, x, y, z = PACKET.unpack(data)
    if not all(math.isfinite(v) for v in (theta, x, y, z)):
        raise InputError(f'packet from {sender} is not finite')
    return Packet(sender, step, theta, rate / THETA_DOT_SCALE, (x, y, z), flags)


def encode_rx(step: int, records: Iterable[Record]) -> bytes:
    """The ``comms/rx`` bytes for one receiver at ``step``: the header, then each record and its
    payload (the inverse of :func:`decode_rx`)."""
    out = [_HEADER.pack(step)]
    for r in records:
        out.append(_RECORD.pack(r.verdict.value, r.sender, r.sent_step, r.due_step,
                                r.reason.value, len(r.payload)))
        out.append(r.payload)
    return b''.join(out)


def decode_rx(data: bytes) -> tuple[int, list[Record]]:
    """(step, records) of an rx message; InputError if the framing is broken."""
    try:
        (step,) = _HEADER.unpack_from(data, 0)
        at, records = _HEADER.size, []
        while at < len(data):
            verdict, sender, sent, due, reason, n = _RECORD.unpack_from(data, at)
            at += _RECORD.size
            payload = bytes(data[at:at + n])
            if len(payload) != n:
                raise InputError('rx record cut short')
            at += n
            records.append(Record(Verdict(verdict), sender, sent, due, Reason(reason), payload))
    except (struct.error, ValueError) as exc:
        raise InputError(f'rx message is not channel framing ({exc})') from None
    return step, records
