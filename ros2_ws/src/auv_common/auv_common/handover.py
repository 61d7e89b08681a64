"""The hand-over of a navigation filter's corrections to what a vehicle steers by (pure).

A fix moves the filter's position estimate at once, by up to a few metres. The estimate goes
out on ``odom`` as it is: it is what the vehicle believes, what it tells the fleet and what it
places its sonar's detections with. Steered by as it is, the jump would be a step in the
controller's error and in its thrust, and in the consensus's lag. The controller and the
formation node therefore each hand the correction over gradually, the same way, from the same
odometry (so they steer by the same position): :class:`Handover` splits the change of the
believed position from one sample to the next into the motion the belief's own velocity
explains (the trapezoid of J(psi) nu over the interval) and the rest, the correction; it holds
the corrections not yet handed over in an offset c and steers by p = x - c, with c decaying
as exp(-t / tau)::

    c(k) = exp(-dt / tau) * (c(k-1) + x(k) - x(k-1) - motion(k))

So the position steered by moves with the vehicle, and a correction Delta reaches it as
Delta (1 - exp(-t / tau)): a step of at most |c| dt / tau instead of Delta. Heading and
velocity pass unchanged: the AHRS and the depth sensor correct them every sample, in steps
far below their noise. The filter never sees p, and neither does the fleet.
"""

from __future__ import annotations

import math

from auv_common.errors import ParameterError


class Handover:
    """The position to steer by, for a filter's estimates, each correction spread over ``tau``.

    Parameters
    ----------
    tau : float
        Time constant of the hand-over [s], >= 0; 0 steers by the estimate as it is.

    Raises
    ------
    ParameterError
        For a negative or non-finite ``tau`` (key ``handover``).
    """

    def __init__(self, tau: float):
        if isinstance(tau, bool) or not isinstance(tau, int | float) or not (
                math.isfinite(tau) and tau >= 0):
            raise ParameterError('handover', 'must be a number of seconds >= 0', tau)
        self.tau = float(tau)
        self.offset = [0.0, 0.0, 0.0]
        self._last: tuple[int, tuple[float, float, float], tuple[float, float, float]] | None \
            = None

    def __call__(self, t_ns: int, position, yaw: float, nu) -> tuple[float, float, float]:
        """The position [m, map_ned] to steer by for the estimate stamped ``t_ns`` [ns]
        (stamps increase from call to call): ``position`` [m], ``yaw`` [rad] and body
        velocity ``nu`` [u, v, w, ...] [m/s], all finite; ``position`` itself while nothing
        is held back (``tau`` 0, the first sample)."""
        x = (float(position[0]), float(position[1]), float(position[2]))
        c, s = math.cos(yaw), math.sin(yaw)
        u, v, w = float(nu[0]), float(nu[1]), float(nu[2])
        ground = (u * c - v * s, u * s + v * c, w)          # J(psi) nu
        last, self._last = self._last, (t_ns, x, ground)
        if last is None or self.tau == 0.0:
            return x
        t0, x0, g0 = last
        dt = (t_ns - t0) * 1e-9
        decay = math.exp(-dt / self.tau)
        off = self.offset
        for i in range(3):
            moved = x[i] - x0[i] - 0.5 * dt * (g0[i] + ground[i])
            off[i] = decay * (off[i] + moved)
        return (x[0] - off[0], x[1] - off[1], x[2] - off[2])

    def held(self, position) -> tuple[float, float, float]:
        """The position to steer by for ``position`` [m] without a sample of its own (an
        estimate whose heading or velocity is unusable): ``position`` less the offset held
        now, which neither decays nor takes anything in."""
        off = self.offset
        return (float(position[0]) - off[0], float(position[1]) - off[1],
                float(position[2]) - off[2])
