"""Consensus on the path parameters theta_k (paper eq. 40) with a virtual leader, bounded.

theta_k is vehicle k's nominal time along its own smoothed path (the stamps of ``/<ns>/path``).
The virtual leader advances at theta_dot = 1, the plan's pace, which every vehicle knows; eq. 40
becomes

    u_k = pace_k - beta G_k - delta_c sat(G_k / epsilon),
    G_k = sum_{l in N_k} d alpha_kl / d theta_k

(sat: the sgn of eq. 40 with a boundary layer of width epsilon). The paper's pace is the
virtual leader's, 1. Here it leans towards the neighbours' estimated rates,

    pace_k = 1 + kappa (mean_l theta_hat_dot_l - 1),   0 <= kappa < 1  (``rate_gain``, 0.8)

because a first-order consensus follows a neighbour that brakes at a constant rate only with
a gap growing like (its deceleration) x t / beta: a leader stopping for a hold over 30 s left
its followers 5 m out of their slots on an acoustic channel (beta 0.29), 1 m with kappa 0.8
(auv_formation README, "Tuning"). kappa < 1 keeps the plan's pace the only rest point: with
kappa = 1 a fleet that had slowed together could settle at any common pace. A vehicle that
hears nothing has pace 1. What vehicle k knows of a
neighbour l is only what the channel delivered: its last report (theta_l, its rate w_l, the
step it was sent at t_l), extrapolated at the reported rate,

    theta_hat_l(t) ~ theta_l + w_l (t - t_l),   r_hat_l(t) = r_l(theta_hat_l(t))

(r_l: l's smoothed path, which every vehicle has), the rate relaxing towards the plan's pace
over a third of ``age_limit`` (:func:`extrapolate`). A report older than ``age_limit`` seconds is
stale and is dropped altogether: a silent vehicle is not waited for forever, while a slow one
that still reports is. A vehicle that hears nothing goes on at the plan's pace, bounded by its
own progress (bound 2).

Progress is bounded three ways, so a vehicle can neither run away from the group nor from
itself:

1. u_k is clipped to [0, theta_dot_max] (theta never runs backwards);
2. a lag gate g in [0, 1] scales u_k: g = 1 while the vehicle lags its reference along the path
   by at most ``lag_tolerance`` metres, falling linearly to 0 at ``lag_stop``: a vehicle that
   cannot keep the pace (a thrust fault, a head current) slows its own theta, which the others
   hear in its reports and follow;
3. while theta_k(t + dt) would pass min over fresh neighbours of theta_hat_l(t + dt) +
   max_lead, u_k = 0 (the vehicle brakes, as hard as ``decel_max`` lets it); theta_k <=
   theta_end.

During a hold (an inspection) u_k = 0. theta_dot follows u_k through a first-order lag of time
constant ``tau``, and changes by at most ``accel_max / |r'|`` per second, so the reference
asks no more acceleration along the path than the vehicle can give (a stop from 1.5 m/s at
0.05 m/s^2 takes 30 s and 22 m, which is what the hull can do with 200 N of surge thrust).
That is how a vehicle stops for its own hold. A slowing the consensus asks may brake at up to
``decel_max`` (0.08 m/s^2): reversed thrust and drag act together ((200 + 80) N over 2376 kg
is 0.12 m/s^2 at 1.5 m/s), and the others, who hear of a hold late, must be able to stop as
quickly as the holding vehicle does. While the lag gate is closing the reference may slow
by up to ``lag_decel`` (0.3 m/s^2: a stop in 3.75 m): its vehicle is behind it and slower
already, so the quicker stop asks nothing of the hull, and a vehicle that cannot follow is
not left 22 m behind.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from auv_common.checks import require
from auv_common.comms import THETA_DOT_SCALE
from auv_formation.errors import ConfigError
from auv_formation.potential import PotentialParams, gradient

#: The resolution of a reported rate (the packet's fixed point), 1e-4, with a margin.
RATE_QUANTUM = 1.5 / THETA_DOT_SCALE


@dataclass(frozen=True)
class ConsensusParams:
    """Gains and bounds of the consensus law. Times in seconds, distances in metres.

    beta: gain on the potential gradient (eq. 40), 1/s.
    delta_c: gain of the sgn term (eq. 40), dimensionless rate.
    epsilon: boundary layer of the sgn term, in units of G (s).
    theta_dot_max: upper bound of theta_dot (vehicle speed / nominal speed).
    max_lead: how far theta_k may run ahead of any fresh neighbour's estimate, s.
    age_limit: how long a neighbour's last report counts, s (follow the channel's cycle).
    tau: time constant of the theta_dot lag, s (0 disables it).
    lag_tolerance, lag_stop: along-path lag (m) where the lag gate starts / reaches 0.
    accel_max: largest acceleration along the path the reference may ask, m/s^2.
    rate_gain: kappa, the weight of the neighbours' mean estimated rate in the pace (< 1).
    decel_max: largest deceleration along the path the consensus may ask, m/s^2 (more than
        accel_max: reversed thrust and drag act together; a planned hold brakes at accel_max,
        so the others can stop as quickly as a holding vehicle does, though they hear late).
    lag_decel: largest deceleration along the path while the lag gate is closing (g < 1),
        m/s^2: the vehicle is behind and slower already, so a quicker stop of its reference
        asks nothing of it, and keeps the reference near a vehicle that cannot follow.
    """

    beta: float = 1.0
    delta_c: float = 0.05
    epsilon: float = 0.5
    theta_dot_max: float = 1.3
    max_lead: float = 2.0
    age_limit: float = 5.0
    tau: float = 0.5
    lag_tolerance: float = 1.0
    lag_stop: float = 4.0
    accel_max: float = 0.05
    decel_max: float = 0.08
    rate_gain: float = 0.8
    lag_decel: float = 0.3
    potential: PotentialParams = field(default_factory=PotentialParams)

    def __post_init__(self):
        require(self, non_negative=('beta', 'delta_c', 'tau'),
                positive=('epsilon', 'theta_dot_max', 'max_lead', 'age_limit', 'lag_tolerance',
                          'accel_max', 'decel_max', 'lag_decel'),
                error=ConfigError)
        if self.theta_dot_max < 1.0:
            raise ConfigError('theta_dot_max', 'must be at least 1 (the virtual leader rate)',
                              self.theta_dot_max)
        if not (isinstance(self.rate_gain, int | float) and 0.0 <= self.rate_gain < 1.0):
            raise ConfigError('rate_gain', 'must be in [0, 1) (1: the fleet could settle at '
                              'any pace)', self.rate_gain)
        if not (math.isfinite(self.lag_stop) and self.lag_stop > self.lag_tolerance):
            raise ConfigError('lag_stop', f'must exceed lag_tolerance={self.lag_tolerance:g}',
                              self.lag_stop)


@dataclass(frozen=True)
class Report:
    """The last thing heard from a neighbour: theta [s], its rate, when it was sent [s]."""

    theta: float
    theta_dot: float
    sent_time: float
    holding: bool = False


@dataclass(frozen=True)
class Estimate:
    """A fresh neighbour at the step: theta_hat now and one step ahead, its reference position
    (None when its path is not known)."""

    theta: float
    theta_next: float
    position: tuple[float, float, float] | None


def extrapolate(report: Report, t: float, relax: float, brake: float | None = None) -> float:
    """theta_hat_l(t): the report carried forward at its own rate, which relaxes towards the
    plan's pace 1 with time constant ``relax`` (s):

        theta_hat = theta_l + a + (w_l - 1) T (1 - exp(-a / T)),   a = t - t_l

    A vehicle that reported it was holding is expected to stop as the law stops it, braking
    from its reported rate at ``brake`` (theta's deceleration, 1/s: accel_max over the speed of
    its path), and to stay put until it says otherwise (without ``brake``: at its reported rate
    for up to ``relax``); one that reported the plan's pace goes on at it."""
    a = max(0.0, t - report.sent_time)
    if report.holding:      # it said it is holding: it stops, and stays put
        if brake is None or brake <= 0.0:
            return report.theta + report.theta_dot * min(a, relax)
        a = min(a, report.theta_dot / brake)
        return report.theta + report.theta_dot * a - 0.5 * brake * a * a
    return report.theta + a + (report.theta_dot - 1.0) * relax * -math.expm1(-a / relax)


