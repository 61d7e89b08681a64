"""4-DOF AUV dynamics after the paper's eqs. 3-8 with Table 2: M nu_dot + C nu + D nu + g = tau.

Degrees of freedom surge, sway, heave, yaw: nu = [u, v, w, r] (body), eta = [x, y, z, psi]
(map_ned), tau = [X, Y, Z, N]. Roll and pitch are zero (the paper's assumptions: centres of
gravity and buoyancy aligned, horizontal stability; body origin at the centre of gravity, r_g = 0).

* M (eq. 4) = M_RB + M_A = diag(m - X_udot, m - Y_vdot, m - Z_wdot, I_z - N_rdot).
* C(nu) (eq. 5) = C_RB(nu) + C_A(nu), both skew-symmetric (Fossen 2011's rigid-body and
  added-mass forms). The added-mass part is written with Table 2's X_vr, which equals -Y_vdot:
  it yields X_vr v r in surge, X_udot u r in sway and the Munk moment -(X_vr + X_udot) u v in yaw.
* D(nu) (eq. 6): every damping and cross term of Table 2 (quadratic, no linear terms are given):
  X = X_uu |u| u,   Y = Y_vv |v| v + Y_uv |u| v + Y_ur |u| r,   Z = Z_ww |w| w,
  N = N_rr |r| r + N_vv |v| v + N_ur |u| r + N_vr |v| r     (the forces are -D(nu) nu).
  Two departures from a literal reading, both so that D is dissipative for every nu (eq. 18
  needs D > 0): the lift-like terms use |u| (identical for forward motion, dissipative in
  reverse), and N_vr multiplies |v| r (Fossen's cross-flow form N_|v|r): a plain v r term would
  break port-starboard symmetry and inject energy when v and r are both negative.
* g(eta) (eq. 7) in 4 DOF: only heave remains, -(W - B); zero for the paper's neutral vehicle.
* Ocean current (Fossen 2011, relative-velocity form; current irrotational, constant in map_ned):
  hydrodynamic terms act on the relative velocity nu_r = nu - nu_c with
  nu_c = [R_z(psi)^T V_c, 0], and nu_dot = nu_r_dot + nu_c_dot, nu_c_dot = [r v_c, -r u_c, 0, 0].

The public matrix functions document the model and serve tests; `nu_dot` and `hydro_forces`
compute the same quantities with scalar arithmetic because they run every step.
"""

from __future__ import annotations

import math

import numpy as np

from .params import VehicleParams

_ZERO3 = (0.0, 0.0, 0.0)


def mass_matrix(p: VehicleParams) -> np.ndarray:
    """M = M_RB + M_A of eq. 4, (4, 4) in [kg, kg, kg, kg m^2]."""
    return np.diag([p.m11, p.m22, p.m33, p.m44])


def coriolis(p: VehicleParams, nu) -> np.ndarray:
    """C(nu) = C_RB(nu) + C_A(nu) of eq. 5, (4, 4); skew-symmetric."""
    u, v = float(nu[0]), float(nu[1])
    m = p.mass
    c = np.zeros((4, 4))
    c[0, 3] = -m * v - p.X_vr * v
    c[1, 3] = m * u - p.X_udot * u
    c[3, 0] = -c[0, 3]
    c[3, 1] = -c[1, 3]
    return c


def damping(p: VehicleParams, nu) -> np.ndarray:
    """D(nu) of eq. 6, (4, 4): the hydrodynamic damping force is -D(nu) nu."""
    au, av, aw, ar = (abs(float(x)) for x in nu)
    d = np.zeros((4, 4))
    d[0, 0] = -p.X_uu * au
    d[1, 1] = -(p.Y_vv * av + p.Y_uv * au)
    d[1, 3] = -p.Y_ur * au
    d[2, 2] = -p.Z_ww * aw
    d[3, 1] = -p.N_vv * av
    d[3, 3] = -(p.N_rr * ar + p.N_ur * au + p.N_vr * av)
    return d


def restoring(p: VehicleParams, eta=None) -> np.ndarray:
    """g(eta) of eq. 7 in 4 DOF, (4,) in [N, N, N, N m]: heave -(W - B), nothing else.

    With roll = pitch = 0 the metacentric moments of eq. 7 vanish and the heave term does not
    depend on eta; the argument is kept so the signature matches the paper's g(eta).
    """
    return np.array([0.0, 0.0, -p.net_weight, 0.0])


