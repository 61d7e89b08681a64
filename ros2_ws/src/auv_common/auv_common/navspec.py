"""How a vehicle navigates: the mission's ``navigation:`` block, validated once.

The block (every key optional; a mission without it, or with ``model: truth``, flies on the
true state as before)::

    navigation:
      model: ins-dvl          # truth | ins-dvl
      fixes: [usbl]           # any of usbl, ranging; [] = dead reckoning alone
      usbl: {position: [250, 250, 0], period: 10.0, noise: 0.005, max_range: 1000.0}
      sound_speed: 1500.0     # m/s the vehicles assume (comms.sound_speed is the water's)
      seabed: null            # depth of the seabed [m]; null = the bounds' deepest face
      handover: 20.0          # s for a correction to reach what the vehicle steers by (0: at once)
      velocity_filter: 3.0    # s: the controller's low-pass of the estimate's velocity (0: off)
      velocity_disturbance: 5.0   # s: the low-pass learns its model's error from the IMU (0: off)
      boundary_layer: 0.3     # m/s: the controller's boundary layer on x, y, z on an estimate
      sensors:
        imu:   {rate: 10.0, heading_noise: 0.5, heading_bias: 1.0, heading_drift: 0.0,
                gyro_noise: 0.002, gyro_bias: 0.0005, gyro_bias_tau: 300.0,
                accel_noise: 0.02, accel_bias: 0.005, accel_bias_tau: 300.0}
        dvl:   {rate: 5.0, noise: 0.01, scale_error: 0.003, bottom_range: 90.0,
                water_noise: 0.05}
        depth: {rate: 5.0, noise: 0.05}

Units: rates Hz, ``heading_noise`` and ``heading_bias`` deg (1 sigma), ``heading_drift`` deg/h,
gyro noise and bias
rad/s, accelerometer noise and bias m/s^2, time constants s, DVL noise m/s, ``scale_error`` a
fraction, ``bottom_range`` m of altitude, depth noise m, USBL ``period`` s, ``noise`` a
fraction of the slant range (1 sigma per axis), ``max_range`` m. Every rate and the USBL
period must be a whole number of steps of the mission's ``dt``.

The defaults describe a low-cost DVL-aided inertial navigation system, the sensor suite
Paull et al. (2014, "AUV navigation and localization: a review", IEEE J. Oceanic Eng.) survey
for survey-class AUVs; each figure sits within what the datasheet class named quotes:

- IMU (a MEMS attitude and heading reference system, the Xsens MTi / LORD 3DM-GX5 class):
  heading noise 0.5 deg, the dynamic heading accuracy of such units with magnetic aiding,
  on top of a constant heading bias drawn once per vehicle with a 1 deg standard deviation
  (what is left of the hull's magnetic deviation after a hard- and soft-iron calibration,
  and of the unit's mounting misalignment: such units quote about 1 deg of heading accuracy
  in a magnetically clean setting; a bias b shifts every dead-reckoned step sideways by
  tan b, 1.7 % of the distance for 1 deg, which is why a compass/DVL system drifts 1-3 % of
  distance travelled and a navigation-grade INS/DVL, whose heading comes from gyrocompassing,
  0.1-0.2 %); no heading drift (magnetic aiding bounds it; a set value models a gyro-only
  heading, which drifts by degrees per hour on MEMS gyros and far less on fibre-optic ones);
  yaw-rate noise
  0.002 rad/s per sample (a noise density near 0.01 deg/s/sqrt(Hz) over the sensor's
  bandwidth); gyro bias 0.0005 rad/s (about 100 deg/h, a low-cost MEMS bias) and
  accelerometer noise 0.02 m/s^2 with a 0.005 m/s^2 (half a milli-g) bias, both biases
  first-order Gauss-Markov with a 300 s time constant (the bias model of Fossen's "Handbook
  of Marine Craft Hydrodynamics and Motion Control", 2011, in its navigation chapter); 10 Hz,
  the finest the 0.1 s lockstep resolves.
- DVL (the Teledyne RDI Workhorse Navigator / Pathfinder 600 kHz class): 5 Hz pings, 0.01 m/s
  single-ping noise, a scale-factor error within +-0.3 % (the class's long-term accuracy is
  a few tenths of a percent of the speed), bottom lock up to 90 m of altitude (the class's
  bottom-track range at 600 kHz), water-track noise 0.05 m/s (tracking a water layer is
  noisier than tracking the bottom).
- Depth (a Paroscientific Digiquartz class pressure sensor): 5 Hz, 0.05 m, the class's
  0.01 % of full scale on a few-hundred-metre rating, with some margin for water density
  and atmospheric pressure.
- USBL (a compact surface USBL, the Sonardyne Mini-Ranger / Evologics class): a fix every
  10 s, 0.5 % of the slant range per axis (such systems quote a few tenths of a percent to
  about 1 % of slant range), no fix beyond 1000 m.
- ``sound_speed`` 1500 m/s, the nominal speed of sound in sea water.
- ``handover`` 20 s: the odometry carries the filter's estimate as it is, each correction (a
  fix, a range) included the step it is made; the controller and the consensus steer by its
  position with each correction handed over with this time constant
  (:mod:`auv_common.handover`), so a 1 m correction moves the controller's position error by
  at most 1 m x dt / handover a step. What the fleet hears (the state packet's position, the
  beacon a range is fused to) stays the estimate itself: handed over there too, the lag
  would reach every filter that ranges on the vehicle. 0 steers by the estimate as it is
  (docs/bench-navigation.md sets the two side by side).
- ``velocity_filter`` 3 s and ``boundary_layer`` 0.3 m/s: how the sliding-mode controller
  reads an estimate (``auv_control.smc.VelocityFilter``; on the truth it keeps the paper's
  law). On the rich missions the filter's velocity moves 0.02 m/s RMS from one step to the
  next (the truth's 0.006: the accelerometers' noise integrated, each DVL reading's pull)
  and lies 0.05 m/s RMS, 0.1 m/s at the 99th percentile, off the truth. Inside the paper's
  layer of 0.02 m/s the switching gain turns that into a force command that changes by about
  200 N a step, where the truth's changes by 3. A low-pass of 3 s on the velocity the law
  reads, and a layer three times that 99th percentile on x, y and z (yaw keeps its own),
  bring the step down some fortyfold and leave navigation error, formation error and arrival
  as they were (``paper-law`` against ``usbl+ranging``, docs/bench-navigation.md). The low-pass
  predicts each sample with the vehicle model and the command sent and smooths only the rest,
  so it adds no lag to the motion the model explains: converging onto a circle on the true
  velocity, a plain low-pass of 3 s steps the command 2.2 times as much as the law reading
  the velocity as it is, from the ringing its lag causes; the model-aided one, as much
  (auv_control's test_smc). What the model gets wrong (the plant's mismatch, the current)
  biases the filtered velocity by about 3 s times the acceleration error
  (auv_control.smc.VelocityFilter).
- ``velocity_disturbance`` 5 s: that bias feeds back through the law and, on a vehicle the
  model misjudges, can hold an axis at its force limit (a generated mission held its
  leader's sway at 400 N for 100 s, docs/bench-navigation.md). The low-pass therefore learns
  the model's acceleration error from the vehicle's own accelerometers, averaged over 5 s
  (50 samples at the IMU's 10 Hz: its 0.02 m/s^2 noise falls to about 0.003 m/s^2, which
  over the 3 s low-pass moves the velocity by 0.01 m/s). 0 leaves the model alone (the
  ``model-only`` control of ``auv-bench navigation``).
- ``fixes`` defaults to ``[usbl]``. ``usbl``: the station's fixes of this vehicle;
  ``ranging`` (needs the acoustic channel): a range to the sender of every frame heard and to
  the station from each of its broadcasts, the travel time at ``sound_speed``. Without the
  mission's bounds ``seabed`` stays None (no seabed within reach: the DVL water-tracks) and
  ``usbl.position`` defaults to the origin; with them (:meth:`NavigationSpec.from_mission`)
  the seabed is the bounds' deepest face and the station sits at the centre of their top face.

The spec lives in the shared layer because the mission schema validates it, the simulator
draws the sensors from it and the navigation filter fuses them, and none of the three may
import another. It travels to the nodes as flat ``nav_*`` ROS parameters
(:meth:`NavigationSpec.to_parameters`). No rclpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from enum import Enum
from typing import Any

from auv_common.errors import ParameterError
from auv_common.paramspec import Param

#: The prefix of every navigation parameter.
PREFIX = 'nav_'
#: The position fixes a vehicle may fuse.
FIXES = ('usbl', 'ranging')
#: The block's top-level keys.
KEYS = ('model', 'fixes', 'usbl', 'sound_speed', 'seabed', 'handover', 'velocity_filter',
        'velocity_disturbance', 'boundary_layer', 'sensors')
#: The sensors under ``sensors:``.
SENSORS = ('imu', 'dvl', 'depth')


class NavModel(Enum):
    """What a vehicle's odometry is: the truth, or a filter on its INS, DVL and depth sensor."""

    TRUTH = 'truth'
    INS_DVL = 'ins-dvl'


