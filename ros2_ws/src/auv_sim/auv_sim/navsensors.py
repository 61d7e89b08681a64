"""The navigation sensors: what an IMU, a DVL, a depth sensor and a USBL station say of the truth.

Each function takes the true state, the sensor's spec (:mod:`auv_common.navspec`) and a
generator, and returns the reading (:mod:`auv_common.navreadings`); the caller
(:class:`auv_sim.vehicle.Vehicle`) holds the biases and the pending fixes. Frames: map_ned and
the body FRD frame, which differ by the yaw psi alone (the 4-DOF model), so a map_ned vector v
is ``R(psi)^T v`` in the body frame.

- **IMU** (an AHRS-aided MEMS unit). Heading = psi + b_psi + ``heading_drift`` t + N(0,
  ``heading_noise``^2), wrapped to (-pi, pi], b_psi the vehicle's heading bias, drawn once
  from N(0, ``heading_bias``^2); yaw rate = r + b_g + N(0, ``gyro_noise``^2);
  acceleration = the body-frame finite difference (nu_k - nu_{k-1}) / dt of [u, v, w] over
  the last step (zero at step 0) + b_a + N(0, ``accel_noise``^2) per axis. The biases b_g,
  b_a are first-order Gauss-Markov processes (Fossen 2011, ch. 14) started from their
  stationary law N(0, sigma^2) and advanced once per sample of period T by
  ``b <- exp(-T / tau) b + sigma sqrt(1 - exp(-2 T / tau)) w``, w ~ N(0, 1), so their
  standard deviation stays sigma. The variances reported are the white noises' (the filter
  estimates the biases, the heading's among them).
- **DVL**. Bottom lock when the seabed is within ``bottom_range`` below the vehicle
  (``seabed - z <= bottom_range``): the velocity over the ground [u, v, w]; otherwise
  water-track, the velocity through the water ``[u, v, w] - R^T current``, with
  ``water_noise`` in place of ``noise``. Either is scaled by (1 + s), s the vehicle's
  scale-factor error drawn once, **uniform** in [-``scale_error``, +``scale_error``] (a
  datasheet's +- bound read as the support of a uniform law), then noise is added.
- **Depth**: z + N(0, ``noise``^2).
- **USBL**: the slant range rho from the station to the true position; beyond ``max_range``
  no fix; otherwise the fix is lost with probability ``dropout`` (the mission's comms
  dropout), and else it is the true position + N(0, (``noise`` rho)^2) per axis.
- **Station range** (``ranging`` among the fixes): each fix the station sends is a broadcast
  every vehicle in range hears, and its one-way travel time is a range to the station's
  surveyed position, as every frame on the acoustic channel is a range to its sender
  (:mod:`auv_formation.ranging`): the distance rho at the sending step times the sound speed
  the vehicle assumes over the water's; nothing beyond ``max_range``, lost with probability
  ``dropout`` on its own draw.

Every sample draws a fixed number of standard normals (or uniforms) whatever the state, in a
fixed order (IMU: 5 normals, then the 4 of its biases' advance; DVL: 3; depth: 1; USBL: one
uniform and 3 normals, drawn even when there is no fix; station range: one uniform), so a run
is a pure function of its seeds. Pure numpy: no rclpy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from auv_common.comms import SOUND_SPEED
from auv_common.errors import ParameterError
from auv_common.navreadings import DepthReading, DvlReading, ImuReading, StationRange, UsblFix
from auv_common.navspec import DepthSpec, DvlSpec, ImuSpec, NavigationSpec, UsblSpec
from auv_common.paramspec import Param
from auv_sim.kinematics import wrap_angle

__all__ = ['SIM_PARAMETERS', 'body_acceleration', 'bottom_lock', 'check_dropout', 'depth_reading',
           'dvl_reading', 'gauss_markov', 'imu_reading', 'initial_biases', 'scale_factor',
           'sim_parameters', 'station_range', 'to_body', 'usbl_fix']

#: The simulator's navigation parameters beyond :meth:`NavigationSpec.to_parameters`.
SIM_PARAMETERS = {
    'nav_usbl_dropout': Param(0.0, 'chance a USBL fix is lost (the mission\'s comms dropout)'),
    'nav_water_sound_speed': Param(SOUND_SPEED, 'the water\'s speed of sound, fixing the USBL '
                                   'fix latency [m/s]'),
}


def sim_parameters(spec: NavigationSpec, comms_dropout: float,
                   water_sound_speed: float = SOUND_SPEED) -> dict:
    """The simulator node's ``nav_*`` parameters for ``spec``.

    Parameters
    ----------
    spec : NavigationSpec
        The mission's navigation.
    comms_dropout : float
        The mission's comms dropout, the chance a USBL fix is lost, in [0, 1].
    water_sound_speed : float
        The water's speed of sound (the mission's ``comms.sound_speed``) [m/s].

    Returns
    -------
    dict
        :meth:`NavigationSpec.to_parameters` plus ``nav_usbl_dropout`` and
        ``nav_water_sound_speed`` (:mod:`auv_sim.sim_node`).
    """
    return {**spec.to_parameters(), 'nav_usbl_dropout': float(comms_dropout),
            'nav_water_sound_speed': float(water_sound_speed)}


def check_dropout(value: object, key: str = 'nav_usbl_dropout') -> float:
    """``value`` as a probability in [0, 1], or a ParameterError naming ``key``."""
    if (isinstance(value, bool) or not isinstance(value, int | float)
            or not 0.0 <= value <= 1.0):
        raise ParameterError(key, 'must be a probability in [0, 1]', value)
    return float(value)


def to_body(psi: float, v: ArrayLike) -> np.ndarray:
    """A map_ned vector ``v`` (3,) in the body frame of yaw ``psi`` [rad]: R(psi)^T v."""
    x, y, z = np.asarray(v, dtype=float)
    c, s = math.cos(psi), math.sin(psi)
    return np.array([c * x + s * y, -s * x + c * y, z])


def body_acceleration(nu: ArrayLike, nu_prev: ArrayLike | None, dt: float) -> np.ndarray:
    """(nu - nu_prev)[:3] / dt [m/s^2]: the body-frame acceleration over the last step of
    ``dt`` [s]; zeros without a previous state (step 0)."""
    if nu_prev is None:
        return np.zeros(3)
    return (np.asarray(nu, dtype=float)[:3] - np.asarray(nu_prev, dtype=float)[:3]) / dt


def gauss_markov(bias: ArrayLike, sigma: float, tau: float, period: float,
                 rng: np.random.Generator) -> np.ndarray:
    """One advance of a first-order Gauss-Markov bias over ``period`` [s] (module docstring).

    ``bias`` (...,) in the unit of ``sigma`` (its stationary standard deviation), ``tau`` the
    time constant [s]. Returns the new bias, same shape; draws ``bias.size`` normals.
    """
    b = np.asarray(bias, dtype=float)
    a = math.exp(-period / tau)
    return a * b + sigma * math.sqrt(1.0 - a * a) * rng.standard_normal(b.shape)


def initial_biases(spec: ImuSpec, rng: np.random.Generator
                   ) -> tuple[float, np.ndarray, float]:
    """The IMU's biases at t = 0, drawn from their laws: the gyro's [rad/s] and the
    accelerometers' (3,) [m/s^2] from their stationary ones, then the heading's [rad], held
    for the run. Draws 5 normals."""
    z = rng.standard_normal(5)
    return (float(spec.gyro_bias * z[0]), spec.accel_bias * z[1:4],
            float(math.radians(spec.heading_bias) * z[4]))


def scale_factor(spec: DvlSpec, rng: np.random.Generator) -> float:
    """The DVL's scale-factor error, uniform in [-scale_error, scale_error] (one draw)."""
    return float(spec.scale_error * (2.0 * rng.random() - 1.0))


