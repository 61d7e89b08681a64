"""Kinematics of the 4-DOF vehicle: the yaw-only rotation J(eta) of eqs. 11-13, angle wrapping.

eta = [x, y, z, psi] in map_ned, nu = [u, v, w, r] in the body frame; eta_dot = J(psi) nu with
J = blockdiag(R_z(psi), 1, 1): the paper's R_1 of eq. 12 for the linear velocities and its
R_2 = I of eq. 13 for the yaw rate (roll and pitch are zero: horizontal stability).
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def rotation(psi: float) -> np.ndarray:
    """J(eta) of eqs. 11-13 reduced to [x, y, z, psi]: (4, 4), body -> map_ned."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0, 0.0],
                     [s, c, 0.0, 0.0],
                     [0.0, 0.0, 1.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


def eta_dot(eta, nu) -> np.ndarray:
    """World-frame rate of eta: J(psi) nu, (4,) in [m/s, m/s, m/s, rad/s]."""
    c, s = math.cos(eta[3]), math.sin(eta[3])
    return np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2], nu[3]])


def wrap_angle(angle):
    """Angle(s) in radians wrapped to (-pi, pi]; a float for a float, an array for an array."""
    if isinstance(angle, (float, int)):
        r = math.remainder(float(angle), TWO_PI)
        return math.pi if r <= -math.pi else r
    a = np.asarray(angle, dtype=float)
    w = np.remainder(a + math.pi, TWO_PI) - math.pi
    return np.where(w <= -math.pi, math.pi, w)
