"""What travels on ``comms/tx`` and ``comms/rx`` (std_msgs/UInt8MultiArray, raw bytes).

``comms/tx`` carries one frame exactly as a vehicle's modem would send it: its state packet,
the 24 bytes of :data:`auv_common.comms.PACKET` (sender index, flags, the step it was sent at,
theta as float32, theta_dot as int16 x 1e-4, position as 3 x float32), then any packets of the
kinds in :data:`auv_common.comms.KINDS` (a kind byte, then the kind's fixed body). The state
packet is what the consensus needs: a sender's progress (theta, its rate) and where it
believes it is; a receiver computes the sender's reference from theta on the sender's path,
which every formation node has.

``comms/rx`` is the channel's word to one receiver at one step (ARCHITECTURE.md): a header
(u32 step) and records, each ``<BBIIQBB`` = verdict, sender, sent step, due step, travel time
[ns], reason, payload length, then the payload (the frame, for the verdict PACKET).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass

from auv_common.comms import (
    KINDS,
    PACKET,
    PACKET_BYTES,
    THETA_DOT_SCALE,
    frame_layout,
    kind_named,
)
from auv_common.detour import DETOUR
from auv_common.errors import InputError
from auv_formation.channel import Reason, Record, Verdict

_HEADER = struct.Struct('<I')
_RECORD = struct.Struct('<BBIIQBB')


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


@dataclass(frozen=True)
class Frame:
    """A decoded frame: the state packet, then ``(kind code, body fields)`` per further packet.

    ``problem`` says why the rest of the frame was dropped ('' when it was read whole): an
    unknown kind byte, or a packet cut short.
    """

    state: Packet
    packets: tuple[tuple[int, tuple], ...] = ()
    problem: str = ''


def encode_frame(state: Packet, packets: Iterable[tuple[int, tuple]] = ()) -> bytes:
    """The bytes of a frame: ``state``'s 24 bytes, then each ``(kind code, body fields)``."""
    out = [encode(state)]
    for code, fields in packets:
        body = KINDS[code].body
        if body is None:
            raise ValueError(f'packet kind {code} ({KINDS[code].name}) is reserved')
        out += [bytes((code,)), body.pack(*fields)]
    return b''.join(out)


#: The kind byte of a track packet.
TRACK = kind_named('track').code
#: The kind byte of a path-change packet (a leader's detour, :data:`auv_common.detour.DETOUR`).
PATH_CHANGE = kind_named('path_change').code


@dataclass(frozen=True)
class FilledFrame:
    """A frame filled within a budget (:func:`fill_frame`).

    Attributes
    ----------
    data : bytes
        The frame: the state packet, then the packets that fit.
    sent : tuple of int
        Indices (into the offered packets) of those that went in.
    overflow : int
        Offered packets that did not fit and wait for a later frame.
    """

    data: bytes
    sent: tuple[int, ...]
    overflow: int


def fill_frame(state: Packet, packets: Iterable[tuple[int, tuple]], budget: int) -> FilledFrame:
    """A frame of at most ``budget`` bytes: ``state`` first, always, then the offered
    ``(kind code, body fields)`` packets by kind rank (:data:`auv_common.comms.KINDS`), in the
    offered order within a kind, each that still fits. With nothing offered the frame is the
    24 bytes of :func:`encode`."""
    offered = list(packets)
    order = sorted(range(len(offered)), key=lambda i: KINDS[offered[i][0]].rank)  # stable
    room = budget - PACKET_BYTES
    chosen = []
    for i in order:
        size = KINDS[offered[i][0]].size
        if size <= room:
            chosen.append(i)
            room -= size
    data = encode_frame(state, [offered[i] for i in chosen])
    return FilledFrame(data, tuple(chosen), len(offered) - len(chosen))


def tracks_of(frame: Frame) -> list[tuple]:
    """The track packet bodies of a frame ``(id, cx, cy, cz, vx, vy, vz, radius, quality)``,
    in frame order."""
    return [fields for code, fields in frame.packets if code == TRACK]


def path_changes_of(frame: Frame) -> list[bytes]:
    """The path-change packet bodies of a frame, as bytes, in frame order."""
    return [DETOUR.pack(*fields) for code, fields in frame.packets if code == PATH_CHANGE]


def usable_track(body: tuple) -> bool:
    """A track packet body with every number finite and a positive radius."""
    return all(math.isfinite(v) for v in body[1:8]) and body[7] > 0


def decode_frame(data: bytes) -> Frame:
    """A frame from its bytes; InputError if its state packet is not one (:func:`decode`).

    What follows an unknown kind cannot be measured, so the rest of the frame is dropped and
    named in :attr:`Frame.problem`; the state packet and the packets before stay.
    """
    if len(data) < PACKET_BYTES:
        raise InputError(f'a frame starts with a {PACKET_BYTES}-byte state packet (got '
                         f'{len(data)} bytes)')
    state = decode(data[:PACKET_BYTES])
    parts, problem = frame_layout(data)
    packets, at = [], PACKET_BYTES
    for _, end in parts[1:]:
        code = data[at]
        packets.append((code, KINDS[code].body.unpack_from(data, at + 1)))  # type: ignore[union-attr]
        at = end
    return Frame(state, tuple(packets), problem)


def encode_rx(step: int, records: Iterable[Record]) -> bytes:
    """The ``comms/rx`` bytes for one receiver at ``step``: the header, then each record and its
    payload (the inverse of :func:`decode_rx`)."""
    out = [_HEADER.pack(step)]
    for r in records:
        out.append(_RECORD.pack(r.verdict.value, r.sender, r.sent_step, r.due_step,
                                r.travel_ns, r.reason.value, len(r.payload)))
        out.append(r.payload)
    return b''.join(out)


def decode_rx(data: bytes) -> tuple[int, list[Record]]:
    """(step, records) of an rx message; InputError if the framing is broken."""
    try:
        (step,) = _HEADER.unpack_from(data, 0)
        at, records = _HEADER.size, []
        while at < len(data):
            verdict, sender, sent, due, travel, reason, n = _RECORD.unpack_from(data, at)
            at += _RECORD.size
            payload = bytes(data[at:at + n])
            if len(payload) != n:
                raise InputError('rx record cut short')
            at += n
            records.append(Record(Verdict(verdict), sender, sent, due, Reason(reason), payload,
                                  travel))
    except (struct.error, ValueError) as exc:
        raise InputError(f'rx message is not channel framing ({exc})') from None
    return step, records