def is_fresh(p: ConsensusParams, report: Report, t: float) -> bool:
    """Whether ``report`` is at most ``age_limit`` seconds old at time ``t`` [s] (1e-9 s slack)."""
    return t - report.sent_time <= p.age_limit + 1e-9


def lag_gate(p: ConsensusParams, lag: float) -> float:
    """1 for lag <= lag_tolerance, 0 for lag >= lag_stop, linear between."""
    if lag <= p.lag_tolerance:
        return 1.0
    if lag >= p.lag_stop:
        return 0.0
    return (p.lag_stop - lag) / (p.lag_stop - p.lag_tolerance)


@dataclass(frozen=True)
class StepResult:
    """One consensus step. theta_dot holds over [t, t + dt); theta_next = theta(t + dt)."""

    theta_next: float
    theta_dot: float
    theta_ddot: float
    command: float            # u_k after clipping, the lag gate and a hold
    gradient: float           # G_k
    lag_factor: float         # the lag gate g
    capped: bool              # bound 3 braked the step
    neighbours: int           # fresh neighbours that steered


def step(p: ConsensusParams, *, theta: float, theta_dot_prev: float, dt: float,
         ref_position, tangent, estimates: Sequence[Estimate], lag: float,
         theta_end: float = math.inf, holding: bool = False,
         progress: float | None = None) -> StepResult:
    """Advance theta_k by one step of ``dt`` seconds (pure function).

    ``ref_position`` and ``tangent`` are r_k(theta) and dr_k/dtheta (3-sequences, m and m/s);
    ``estimates`` the fresh neighbours; ``lag`` how far (m) the vehicle is behind its
    reference; ``progress`` the theta of where the vehicle really is (theta less its
    along-track lag, what it reports), which is what it compares with its neighbours'
    reports (theta itself when not given).
    """
    G = 0.0
    bound = math.inf
    pot = p.potential
    mine = theta if progress is None else progress
    pace = 1.0
    if estimates and p.rate_gain > 0.0:
        rates = [(e.theta_next - e.theta) / dt for e in estimates]
        off = sum(rates) / len(rates) - 1.0
        # a packet carries the rate to 1e-4: a neighbour within that of the plan's pace is at
        # it (else the rounding would be a rest point: 1 + kappa (q(w) - 1) = w near 1)
        if abs(off) > RATE_QUANTUM:
            pace = 1.0 + p.rate_gain * off
    for est in estimates:
        if est.position is not None:
            G += gradient(pot, mine, est.theta, ref_position, est.position, tangent)
        else:
            G += pot.sync_weight * (mine - est.theta)
        bound = min(bound, est.theta_next + p.max_lead)
    s = max(-1.0, min(1.0, G / p.epsilon))
    correction = p.beta * G + p.delta_c * s
    speed = math.sqrt(sum(c * c for c in tangent))
    a = p.accel_max / speed if speed > 1e-6 else math.inf       # theta's acceleration limit
    # never ask much more of a rate change than could be undone before the gap G closes: twice
    # the braking curve sqrt(2 a |G|) of a double integrator (module docstring)
    correction = math.copysign(min(abs(correction), 2.0 * math.sqrt(2.0 * a * abs(G))),
                               correction)
    u = max(0.0, min(p.theta_dot_max, pace - correction))
    g = lag_gate(p, lag)
    u = 0.0 if holding else u * g
    capped = mine + u * dt > bound
    if capped:        # ahead of a neighbour by max_lead: brake (as hard as the hull allows)
        u = 0.0
    lag_rate = min(1.0, dt / p.tau) if p.tau > 0.0 else 1.0
    decel = p.accel_max if holding else p.lag_decel if g < 1.0 else p.decel_max
    brake = max(a, decel / speed) if speed > 1e-6 else math.inf
    change = max(-brake * dt, min(a * dt, lag_rate * (u - theta_dot_prev)))
    theta_dot = max(0.0, theta_dot_prev + change)
    theta_next = theta + theta_dot * dt
    if theta_next > theta_end:
        theta_next = max(theta, theta_end)
        theta_dot = (theta_next - theta) / dt
    return StepResult(theta_next, theta_dot, (theta_dot - theta_dot_prev) / dt, u, G, g, capped,
                      len(estimates))