def kinetic_energy(p: VehicleParams, nu) -> float:
    """T = 1/2 nu^T M nu in joules (the kinetic part of the Lyapunov function of eq. 14)."""
    u, v, w, r = (float(x) for x in nu)
    return 0.5 * (p.m11 * u * u + p.m22 * v * v + p.m33 * w * w + p.m44 * r * r)


def hydro_forces(p: VehicleParams, u: float, v: float, w: float, r: float
                 ) -> tuple[float, float, float, float]:
    """C(nu) nu + D(nu) nu + g as four floats (what tau must supply to hold nu steady)."""
    au, av, aw, ar = abs(u), abs(v), abs(w), abs(r)
    m = p.mass
    cx = -(m + p.X_vr) * v * r
    cy = (m - p.X_udot) * u * r
    cn = (m + p.X_vr) * v * u - (m - p.X_udot) * u * v
    dx = -p.X_uu * au * u
    dy = -(p.Y_vv * av + p.Y_uv * au) * v - p.Y_ur * au * r
    dz = -p.Z_ww * aw * w
    dn = -p.N_vv * av * v - (p.N_rr * ar + p.N_ur * au + p.N_vr * av) * r
    return cx + dx, cy + dy, dz - p.net_weight, cn + dn


def generalized_forces(p: VehicleParams, eta, nu) -> np.ndarray:
    """C(nu) nu + D(nu) nu + g(eta), (4,) in [N, N, N, N m] (no current)."""
    return np.array(hydro_forces(p, float(nu[0]), float(nu[1]), float(nu[2]), float(nu[3])))


def body_current(psi: float, current_ned) -> tuple[float, float, float]:
    """nu_c: the map_ned current velocity [m/s] in the body frame (u_c, v_c, w_c)."""
    c, s = math.cos(psi), math.sin(psi)
    vx, vy, vz = current_ned
    return c * vx + s * vy, -s * vx + c * vy, float(vz)


def nu_dot(p: VehicleParams, eta, nu, tau, current_ned=_ZERO3) -> np.ndarray:
    """Body acceleration (4,) in [m/s^2, m/s^2, m/s^2, rad/s^2] from eqs. 3-8.

    ``current_ned`` is the water velocity [m/s] in map_ned (x, y, z), constant over the call;
    the hydrodynamic terms see the relative velocity nu - nu_c. ``tau`` is applied as given
    (saturation and the actuation mask are the simulator's business).
    """
    return np.array(_nu_dot(p, float(eta[3]), float(nu[0]), float(nu[1]), float(nu[2]),
                            float(nu[3]), tau, current_ned))


def _nu_dot(p: VehicleParams, psi, u, v, w, r, tau, current_ned):
    uc, vc, wc = body_current(psi, current_ned)
    fx, fy, fz, fn = hydro_forces(p, u - uc, v - vc, w - wc, r)
    return ((tau[0] - fx) / p.m11 + r * vc,
            (tau[1] - fy) / p.m22 - r * uc,
            (tau[2] - fz) / p.m33,
            (tau[3] - fn) / p.m44)


def state_derivative(p: VehicleParams, x, tau, current_ned=_ZERO3) -> np.ndarray:
    """d/dt of the state x = [eta, nu] (8,): [J(psi) nu, nu_dot]."""
    psi, u, v, w, r = float(x[3]), float(x[4]), float(x[5]), float(x[6]), float(x[7])
    c, s = math.cos(psi), math.sin(psi)
    du, dv, dw, dr = _nu_dot(p, psi, u, v, w, r, tau, current_ned)
    return np.array([c * u - s * v, s * u + c * v, w, r, du, dv, dw, dr])


def saturate(p: VehicleParams, tau) -> np.ndarray:
    """tau clipped to +-max_thrust and zeroed where the vehicle has no actuator, (4,)."""
    out = np.clip(np.asarray(tau, dtype=float), [-m for m in p.max_thrust], p.max_thrust)
    out[~np.asarray(p.actuated)] = 0.0
    return out
