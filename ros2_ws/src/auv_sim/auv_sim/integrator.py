"""Fixed-step integration: classic 4th-order Runge-Kutta, and one vehicle step built on it.

The model (`dynamics.py`) knows nothing about time stepping; the simulator node holds the state
and calls `vehicle_step` once per lockstep step, with tau and the current held constant over the
step (zero-order hold, as a sampled controller delivers them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .dynamics import state_derivative
from .kinematics import wrap_angle
from .params import VehicleParams


def rk4_step(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float) -> np.ndarray:
    """One classic RK4 step of x' = f(x) with step h; local error O(h^5), global O(h^4)."""
    k1 = f(x)
    k2 = f(x + (0.5 * h) * k1)
    k3 = f(x + (0.5 * h) * k2)
    k4 = f(x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


@dataclass(frozen=True)
class VehicleState:
    """eta = [x, y, z, psi] in map_ned [m, m, m, rad], nu = [u, v, w, r] body [m/s, rad/s]."""

    eta: np.ndarray
    nu: np.ndarray


def vehicle_step(p: VehicleParams, eta, nu, tau, h: float,
                 current_ned=(0.0, 0.0, 0.0)) -> VehicleState:
    """Advance the vehicle by h seconds under constant tau [N, N, N, N m] and current [m/s].

    tau is applied as given (saturate first); psi of the result is wrapped to (-pi, pi].
    """
    tau = tuple(float(t) for t in tau)
    current = tuple(float(c) for c in current_ned)
    x = np.concatenate([np.asarray(eta, dtype=float), np.asarray(nu, dtype=float)])
    x = rk4_step(lambda s: state_derivative(p, s, tau, current), x, h)
    x[3] = wrap_angle(float(x[3]))
    return VehicleState(eta=x[:4], nu=x[4:])
