"""One vehicle's formation logic: reports in, consensus step, reference and packet out.

The formation node is a thin ROS shell around :class:`FormationAgent`; the core tests drive the
same class with the core channel, so what they check is what the node does. (The agent holds
state, unlike the pure step functions elsewhere, because the per-vehicle bookkeeping -- last
reports, theta, theta_dot, continuous yaw -- is the behaviour under test.)

Per step at t_k, given the odometry position p(t_k):

1. r, r', r'', r''' = the smoothed path at theta_k (:mod:`auv_formation.smoothing`);
2. lag = -(p - r) . r'/|r'| (how far the vehicle is behind its reference along the path);
3. theta_dot_k, theta_{k+1} from :func:`auv_formation.consensus.step`;
4. reference: position r, velocity r' theta_dot, acceleration r'' theta_dot^2 + r' theta_ddot,
   yaw psi = atan2(r'_y, r'_x) (unwrapped, held where the horizontal tangent vanishes), yaw rate
   psi' theta_dot and yaw acceleration psi'' theta_dot^2 + psi' theta_ddot;
5. the packet of :mod:`auv_formation.packets`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from auv_common.reference import Reference
from auv_common.stamps import ns_to_seconds, seconds_to_ns
from auv_formation import packets as pk
from auv_formation.consensus import ConsensusParams, Report, StepResult, step
from auv_formation.errors import ConfigError
from auv_formation.smoothing import SmoothPath

MIN_HEADING_SPEED = 1e-3   # m/s of horizontal tangent below which the yaw is held


@dataclass(frozen=True)
class AgentConfig:
    """index: own index in the fleet; neighbours: fleet indices heard from (graph edges);
    theta_start: the common initial theta of every vehicle, s (minus the blend time)."""

    index: int
    neighbours: tuple[int, ...]
    consensus: ConsensusParams
    theta_start: float

    def __post_init__(self):
        if self.index in self.neighbours:
            raise ConfigError('neighbours', 'a vehicle cannot be its own neighbour',
                              list(self.neighbours))
        if len(set(self.neighbours)) != len(self.neighbours):
            raise ConfigError('neighbours', 'repeated neighbour', list(self.neighbours))


@dataclass(frozen=True)
class AgentOutput:
    stamp_ns: int
    theta: float
    reference: Reference
    packet: list[float]
    consensus: StepResult
    lag: float
    done: bool                   # the reference has reached the end of the path


class FormationAgent:
    """Formation state of one vehicle; see the module docstring."""

    def __init__(self, config: AgentConfig, path: SmoothPath):
        self.config = config
        self.path = path
        self.theta = config.theta_start
        self.theta_dot = 1.0
        self.reports: dict[int, Report] = {}
        self.ignored = 0
        self._yaw: float | None = None
        self._t_prev: float | None = None

    def set_path(self, path: SmoothPath) -> None:
        """Replace the path (a replan); theta carries over."""
        self.path = path

    def receive(self, batch: Iterable[Sequence[float]]) -> int:
        """Take the packets of one rx batch; returns how many were ignored (unknown sender,
        malformed, or older than what is already known)."""
        ignored = 0
        for p in batch:
            if len(p) != pk.F or not all(math.isfinite(x) for x in p):
                ignored += 1
                continue
            s = p[pk.SENDER]
            sender = int(s)
            if sender != s or sender not in self.config.neighbours:
                ignored += 1
                continue
            t = ns_to_seconds(seconds_to_ns(p[pk.SENT_TIME]))
            old = self.reports.get(sender)
            if old is not None and old.sent_time >= t:
                continue
            rp, rv = p[pk.REF_POS], p[pk.REF_VEL]
            self.reports[sender] = Report(p[pk.THETA], t, (rp[0], rp[1], rp[2]),
                                          (rv[0], rv[1], rv[2]))
        self.ignored += ignored
        return ignored

    def step(self, stamp_ns: int, dt: float, position: Sequence[float]) -> AgentOutput:
        """One lockstep step at ``stamp_ns`` with odometry ``position`` (m); ``dt`` in s."""
        t = ns_to_seconds(stamp_ns)
        if self._t_prev is None:
            # What every vehicle knows before hearing anything: all start together.
            for n in self.config.neighbours:
                self.reports.setdefault(n, Report(self.config.theta_start, t))
        self._t_prev = t
        cfg = self.config
        s = self.path.evaluate(self.theta)
        r, d1, d2, d3 = s.position, s.d1, s.d2, s.d3
        speed = math.sqrt(d1[0] ** 2 + d1[1] ** 2 + d1[2] ** 2)
        lag = 0.0
        if speed > 1e-9:
            lag = -sum((position[a] - r[a]) * d1[a] for a in range(3)) / speed
        res = step(cfg.consensus, theta=self.theta, theta_dot_prev=self.theta_dot, t=t, dt=dt,
                   ref_position=r, tangent=d1, reports=list(self.reports.values()), lag=lag,
                   theta_end=self.path.theta_end)
        w, wd = res.theta_dot, res.theta_ddot
        vel = (d1[0] * w, d1[1] * w, d1[2] * w)
        acc = (d2[0] * w * w + d1[0] * wd, d2[1] * w * w + d1[1] * wd,
               d2[2] * w * w + d1[2] * wd)
        yaw, yaw_rate, yaw_acc = self._heading(d1, d2, d3, w, wd)
        ref = Reference((r[0], r[1], r[2], yaw), (vel[0], vel[1], vel[2], yaw_rate),
                        (acc[0], acc[1], acc[2], yaw_acc))
        packet = pk.pack(cfg.index, stamp_ns, self.theta, w, position, r, vel)
        out = AgentOutput(stamp_ns, self.theta, ref, packet, res, lag,
                          self.theta >= self.path.theta_end - 1e-9)
        self.theta, self.theta_dot = res.theta_next, w
        return out

    def _heading(self, d1, d2, d3, w, wd) -> tuple[float, float, float]:
        h2 = d1[0] * d1[0] + d1[1] * d1[1]
        if h2 < MIN_HEADING_SPEED ** 2:
            if self._yaw is None:
                self._yaw = self._first_heading()
            return self._yaw, 0.0, 0.0
        psi = math.atan2(d1[1], d1[0])
        if self._yaw is not None:
            psi = self._yaw + math.remainder(psi - self._yaw, 2 * math.pi)
        self._yaw = psi
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        dpsi = cross / h2
        dcross = d1[0] * d3[1] - d1[1] * d3[0]
        dh2 = 2.0 * (d1[0] * d2[0] + d1[1] * d2[1])
        ddpsi = dcross / h2 - cross * dh2 / (h2 * h2)
        return psi, dpsi * w, ddpsi * w * w + dpsi * wd

    def _first_heading(self) -> float:
        for v in self.path.velocities.tolist():
            if v[0] * v[0] + v[1] * v[1] > MIN_HEADING_SPEED ** 2:
                return math.atan2(v[1], v[0])
        return 0.0
