"""One vehicle's formation logic: packets in, consensus step, reference and packet out.

The formation node is a thin ROS shell around :class:`FormationAgent`; the core tests drive the
same class with the core channel, so what they check is what the node does. (The agent holds
state, unlike the pure step functions elsewhere, because the per-vehicle bookkeeping -- last
reports, theta, theta_dot, continuous yaw -- is the behaviour under test.)

Per step k at t_k, given the odometry position p(t_k):

1. r and its first three theta-derivatives = the smoothed path at theta_k
   (:mod:`auv_formation.smoothing`);
2. lag = -(p - r) . r'/|r'| (how far the vehicle is behind its reference along the path);
3. each fresh neighbour's theta extrapolated from its last report, and its reference position
   on its own path at that theta (:mod:`auv_formation.consensus`);
4. theta_dot_k, theta_{k+1} from :func:`auv_formation.consensus.step`;
5. reference: position r, velocity r' theta_dot, acceleration r'' theta_dot^2 + r' theta_ddot,
   yaw psi = atan2(r'_y, r'_x) (unwrapped, held where the horizontal tangent vanishes), yaw rate
   psi' theta_dot and yaw acceleration psi'' theta_dot^2 + psi' theta_ddot;
6. the packet of :mod:`auv_formation.packets` (theta, its rate, the position, flags).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from auv_common.comms import ARRIVED, HOLDING
from auv_common.reference import Reference
from auv_formation.consensus import (
    ConsensusParams,
    Estimate,
    Report,
    StepResult,
    extrapolate,
    is_fresh,
    step,
)
from auv_formation.errors import ConfigError
from auv_formation.packets import Packet
from auv_formation.smoothing import SmoothPath

MIN_HEADING_SPEED = 1e-3   # m/s of horizontal tangent below which the yaw is held
MAX_LAG_S = 10.0           # largest correction of the reported theta for the vehicle's lag, s
#: A lag counts only beyond this many standard deviations of the position belief: a vehicle
#: on an uncertain estimate cannot tell a lag within them from its own noise, and counting a
#: noisy lag (clipped at 0, so always >= 0) biases its reports behind; with the consensus's
#: rate gain kappa that bias slows the whole fleet by 1 / (1 - kappa) times as much.
LAG_SIGMAS = 2.0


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
    """What :meth:`FormationAgent.step` produces for step ``step``.

    Attributes
    ----------
    step : int
        The lockstep step k.
    theta : float
        The path parameter at this step (nominal time along the path), s.
    reference : Reference
        Pose, velocity and acceleration the controller is to track.
    packet : Packet
        The report to send the neighbours (theta corrected for the vehicle's lag).
    consensus : StepResult
        The consensus step that advanced theta.
    lag : float
        Distance from the vehicle to its reference when it is behind it, m (0 when ahead).
    done : bool
        The reference has reached the end of the path.
    """
    step: int
    theta: float
    reference: Reference
    packet: Packet
    consensus: StepResult
    lag: float
    done: bool                   # the reference has reached the end of the path


class FormationAgent:
    """Formation state of one vehicle; see the module docstring.

    ``paths`` maps fleet indices to smoothed paths: its own, and its neighbours' (to place a
    neighbour from its theta alone); a neighbour without one steers by the sync term only.
    """

    def __init__(self, config: AgentConfig, paths: dict[int, SmoothPath], dt: float):
        self.config = config
        self.paths = paths
        self.path = paths[config.index]
        self.dt = dt
        self.theta = config.theta_start
        self.theta_dot = 1.0
        # What every vehicle knows before hearing anything: all start together, on the plan.
        self.reports: dict[int, Report] = {n: Report(config.theta_start, 1.0, 0.0)
                                           for n in config.neighbours}
        self.ignored = 0
        self._yaw: float | None = None

    def set_paths(self, paths: dict[int, SmoothPath]) -> None:
        """Replace the paths (a replan); theta carries over."""
        self.paths = paths
        self.path = paths[self.config.index]

    def receive(self, packet: Packet) -> bool:
        """Take one delivered packet; False (and counted) if it is not from a neighbour.
        A report older than the one held is dropped silently."""
        if packet.sender not in self.config.neighbours:
            self.ignored += 1
            return False
        t = packet.sent_step * self.dt
        old = self.reports.get(packet.sender)
        if old is None or old.sent_time < t:
            self.reports[packet.sender] = Report(packet.theta, packet.theta_dot, t,
                                                 bool(packet.flags & HOLDING))
        return True

    def estimates(self, t: float) -> list[Estimate]:
        """The fresh neighbours at time t [s]: theta_hat now and one step ahead, position."""
        out = []
        cons = self.config.consensus
        relax = cons.age_limit / 3.0
        for n, rep in sorted(self.reports.items()):
            if not is_fresh(cons, rep, t):
                continue
            path = self.paths.get(n)
            brake = None
            if path is not None and rep.holding:   # it brakes as its own law brakes it
                speed = math.hypot(*path.evaluate(rep.theta).d1)
                brake = cons.accel_max / speed if speed > 1e-6 else None
            th = extrapolate(rep, t, relax, brake)
            pos = path.evaluate(th).position if path is not None else None
            out.append(Estimate(th, extrapolate(rep, t + self.dt, relax, brake), pos))
        return out

    def step(self, k: int, position: Sequence[float], *, holding: bool = False,
             flags: int = 0, covariance=None,
             report: Sequence[float] | None = None) -> AgentOutput:
        """One lockstep step k with odometry ``position`` (m); ``holding``: an inspection or a
        re-plan that found no path; ``flags``: further bits of the state packet (the path
        version, :func:`auv_formation.replanner.version_flags`; 0 without re-planning);
        ``covariance``: the position belief's (3, 3) covariance [m^2] (None: the truth), whose
        :data:`LAG_SIGMAS` standard deviations are taken off the lag; ``report``: the position
        the state packet reports (None: ``position``), the filter's estimate as it is where
        ``position`` has its corrections handed over (:mod:`auv_common.handover`)."""
        t = k * self.dt
        cfg = self.config
        s = self.path.evaluate(self.theta)
        r, d1, d2, d3 = s.position, s.d1, s.d2, s.d3
        speed = math.sqrt(d1[0] ** 2 + d1[1] ** 2 + d1[2] ** 2)
        along = 0.0
        if speed > 1e-9:
            along = -sum((position[a] - r[a]) * d1[a] for a in range(3)) / speed
        # how far the vehicle is from its reference when behind it: along-track lag, and the
        # cross-track shortfall of a vehicle that cannot follow (weak heave on a dive)
        lag = math.dist(position, r) if along > 0 else 0.0
        if covariance is not None and speed > 1e-9:
            c = covariance
            var_along = sum(d1[a] * c[a][b] * d1[b] for a in range(3) for b in range(3))
            along -= LAG_SIGMAS * math.sqrt(max(var_along, 0.0)) / speed
            spread = LAG_SIGMAS * math.sqrt(max(c[0][0] + c[1][1] + c[2][2], 0.0))
            lag = max(lag - spread, 0.0) if along > 0 else 0.0
        # where it is, in theta: what it tells the others, so they wait for the vehicle, not
        # for its reference
        progress = (self.theta - min(max(along, 0.0) / speed, MAX_LAG_S) if speed > 0.1
                    else self.theta)
        res = step(cfg.consensus, theta=self.theta, theta_dot_prev=self.theta_dot, dt=self.dt,
                   ref_position=r, tangent=d1, estimates=self.estimates(t), lag=lag,
                   theta_end=self.path.theta_end, holding=holding)
        w, wd = res.theta_dot, res.theta_ddot
        vel = (d1[0] * w, d1[1] * w, d1[2] * w)
        acc = (d2[0] * w * w + d1[0] * wd, d2[1] * w * w + d1[1] * wd,
               d2[2] * w * w + d1[2] * wd)
        yaw, yaw_rate, yaw_acc = self._heading(d1, d2, d3, w, wd)
        ref = Reference((r[0], r[1], r[2], yaw), (vel[0], vel[1], vel[2], yaw_rate),
                        (acc[0], acc[1], acc[2], yaw_acc))
        done = self.theta >= self.path.theta_end - 1e-9
        bits = (HOLDING if holding else 0) | (ARRIVED if done else 0) | flags
        said = position if report is None else report
        packet = Packet(cfg.index, k, progress, w,
                        (float(said[0]), float(said[1]), float(said[2])), bits)
        out = AgentOutput(k, self.theta, ref, packet, res, lag, done)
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
