"""What a vehicle's navigation sensors say at a step, as plain values (no rclpy).

The simulator draws these from the true state (:mod:`auv_sim.navsensors`), turns them into
messages on ``imu``, ``dvl``, ``depth``, ``usbl/fix`` and ``usbl/range``, and the navigation filter
(:mod:`auv_nav.ekf`) takes them back from those messages; the in-process twin hands them from
one core to the other directly. The types sit in the shared layer because the simulator and
the filter may not import one another. Angles in radians, map_ned and body FRD frames, SI
units, times as integer nanoseconds on the step grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImuReading:
    """An AHRS-aided IMU sample.

    Attributes
    ----------
    t_ns : int
        Time of the sample [ns].
    yaw, yaw_var : float
        Heading from the AHRS [rad] and its variance [rad^2].
    rate, rate_var : float
        Yaw rate about the body z axis, bias included [rad/s], and its noise variance.
    accel, accel_var : numpy.ndarray
        (3,) body-frame linear acceleration [m/s^2], bias included, and its noise variance.
    """

    t_ns: int
    yaw: float
    yaw_var: float
    rate: float
    rate_var: float
    accel: np.ndarray
    accel_var: np.ndarray


@dataclass(frozen=True)
class DvlReading:
    """A Doppler velocity log sample.

    Attributes
    ----------
    t_ns : int
        Time of the sample [ns].
    velocity, variance : numpy.ndarray
        (3,) body-frame velocity [m/s] and its variance [m^2/s^2].
    bottom_lock : bool
        True: velocity over the ground; False: water-track, velocity through the water.
    """

    t_ns: int
    velocity: np.ndarray
    variance: np.ndarray
    bottom_lock: bool


@dataclass(frozen=True)
class DepthReading:
    """A pressure-sensor depth sample: z in map_ned [m] and its variance [m^2] at ``t_ns``."""

    t_ns: int
    z: float
    var: float


@dataclass(frozen=True)
class UsblFix:
    """A position fix from the surface station, delivered after its measurement time.

    Attributes
    ----------
    t_measured_ns : int
        When the station measured the vehicle [ns] (the fix arrives later).
    position : numpy.ndarray or None
        (3,) measured position in map_ned [m]; None when there is no fix (out of range, or
        lost on the way), so the vehicle still hears at the known step that nothing came.
    variance : numpy.ndarray
        (3,) variance per axis [m^2] (zeros without a fix).
    """

    t_measured_ns: int
    position: np.ndarray | None
    variance: np.ndarray


@dataclass(frozen=True)
class StationRange:
    """The range to the USBL station that a vehicle takes from the station's fix broadcast,
    delivered after it was sent (as a fix is).

    Attributes
    ----------
    t_sent_ns : int
        When the station sent the broadcast [ns]: the range is the vehicle's distance to the
        station then.
    range : float or None
        The one-way travel time times the sound speed the vehicle assumes [m]; None when
        nothing was heard (out of range, or lost on the way).
    """

    t_sent_ns: int
    range: float | None


#: The columns of an acoustic range row, as the formation node hands ranges to the filter on
#: ``nav/ranges`` (sensor_msgs/PointCloud2, float64 fields, one point per range): the step the
#: frame was sent at, the range [m], where the sender believed it was [m, map_ned] and the
#: standard deviations of that belief [m].
RANGE_FIELDS = ('sent_step', 'range', 'beacon_x', 'beacon_y', 'beacon_z', 'sigma_x', 'sigma_y',
                'sigma_z')


@dataclass(frozen=True)
class Readings:
    """The sensor readings due at one step; a sensor not due then is None."""

    imu: ImuReading | None = None
    dvl: DvlReading | None = None
    depth: DepthReading | None = None
    fix: UsblFix | None = None
    station: StationRange | None = None