def _number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _check(prefix: str, obj: object, *, positive: Sequence[str] = (),
           non_negative: Sequence[str] = (), finite: Sequence[str] = ()) -> None:
    """Check and float the named fields of a frozen ``obj``; errors name ``prefix.<field>``."""
    for names, ok, problem in ((positive, lambda v: v > 0, 'must be a positive number'),
                               (non_negative, lambda v: v >= 0, 'must be a number >= 0'),
                               (finite, lambda v: True, 'must be a finite number')):
        for name in names:
            value = getattr(obj, name)
            if not (_number(value) and ok(value)):
                raise ParameterError(f'{prefix}.{name}', problem, value)
            object.__setattr__(obj, name, float(value))


def _whole_steps(seconds: float, dt: float) -> int | None:
    """``seconds`` as a whole number (>= 1) of steps of ``dt`` [s]; None when it is not."""
    steps = seconds / dt if dt > 0 else math.inf
    if not math.isfinite(steps) or round(steps) < 1 or abs(steps - round(steps)) > 1e-9:
        return None
    return round(steps)


@dataclass(frozen=True)
class ImuSpec:
    """An AHRS-aided MEMS IMU (module docstring for the defaults and their sources).

    Attributes
    ----------
    rate : float
        Samples per second [Hz], > 0.
    heading_noise : float
        White heading noise, 1 sigma [deg], >= 0.
    heading_bias : float
        Standard deviation of the constant heading bias drawn once per vehicle [deg], >= 0.
    heading_drift : float
        Heading drift rate [deg/h] (the heading error grows by it; any sign).
    gyro_noise : float
        Yaw-rate white noise per sample, 1 sigma [rad/s], >= 0.
    gyro_bias, gyro_bias_tau : float
        Stationary sigma [rad/s] (>= 0) and time constant [s] (> 0) of the Gauss-Markov bias.
    accel_noise : float
        Accelerometer white noise per sample and axis, 1 sigma [m/s^2], >= 0.
    accel_bias, accel_bias_tau : float
        Stationary sigma [m/s^2] and time constant [s] of the Gauss-Markov bias per axis.
    """

    rate: float = 10.0
    heading_noise: float = 0.5
    heading_bias: float = 1.0
    heading_drift: float = 0.0
    gyro_noise: float = 0.002
    gyro_bias: float = 0.0005
    gyro_bias_tau: float = 300.0
    accel_noise: float = 0.02
    accel_bias: float = 0.005
    accel_bias_tau: float = 300.0

    def __post_init__(self) -> None:
        _check('navigation.sensors.imu', self,
               positive=('rate', 'gyro_bias_tau', 'accel_bias_tau'),
               non_negative=('heading_noise', 'heading_bias', 'gyro_noise', 'gyro_bias',
                             'accel_noise', 'accel_bias'),
               finite=('heading_drift',))


