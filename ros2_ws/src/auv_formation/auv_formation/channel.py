"""The channel between vehicles: graph edges, schedule, propagation, range loss, seeded losses.

At each step j the vehicles that the schedule (:class:`auv_common.comms.Schedule`) lets transmit
hand the channel their frame (:mod:`auv_common.comms`), and the lockstep gives it every
vehicle's true position. For every directed link s -> r of the undirected mission graph (a
fixed order: edges as given, each as a -> b then b -> a) whose sender is scheduled at j, the
channel draws two uniform numbers, always (so the random stream does not depend on the
geometry), and decides:

Fixed-delay models hear from every vehicle every ``period``; acoustic ones in TDMA slots.

1. **range**: fixed-delay models lose the packet if |x_s - x_r| > H; the acoustic model loses it
   with probability p_range(d) = 0 for d <= critical_range, ((d - c) / (m - c))^2 between, 1
   for d >= max_range (a smooth rise after MOOS-IvP's uFldNodeComms ranges);
2. **loss**, on top, at every range, with the loss law: Bernoulli, lost iff u < p; or
   Gilbert-Elliott, a Good/Bad chain per link, every packet lost in Bad, P(B -> G) = 1/L,
   P(G -> B) = p / (1 - p) / L (stationary loss p; needs p / (1 - p) <= L), started from its
   stationary law; p = 1 loses everything (the ablation) under either law;
3. **fault**: while a ``comms`` fault is in force on the link (from its ``at`` for its
   ``duration``, on the links to and from its vehicle, or every link), a third number from a
   stream of its own (spawned from the channel's generator, drawn only then) loses the frame
   with the fault's probability, on top of 1 and 2;
4. **arrival**: fixed-delay models at step j + D; acoustic at t_j + airtime + d / sound_speed,
   rounded up to a step, where the airtime is the frame's own (8 x its bytes / bitrate) and d
   the distance between the true positions at step j. The record carries the exact travel
   time, airtime + d / sound_speed, in nanoseconds (0 on the fixed-delay models).

A frame longer than the budget (:func:`auv_common.comms.frame_budget`) is cut at the last whole
packet that fits, the rest counted as overflow of its kinds. Each kind's packets are counted
as sent, delivered and dropped with their frame.

The channel owes every receiver a *verdict* on each transmission of each neighbour at step
j + latency (the schedule's): :data:`PACKET` (it arrives now), :data:`PENDING` (it arrives at a
later step, where it is then delivered as PACKET), or :data:`LOST` with the reason (range, loss,
burst, or the sender was silent: it did not transmit in its slot). So a receiver knows at which
steps something is due, and it never waits anywhere else. Nothing is ever delivered along a
pair that is not an edge.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from auv_common import comms
from auv_common.comms import ChannelModel, LossModel, Schedule, airtime_s, schedule_for
from auv_formation.errors import ConfigError


class Verdict(Enum):
    """What the channel tells a receiver about one transmission at the step the verdict is due."""
    PACKET = 0      # the packet arrives at this step (payload attached)
    PENDING = 1     # it will arrive at a later step (``due_step``)
    LOST = 2        # it will not arrive (``reason``)


class Reason(Enum):
    """Why a transmission is lost (NONE unless the verdict is LOST)."""
    NONE = 0
    RANGE = 1       # beyond range (fixed: H; acoustic: the range-loss draw)
    LOSS = 2        # the Bernoulli draw
    BURST = 3       # the Gilbert-Elliott chain was in its Bad state
    SILENT = 4      # the sender did not transmit in its slot
    FAULT = 5       # a comms fault in force on the link


@dataclass(frozen=True)
class Record:
    """What a receiver hears at a step about one transmission."""

    verdict: Verdict
    sender: int
    sent_step: int
    due_step: int                    # PACKET: this step; PENDING: the arrival step
    reason: Reason = Reason.NONE
    payload: bytes = b''
    travel_ns: int = 0               # PACKET: airtime + true distance / sound speed, ns


@dataclass(frozen=True)
class CommsFault:
    """Extra loss ``dropout`` on the links to and from ``vehicle`` (-1: every link) for the
    transmissions at steps ``start_step <= j < end_step`` (end_step -1: to the end)."""

    start_step: int
    end_step: int
    dropout: float
    vehicle: int = -1

    def covers(self, step: int, link: tuple[int, int]) -> bool:
        """Is ``link`` (sender, receiver) under this fault at ``step``?"""
        return (self.start_step <= step and (self.end_step < 0 or step < self.end_step)
                and (self.vehicle < 0 or self.vehicle in link))


@dataclass(frozen=True)
class ChannelConfig:
    """n_vehicles; edges: undirected (i, j) index pairs; dt (s); the model and its settings
    (auv_planner.mission's ``comms``); comm_range: H, the fixed models' hard range (m)."""

    n_vehicles: int
    edges: tuple[tuple[int, int], ...]
    dt: float = 0.1
    model: ChannelModel = ChannelModel.BERNOULLI
    dropout: float = 0.0
    delay: float = 0.2
    period: float = comms.PERIOD
    burst_length: float = 5.0
    loss: LossModel = LossModel.BERNOULLI
    comm_range: float = 250.0
    bitrate: float = comms.BITRATE
    sound_speed: float = comms.SOUND_SPEED
    slot: float = comms.SLOT
    critical_range: float = comms.CRITICAL_RANGE
    max_range: float = comms.MAX_RANGE
    frame_bytes: int = comms.FRAME_BYTES    # fixed-delay models: the largest frame
    faults: tuple[CommsFault, ...] = ()

    def __post_init__(self):
        if self.n_vehicles < 1:
            raise ConfigError('vehicles', 'need at least one vehicle', self.n_vehicles)
        seen = set()
        for a, b in self.edges:
            if not (0 <= a < self.n_vehicles and 0 <= b < self.n_vehicles) or a == b:
                raise ConfigError('edges', 'an edge joins two different fleet members', (a, b))
            if (min(a, b), max(a, b)) in seen:
                raise ConfigError('edges', 'repeated edge', (a, b))
            seen.add((min(a, b), max(a, b)))
        _positive('dt', self.dt)
        _positive('range', self.comm_range)
        for key in ('bitrate', 'sound_speed', 'slot', 'max_range'):
            _positive(key, getattr(self, key))
        if not (isinstance(self.dropout, int | float) and 0.0 <= self.dropout <= 1.0):
            raise ConfigError('dropout', 'must be in [0, 1]', self.dropout)
        if not (isinstance(self.delay, int | float) and self.delay >= 0):
            raise ConfigError('delay', 'must be a number >= 0', self.delay)
        if not (isinstance(self.burst_length, int | float) and self.burst_length >= 1.0):
            raise ConfigError('burst_length', 'must be at least 1 packet', self.burst_length)
        if not 0.0 <= self.critical_range <= self.max_range:
            raise ConfigError('critical_range', f'must be in [0, max_range={self.max_range:g}]',
                              self.critical_range)
        p, law = self.dropout, self.loss_law
        if law is LossModel.GILBERT_ELLIOTT and p < 1.0 and p / (1.0 - p) > self.burst_length:
            raise ConfigError('burst_length', f'too short for dropout={p:g} (needs '
                              f'dropout/(1-dropout) <= burst_length)', self.burst_length)
        if self.model is ChannelModel.ACOUSTIC:
            guard = self.airtime + self.max_range / self.sound_speed
            if guard > self.slot + 1e-9:
                raise ConfigError('slot', f'shorter than airtime + max_range / sound_speed = '
                                  f'{guard:.3f} s', self.slot)
        elif not (isinstance(self.frame_bytes, int) and self.frame_bytes >= comms.PACKET_BYTES):
            raise ConfigError('frame_bytes', f'must be a whole number >= {comms.PACKET_BYTES} '
                              '(the state packet)', self.frame_bytes)
        for f in self.faults:
            if not (0.0 <= f.dropout <= 1.0) or f.vehicle >= self.n_vehicles:
                raise ConfigError('faults', 'a comms fault needs dropout in [0, 1] and a fleet '
                                  'member', f)

    @property
    def acoustic(self) -> bool:
        """True for the acoustic TDMA model."""
        return self.model is ChannelModel.ACOUSTIC

    @property
    def loss_law(self) -> LossModel:
        """The loss law in force: the model's own, or ``loss`` for the acoustic model."""
        return self.loss if self.acoustic else LossModel(self.model.value)

    @property
    def airtime(self) -> float:
        """Seconds one state packet occupies the medium at ``bitrate``."""
        return airtime_s(self.bitrate)

    @property
    def budget(self) -> int:
        """The largest frame, bytes (:func:`auv_common.comms.frame_budget`)."""
        return comms.budget_of(self)

    @property
    def schedule(self) -> Schedule:
        """When each vehicle transmits and when verdicts are due (:class:`Schedule`)."""
        return schedule_for(self.model, self.n_vehicles, self.dt, delay=self.delay,
                            bitrate=self.bitrate, slot=self.slot, period=self.period)

    @property
    def links(self) -> tuple[tuple[int, int], ...]:
        """Directed links (sender, receiver) in channel order."""
        out: list[tuple[int, int]] = []
        for a, b in self.edges:
            out += [(a, b), (b, a)]
        return tuple(out)

    def range_loss(self, d: float) -> float:
        """Probability that range alone loses a packet over ``d`` metres."""
        if not self.acoustic:
            return 0.0 if d <= self.comm_range else 1.0
        if d <= self.critical_range:
            return 0.0
        if d >= self.max_range:
            return 1.0
        return ((d - self.critical_range) / (self.max_range - self.critical_range)) ** 2


def _positive(key: str, value) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ConfigError(key, 'must be a positive number', value)


@dataclass
class LinkStats:
    """Counts of one directed link since start-up."""

    sent: int = 0
    delivered: int = 0
    range: int = 0
    loss: int = 0
    burst: int = 0
    silent: int = 0
    fault: int = 0

    @property
    def dropped(self) -> int:
        """Frames lost to range, Bernoulli loss, a burst or a fault (silent senders not
        counted)."""
        return self.range + self.loss + self.burst + self.fault


@dataclass
class KindStats:
    """Counts of one packet kind since start-up, over every link: packets in frames sent,
    delivered and dropped with their frame, and cut for want of room (overflow, once per
    transmission), or unreadable after an unknown kind (unknown, once per transmission)."""

    sent: int = 0
    delivered: int = 0
    dropped: int = 0
    overflow: int = 0


@dataclass
class _Pending:
    """Records owed to one receiver, by the step they are due."""

    by_step: dict[int, list[Record]] = field(default_factory=dict)

    def add(self, step: int, record: Record) -> None:
        self.by_step.setdefault(step, []).append(record)

    def pop(self, step: int) -> list[Record]:
        return sorted(self.by_step.pop(step, []),
                      key=lambda r: (r.sent_step, r.sender, r.verdict.value))


class Channel:
    """Stateful channel (per-link loss state, owed records, counters); see the module doc."""

    def __init__(self, config: ChannelConfig, rng: np.random.Generator,
                 positions: np.ndarray | None = None):
        self.config = config
        self.schedule = config.schedule
        self.rng = rng
        # the faults' own stream: spawning draws nothing from rng, so a run without faults
        # keeps its draws
        self._fault_rng = rng.spawn(1)[0] if config.faults else None
        self.links = config.links
        self.stats = {link: LinkStats() for link in self.links}
        self.kinds = {name: KindStats() for name in comms.KIND_NAMES}
        self.unknown_kinds = 0         # transmissions whose frame held an unknown kind
        self.budget = config.budget
        self.positions = (np.zeros((config.n_vehicles, 3)) if positions is None
                          else np.array(positions, dtype=float).reshape(config.n_vehicles, 3))
        self._owed = [_Pending() for _ in range(config.n_vehicles)]
        p, L = config.dropout, config.burst_length
        self._to_good = 1.0 / L
        self._to_bad = math.inf if p >= 1.0 else p / (1.0 - p) / L
        n = len(self.links)
        self._bad = np.zeros(n, dtype=bool)
        if config.loss_law is LossModel.GILBERT_ELLIOTT and n:
            self._bad = rng.random(n) < p

    def transmit(self, step: int, frames: Mapping[int, bytes],
                 positions: Mapping[int, Sequence[float]] | None = None,
                 silent: Sequence[int] = ()) -> None:
        """The frames sent at ``step`` by the scheduled senders (index -> bytes) and the true
        positions [m] at ``step`` of the vehicles that have one (the others keep their last);
        ``silent`` scheduled senders sent nothing (lost, or gone)."""
        cfg, sched = self.config, self.schedule
        for s, pos in (positions or {}).items():
            self.positions[s] = pos
        scheduled = set(sched.senders(step))
        fitted = {s: self._fit(data) for s, data in frames.items() if s in scheduled}
        verdict_step = step + sched.latency_steps
        for j, (s, r) in enumerate(self.links):
            if s not in scheduled:
                continue
            u_range, u_loss = self.rng.random(2)
            bad = self._step_chain(j, u_loss)
            st = self.stats[(s, r)]
            if s in silent or s not in fitted:
                st.silent += 1
                self._owed[r].add(verdict_step, Record(Verdict.LOST, s, step, verdict_step,
                                                       Reason.SILENT))
                continue
            frame, kinds = fitted[s]
            st.sent += 1
            self._count(kinds, 'sent')
            d = float(np.linalg.norm(self.positions[s] - self.positions[r]))
            reason = self._fate(u_range < cfg.range_loss(d), u_loss, bad)
            if self._faulted(step, (s, r)) and reason is Reason.NONE:
                reason = Reason.FAULT
            if reason is not Reason.NONE:
                setattr(st, reason.name.lower(), getattr(st, reason.name.lower()) + 1)
                self._count(kinds, 'dropped')
                self._owed[r].add(verdict_step, Record(Verdict.LOST, s, step, verdict_step,
                                                       reason))
                continue
            airtime = airtime_s(cfg.bitrate, len(frame))
            arrival = self._arrival_step(step, airtime, d)
            travel_ns = round((airtime + d / cfg.sound_speed) * 1e9) if cfg.acoustic else 0
            st.delivered += 1
            self._count(kinds, 'delivered')
            packet = Record(Verdict.PACKET, s, step, arrival, payload=frame, travel_ns=travel_ns)
            if arrival != verdict_step:
                self._owed[r].add(verdict_step, Record(Verdict.PENDING, s, step, arrival))
            self._owed[r].add(arrival, packet)

    def _fit(self, data: bytes) -> tuple[bytes, list[str]]:
        """A frame cut to the budget at a whole packet, and the kinds it carries; what is cut
        counts as overflow of its kinds, an unknown kind once in :attr:`unknown_kinds`."""
        parts, problem = comms.frame_layout(data)
        if problem:
            self.unknown_kinds += 1
        kept = [(name, end) for name, end in parts if end <= self.budget]   # a prefix
        for name, _ in parts[len(kept):]:
            self.kinds[name].overflow += 1
        # cut at the last whole packet that fits; else whole (an unknown tail goes as sent)
        end = kept[-1][1] if len(kept) < len(parts) else min(len(data), self.budget)
        return data[:end], [name for name, _ in kept]

    def _count(self, kinds: list[str], field: str) -> None:
        for name in kinds:
            st = self.kinds[name]
            setattr(st, field, getattr(st, field) + 1)

    def _faulted(self, step: int, link: tuple[int, int]) -> bool:
        """Does a comms fault in force on ``link`` lose this frame? Draws only while one is."""
        faults = [f for f in self.config.faults if f.covers(step, link)]
        if not faults or self._fault_rng is None:
            return False
        u = self._fault_rng.random(len(faults))
        return bool(np.any(u < [f.dropout for f in faults]))

    def _step_chain(self, j: int, u: float) -> bool:
        """Advance link j's Gilbert-Elliott chain (if that is the law); True if Bad."""
        if self.config.loss_law is not LossModel.GILBERT_ELLIOTT:
            return False
        self._bad[j] = (u >= self._to_good) if self._bad[j] else (u < self._to_bad)
        return bool(self._bad[j])

    def _fate(self, out_of_range: bool, u_loss: float, bad: bool) -> Reason:
        if out_of_range:
            return Reason.RANGE
        if self.config.loss_law is LossModel.GILBERT_ELLIOTT:
            return Reason.BURST if (bad or self.config.dropout >= 1.0) else Reason.NONE
        return Reason.LOSS if u_loss < self.config.dropout else Reason.NONE

    def _arrival_step(self, step: int, airtime: float, d: float) -> int:
        cfg = self.config
        if not cfg.acoustic:
            return step + self.schedule.latency_steps
        t = step * cfg.dt + airtime + d / cfg.sound_speed
        return max(step + self.schedule.latency_steps, math.ceil(t / cfg.dt - 1e-9))

    def deliver(self, step: int) -> list[list[Record]]:
        """Records due at ``step``, per receiver (index = fleet index), in (sent step, sender)
        order."""
        return [owed.pop(step) for owed in self._owed]

    def due(self, step: int, receiver: int) -> bool:
        """Is anything owed to ``receiver`` at ``step`` (so an rx message must be sent)?"""
        return bool(self._owed[receiver].by_step.get(step))

    @property
    def pending(self) -> int:
        """Records owed to all receivers and not yet delivered."""
        return sum(len(v) for owed in self._owed for v in owed.by_step.values())
