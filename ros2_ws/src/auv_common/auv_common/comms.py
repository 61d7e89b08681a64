"""The communication contract every party shares: models, the transmit schedule, frames.

The mission schema validates against it, the channel node simulates it, and the formation nodes
send and listen by it, so all three agree on which step a packet leaves and when its fate is
known without telling each other.

Models (``comms.model`` of a mission):

* ``bernoulli`` / ``gilbert-elliott``: every vehicle sends once every ``period`` (whole steps,
  all at the same step); a packet arrives a fixed ``delay`` later (whole steps, at least one);
  independent or bursty loss.
* ``acoustic``: TDMA. Vehicle k sends once per cycle, at the start of its own ``slot`` (cycle =
  N x slot); the frame arrives after its airtime (8 x bytes / bitrate) plus the propagation
  time (distance / sound speed); loss grows with range and ``dropout`` applies on top, with
  the loss law ``loss`` (independent or bursty).

A transmission is a *frame*: the sender's state packet (:data:`PACKET`, no kind byte, so a
frame of it alone is the 24 bytes of a bare state packet), then packets of the kinds in
:data:`KINDS`, each a kind byte and a body of the kind's fixed length. A frame is at most
:func:`frame_budget` bytes.

The schedule gives, for every transmission at step j, the step ``j + latency`` at which the
channel owes each receiver its *verdict* on it: the packet (if it arrives then), the step at
which it will arrive, or that it was lost. A receiver therefore waits exactly at the steps
where a verdict or an announced packet is due, and nowhere else (ARCHITECTURE.md).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import Enum

from auv_common.detour import DETOUR


class LossModel(Enum):
    """The loss law: independent (Bernoulli) or bursty (a Gilbert-Elliott chain per link)."""

    BERNOULLI = 'bernoulli'
    GILBERT_ELLIOTT = 'gilbert-elliott'

    @classmethod
    def names(cls) -> list[str]:
        """The values a mission may name, in declaration order."""
        return [m.value for m in cls]


class ChannelModel(Enum):
    """How packets travel: every step with a fixed delay, or acoustic TDMA."""

    BERNOULLI = 'bernoulli'
    GILBERT_ELLIOTT = 'gilbert-elliott'
    ACOUSTIC = 'acoustic'

    @classmethod
    def names(cls) -> list[str]:
        """The values a mission may name, in declaration order."""
        return [m.value for m in cls]


#: Acoustic defaults. 1200 bit/s is a mid-range rate of low-power acoustic modems (80-5400
#: bit/s are common): a 24-byte packet takes 0.16 s on the air, so with 1000 m of range (0.67 s
#: of propagation) a 1.0 s slot is collision-free, and three vehicles report every 3 s.
BITRATE = 1200.0          # bit/s
SLOT = 1.0                # s
SOUND_SPEED = 1500.0      # m/s
CRITICAL_RANGE = 500.0    # m: no range loss within
MAX_RANGE = 1000.0        # m: nothing arrives beyond
#: Fixed-delay models: a vehicle reports twice a second, a mild rate for an underwater link
#: and plenty for a consensus whose vehicles change pace over tens of seconds.
PERIOD = 0.5              # s

#: The packet a vehicle sends, little endian, 24 bytes: sender index (u8), flags (u8), the step
#: it was sent at (u32), theta [s] (f32), theta_dot x 1e4 (i16), position x, y, z [m] (3 x f32).
#: float32 keeps theta to 1e-4 s and positions to 1e-4 m within 1000 s and 1000 m.
PACKET = struct.Struct('<BBIfh3f')
PACKET_BYTES = PACKET.size
THETA_DOT_SCALE = 1e4
#: Flag bits of a packet.
HOLDING, ARRIVED = 1, 2


#: Fixed-delay models: the largest frame, bytes (``comms.frame_bytes`` of a mission).
FRAME_BYTES = 128


@dataclass(frozen=True)
class Kind:
    """A packet kind: its kind byte, name, body layout (after the kind byte) and rank.

    A sender fills a frame by rank (lower first) after its state packet; ``body`` is None for a
    kind that is reserved and not yet defined (a reader treats it as unknown).
    """

    code: int
    name: str
    body: struct.Struct | None
    rank: int

    @property
    def size(self) -> int:
        """Bytes the packet takes in a frame, its kind byte included (0 if reserved)."""
        return 1 + self.body.size if self.body is not None else 0


#: Every packet kind a frame may carry after its state packet, by kind byte. A track is an
#: obstacle a vehicle shares: track id (u16), centre x, y, z [m] (3 x f32), velocity [m/s]
#: (3 x f32), radius [m] (f32), quality in [0, 255] (u8); 31 bytes after the kind byte. A path
#: change is a leader's detour (:data:`auv_common.detour.DETOUR`, 25 bytes after the kind byte).
KINDS: dict[int, Kind] = {k.code: k for k in (
    Kind(1, 'track', struct.Struct('<H3f3ffB'), 3),
    Kind(2, 'path_change', DETOUR, 1),
    Kind(3, 'position_fix', None, 0),     # reserved: an acoustic position fix
    Kind(4, 'navigation', struct.Struct('<3f'), 2),   # the sender's position sigma x, y, z
)}
#: Kind names as ``/comms/stats`` counts them: the state packet first.
KIND_NAMES = ('state', *(k.name for k in sorted(KINDS.values(), key=lambda k: k.code)))


def kind_named(name: str) -> Kind:
    """The kind called ``name``; KeyError if there is none."""
    for k in KINDS.values():
        if k.name == name:
            return k
    raise KeyError(name)


def frame_layout(data: bytes) -> tuple[list[tuple[str, int]], str]:
    """The packets of a frame as ``(kind name, end offset)``, the state packet first, and why
    reading stopped early ('' if the frame is whole): after an unknown or reserved kind byte,
    or a packet cut short, nothing more can be measured. The frame is assumed to begin with a
    whole state packet."""
    parts, at = [('state', PACKET_BYTES)], PACKET_BYTES
    while at < len(data):
        kind = KINDS.get(data[at])
        if kind is None or kind.body is None:
            return parts, f'unknown packet kind {data[at]} at byte {at}'
        if at + kind.size > len(data):
            return parts, f'{kind.name} packet cut short at byte {at}'
        at += kind.size
        parts.append((kind.name, at))
    return parts, ''


def frame_budget(model: ChannelModel, *, frame_bytes: int = FRAME_BYTES,
                 bitrate: float = BITRATE, slot: float = SLOT,
                 max_range: float = MAX_RANGE, sound_speed: float = SOUND_SPEED) -> int:
    """The largest frame in bytes: ``frame_bytes`` on the fixed-delay models; on the acoustic
    model what fits in a slot less its guard time (the longest propagation, max_range /
    sound_speed), floor((slot - guard) x bitrate / 8)."""
    if model is not ChannelModel.ACOUSTIC:
        return frame_bytes
    return math.floor((slot - max_range / sound_speed) * bitrate / 8.0 + 1e-9)


def budget_of(settings) -> int:
    """:func:`frame_budget` of anything that carries a channel's settings as attributes
    (``model``, ``frame_bytes``, ``bitrate``, ``slot``, ``max_range``, ``sound_speed``): the
    mission's comms section and the channel's configuration alike."""
    return frame_budget(settings.model, frame_bytes=settings.frame_bytes,
                        bitrate=settings.bitrate, slot=settings.slot,
                        max_range=settings.max_range, sound_speed=settings.sound_speed)


def airtime_s(bitrate: float, n_bytes: int = PACKET_BYTES) -> float:
    """Seconds a packet of ``n_bytes`` occupies the medium at ``bitrate`` bit/s."""
    return 8.0 * n_bytes / bitrate


def steps(duration_s: float, dt: float) -> int:
    """A duration as a whole number of steps, rounded up (1e-9 s tolerance)."""
    return math.ceil(duration_s / dt - 1e-9)


@dataclass(frozen=True)
class Schedule:
    """When each of ``n`` vehicles transmits, and when the channel owes a verdict.

    Fixed-delay models: every vehicle at the steps j with j % period_steps == 0, verdict and
    packet ``latency_steps`` later. Acoustic: vehicle k at steps n * cycle + k * slot
    (``slot_steps`` each), verdict ``latency_steps`` = ceil(airtime / dt) later, the packet
    itself at ceil((t_send + airtime + distance / sound_speed) / dt).
    """

    n: int
    slot_steps: int          # 0: fixed-delay model, everybody every period_steps
    latency_steps: int       # step of the verdict after the transmission, >= 1
    period_steps: int = 1    # fixed-delay models

    @property
    def tdma(self) -> bool:
        """True for the acoustic model: one sender per slot instead of everyone at once."""
        return self.slot_steps > 0

    @property
    def cycle_steps(self) -> int:
        """Steps between two transmissions of the same vehicle: N x slot (TDMA) or the period."""
        return self.n * self.slot_steps if self.tdma else self.period_steps

    def sends(self, k: int, j: int) -> bool:
        """Does vehicle ``k`` transmit at step ``j``?"""
        if not self.tdma:
            return j % self.period_steps == 0
        return j % self.cycle_steps == k * self.slot_steps

    def senders(self, j: int) -> list[int]:
        """The vehicles (indices 0..n-1) that transmit at step ``j``, in order; empty if none."""
        if not self.tdma:
            return list(range(self.n)) if j % self.period_steps == 0 else []
        offset = j % self.cycle_steps
        return [offset // self.slot_steps] if offset % self.slot_steps == 0 else []

    def verdict_senders(self, j: int) -> list[int]:
        """Vehicles whose transmission's verdict is due at step ``j``."""
        sent = j - self.latency_steps
        return self.senders(sent) if sent >= 0 else []


def schedule_for(model: ChannelModel, n: int, dt: float, *, delay: float, bitrate: float,
                 slot: float, period: float) -> Schedule:
    """The schedule of ``n`` vehicles under a model (its other settings are ignored)."""
    if model is ChannelModel.ACOUSTIC:
        return Schedule(n, steps(slot, dt), steps(airtime_s(bitrate), dt))
    return Schedule(n, 0, max(1, steps(delay, dt)), max(1, round(period / dt)))