def imu_reading(spec: ImuSpec, t_ns: int, psi: float, r: float, accel: ArrayLike,
                gyro_bias: float, accel_bias: ArrayLike, rng: np.random.Generator,
                heading_bias: float = 0.0) -> ImuReading:
    """The IMU sample at ``t_ns`` [ns] of the true yaw ``psi`` [rad], yaw rate ``r`` [rad/s]
    and body acceleration ``accel`` (3,) [m/s^2], with the biases held (module docstring).

    Returns
    -------
    ImuReading
        Heading [rad] and its variance, rate [rad/s], acceleration (3,) [m/s^2]; 5 normals.
    """
    z = rng.standard_normal(5)
    sigma_psi = math.radians(spec.heading_noise)
    drift = math.radians(spec.heading_drift) / 3600.0 * (t_ns * 1e-9)
    yaw = wrap_angle(psi + heading_bias + drift + sigma_psi * z[0])
    rate = r + gyro_bias + spec.gyro_noise * z[1]
    acc = np.asarray(accel, dtype=float) + np.asarray(accel_bias, dtype=float) \
        + spec.accel_noise * z[2:]
    return ImuReading(t_ns, float(yaw), sigma_psi ** 2, float(rate), spec.gyro_noise ** 2,
                      acc, np.full(3, spec.accel_noise ** 2))


