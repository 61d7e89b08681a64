"""The acoustic channel between vehicles: graph edges, range H, seeded losses, whole-step delay.

At lockstep step k every vehicle hands the channel one packet and its measured position. For each
directed link s -> r of the undirected mission graph (in a fixed order: edges as given, each as
a -> b then b -> a) the channel

1. draws one uniform number u (always, so the random stream does not depend on the geometry);
2. counts the packet ``out_of_range`` if |x_s - x_r| > H (the last reported positions);
3. otherwise drops it with the loss model, or schedules it for step k + D, where
   D = max(1, ceil(delay / dt)) (the delay rounded up to whole steps, at least one).

Loss models (stationary loss rate p = ``dropout`` in both):

* Bernoulli: lost iff u < p, independently per link and step.
* Gilbert-Elliott (two-state Markov chain per link; every packet in the Bad state is lost, none in
  the Good state): P(Bad -> Good) = 1/L with L = ``burst_length`` the mean burst length, and
  P(Good -> Bad) = p / (1 - p) / L, so the stationary Bad probability is p. The chain starts
  from its stationary distribution (one extra draw per link at construction). Needs
  p / (1 - p) <= L.

Nothing is ever delivered along a pair that is not an edge. Packets delivered at one step come
in (sent step, sender index) order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auv_common.loss import LossModel
from auv_formation.errors import ConfigError


@dataclass(frozen=True)
class ChannelConfig:
    """n_vehicles; edges: undirected (i, j) index pairs; comm_range H (m); dropout p; delay (s);
    dt (s); model; burst_length L (packets, Gilbert-Elliott)."""

    n_vehicles: int
    edges: tuple[tuple[int, int], ...]
    comm_range: float = 250.0
    dropout: float = 0.0
    delay: float = 0.2
    dt: float = 0.1
    model: LossModel = LossModel.BERNOULLI
    burst_length: float = 5.0

    def __post_init__(self):
        if self.n_vehicles < 1:
            raise ConfigError('vehicles', 'need at least one vehicle', self.n_vehicles)
        seen = set()
        for a, b in self.edges:
            if not (0 <= a < self.n_vehicles and 0 <= b < self.n_vehicles) or a == b:
                raise ConfigError('edges', 'an edge joins two different fleet members',
                                  (a, b))
            key = (min(a, b), max(a, b))
            if key in seen:
                raise ConfigError('edges', 'repeated edge', (a, b))
            seen.add(key)
        _check('range', self.comm_range, positive=True)
        _check('dropout', self.dropout)
        if self.dropout >= 1.0:
            raise ConfigError('dropout', 'must be below 1', self.dropout)
        _check('delay', self.delay)
        _check('dt', self.dt, positive=True)
        if not isinstance(self.model, LossModel):
            raise ConfigError('model', f'must be one of {[m.value for m in LossModel]}',
                              self.model)
        _check('burst_length', self.burst_length)
        if self.burst_length < 1.0:
            raise ConfigError('burst_length', 'must be at least 1 packet', self.burst_length)
        if (self.model is LossModel.GILBERT_ELLIOTT
                and self.dropout / (1.0 - self.dropout) > self.burst_length):
            raise ConfigError('burst_length', f'too short for dropout={self.dropout:g} '
                              f'(needs dropout/(1-dropout) <= burst_length)', self.burst_length)

    @property
    def delay_steps(self) -> int:
        """D: whole steps between sending and delivery, at least 1."""
        return max(1, math.ceil(self.delay / self.dt - 1e-9))

    @property
    def links(self) -> tuple[tuple[int, int], ...]:
        """Directed links (sender, receiver) in channel order."""
        out = []
        for a, b in self.edges:
            out += [(a, b), (b, a)]
        return tuple(out)


def _check(key, value, positive=False):
    ok = isinstance(value, int | float) and math.isfinite(value)
    ok = ok and (value > 0 if positive else value >= 0)
    if not ok:
        raise ConfigError(key, 'must be a positive number' if positive
                          else 'must be a non-negative number', value)


@dataclass
class LinkStats:
    delivered: int = 0
    dropped: int = 0
    out_of_range: int = 0


class Channel:
    """Stateful channel (per-link loss state, delivery queue, counters); see module docstring."""

    def __init__(self, config: ChannelConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.links = config.links
        self.stats = {link: LinkStats() for link in self.links}
        self._queue: dict[int, list[tuple[int, int, int, object]]] = {}
        n = len(self.links)
        p, L = config.dropout, config.burst_length
        self._to_good = 1.0 / L
        self._to_bad = p / (1.0 - p) / L if p > 0 else 0.0
        self._bad = np.zeros(n, dtype=bool)
        if config.model is LossModel.GILBERT_ELLIOTT and n:
            self._bad = rng.random(n) < p

    def transmit(self, step: int, payloads: Sequence[object | None],
                 positions: np.ndarray) -> None:
        """Offer every vehicle's packet of ``step`` (None: nothing sent) with (n, 3) positions."""
        cfg = self.config
        positions = np.asarray(positions, dtype=float).reshape(cfg.n_vehicles, 3)
        n = len(self.links)
        if n == 0:
            return
        u = self.rng.random(n)
        if cfg.model is LossModel.GILBERT_ELLIOTT:
            self._bad = np.where(self._bad, u >= self._to_good, u < self._to_bad)
            lost = self._bad
        else:
            lost = u < cfg.dropout
        H2 = cfg.comm_range ** 2
        due = step + cfg.delay_steps
        for j, (s, r) in enumerate(self.links):
            payload = payloads[s]
            if payload is None:
                continue
            st = self.stats[(s, r)]
            d = positions[s] - positions[r]
            if float(d @ d) > H2:
                st.out_of_range += 1
            elif lost[j]:
                st.dropped += 1
            else:
                self._queue.setdefault(due, []).append((step, s, r, payload))

    def deliver(self, step: int) -> list[list[object]]:
        """Packets arriving at ``step``, per receiver (index = fleet index)."""
        out: list[list[object]] = [[] for _ in range(self.config.n_vehicles)]
        for _sent, s, r, payload in sorted(self._queue.pop(step, []), key=lambda e: e[:3]):
            out[r].append(payload)
            self.stats[(s, r)].delivered += 1
        return out

    @property
    def pending(self) -> int:
        return sum(len(v) for v in self._queue.values())
