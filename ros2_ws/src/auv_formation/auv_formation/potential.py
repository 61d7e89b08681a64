"""Potential functions alpha_kl of the consensus law (paper section 4, conditions i-iv).

The paper writes alpha_kl as a function of |theta_k - theta_l| and asks for (i) a minimum at the
desired spacing d_kl, (ii) alpha -> inf as the two close in, (iii) alpha -> inf as they approach
the communication range H (and no force beyond it), (iv) alpha_kk = a. Here theta is the nominal
time along each vehicle's own path, so the desired spacing in theta is 0 (synchronised) while
closing in and losing range are physical: rho_kl = |r_k(theta_k) - r_l(theta_l)| is the distance
between the two references. We use

    alpha_kl = (w/2) (theta_k - theta_l)^2 + k_s phi_s(rho_kl) + k_H phi_H(rho_kl)

    phi_s(rho) = (1/(rho - rho_c) - 1/(rho_a - rho_c))^2   for rho_c < rho < rho_a, else 0
    phi_H(rho) = (1/(H - rho) - 1/(H - rho_b))^2           for rho_b < rho < H,     else 0

with rho_c the collision distance (ii), rho_a = rho_c + separation_margin where the repulsion
starts, rho_b = H - range_margin where the range term starts. Both terms are C1 (value and slope
vanish at rho_a and rho_b), so alpha is differentiable; for rho_c < rho_a <= rho <= rho_b < H it
is the sync term alone, whose minimum 0 is at theta_k = theta_l: where the synchronised paths put
the vehicles (i; after the rendezvous rho_kl = d_kl = |offset_k - offset_l|). For numerical
safety rho is clipped to [rho_c + clip, H - clip] before the singular terms are evaluated, so the
values stay finite (large) and the slopes keep their sign. The range slope is zero for rho >= H
(the link is gone). alpha_kk = a (iv) is a constant and adds no force.

The gradient with respect to theta_k used by eq. 40 is

    d alpha_kl / d theta_k = w (theta_k - theta_l)
        + (k_s phi_s'(rho) + k_H phi_H'(rho)) (r_k - r_l) . r_k'(theta_k) / rho

where r_k' = dr_k/dtheta_k is the tangent of the vehicle's own reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auv_common.checks import require
from auv_formation.errors import ConfigError


@dataclass(frozen=True)
class PotentialParams:
    """Shape of alpha_kl. Distances in metres, theta in seconds.

    sync_weight: w, weight of the synchronisation term (1/s^2 scale of alpha).
    collision_distance: rho_c, singular distance of the repulsion (ii), m.
    separation_margin: rho_a - rho_c, width of the repulsion zone, m.
    separation_gain: k_s.
    comm_range: H, communication range (iii), m.
    range_margin: H - rho_b, width of the range-keeping zone, m.
    range_gain: k_H.
    self_value: a, the constant alpha_kk (iv).
    clip: distance kept from each singularity when evaluating, m.
    """

    sync_weight: float = 1.0
    collision_distance: float = 10.0
    separation_margin: float = 2.0
    separation_gain: float = 1.0
    comm_range: float = 250.0
    range_margin: float = 20.0
    range_gain: float = 1.0
    self_value: float = 1.0
    clip: float = 0.05

    def __post_init__(self):
        require(self, positive=('sync_weight', 'separation_margin', 'comm_range',
                                'range_margin', 'self_value', 'clip'),
                non_negative=('collision_distance', 'separation_gain', 'range_gain'),
                error=ConfigError)
        if self.clip >= min(self.separation_margin, self.range_margin):
            raise ConfigError('clip', 'must be below separation_margin and range_margin',
                              self.clip)
        if self.separation_active >= self.range_active:
            raise ConfigError('comm_range', f'must leave room between the repulsion zone (up to '
                              f'{self.separation_active:g} m) and the range zone (from H - '
                              f'range_margin)', self.comm_range)

    @property
    def separation_active(self) -> float:
        """rho_a: the repulsion acts below this distance, m."""
        return self.collision_distance + self.separation_margin

    @property
    def range_active(self) -> float:
        """rho_b: the range term acts above this distance, m."""
        return self.comm_range - self.range_margin


def separation_term(p: PotentialParams, rho: float) -> tuple[float, float]:
    """phi_s(rho) and d phi_s / d rho (unscaled by k_s)."""
    ra = p.separation_active
    if rho >= ra:
        return 0.0, 0.0
    g = max(rho, p.collision_distance + p.clip) - p.collision_distance
    u = 1.0 / g - 1.0 / p.separation_margin
    return u * u, -2.0 * u / (g * g)


def range_term(p: PotentialParams, rho: float) -> tuple[float, float]:
    """phi_H(rho) and d phi_H / d rho (unscaled by k_H); slope 0 beyond H."""
    rb = p.range_active
    if rho <= rb:
        return 0.0, 0.0
    if rho >= p.comm_range:
        g = p.clip
        u = 1.0 / g - 1.0 / p.range_margin
        return u * u, 0.0
    g = max(p.comm_range - rho, p.clip)
    u = 1.0 / g - 1.0 / p.range_margin
    return u * u, 2.0 * u / (g * g)


def alpha(p: PotentialParams, dtheta: float, rho: float) -> float:
    """alpha_kl for theta_k - theta_l = ``dtheta`` (s) and reference distance ``rho`` (m)."""
    s, _ = separation_term(p, rho)
    r, _ = range_term(p, rho)
    return 0.5 * p.sync_weight * dtheta * dtheta + p.separation_gain * s + p.range_gain * r


def alpha_self(p: PotentialParams) -> float:
    """alpha_kk = a (condition iv)."""
    return p.self_value


def distance_slope(p: PotentialParams, rho: float) -> float:
    """d alpha_kl / d rho: the physical part of the gradient (1/m scale)."""
    return (p.separation_gain * separation_term(p, rho)[1]
            + p.range_gain * range_term(p, rho)[1])


def gradient(p: PotentialParams, theta_k: float, theta_l: float, r_k, r_l, tangent_k) -> float:
    """d alpha_kl / d theta_k (see the module docstring); plain floats, 3-sequences in metres."""
    g = p.sync_weight * (theta_k - theta_l)
    dx = r_k[0] - r_l[0]
    dy = r_k[1] - r_l[1]
    dz = r_k[2] - r_l[2]
    rho = math.sqrt(dx * dx + dy * dy + dz * dz)
    if rho <= p.separation_active or rho >= p.range_active:
        slope = distance_slope(p, rho)
        if slope != 0.0 and rho > 1e-12:
            g += slope * (dx * tangent_k[0] + dy * tangent_k[1] + dz * tangent_k[2]) / rho
    return g