@dataclass(frozen=True)
class DvlSpec:
    """A Doppler velocity log (module docstring for the defaults and their sources).

    Attributes
    ----------
    rate : float
        Pings per second [Hz], > 0.
    noise : float
        Bottom-lock velocity noise per axis, 1 sigma [m/s], >= 0.
    scale_error : float
        Bound of the scale-factor error drawn once per vehicle, a fraction in [0, 1).
    bottom_range : float
        Largest altitude above the seabed with bottom lock [m], >= 0.
    water_noise : float
        Water-track velocity noise per axis, 1 sigma [m/s], >= 0.
    """

    rate: float = 5.0
    noise: float = 0.01
    scale_error: float = 0.003
    bottom_range: float = 90.0
    water_noise: float = 0.05

    def __post_init__(self) -> None:
        _check('navigation.sensors.dvl', self, positive=('rate',),
               non_negative=('noise', 'scale_error', 'bottom_range', 'water_noise'))
        if self.scale_error >= 1.0:
            raise ParameterError('navigation.sensors.dvl.scale_error',
                                 'must be a fraction in [0, 1)', self.scale_error)


@dataclass(frozen=True)
class DepthSpec:
    """A pressure depth sensor: ``rate`` [Hz], > 0, and ``noise`` 1 sigma [m], >= 0."""

    rate: float = 5.0
    noise: float = 0.05

    def __post_init__(self) -> None:
        _check('navigation.sensors.depth', self, positive=('rate',), non_negative=('noise',))


