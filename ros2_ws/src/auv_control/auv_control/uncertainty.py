"""How wrong the equivalent control may be, the switching gain chosen against it, and eq. 32 then.

The equivalent control (eq. 24) inverts the nominal model, while the vehicle flown is a plant
whose mass, added mass and damping are scaled by factors in [1 - X, 1 + X]
(``auv_sim.params.scaled``), possibly in a current the controller does not know. Per body axis,
with b = b_eq + b_sw the acceleration the law commands (b_eq from the equivalent control,
b_sw = J^T (-c s - K sat(s / phi)) from the switching term) and R = diag(m_model / m_plant):

    nu_dot = R b + delta,
    delta = (f_model(nu) - f_plant(nu - nu_c)) / m_plant + [r v_c, -r u_c, 0, 0]

where f = C(nu) nu + D(nu) nu + g (``auv_sim.dynamics.hydro_forces``, called here, not copied)
and the last term is the body-frame turn of the current, as ``auv_sim.dynamics`` integrates it.
So the surface obeys

    s_dot = -A (c s + K sat(s / phi)) + d,   A = J R J^T,   d = J ((R - I) b_eq + delta),

and every component, outside its layer,

    d|s_i|/dt <= -mu_i (c_i |s_i| + K_i) + D_i.

mu_i is the least share of a commanded acceleration the plant delivers: R's entry at the heaviest
corner for z and yaw; for x and y the lesser of R_11, R_22 less |R_11 - R_22| / 2, the part of
J R J^T off the diagonal that the heading mixes in when the mass and added-mass factors differ
(with it the inequality holds for the larger of |s_x|, |s_y|, the gains of x and y being equal).
D_i is the largest |d_i| over the operating :class:`Envelope`; x and y share the norm of the
body (u, v) error, since the heading can turn it into either. Hence:

* the switching gain that keeps the reaching condition with a margin eta (eq. 30, robustly):
  ``K_i >= (D_i + eta_i) / mu_i`` (:func:`switching_gain`);
* eq. 32 for every plant in the box: the reaching law holds with c' = mu c and K' = mu K - D,
  so ``t_r = ln(1 + c' |s0| / K') / c'`` (infinite when K' <= 0: no guarantee), and the layer
  is entered by ``ln((|s0| + K'/c') / (phi + K'/c')) / c'`` (:func:`robust_reaching_time`,
  :func:`robust_layer_entry_time`). With X = 0 and no current, mu = 1, D = 0: eqs. 31-32;
* once inside, the layer is invariant while mu (K + c phi) > D.

What the bound leaves out: the actuator limits (a clipped component voids eq. 32, as in
``smc``) and motion outside the envelope. The shipped gains (``SmcGains``) are chosen for
:data:`DESIGN_MISMATCH` over the default envelope in still water: the current is rejected by
the layer's linear gain c + K/phi, not covered by K, because its worst case at cruise (the
Munk moment and the sway drag of a cross-current) would ask more surge than the actuator has
(README, "Gains").
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from auv_control.errors import GainError
from auv_control.smc import SmcGains
from auv_sim.dynamics import hydro_forces
from auv_sim.params import VehicleParams, scaled

Vector4 = tuple[float, float, float, float]

#: The plant mismatch the shipped switching gains are chosen for: every factor within +-20 %.
DESIGN_MISMATCH = 0.2
#: The margin eta of the reaching condition they keep at that mismatch [m/s^2 x3, rad/s^2].
DESIGN_MARGIN: Vector4 = (0.005, 0.005, 0.005, 0.01)


def _nonnegative4(name: str, value) -> Vector4:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise GainError(name, 'must be 4 numbers', value) from None
    if len(out) != 4 or not all(math.isfinite(v) and v >= 0 for v in out):
        raise GainError(name, 'must be 4 finite numbers >= 0', value)
    return (out[0], out[1], out[2], out[3])


@dataclass(frozen=True)
class Envelope:
    """The motion a bound holds for, each entry a bound on a magnitude.

    velocity: |u|, |v|, |w| [m/s] and |r| [rad/s] over ground (what the controller sees);
    current: horizontal current speed [m/s]; acceleration: |b_eq| per body axis, what the
    equivalent control commands [m/s^2, m/s^2, m/s^2, rad/s^2].

    The defaults are the cruise the gains are designed for: 1.5 m/s, the missions' nominal
    speed; 0.15 m/s of sway, a turn's side-slip (the tracking bench's reaches 0.14); 0.9 m/s of
    heave, the paper's 35 degree descent at 1.5 m/s (vehicle.yaml; heave is decoupled from the
    other axes in this model, so it costs them nothing); 0.06 rad/s, the tracking bench's
    0.05 rad/s turn with its overshoot; still water (see the module docstring); 0.05 m/s^2,
    the references' body accelerations (the bench's speed-up asks 0.047).
    """

    velocity: Vector4 = (1.5, 0.15, 0.9, 0.06)
    current: float = 0.0
    acceleration: Vector4 = (0.05, 0.05, 0.05, 0.05)

    def __post_init__(self):
        object.__setattr__(self, 'velocity', _nonnegative4('velocity', self.velocity))
        object.__setattr__(self, 'acceleration',
                           _nonnegative4('acceleration', self.acceleration))
        try:
            current = float(self.current)
        except (TypeError, ValueError):
            raise GainError('current', 'must be a speed [m/s]', self.current) from None
        if not (math.isfinite(current) and current >= 0):
            raise GainError('current', 'must be a finite speed >= 0 [m/s]', self.current)
        object.__setattr__(self, 'current', current)


@dataclass(frozen=True)
class UncertaintyBound:
    """What the switching term must overcome, per surface component [x, y, z, yaw].

    mismatch: X, the plant's factors in [1 - X, 1 + X]; mu (4,): the least share of a commanded
    acceleration a plant in the box delivers (1 for the model itself); d (4,): the largest
    |d_i| [m/s^2, m/s^2, m/s^2, rad/s^2] over the envelope.
    """

    mismatch: float
    mu: np.ndarray
    d: np.ndarray


def corners(mismatch: float) -> list[tuple[float, float, float]]:
    """The corners (mass, added mass, damping) of the factor box +-``mismatch`` (a fraction):
    8 of them, or the model itself for 0."""
    if not (isinstance(mismatch, int | float) and math.isfinite(mismatch)
            and 0.0 <= mismatch < 1.0):
        raise GainError('mismatch', 'must be a fraction in [0, 1)', mismatch)
    if mismatch == 0.0:
        return [(1.0, 1.0, 1.0)]
    lo, hi = 1.0 - mismatch, 1.0 + mismatch
    return [(a, b, c) for a, b, c in itertools.product((lo, hi), repeat=3)]


def _masses(p: VehicleParams) -> np.ndarray:
    return np.array([p.m11, p.m22, p.m33, p.m44])


def _axis(bound: float, n: int) -> np.ndarray:
    return np.linspace(-bound, bound, n) if bound > 0 else np.zeros(1)


def model_error_bound(params: VehicleParams, mismatch: float,
                      envelope: Envelope | None = None, *, points: int = 9
                      ) -> UncertaintyBound:
    """mu and D of the module docstring for every plant within +-``mismatch`` of ``params``.

    d is linear-fractional in each factor, so its extremes over the box lie at the 8 corners.
    Over the velocities it is searched on a grid of ``points`` per axis (the cross terms |v| v
    and |v| r have interior extremes a corner search would miss), the current over 12 headings
    at half and full speed. (R - I) b_eq is taken at its worst sign on every axis.
    """
    env = envelope or Envelope()
    m_model = _masses(params)
    u, v, w, r = (a.reshape(-1, 1) for a in np.meshgrid(
        *(_axis(b, points) for b in env.velocity), indexing='ij'))
    if env.current > 0:
        heading = np.linspace(0.0, 2 * math.pi, 12, endpoint=False)
        speed = np.array([[0.5], [1.0]]) * env.current
        uc, vc = (speed * np.cos(heading)).reshape(1, -1), (speed * np.sin(heading)).reshape(1, -1)
    else:
        uc = vc = np.zeros((1, 1))
    f_model = hydro_forces(params, u, v, w, r)
    acc = np.asarray(env.acceleration)
    mu = np.full(4, np.inf)
    d = np.zeros(4)
    for mass, added, damping in corners(mismatch):
        plant = scaled(params, mass=mass, added_mass=added, damping=damping)
        m_plant = _masses(plant)
        ratio = m_model / m_plant
        f_plant = hydro_forces(plant, u - uc, v - vc, w, r)
        delta = [(f_model[i] - f_plant[i]) / m_plant[i] for i in range(4)]
        delta[0] = delta[0] + r * vc
        delta[1] = delta[1] - r * uc
        feed = np.abs(ratio - 1.0) * acc
        horizontal = np.hypot(np.abs(delta[0]) + feed[0], np.abs(delta[1]) + feed[1])
        d = np.maximum(d, [np.max(horizontal), np.max(horizontal),
                           np.max(np.abs(delta[2])) + feed[2],
                           np.max(np.abs(delta[3])) + feed[3]])
        mu_xy = min(ratio[0], ratio[1]) - abs(ratio[0] - ratio[1]) / 2
        mu = np.minimum(mu, [mu_xy, mu_xy, ratio[2], ratio[3]])
    return UncertaintyBound(mismatch=float(mismatch), mu=mu, d=d)


def switching_gain(bound: UncertaintyBound, eta=DESIGN_MARGIN) -> np.ndarray:
    """The least K (4,) [m/s^2, m/s^2, m/s^2, rad/s^2] with d|s_i|/dt <= -eta_i outside the
    layer for every plant within ``bound``: (D + eta) / mu."""
    return (bound.d + np.asarray(eta, dtype=float)) / bound.mu


def _robust_rates(gains: SmcGains, bound: UncertaintyBound) -> tuple[np.ndarray, np.ndarray]:
    """c' = mu c and K' = mu K - D: the reaching law every plant in the box is sure to obey."""
    return bound.mu * np.asarray(gains.c), bound.mu * np.asarray(gains.k) - bound.d


def robust_reaching_time(gains: SmcGains, bound: UncertaintyBound, s0) -> np.ndarray:
    """Eq. 32 for every plant within ``bound``: time [s] by which |s_i| reaches 0 from |s0_i|,
    (4,); inf where mu K <= D (these gains guarantee nothing against that uncertainty)."""
    s0 = np.abs(np.asarray(s0, dtype=float))
    c, k = _robust_rates(gains, bound)
    with np.errstate(divide='ignore', invalid='ignore'):
        t = np.log1p(c * s0 / k) / c
    return np.where(s0 == 0, 0.0, np.where(k > 0, t, np.inf))


def robust_layer_entry_time(gains: SmcGains, bound: UncertaintyBound, s0) -> np.ndarray:
    """Time [s] by which |s_i| is within phi_i for every plant within ``bound``, (4,): 0 when
    already inside, inf where mu K <= D; never later than :func:`robust_reaching_time`."""
    s0 = np.abs(np.asarray(s0, dtype=float))
    c, k = _robust_rates(gains, bound)
    phi = np.asarray(gains.phi)
    with np.errstate(divide='ignore', invalid='ignore'):
        t = np.log((s0 + k / c) / (phi + k / c)) / c
    return np.where(s0 <= phi, 0.0, np.where(k > 0, t, np.inf))
