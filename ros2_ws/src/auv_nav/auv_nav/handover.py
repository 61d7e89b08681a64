"""The hand-over of the filter's corrections to the flying nodes (pure, no rclpy).

A fix moves the filter's position estimate at once, by up to a few metres; published as it
is, the jump is a step in every controller's error and in its thrust. :class:`Handover` hands
each correction over gradually instead. It splits the filter's change of position from one
step to the next into the motion its own velocity estimate explains (the trapezoid of
J(psi) nu over the step, the filter's prediction) and the rest, the correction; it holds the
corrections not yet handed over in an offset c, and publishes p = x - c, with c decaying as
exp(-t / tau)::

    c(k) = exp(-dt / tau) * (c(k-1) + x(k) - x(k-1) - motion(k))

So the published position moves with the vehicle, and a correction Delta reaches it as
Delta (1 - exp(-t / tau)): a step of at most |c| dt / tau instead of Delta. The offset is
a known displacement from the filter's estimate, so the published covariance carries it:
P + c c^T, which keeps the truth inside the published ellipsoid as often as inside the
filter's. Heading, velocity and depth pass unchanged: the AHRS and the depth sensor
correct them every sample, in steps far below their noise.

The filter itself never sees the published estimate: it fuses on its own state, so the
hand-over adds lag to what the flying nodes read, never error to the filter.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from auv_common.errors import ParameterError
from auv_nav.ekf import Estimate


def _ground_velocity(est: Estimate) -> tuple[float, float, float]:
    # J(psi) nu: the body velocity over the ground in map_ned [m/s]
    u, v, w = (float(a) for a in est.velocity[:3])
    c, s = math.cos(est.yaw), math.sin(est.yaw)
    return u * c - v * s, u * s + v * c, w


class Handover:
    """Publishes a filter's estimates with each position correction spread over ``tau``.

    Parameters
    ----------
    tau : float
        Time constant of the hand-over [s], >= 0; 0 passes every correction at once (the
        filter's estimate itself).
    dt : float
        Lockstep period [s], > 0.

    Raises
    ------
    ParameterError
        For a negative or non-finite ``tau`` (key ``handover``) or a non-positive ``dt``.
    """

    def __init__(self, tau: float, dt: float):
        if not (math.isfinite(tau) and tau >= 0):
            raise ParameterError('handover', 'must be a number of seconds >= 0', tau)
        if not (math.isfinite(dt) and dt > 0):
            raise ParameterError('dt', 'must be a positive number of seconds', dt)
        self.tau = float(tau)
        self.dt = float(dt)
        self.decay = math.exp(-dt / tau) if tau > 0 else 0.0
        self.offset = np.zeros(3)
        self._last: Estimate | None = None

    def __call__(self, est: Estimate) -> Estimate:
        """The estimate to publish for the filter's ``est`` of the next step.

        Returns
        -------
        Estimate
            ``est`` with its position less the offset and the offset's outer product added
            to its position covariance; ``est`` itself while nothing is held back (``tau`` 0,
            the first step).
        """
        last, self._last = self._last, est
        if last is None or self.decay == 0.0:
            return est
        h = 0.5 * (est.t_ns - last.t_ns) * 1e-9
        v0, v1 = _ground_velocity(last), _ground_velocity(est)
        c = self.offset
        for i in range(3):
            moved = float(est.position[i]) - float(last.position[i]) - h * (v0[i] + v1[i])
            c[i] = self.decay * (c[i] + moved)
        cov = est.pose_cov.copy()
        cov[:3, :3] += np.outer(c, c)
        return replace(est, position=est.position - c, pose_cov=cov)
