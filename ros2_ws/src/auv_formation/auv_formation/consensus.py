"""Consensus on the path parameters theta_k (paper eq. 40) with a virtual leader, bounded.

theta_k is vehicle k's nominal time along its own smoothed path (the stamps of ``/<ns>/path``).
The virtual leader advances at theta_dot = 1; every vehicle knows that rate, so eq. 40 becomes

    u_k = 1 - beta G_k - delta_c sat(G_k / epsilon),   G_k = sum_{l in N_k} d alpha_kl / d theta_k

(sat: the sgn of eq. 40 with a boundary layer of width epsilon). What vehicle k knows of a
neighbour l is its last report (theta_l, sent time t_l, reference position and velocity),
extrapolated at the nominal rate (the group is assumed to go on at the virtual leader's pace):

    theta_hat_l(t) = theta_l + (t - t_l),   r_hat_l(t) = r_l + v_l (t - t_l)

A report older than ``age_limit`` seconds is stale: it no longer enters G_k (old news must not
steer), but its extrapolation still bounds progress (bound 3 below), so a vehicle that hears
nothing goes on at no more than the nominal pace of what it last heard.
Progress is bounded three ways, so a vehicle cannot run away from the group:

1. u_k is clipped to [0, theta_dot_max] (theta never runs backwards);
2. u_k is scaled by a lag gate g in [0, 1]: g = 1 while the vehicle lags its reference along
   the path by at most ``lag_tolerance`` metres, falling linearly to 0 at ``lag_stop`` (the
   feedback from the vehicle's actual progress: the group waits for a slow vehicle, because its
   theta stops and the consensus holds the others);
3. theta_k(t + dt) <= min_l theta_hat_l(t + dt) + max_lead, and theta_k <= theta_end.

theta_dot follows u_k through a first-order lag of time constant ``tau`` (tau = 0: none), so the
reference velocity r'(theta) theta_dot is continuous in time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from auv_common.checks import require
from auv_formation.errors import ConfigError
from auv_formation.potential import PotentialParams, gradient


@dataclass(frozen=True)
class ConsensusParams:
    """Gains and bounds of the consensus law. Times in seconds, distances in metres.

    beta: gain on the potential gradient (eq. 40), 1/s.
    delta_c: gain of the sgn term (eq. 40), dimensionless rate.
    epsilon: boundary layer of the sgn term, in units of G (s).
    theta_dot_max: upper bound of theta_dot (vehicle speed / nominal speed).
    max_lead: how far theta_k may run ahead of any neighbour's estimate, s.
    age_limit: how long a neighbour's last report steers the consensus, s.
    tau: time constant of the theta_dot lag, s (0 disables it).
    lag_tolerance, lag_stop: along-path lag (m) where the lag gate starts / reaches 0.
    """

    beta: float = 0.1
    delta_c: float = 0.1
    epsilon: float = 0.5
    theta_dot_max: float = 1.5
    max_lead: float = 5.0
    age_limit: float = 5.0
    tau: float = 0.5
    lag_tolerance: float = 3.0
    lag_stop: float = 10.0
    potential: PotentialParams = field(default_factory=PotentialParams)

    def __post_init__(self):
        require(self, non_negative=('beta', 'delta_c', 'tau'),
                positive=('epsilon', 'theta_dot_max', 'max_lead', 'age_limit', 'lag_tolerance'),
                error=ConfigError)
        if self.theta_dot_max < 1.0:
            raise ConfigError('theta_dot_max', 'must be at least 1 (the virtual leader rate)',
                              self.theta_dot_max)
        if not (math.isfinite(self.lag_stop) and self.lag_stop > self.lag_tolerance):
            raise ConfigError('lag_stop', f'must exceed lag_tolerance={self.lag_tolerance:g}',
                              self.lag_stop)


@dataclass(frozen=True)
class Report:
    """The last thing heard from a neighbour. Positions (3-tuples, m) may be None (unknown)."""

    theta: float
    sent_time: float                              # s
    ref_position: tuple[float, float, float] | None = None
    ref_velocity: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Estimate:
    theta: float
    position: tuple[float, float, float] | None
    fresh: bool                                   # report no older than age_limit


def estimate(p: ConsensusParams, report: Report, t: float) -> Estimate:
    """A neighbour's theta and reference position at time ``t``, extrapolated (see module)."""
    a = max(0.0, t - report.sent_time)
    pos = None
    if report.ref_position is not None:
        r, v = report.ref_position, report.ref_velocity or (0.0, 0.0, 0.0)
        pos = (r[0] + v[0] * a, r[1] + v[1] * a, r[2] + v[2] * a)
    return Estimate(report.theta + a, pos, a <= p.age_limit + 1e-9)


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
    command: float            # u_k after clipping and the lag gate
    gradient: float           # G_k
    lag_factor: float         # the lag gate g
    capped: bool              # bound 3 limited the step


def step(p: ConsensusParams, *, theta: float, theta_dot_prev: float, t: float, dt: float,
         ref_position, tangent, reports: Sequence[Report], lag: float,
         theta_end: float = math.inf) -> StepResult:
    """Advance theta_k by one step of ``dt`` seconds from time ``t`` (pure function).

    ``ref_position`` and ``tangent`` are r_k(theta) and dr_k/dtheta (3-sequences, m and m/s);
    ``lag`` is how far (m) the vehicle is behind its reference along the tangent.
    """
    G = 0.0
    bound = math.inf
    pot = p.potential
    for rep in reports:
        est = estimate(p, rep, t)
        if est.fresh:
            if est.position is not None:
                G += gradient(pot, theta, est.theta, ref_position, est.position, tangent)
            else:
                G += pot.sync_weight * (theta - est.theta)
        ahead = estimate(p, rep, t + dt).theta + p.max_lead
        bound = min(bound, ahead)
    s = max(-1.0, min(1.0, G / p.epsilon))
    u = 1.0 - p.beta * G - p.delta_c * s
    u = max(0.0, min(p.theta_dot_max, u))
    g = lag_gate(p, lag)
    u *= g
    lag_rate = min(1.0, dt / p.tau) if p.tau > 0.0 else 1.0
    theta_dot = theta_dot_prev + lag_rate * (u - theta_dot_prev)
    theta_next = theta + theta_dot * dt
    limit = min(bound, theta_end)
    capped = False
    if theta_next > limit:
        theta_next = max(theta, limit)
        theta_dot = (theta_next - theta) / dt
        capped = True
    return StepResult(theta_next, theta_dot, (theta_dot - theta_dot_prev) / dt, u, G, g, capped)
