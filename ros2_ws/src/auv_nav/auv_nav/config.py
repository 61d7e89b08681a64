"""The navigation node's parameters, and the filter and schedule they make (pure, no rclpy).

The node (:mod:`auv_nav.nav_node`) declares :data:`PARAMETERS`; the launcher writes them from
the mission (the ``nav_*`` ones from :meth:`auv_common.navspec.NavigationSpec.to_parameters`);
an in-process twin builds the same filter with :func:`from_parameters` on the same values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from auv_common import navspec
from auv_common.checks import natural, positive, vector
from auv_common.errors import ParameterError
from auv_common.navreadings import StationRange
from auv_common.navspec import NavigationSpec
from auv_common.paramspec import Param, coerce, defaults
from auv_nav.ekf import (
    AXES,
    DEFAULT_CONFIGS,
    DEFAULT_PROCESS_NOISE,
    N_STATE,
    Navigator,
    NavigatorConfig,
)
from auv_nav.schedule import Schedule


def _bools(name: str, value) -> tuple[bool, ...]:
    if not all(isinstance(v, bool) for v in value):
        raise ParameterError(name, f'must be {len(AXES)} booleans {list(AXES)}', list(value))
    return tuple(value)


#: The filter's own settings (the ``nav_*`` ones describe the sensors and the station).
FILTER_PARAMETERS: dict[str, Param] = {
    'process_noise': Param(list(DEFAULT_PROCESS_NOISE), 'process-noise densities of '
                           '[x, y, z, psi, u, v, w, r, gyro bias, current x, current y] '
                           '[unit^2/s], >= 0', vector(N_STATE)),
    'imu_config': Param(list(DEFAULT_CONFIGS['imu']), 'what the IMU updates, 15 booleans '
                        '[x y z roll pitch yaw vx vy vz vroll vpitch vyaw ax ay az] (yaw: '
                        'AHRS heading; vyaw, ax-az: gyro and accelerometer inputs)', _bools),
    'dvl_config': Param(list(DEFAULT_CONFIGS['dvl']), 'what the DVL updates (15 booleans, '
                        'of vx vy vz)', _bools),
    'depth_config': Param(list(DEFAULT_CONFIGS['depth']), 'what the depth sensor updates '
                          '(15 booleans, of z)', _bools),
    'usbl_config': Param(list(DEFAULT_CONFIGS['usbl']), 'what a USBL fix updates (15 '
                         'booleans, of x y z)', _bools),
    'sensor_timeout': Param(1.0, 'IMU, DVL or depth silent longer than this [sim s] is '
                            'reported stale', positive),
    'fix_timeout': Param(-1.0, 'USBL silent longer than this [sim s] is reported stale (< 0: '
                         'two USBL periods plus the latency)'),
    'buffer_steps': Param(0, 'steps kept to fuse a late fix at its measurement time (0: twice '
                          'the fix latency plus 10)', natural),
    'range_noise': Param([0.5, 0.002], "an acoustic range's standard deviation: a floor [m] and "
                         "a fraction of the range (the sound speed the vehicles assume is off "
                         "the water's by about that much)", vector(2)),
}

#: Every parameter of the node ``nav``.
PARAMETERS: dict[str, Param] = {
    'dt': Param(0.1, 'lockstep period [s]', positive),
    'initial_pose': Param([0.0, 0.0, 0.0, 0.0], 'where the vehicle is launched, known: '
                          '[x, y, z, psi] in map_ned [m, rad]', vector(4)),
    'initial_sigma': Param([1.0, 1.0, 0.1, 0.02], 'standard deviation of the launch pose '
                           '[m, m, m, rad], > 0', vector(4)),
    'lost_at': Param(-1.0, 'the vehicle ends at this sim time, s (< 0: never)'),
    **navspec.parameter_table(),
    'nav_water_sound_speed': Param(1500.0, "the water's speed of sound [m/s] (the mission's "
                                   'comms.sound_speed): sets the USBL fix latency', positive),
    **FILTER_PARAMETERS,
}


@dataclass(frozen=True)
class NavSetup:
    """What the parameters make: the filter's configuration, the schedule and the spec."""

    config: NavigatorConfig
    schedule: Schedule
    spec: NavigationSpec
    range_noise: tuple[float, float] = (0.5, 0.002)   # m, fraction of the range

    def range_sigma(self, distance: float) -> float:
        """The standard deviation of an acoustic range of ``distance`` [m]."""
        floor, fraction = self.range_noise
        return floor + fraction * abs(distance)

    def fuse_station(self, nav: Navigator, reading: StationRange | None) -> None:
        """Fuse the range to the USBL station that ``reading`` carries at its sending step, as
        a range to a surveyed beacon (the plain update: the station's position is known and
        shares nothing with the vehicle's estimate); nothing when no range was heard."""
        if reading is None or reading.range is None:
            return
        nav.fuse_range(self.spec.usbl.position, np.zeros((3, 3)), reading.range,
                       self.range_sigma(reading.range), independent=True,
                       at_step=reading.t_sent_ns // nav.dt_ns)


def from_parameters(values: Mapping[str, Any], *, checked: bool = False) -> NavSetup:
    """The filter configuration and schedule of the node's parameter values.

    Parameters
    ----------
    values : mapping
        Parameter values by name (:data:`PARAMETERS`; absent: the default).
    checked : bool
        The values went through their checks already (``declare_parameters`` did them).

    Returns
    -------
    NavSetup

    Raises
    ------
    ParameterError
        Naming the parameter and its value.
    """
    v = dict(defaults(PARAMETERS))
    v.update(values)
    if not checked:
        for name, p in PARAMETERS.items():
            value = coerce(name, v[name], p.default)
            v[name] = p.check(name, value) if p.check else value
    dt = float(v['dt'])
    spec = NavigationSpec.from_parameters(v)
    s = Schedule.from_spec(spec, dt, v['nav_water_sound_speed'])
    fix_timeout = float(v['fix_timeout'])
    if not math.isfinite(fix_timeout):
        raise ParameterError('fix_timeout', 'must be a finite number', fix_timeout)
    if fix_timeout < 0:
        fix_timeout = (2 * s.period + s.latency) * dt
    buffer_steps = int(v['buffer_steps']) or 2 * s.latency + 10
    if s.usbl and buffer_steps <= s.latency:
        raise ParameterError('buffer_steps', f'must exceed the fix latency of {s.latency} '
                             f'steps', buffer_steps)
    config = NavigatorConfig(
        dt=dt, initial_pose=tuple(v['initial_pose']), initial_sigma=tuple(v['initial_sigma']),
        gyro_bias_sigma=spec.imu.gyro_bias, gyro_bias_tau=spec.imu.gyro_bias_tau,
        dvl_scale_error=spec.dvl.scale_error,
        heading_bias_sigma=math.radians(spec.imu.heading_bias),
        process_noise=tuple(v['process_noise']),
        imu_config=tuple(v['imu_config']), dvl_config=tuple(v['dvl_config']),
        depth_config=tuple(v['depth_config']), usbl_config=tuple(v['usbl_config']),
        sensor_timeout=float(v['sensor_timeout']), fix_timeout=fix_timeout,
        buffer_steps=buffer_steps)
    floor, fraction = (float(x) for x in v['range_noise'])
    if not (floor >= 0 and fraction >= 0):
        raise ParameterError('range_noise', 'must be two numbers >= 0', list(v['range_noise']))
    return NavSetup(config, s, spec, (floor, fraction))