@dataclass(frozen=True)
class UsblSpec:
    """The surface USBL station (module docstring for the defaults and their sources).

    Attributes
    ----------
    position : tuple of 3 float
        The station's transducer in map_ned [m].
    period : float
        Seconds between two measurements, > 0.
    noise : float
        Position noise per axis as a fraction of the slant range (1 sigma), >= 0.
    max_range : float
        Largest slant range with a fix [m], > 0.
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    period: float = 10.0
    noise: float = 0.005
    max_range: float = 1000.0

    def __post_init__(self) -> None:
        p = self.position
        if (not isinstance(p, tuple | list) or len(p) != 3
                or not all(_number(v) for v in p)):
            raise ParameterError('navigation.usbl.position', 'must be [x, y, z] metres in '
                                 'map_ned', list(p) if isinstance(p, tuple) else p)
        object.__setattr__(self, 'position', tuple(float(v) for v in p))
        _check('navigation.usbl', self, positive=('period', 'max_range'),
               non_negative=('noise',))


_SUBSPECS: dict[str, type] = {'imu': ImuSpec, 'dvl': DvlSpec, 'depth': DepthSpec,
                              'usbl': UsblSpec}


@dataclass(frozen=True)
class NavigationSpec:
    """A mission's navigation (module docstring); every field is checked at construction.

    Attributes
    ----------
    model : NavModel
        ``truth`` (odometry is the true state) or ``ins-dvl`` (a filter on the sensors).
    fixes : tuple of str
        Position fixes fused, each of :data:`FIXES`, no repeats; () = dead reckoning.
    usbl : UsblSpec
        The surface station.
    sound_speed : float
        Speed of sound the vehicles assume [m/s], > 0.
    seabed : float or None
        Depth of the seabed [m], >= 0; None: no seabed within the DVL's reach.
    imu, dvl, depth : ImuSpec, DvlSpec, DepthSpec
        The sensors.
    handover : float
        Time constant over which a position correction of the filter reaches the position
        the controller and the consensus steer by [s], >= 0 (0: at once).
    velocity_filter : float
        Time constant of the controller's low-pass of the estimate's velocity [s], >= 0 (0:
        the velocity as published); used only on an estimate.
    velocity_disturbance : float
        Time constant [s], >= 0, over which the low-pass learns from the IMU's measured
        acceleration what its model's prediction misses (0: the model alone).
    boundary_layer : float
        The controller's boundary-layer half width on x, y and z on an estimate [m/s], > 0.

    Raises
    ------
    ParameterError
        Naming the mission key (``navigation.usbl.period``, ...) and the value.
    """

    model: NavModel = NavModel.TRUTH
    fixes: tuple[str, ...] = ('usbl',)
    usbl: UsblSpec = field(default_factory=UsblSpec)
    sound_speed: float = 1500.0
    seabed: float | None = None
    imu: ImuSpec = field(default_factory=ImuSpec)
    dvl: DvlSpec = field(default_factory=DvlSpec)
    depth: DepthSpec = field(default_factory=DepthSpec)
    handover: float = 20.0
    velocity_filter: float = 3.0
    boundary_layer: float = 0.3
    velocity_disturbance: float = 5.0

    def __post_init__(self) -> None:
        if not isinstance(self.model, NavModel):
            try:
                object.__setattr__(self, 'model', NavModel(self.model))
            except ValueError:
                raise ParameterError('navigation.model', f'must be one of '
                                     f'{[m.value for m in NavModel]}', self.model) from None
        fixes = self.fixes
        if (not isinstance(fixes, tuple | list) or any(f not in FIXES for f in fixes)
                or len(set(fixes)) != len(fixes)):
            raise ParameterError('navigation.fixes', f'must be a list of distinct fixes of '
                                 f'{list(FIXES)}',
                                 list(fixes) if isinstance(fixes, tuple) else fixes)
        object.__setattr__(self, 'fixes', tuple(fixes))
        for name, kind in _SUBSPECS.items():
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(f'navigation.{name}', f'must be a {kind.__name__}',
                                     getattr(self, name))
        _check('navigation', self, positive=('sound_speed', 'boundary_layer'),
               non_negative=('handover', 'velocity_filter', 'velocity_disturbance'))
        if self.seabed is not None:
            _check('navigation', self, non_negative=('seabed',))

    @property
    def active(self) -> bool:
        """Whether the vehicles navigate on their sensors (the model is not the truth)."""
        return self.model is not NavModel.TRUTH

    @classmethod
    def from_mission(cls, raw: object, dt: float, *,
                     bounds: tuple[Sequence[float], Sequence[float]] | None = None
                     ) -> NavigationSpec:
        """The spec of a mission's ``navigation:`` block, its rates on the step grid.

        Parameters
        ----------
        raw : mapping or None
            The block as read from YAML (None or {}: every default).
        dt : float
            The mission's step [s]; every rate and the USBL period must be whole steps of it.
        bounds : (lower, upper) or None
            The mission's bounds [m, map_ned]: a null ``seabed`` becomes ``upper[2]`` and an
            absent ``usbl.position`` the centre of the top face.

        Returns
        -------
        NavigationSpec

        Raises
        ------
        ParameterError
            For a block that is not a mapping, an unknown key or a bad value: one line naming
            ``navigation.<key>`` (``navigation.sensors.imu.rate``, ...) and the value.
        """
        block = _mapping({} if raw is None else raw, 'navigation', KEYS)
        given: dict[str, Any] = {}
        if 'model' in block:
            given['model'] = block['model']
        if 'fixes' in block:
            fixes = block['fixes']
            if not isinstance(fixes, list):
                raise ParameterError('navigation.fixes', f'must be a list of fixes of '
                                     f'{list(FIXES)}', fixes)
            given['fixes'] = tuple(fixes)
        for key in ('sound_speed', 'seabed', 'handover', 'velocity_filter',
                    'velocity_disturbance', 'boundary_layer'):
            if key in block:
                given[key] = block[key]
        usbl = dict(_mapping(_block(block, 'usbl'), 'navigation.usbl',
                             tuple(f.name for f in fields(UsblSpec))))
        if isinstance(usbl.get('position'), list):
            usbl['position'] = tuple(usbl['position'])
        if bounds is not None:
            lower, upper = bounds
            if given.get('seabed') is None:
                given['seabed'] = float(upper[2])
            usbl.setdefault('position', (0.5 * (float(lower[0]) + float(upper[0])),
                                         0.5 * (float(lower[1]) + float(upper[1])),
                                         float(lower[2])))
        given['usbl'] = UsblSpec(**usbl)
        sensors = _mapping(_block(block, 'sensors'), 'navigation.sensors', SENSORS)
        for name in SENSORS:
            kind = _SUBSPECS[name]
            values = _mapping(_block(sensors, name), f'navigation.sensors.{name}',
                              tuple(f.name for f in fields(kind)))
            given[name] = kind(**values)
        spec = cls(**given)
        for name in SENSORS:
            spec.steps_between(dt, name)
        spec.usbl_period_steps(dt)
        return spec

    def steps_between(self, dt: float, which: str, key: str = '') -> int:
        """Steps of ``dt`` [s] between two samples of sensor ``which`` ('imu', 'dvl', 'depth').

        Returns
        -------
        int
            ``round(1 / (rate dt))``, >= 1; samples fall on the steps k with k % n == 0.

        Raises
        ------
        ParameterError
            Naming ``key`` (default ``navigation.sensors.<which>.rate``) when 1 / rate is not
            a whole number of steps.
        """
        if which not in SENSORS:
            raise ValueError(f'no sensor {which!r} (known: {SENSORS})')
        rate = getattr(self, which).rate
        steps = _whole_steps(1.0 / rate, dt) if rate * dt > 0 else None
        if steps is None:
            raise ParameterError(key or f'navigation.sensors.{which}.rate',
                                 f'1 / rate must be a whole number of steps of {dt:g} s (at '
                                 f'most {1 / dt:g} samples per second)', rate)
        return steps

    def usbl_period_steps(self, dt: float, key: str = 'navigation.usbl.period') -> int:
        """Steps of ``dt`` [s] between two USBL measurements (measured at steps j P, j >= 1).

        Raises
        ------
        ParameterError
            Naming ``key`` when the period is not a whole number of steps.
        """
        steps = _whole_steps(self.usbl.period, dt)
        if steps is None:
            raise ParameterError(key, f'must be a whole number of steps of {dt:g} s',
                                 self.usbl.period)
        return steps

    def usbl_latency_steps(self, dt: float, water_sound_speed: float) -> int:
        """Steps from a USBL measurement to its delivery: ``ceil(max_range / c / dt)``, >= 1.

        ``water_sound_speed`` [m/s] is the water's (the mission's ``comms.sound_speed``), so
        a fix of any range within ``max_range`` has arrived by then.
        """
        if not (_number(water_sound_speed) and water_sound_speed > 0):
            raise ParameterError('water_sound_speed', 'must be a positive number',
                                 water_sound_speed)
        # the tolerance keeps an exact quotient (1500 m at 1500 m/s, 0.1 s) from rounding up
        return max(1, math.ceil(self.usbl.max_range / water_sound_speed / dt - 1e-9))

    def to_parameters(self) -> dict[str, Any]:
        """The nodes' ROS parameters of this spec, flat, all prefixed ``nav_``.

        Returns
        -------
        dict
            ``nav_model`` (str), ``nav_fixes`` (list of str), ``nav_sound_speed``,
            ``nav_seabed`` (-1.0: None), ``nav_handover``, ``nav_velocity_filter``,
            ``nav_boundary_layer``, ``nav_usbl_position`` (list of 3),
            ``nav_usbl_period``,
            ... ``nav_imu_rate``, ... ``nav_dvl_rate``, ... ``nav_depth_noise`` (floats).
        """
        out: dict[str, Any] = {PREFIX + 'model': self.model.value,
                               PREFIX + 'fixes': list(self.fixes),
                               PREFIX + 'sound_speed': self.sound_speed,
                               PREFIX + 'seabed': -1.0 if self.seabed is None else self.seabed,
                               PREFIX + 'handover': self.handover,
                               PREFIX + 'velocity_filter': self.velocity_filter,
                               PREFIX + 'velocity_disturbance': self.velocity_disturbance,
                               PREFIX + 'boundary_layer': self.boundary_layer}
        for name in ('usbl', *SENSORS):
            sub = getattr(self, name)
            for f in fields(sub):
                value = getattr(sub, f.name)
                out[f'{PREFIX}{name}_{f.name}'] = list(value) if isinstance(value, tuple) \
                    else value
        return out

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> NavigationSpec:
        """The spec the ``nav_*`` parameters give (:meth:`to_parameters`; absent: default).

        Raises
        ------
        ParameterError
            Naming the ``nav_*`` parameter and its value.
        """
        def get(name: str) -> Any:
            return values[PREFIX + name]

        given: dict[str, Any] = {}
        if PREFIX + 'model' in values:
            given['model'] = get('model')
        if PREFIX + 'fixes' in values:
            fixes = get('fixes')
            given['fixes'] = () if fixes is None else (
                tuple(fixes) if isinstance(fixes, list | tuple) else fixes)
        for key in ('sound_speed', 'handover', 'velocity_filter', 'velocity_disturbance',
                    'boundary_layer'):
            if PREFIX + key in values:
                given[key] = get(key)
        if PREFIX + 'seabed' in values:
            seabed = get('seabed')
            given['seabed'] = None if _number(seabed) and seabed < 0 else seabed
        try:
            for name in ('usbl', *SENSORS):
                sub = {f.name: values[f'{PREFIX}{name}_{f.name}']
                       for f in fields(_SUBSPECS[name]) if f'{PREFIX}{name}_{f.name}' in values}
                if isinstance(sub.get('position'), list):
                    sub['position'] = tuple(sub['position'])
                given[name] = _SUBSPECS[name](**sub)
            return cls(**given)
        except ParameterError as exc:       # name the parameter, not the mission key
            raise ParameterError(parameter_name(exc.key), exc.problem, exc.value) from None


def parameter_name(key: str) -> str:
    """The ``nav_*`` parameter of a mission key: ``navigation.sensors.imu.rate`` ->
    ``nav_imu_rate``, ``navigation.usbl.period`` -> ``nav_usbl_period``."""
    parts = [p for p in key.split('.') if p not in ('navigation', 'sensors')]
    return PREFIX + '_'.join(parts)


def _block(parent: Mapping[str, Any], key: str) -> object:
    """``parent[key]``, an absent or null one as {} (every default)."""
    value = parent.get(key)
    return {} if value is None else value


def _mapping(block: object, key: str, known: Sequence[str]) -> Mapping[str, Any]:
    """``block`` as a mapping of ``known`` keys, or a ParameterError naming ``key``."""
    if not isinstance(block, Mapping):
        raise ParameterError(key, 'must be a mapping', block)
    for k in block:
        if k not in known:
            raise ParameterError(f'{key}.{k}', f'unknown key (known: {", ".join(known)})')
    return block


_UNITS = {'rate': 'Hz', 'heading_noise': 'deg, 1 sigma',
          'heading_bias': 'deg, 1 sigma of the per-vehicle draw', 'heading_drift': 'deg/h',
          'gyro_noise': 'rad/s, 1 sigma', 'gyro_bias': 'rad/s, Gauss-Markov sigma',
          'gyro_bias_tau': 's', 'accel_noise': 'm/s^2, 1 sigma',
          'accel_bias': 'm/s^2, Gauss-Markov sigma', 'accel_bias_tau': 's',
          'noise': '1 sigma', 'scale_error': 'fraction, bound of the per-vehicle draw',
          'bottom_range': 'm of altitude', 'water_noise': 'm/s, 1 sigma',
          'position': 'm, map_ned', 'period': 's', 'max_range': 'm'}


def parameter_table() -> dict[str, Param]:
    """The ``nav_*`` parameters a node declares, with the defaults of a truth-model spec.

    Returns
    -------
    dict of str to Param
        One entry per :meth:`NavigationSpec.to_parameters` key (values checked together by
        :meth:`NavigationSpec.from_parameters`).
    """
    defaults = NavigationSpec().to_parameters()
    described = {PREFIX + 'model': 'navigation model: truth (odom is the truth) or ins-dvl',
                 PREFIX + 'fixes': 'position fixes fused: any of usbl, ranging',
                 PREFIX + 'sound_speed': 'speed of sound the vehicles assume [m/s]',
                 PREFIX + 'seabed': 'seabed depth [m] (< 0: out of the DVL\'s reach)',
                 PREFIX + 'handover': 'time constant over which a correction reaches the '
                                      'position the vehicle steers by [s] (0: at once)',
                 PREFIX + 'velocity_filter': "time constant of the controller's low-pass of "
                                             "the estimate's velocity [s] (0: off)",
                 PREFIX + 'velocity_disturbance': 'time constant over which that low-pass '
                                                  "learns from the IMU what its model's "
                                                  'prediction misses [s] (0: the model alone)',
                 PREFIX + 'boundary_layer': "the controller's boundary layer on x, y, z on an "
                                            'estimate [m/s]'}
    out = {}
    for name, default in defaults.items():
        if name not in described:
            sensor, _, key = name[len(PREFIX):].partition('_')
            unit = 'fraction of slant range, 1 sigma' if (sensor, key) == ('usbl', 'noise') \
                else ('m, 1 sigma' if (sensor, key) == ('depth', 'noise') else
                      ('m/s, 1 sigma' if (sensor, key) == ('dvl', 'noise') else _UNITS[key]))
            described[name] = f'{sensor} {key.replace("_", " ")} [{unit}]'
        out[name] = Param(default, described[name])
    return out