def bottom_lock(spec: DvlSpec, z: float, seabed: float | None) -> bool:
    """Whether the DVL holds bottom lock at depth ``z`` [m] over ``seabed`` [m] (None: none)."""
    return seabed is not None and seabed - z <= spec.bottom_range


def dvl_reading(spec: DvlSpec, t_ns: int, nu: ArrayLike, psi: float, current: ArrayLike,
                z: float, seabed: float | None, scale: float, rng: np.random.Generator
                ) -> DvlReading:
    """The DVL sample at ``t_ns`` [ns] (module docstring).

    Parameters
    ----------
    nu : array_like
        True body velocity, [u, v, w] first [m/s].
    psi : float
        True yaw [rad].
    current : array_like
        (3,) ocean current at the vehicle, map_ned [m/s].
    z, seabed : float
        True depth and seabed depth [m] (seabed None: no bottom lock).
    scale : float
        The vehicle's scale-factor error (:func:`scale_factor`).

    Returns
    -------
    DvlReading
        Body velocity [m/s], its variance, and whether it is over the ground; 3 normals.
    """
    noise = rng.standard_normal(3)
    locked = bottom_lock(spec, z, seabed)
    v = np.asarray(nu, dtype=float)[:3]
    if not locked:
        v = v - to_body(psi, current)
    sigma = spec.noise if locked else spec.water_noise
    return DvlReading(t_ns, v * (1.0 + scale) + sigma * noise, np.full(3, sigma ** 2), locked)


def depth_reading(spec: DepthSpec, t_ns: int, z: float, rng: np.random.Generator
                  ) -> DepthReading:
    """The depth sample at ``t_ns`` [ns]: true ``z`` [m] + N(0, noise^2); one normal."""
    return DepthReading(t_ns, float(z + spec.noise * rng.standard_normal()), spec.noise ** 2)


def usbl_fix(spec: UsblSpec, t_ns: int, position: ArrayLike, dropout: float,
             rng: np.random.Generator) -> UsblFix:
    """The station's measurement at ``t_ns`` [ns] of the true ``position`` (3,) [m, map_ned].

    Returns
    -------
    UsblFix
        Measured at ``t_ns``: the position with noise sigma = noise x slant range per axis and
        its variance, or no fix (position None, variance zeros) beyond ``max_range`` or when
        lost with probability ``dropout``; one uniform and 3 normals either way.
    """
    lost = rng.random() < dropout
    noise = rng.standard_normal(3)
    p = np.asarray(position, dtype=float)
    rho = float(np.linalg.norm(p - np.asarray(spec.position)))
    if rho > spec.max_range or lost:
        return UsblFix(t_ns, None, np.zeros(3))
    sigma = spec.noise * rho
    return UsblFix(t_ns, p + sigma * noise, np.full(3, sigma ** 2))


def station_range(spec: UsblSpec, t_ns: int, position: ArrayLike, speed_ratio: float,
                  dropout: float, rng: np.random.Generator) -> StationRange:
    """The range a vehicle at the true ``position`` (3,) [m, map_ned] takes from the station's
    broadcast sent at ``t_ns`` [ns].

    ``speed_ratio`` is the sound speed the vehicle assumes over the water's, so the range is
    the slant range rho times it (the one-way travel time rho / c_water, times c_assumed).

    Returns
    -------
    StationRange
        Sent at ``t_ns``, the range rounded to float32; no range (None) beyond ``max_range``
        or when lost with probability ``dropout``; one uniform either way.
    """
    lost = rng.random() < dropout
    rho = float(np.linalg.norm(np.asarray(position, dtype=float) - np.asarray(spec.position)))
    if rho > spec.max_range or lost:
        return StationRange(t_ns, None)
    # rounded to what the message carries (sensor_msgs/Range: float32), so the in-process twin
    # and the graph fuse the same number
    return StationRange(t_ns, float(np.float32(rho * speed_ratio)))
