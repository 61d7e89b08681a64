"""Extended Kalman filter of a vehicle's navigation: IMU-driven prediction, DVL, depth, AHRS
heading, USBL fixes fused at their measurement time, and ranges to uncertain beacons.

State (12,), map_ned and body FRD, SI units::

    s = [x, y, z, psi, u, v, w, r, b_g, c_x, c_y, b_psi]

position eta = [x, y, z, psi], body velocity over the ground nu = [u, v, w, r], the gyro's
yaw-rate bias b_g [rad/s], the horizontal water current [c_x, c_y] in map_ned [m/s] (a
random walk, seen only through water-track DVL readings and position fixes) and the AHRS's
heading bias b_psi [rad] (a constant: the heading measures psi + b_psi, so dead reckoning
cannot tell the two apart and the position's covariance grows sideways by the bias's
uncertainty; fixes along a leg show which way the track bends and estimate it). Kinematics
eta_dot = J(psi) nu (the 4-DOF model: x_dot = u cos psi - v sin psi,
y_dot = u sin psi + v cos psi, z_dot = w, psi_dot = r).

Prediction over one step dt, the IMU as the input (held from its last sample between samples)::

    r'   = omega - b_g                           (gyro minus the estimated bias)
    nu'  = nu + a dt                             (a: body-frame acceleration [du/dt, dv/dt, dw/dt])
    psi' = psi + dt (r + r') / 2
    p'   = p + dt (J(psi) nu + J(psi') nu') / 2  (trapezoid)
    b_g' = exp(-dt / tau) b_g                    (first-order Gauss-Markov bias)
    c'   = c                                      (the current: a random walk)
    b_psi' = b_psi

P' = F P F^T + G Q_u G^T + Q dt, with F and G the Jacobians in the state and in the input
[omega, a_x, a_y, a_z], Q_u the reading's own noise variances, Q the configured
``process_noise`` diagonal [per s] and the bias's Gauss-Markov variance sigma_b^2 (1 - phi^2).
Accelerometer biases are not states: the DVL measures the velocity they would drift at every
sample (5 Hz), so a bias of 0.005 m/s^2 moves the velocity by 0.001 m/s between samples, a
tenth of the DVL noise; ``process_noise`` on u, v, w covers it.

Updates, each a sequence of scalar Kalman updates (the readings' covariances are diagonal):
AHRS heading psi + b_psi (innovation wrapped to [-pi, pi)), DVL body velocity with the
reading's variance (plus (scale_error v)^2), depth, USBL position. A bottom-lock DVL reading
measures nu over the ground; a water-track one measures it through the water,
nu - R(psi)^T [c_x, c_y, 0],
with the larger water-track variance: the current is then estimated from what the fixes say
the water-track readings missed, and the position covariance grows while out of bottom lock
and shrinks when it returns. Which quantities a sensor updates is
robot_localization's 15-entry boolean vector [x y z roll pitch yaw vx vy vz vroll vpitch vyaw
ax ay az] per sensor; for the IMU, ``vyaw`` and ``ax ay az`` select the gyro and accelerometer
inputs of the prediction and ``yaw`` the heading update.

A USBL fix arrives L steps after it was measured. The filter keeps the last ``buffer_steps``
steps (each step's input, readings and posterior); a fix measured at step m < k rewinds to the
posterior of step m, is fused there, and the stored steps m + 1 ... k are replayed (prediction
and their readings), so a late fix gives the estimate it would have given on time. A fix
measured before the oldest stored step is dropped and counted (``Estimate.fixes_dropped``).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from auv_common.checks import vector
from auv_common.errors import InputError, ParameterError
from auv_common.navreadings import DepthReading, DvlReading, ImuReading, Readings, UsblFix

N_STATE = 12
X, Y, Z, PSI, U, V, W, R, BG, CX, CY, BPSI = range(N_STATE)
STATE_NAMES = ('x', 'y', 'z', 'psi', 'u', 'v', 'w', 'r', 'b_g', 'c_x', 'c_y', 'b_psi')
#: robot_localization's order of the entries of a sensor's configuration vector.
AXES = ('x', 'y', 'z', 'roll', 'pitch', 'yaw', 'vx', 'vy', 'vz', 'vroll', 'vpitch', 'vyaw',
        'ax', 'ay', 'az')
SENSORS = ('imu', 'dvl', 'depth', 'usbl')
#: The entries each sensor can select (what it measures; roll and pitch are not estimated).
MEASURABLE = {'imu': frozenset({'yaw', 'vyaw', 'ax', 'ay', 'az'}),
              'dvl': frozenset({'vx', 'vy', 'vz'}),
              'depth': frozenset({'z'}),
              'usbl': frozenset({'x', 'y', 'z'})}


def config_vector(*names: str) -> tuple[bool, ...]:
    """A 15-entry robot_localization configuration vector selecting ``names`` (:data:`AXES`)."""
    return tuple(a in names for a in AXES)


DEFAULT_CONFIGS = {'imu': config_vector('yaw', 'vyaw', 'ax', 'ay', 'az'),
                   'dvl': config_vector('vx', 'vy', 'vz'),
                   'depth': config_vector('z'),
                   'usbl': config_vector('x', 'y', 'z')}
#: Process-noise spectral densities per state [unit^2 / s]. x, y: a DVL scale error of 0.003 at
#: about 1.5 m/s is a 0.0045 m/s bias, constant for the vehicle; a random walk that keeps up
#: with it over the few minutes out of a fix's reach has (0.0045 m/s)^2 x 200 s; u, v, w: the
#: unestimated accelerometer bias b = 0.005 m/s^2 integrated, which drifts the velocity by b t:
#: a random walk that grows as much over a minute has the density b^2 x 60 s (in bottom lock
#: the DVL corrects the velocity five times a second anyway; in water-track it must not look
#: surer than the current, or the filter explains the accelerometers' drift as current);
#: c_x, c_y: a current wandering by 0.03 m/s over a minute (2 sigma^2 / tau of a
#: Gauss-Markov current); b_psi: none (a constant).
DEFAULT_PROCESS_NOISE = (4e-3, 4e-3, 1e-4, 1e-6, 1.5e-3, 1.5e-3, 1.5e-3, 1e-4, 0.0, 3e-5, 3e-5,
                         0.0)
#: Standard deviation of the current at launch [m/s]: nothing is known of it but its scale.
CURRENT_SIGMA = 0.2
# Where the step's terms go in the Jacobians F (state) and G (input [omega, a_x, a_y, a_z]).
_F_ROWS, _F_COLS = np.array([(X, PSI), (Y, PSI), (X, R), (Y, R), (X, BG), (Y, BG), (X, U),
                             (Y, U), (X, V), (Y, V), (Z, W), (PSI, R), (PSI, BG), (R, R),
                             (R, BG), (BG, BG)]).T
_G_ROWS, _G_COLS = np.array([(X, 0), (Y, 0), (PSI, 0), (R, 0), (X, 1), (Y, 1), (U, 1),
                             (X, 2), (Y, 2), (V, 2), (Z, 3), (W, 3)]).T
_DIAG = np.diag_indices(N_STATE)
_EYE = np.eye(N_STATE)
#: What the AHRS heading measures: psi + b_psi.
_HEADING_ROW = np.zeros(N_STATE)
_HEADING_ROW[[PSI, BPSI]] = 1.0
#: The grid of covariance-intersection weights :meth:`Navigator.fuse_range` searches.
CI_WEIGHTS = np.linspace(0.02, 0.98, 49)
#: A range whose innovation is beyond this many standard deviations of its prediction is left
#: out (a chi-square gate): a range says nothing of the bearing, and fused far from where the
#: filter expects it, its linearisation pulls the estimate the wrong way.
RANGE_GATE = 3.0


def _floats(key: str, value, n: int, *, minimum: float | None = None,
            strict: bool = False) -> tuple[float, ...]:
    out = vector(n)(key, value)
    if minimum is not None and any(v < minimum or (strict and v <= minimum) for v in out):
        raise ParameterError(key, f'must be {n} numbers {">" if strict else ">="} {minimum:g}',
                             list(out))
    return out


@dataclass(frozen=True)
class NavigatorConfig:
    """What the filter needs, validated once; a bad field raises ParameterError naming it.

    Attributes
    ----------
    dt : float
        Step period [s], > 0.
    initial_pose : tuple of 4 float
        [x, y, z, psi] where the vehicle starts [m, rad] (known at launch).
    initial_sigma : tuple of 4 float
        Standard deviations of the initial pose [m, m, m, rad], > 0.
    initial_velocity_sigma : float
        Standard deviation of the initial body velocity [m/s] (launched at rest), > 0.
    gyro_bias_sigma, gyro_bias_tau : float
        Gyro bias standard deviation [rad/s] (>= 0) and correlation time [s] (> 0).
    dvl_scale_error : float
        DVL scale-factor error (fraction, >= 0): adds (scale_error v)^2 to each axis' variance.
    heading_bias_sigma : float
        Standard deviation of the AHRS's constant heading bias [rad], >= 0 (its prior).
    process_noise : tuple of 12 float
        Spectral densities per state [unit^2/s], >= 0, added as diag(process_noise) dt.
    imu_config, dvl_config, depth_config, usbl_config : tuple of 15 bool
        robot_localization configuration vectors (:data:`AXES`); a sensor may select only what
        it measures (:data:`MEASURABLE`).
    sensor_timeout : float
        A sensor (IMU, DVL, depth) silent longer than this [simulated s] is reported stale, > 0.
    fix_timeout : float
        The same for USBL fixes [s] (inf: never stale), > 0.
    buffer_steps : int
        Steps kept to fuse a late fix at its measurement time (more than the fix latency), >= 1.
    """

    dt: float
    initial_pose: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    initial_sigma: tuple[float, ...] = (1.0, 1.0, 0.1, 0.02)
    initial_velocity_sigma: float = 0.1
    gyro_bias_sigma: float = 0.0005
    gyro_bias_tau: float = 300.0
    dvl_scale_error: float = 0.0
    heading_bias_sigma: float = 0.0
    process_noise: tuple[float, ...] = DEFAULT_PROCESS_NOISE
    imu_config: tuple[bool, ...] = DEFAULT_CONFIGS['imu']
    dvl_config: tuple[bool, ...] = DEFAULT_CONFIGS['dvl']
    depth_config: tuple[bool, ...] = DEFAULT_CONFIGS['depth']
    usbl_config: tuple[bool, ...] = DEFAULT_CONFIGS['usbl']
    sensor_timeout: float = 1.0
    fix_timeout: float = math.inf
    buffer_steps: int = 50

    def __post_init__(self) -> None:
        """Check every field; raises ParameterError naming the first bad one and its value."""
        for key in ('dt', 'gyro_bias_tau', 'initial_velocity_sigma', 'sensor_timeout'):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ParameterError(key, 'must be a positive number', v)
        if not (isinstance(self.fix_timeout, int | float) and self.fix_timeout > 0):
            raise ParameterError('fix_timeout', 'must be a positive number (inf: never stale)',
                                 self.fix_timeout)
        for key in ('gyro_bias_sigma', 'dvl_scale_error', 'heading_bias_sigma'):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ParameterError(key, 'must be a number >= 0', v)
        set_ = object.__setattr__          # frozen: store the checked, normalised values
        set_(self, 'initial_pose', _floats('initial_pose', self.initial_pose, 4))
        set_(self, 'initial_sigma', _floats('initial_sigma', self.initial_sigma, 4,
                                            minimum=0.0, strict=True))
        set_(self, 'process_noise', _floats('process_noise', self.process_noise, N_STATE,
                                            minimum=0.0))
        for sensor in SENSORS:
            key = f'{sensor}_config'
            value = getattr(self, key)
            if (not isinstance(value, list | tuple) or len(value) != len(AXES)
                    or not all(isinstance(b, bool | np.bool_) for b in value)):
                raise ParameterError(key, f'must be {len(AXES)} booleans {list(AXES)}', value)
            extra = [a for a, b in zip(AXES, value, strict=True)
                     if b and a not in MEASURABLE[sensor]]
            if extra:
                raise ParameterError(key, f'selects {extra}, which the {sensor} does not '
                                     f'measure (it may select {sorted(MEASURABLE[sensor])})',
                                     list(value))
            set_(self, key, tuple(bool(b) for b in value))
        if isinstance(self.buffer_steps, bool) or not isinstance(self.buffer_steps, int) \
                or self.buffer_steps < 1:
            raise ParameterError('buffer_steps', 'must be an integer >= 1', self.buffer_steps)

    def selects(self, sensor: str, axis: str) -> bool:
        """Whether ``sensor``'s configuration vector selects ``axis`` (a name of :data:`AXES`)."""
        return bool(getattr(self, f'{sensor}_config')[AXES.index(axis)])


@dataclass(frozen=True)
class Estimate:
    """What the filter believes at one step.

    Attributes
    ----------
    t_ns : int
        Time of the estimate [ns] (k dt).
    position : numpy.ndarray
        (3,) [x, y, z] in map_ned [m].
    yaw : float
        Heading psi [rad], wrapped to [-pi, pi).
    velocity : numpy.ndarray
        (4,) body velocity [u, v, w, r] [m/s, rad/s].
    pose_cov : numpy.ndarray
        (4, 4) covariance of [x, y, z, psi] [m^2, rad^2].
    velocity_cov : numpy.ndarray
        (4, 4) covariance of [u, v, w, r].
    gyro_bias : float
        Estimated yaw-rate bias [rad/s].
    stale : tuple of str
        Sensors (of ``imu``, ``dvl``, ``depth``, ``usbl``) silent for longer than their timeout.
    fixes_fused, fixes_dropped : int
        USBL fixes fused so far, and dropped because older than the buffer.
    """

    t_ns: int
    position: np.ndarray
    yaw: float
    velocity: np.ndarray
    pose_cov: np.ndarray
    velocity_cov: np.ndarray
    gyro_bias: float
    stale: tuple[str, ...]
    fixes_fused: int
    fixes_dropped: int


def wrap_angle(a: float) -> float:
    """``a`` [rad] wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def reading_is_finite(reading: ImuReading | DvlReading | DepthReading | UsblFix) -> bool:
    """True when every number of ``reading`` is finite (a fix without a position counts as
    finite): what :meth:`Navigator.step` accepts."""
    if isinstance(reading, ImuReading):
        values = [reading.yaw, reading.yaw_var, reading.rate, reading.rate_var,
                  *_numbers(reading.accel), *_numbers(reading.accel_var)]
    elif isinstance(reading, DvlReading):
        values = [*_numbers(reading.velocity), *_numbers(reading.variance)]
    elif isinstance(reading, DepthReading):
        values = [reading.z, reading.var]
    else:
        values = _numbers(reading.variance)
        if reading.position is not None:
            values += _numbers(reading.position)
    return all(map(math.isfinite, values))


def _numbers(a) -> list[float]:
    """The numbers of an array-like as Python floats, flattened (math.isfinite on floats
    costs a tenth of numpy's isfinite on a (3,) array)."""
    return np.asarray(a, dtype=float).ravel().tolist()


@dataclass
class _Input:
    omega: float = 0.0                              # rad/s
    accel: tuple[float, ...] = (0.0, 0.0, 0.0)       # m/s^2
    rate_var: float = 0.0
    accel_var: tuple[float, ...] = (0.0, 0.0, 0.0)


@dataclass
class _Step:
    """One stored step: its input, its updates (replayed in order) and its posterior."""

    k: int
    inp: _Input
    updates: list[tuple] = field(default_factory=list)
    x: np.ndarray | None = None
    P: np.ndarray | None = None


class Navigator:
    """The filter of one vehicle, stepped once per lockstep step.

    Parameters
    ----------
    config : NavigatorConfig
        Validated configuration (noise, sensor selection, timeouts, buffer length).
    """

    def __init__(self, config: NavigatorConfig):
        self.config = c = config
        self.dt_ns = int(round(c.dt * 1e9))
        self._gyro = c.selects('imu', 'vyaw')
        self._accel_mask = tuple(float(c.selects('imu', a)) for a in ('ax', 'ay', 'az'))
        self._heading = c.selects('imu', 'yaw')
        self._dvl_axes = [(i, U + i) for i, a in enumerate(('vx', 'vy', 'vz'))
                          if c.selects('dvl', a)]
        self._depth = c.selects('depth', 'z')
        self._usbl_axes = [i for i, a in enumerate(('x', 'y', 'z')) if c.selects('usbl', a)]
        self._phi = math.exp(-c.dt / c.gyro_bias_tau)
        self._q = np.array(c.process_noise) * c.dt
        self._q[BG] += c.gyro_bias_sigma ** 2 * (1.0 - self._phi ** 2)
        self._enabled = {s: any(getattr(c, f'{s}_config')) for s in SENSORS}
        self._k: int | None = None
        self.x = np.zeros(N_STATE)
        self.x[:4] = c.initial_pose
        sig = np.array([*c.initial_sigma, *(3 * [c.initial_velocity_sigma]),
                        c.initial_velocity_sigma, c.gyro_bias_sigma, CURRENT_SIGMA,
                        CURRENT_SIGMA, c.heading_bias_sigma])
        self.P = np.diag(sig ** 2)
        self._input = _Input()
        self._buffer: deque[_Step] = deque(maxlen=c.buffer_steps + 1)
        self._heard: dict[str, int] = {}
        self.fixes_fused = 0
        self.fixes_dropped = 0
        self.ranges_dropped = 0
        self.ranges_gated = 0

    # ---- the step API ---------------------------------------------------------------------
    def step(self, k: int, readings: Readings | None = None, *, imu: ImuReading | None = None,
             dvl: DvlReading | None = None, depth: DepthReading | None = None,
             fix: UsblFix | None = None) -> Estimate:
        """Advance to step ``k`` with the readings due there and return the estimate at k dt.

        Parameters
        ----------
        k : int
            Step number (>= 0; larger than the previous call's, steps between are predicted
            with the held IMU input and no readings).
        readings : Readings or None
            The readings of step ``k`` (None where a sensor is not due or was unusable); a fix
            may be for an earlier measurement step (see the module docstring).
        imu, dvl, depth, fix
            The same readings one by one, when ``readings`` is None.

        Returns
        -------
        Estimate
            The state and covariances at ``k``.

        Raises
        ------
        InputError
            On a step not after the previous one, a non-finite reading, or a fix measured off
            the step grid or after ``k``.
        """
        if readings is None:
            readings = Readings(imu=imu, dvl=dvl, depth=depth, fix=fix)
        if self._k is None:
            if k < 0:
                raise InputError(f'step {k}: steps start at 0 or later')
            for s in SENSORS:
                self._heard[s] = k * self.dt_ns
        elif k <= self._k:
            raise InputError(f'step {k}: not after the previous step {self._k}')
        for r in (readings.imu, readings.dvl, readings.depth, readings.fix):
            if r is not None and not reading_is_finite(r):
                raise InputError(f'step {k}: a non-finite reading {r}')
        if self._k is not None:
            for j in range(self._k + 1, k):
                self._advance(j, Readings())
        self._advance(k, readings)
        if readings.fix is not None:
            self._fuse_fix(readings.fix, k)
        return self.estimate()

    def estimate(self) -> Estimate:
        """The estimate at the last step (see :class:`Estimate`); the arrays are copies."""
        if self._k is None:
            raise InputError('no step yet')
        t = self._k * self.dt_ns
        c = self.config
        stale = tuple(s for s in SENSORS if self._enabled[s] and t - self._heard[s]
                      > (c.fix_timeout if s == 'usbl' else c.sensor_timeout) * 1e9)
        x, P = self.x, self.P
        return Estimate(t_ns=t, position=x[:3].copy(), yaw=wrap_angle(float(x[PSI])),
                        velocity=x[U:R + 1].copy(), pose_cov=P[:4, :4].copy(),
                        velocity_cov=P[U:R + 1, U:R + 1].copy(), gyro_bias=float(x[BG]),
                        stale=stale, fixes_fused=self.fixes_fused,
                        fixes_dropped=self.fixes_dropped)

    def fuse_range(self, beacon_position, beacon_cov, measured_range: float,
                   range_sigma: float, *, independent: bool = False,
                   at_step: int | None = None) -> Estimate:
        """Fuse a one-way-travel-time range to a beacon whose position is itself uncertain.

        The range is the travel time times the sound speed the vehicle assumes (the caller
        converts), measured at the current step. The measurement is h(p) = |p - b|, linearised
        along the line of sight g = (p - b) / |p - b|; the beacon's covariance, projected on
        that line (g^T Sigma_b g), adds to the range variance (the beacon is considered, not
        estimated). Overconfidence from reusing correlated information (a neighbour's position
        estimate already holds what this vehicle told it) is guarded against by covariance
        intersection on the position, on the assumption that the two estimates share
        information through the positions alone (a heuristic: whole-state intersection is
        the strict bound; ``auv-bench navigation`` measures the result consistent): a Kalman
        update with R / (1 - w) and the prior with its position block inflated by 1/w (its
        cross terms by 1/sqrt(w), so every correlation stays), w the weight of
        :data:`CI_WEIGHTS` that minimises the trace of the whole posterior covariance; no
        update when no weight beats the prior. Inflating the whole prior (P / w) instead would
        grow, range after range, the states no range sees, such as the heading's split
        between psi and the AHRS bias (``test_ekf``). A range whose innovation lies beyond
        :data:`RANGE_GATE` standard deviations is left out and counted (``ranges_gated``).
        ``independent=True`` (a surveyed beacon sharing nothing with this vehicle) makes it
        the plain EKF update. The range is stored with the step, so a late USBL fix that
        rewinds past it fuses it again.

        Parameters
        ----------
        beacon_position : array_like
            (3,) beacon position in map_ned [m].
        beacon_cov : array_like
            (3, 3) covariance of the beacon position [m^2].
        measured_range : float
            Range [m] (travel time x sound speed).
        range_sigma : float
            Standard deviation of the range measurement [m], >= 0.
        independent : bool
            The beacon's error is independent of this vehicle's (plain update, no CI).
        at_step : int or None
            The step the range was measured at (an acoustic packet's send step: it arrives
            later), fused there by rewinding and replaying the buffer as a late USBL fix is;
            None: the current step. A range older than the buffer is dropped and counted in
            ``ranges_dropped``.

        Returns
        -------
        Estimate
            The estimate after the update.

        Raises
        ------
        InputError
            Before the first step, or on non-finite or malformed arguments.
        """
        if self._k is None:
            raise InputError('fuse_range before the first step')
        b = np.asarray(beacon_position, dtype=float).reshape(3)
        Sb = np.asarray(beacon_cov, dtype=float).reshape(3, 3)
        rho, sigma = float(measured_range), float(range_sigma)
        if not (np.all(np.isfinite(b)) and np.all(np.isfinite(Sb)) and math.isfinite(rho)
                and math.isfinite(sigma) and sigma >= 0):
            raise InputError(f'fuse_range: non-finite or negative input (beacon {b}, range '
                             f'{rho}, sigma {sigma})')
        update = ('range', b, Sb, rho, sigma * sigma, bool(independent))
        m = self._k if at_step is None else int(at_step)
        if m > self._k:
            raise InputError(f'fuse_range: measured at step {m}, after the current {self._k}')
        if not self._fuse_at(m, update):
            self.ranges_dropped += 1
        return self.estimate()

    # ---- internals ------------------------------------------------------------------------
    def _advance(self, k: int, readings: Readings) -> None:
        first = self._k is None
        imu = readings.imu
        if imu is not None:
            # a negative variance is ROS's "not measured": no noise of its own to add
            self._input = _Input(float(imu.rate), tuple(map(float, imu.accel)),
                                 max(float(imu.rate_var), 0.0),
                                 tuple(max(float(a), 0.0) for a in imu.accel_var))
        step = _Step(k, self._input)
        t = k * self.dt_ns
        if imu is not None:
            self._heard['imu'] = t
            if self._heading and imu.yaw_var >= 0:
                step.updates.append(('yaw', float(imu.yaw), float(imu.yaw_var)))
        if readings.dvl is not None:
            self._heard['dvl'] = t
            step.updates.append(('dvl', np.asarray(readings.dvl.velocity, dtype=float),
                                 np.asarray(readings.dvl.variance, dtype=float),
                                 bool(readings.dvl.bottom_lock)))
        if readings.depth is not None:
            self._heard['depth'] = t
            if self._depth and readings.depth.var >= 0:
                step.updates.append(('depth', float(readings.depth.z), float(readings.depth.var)))
        # the first step is the initial pose itself: no time passes, the gyro sets r
        self._predict(step.inp, 0.0 if first else self.config.dt)
        for u in step.updates:
            self._apply(u)
        step.x, step.P = self.x.copy(), self.P.copy()
        self._buffer.append(step)
        self._k = k

    def _fuse_fix(self, fix: UsblFix, k: int) -> None:
        if fix.position is None:
            return                                   # no fix this time: nothing heard
        m, off = divmod(int(fix.t_measured_ns), self.dt_ns)
        if off or m > k:
            raise InputError(f'step {k}: a fix measured at t={fix.t_measured_ns} ns, off the '
                             f'step grid or in the future')
        update = ('fix', np.asarray(fix.position, dtype=float),
                  np.asarray(fix.variance, dtype=float))
        if not self._fuse_at(m, update):
            self.fixes_dropped += 1
            return
        self._heard['usbl'] = k * self.dt_ns
        self.fixes_fused += 1

    def _fuse_at(self, m: int, update: tuple) -> bool:
        """Fuse ``update``, measured at step m, there: rewind to the posterior of m, update,
        replay the stored steps after it. False when m is older than the buffer."""
        oldest = self._buffer[0].k
        if m < oldest:
            return False
        i = m - oldest
        rec = self._buffer[i]
        assert rec.x is not None and rec.P is not None
        self.x, self.P = rec.x.copy(), rec.P.copy()
        self._apply(update)
        rec.updates.append(update)
        rec.x, rec.P = self.x.copy(), self.P.copy()
        for j in range(i + 1, len(self._buffer)):    # replay what came after, as it came
            rec = self._buffer[j]
            self._predict(rec.inp, self.config.dt)
            for u in rec.updates:
                self._apply(u)
            rec.x, rec.P = self.x.copy(), self.P.copy()
        return True

    def _predict(self, inp: _Input, dt: float) -> None:
        # Python floats throughout: arithmetic on numpy scalars costs ten times as much here
        x, y, z, psi, u, v, w, r, bg, cx, cy, bpsi = self.x.tolist()
        mx, my, mz = self._accel_mask
        ax, ay, az = inp.accel
        if self._gyro:
            r1, dr_dr, dr_db, dr_dom = inp.omega - bg, 0.0, -1.0, 1.0
        else:
            r1, dr_dr, dr_db, dr_dom = r, 1.0, 0.0, 0.0
        u1, v1, w1 = u + mx * ax * dt, v + my * ay * dt, w + mz * az * dt
        h = 0.5 * dt
        psi1 = psi + h * (r + r1)
        c0, s0, c1, s1 = math.cos(psi), math.sin(psi), math.cos(psi1), math.sin(psi1)
        # d(J(psi) nu)/dpsi at both ends of the step
        hp0x, hp0y = -u * s0 - v * c0, u * c0 - v * s0
        hp1x, hp1y = -u1 * s1 - v1 * c1, u1 * c1 - v1 * s1
        self.x = np.array([x + h * (u * c0 - v * s0 + u1 * c1 - v1 * s1),
                           y + h * (u * s0 + v * c0 + u1 * s1 + v1 * c1),
                           z + h * (w + w1), psi1, u1, v1, w1, r1, self._phi * bg, cx, cy,
                           bpsi])
        dpsi_dr, dpsi_db, dpsi_dom = h * (1.0 + dr_dr), h * dr_db, h * dr_dom
        F = _EYE.copy()
        F[_F_ROWS, _F_COLS] = (
            h * (hp0x + hp1x), h * (hp0y + hp1y), h * hp1x * dpsi_dr, h * hp1y * dpsi_dr,
            h * hp1x * dpsi_db, h * hp1y * dpsi_db, h * (c0 + c1), h * (s0 + s1),
            -h * (s0 + s1), h * (c0 + c1), dt, dpsi_dr, dpsi_db, dr_dr, dr_db, self._phi)
        G = np.zeros((N_STATE, 4))                    # inputs [omega, a_x, a_y, a_z]
        gx, gy, gz = mx * dt, my * dt, mz * dt
        G[_G_ROWS, _G_COLS] = (
            h * hp1x * dpsi_dom, h * hp1y * dpsi_dom, dpsi_dom, dr_dom,
            h * c1 * gx, h * s1 * gx, gx, -h * s1 * gy, h * c1 * gy, gy, h * gz, gz)
        P = F @ self.P @ F.T + (G * (inp.rate_var, *inp.accel_var)) @ G.T   # Q_u diagonal
        if dt > 0:
            P[_DIAG] += self._q
        self.P = P

    def _scalar(self, i: int, innovation: float, var: float) -> None:
        """Kalman update of state ``i`` measured directly with variance ``var``."""
        ph = self.P[:, i].copy()
        s = float(ph[i]) + var
        if s <= 0.0:
            return                                   # a perfect measurement of a known state
        self.x += ph * (innovation / s)
        self.P -= ph[:, None] * (ph / s)

    def _row(self, h: np.ndarray, innovation: float, var: float) -> None:
        """Kalman update of the scalar measurement h . s with variance ``var``."""
        ph = self.P @ h
        s = float(h @ ph) + var
        if s <= 0.0:
            return
        self.x += ph * (innovation / s)
        self.P -= np.outer(ph, ph / s)

    def _water_track(self, i: int, measured: float, var: float) -> None:
        """A water-track reading of body axis ``i`` (0: surge, 1: sway): the velocity over
        the ground less the current, R(psi)^T [c_x, c_y], on that axis."""
        psi, cx, cy = float(self.x[PSI]), float(self.x[CX]), float(self.x[CY])
        c, s = math.cos(psi), math.sin(psi)
        h = np.zeros(N_STATE)
        h[U + i] = 1.0
        if i == 0:                                    # current along the body's x axis
            along = cx * c + cy * s
            h[CX], h[CY], h[PSI] = -c, -s, -(-cx * s + cy * c)
        else:
            along = -cx * s + cy * c
            h[CX], h[CY], h[PSI] = s, -c, -(-cx * c - cy * s)
        self._row(h, measured - (float(self.x[U + i]) - along), var)

    def _apply(self, update: tuple) -> None:
        kind = update[0]
        x = self.x
        if kind == 'yaw':
            _, yaw, var = update
            self._row(_HEADING_ROW, wrap_angle(yaw - x[PSI] - x[BPSI]), var)
        elif kind == 'dvl':
            _, vel, var, bottom = update
            scale = self.config.dvl_scale_error
            for i, s in self._dvl_axes:
                if var[i] < 0:                        # negative: not measured (ROS convention)
                    continue
                var_i = var[i] + (scale * vel[i]) ** 2
                if bottom or i == 2:                  # over the ground (the current is level)
                    self._scalar(s, vel[i] - x[s], var_i)
                else:
                    self._water_track(i, vel[i], var_i)
        elif kind == 'depth':
            _, z, var = update
            self._scalar(Z, z - x[Z], var)
        elif kind == 'fix':
            _, pos, var = update
            for i in self._usbl_axes:
                if var[i] >= 0:
                    self._scalar(X + i, pos[i] - x[X + i], var[i])
        else:
            self._range(*update[1:])

    def _range(self, b: np.ndarray, Sb: np.ndarray, rho: float, var: float,
               independent: bool) -> None:
        d = self.x[:3] - b
        rho_hat = float(np.linalg.norm(d))
        if rho_hat < 1e-6:
            return                                   # on the beacon: no direction to pull
        g = d / rho_hat
        Rr = var + float(g @ Sb @ g)
        ph = self.P[:, :3] @ g                       # P H^T, (12,)
        s = float(g @ ph[:3])                        # H P H^T
        innovation = rho - rho_hat
        if innovation * innovation > RANGE_GATE ** 2 * (s + Rr):
            self.ranges_gated += 1                   # an outlier, or a linearisation gone
            return                                   # wrong: left out, counted
        if independent:
            self._kalman(self.P, ph, s + Rr, innovation)
            return
        # the prior P_w = D P D, D = diag(1/sqrt(w) on x, y, z, 1 elsewhere): then
        # P_w h = (ph_pos / w, ph_rest / sqrt(w)), h' P_w h = s / w, and w minimises the trace
        # of the posterior P_w - (P_w h)(P_w h)' / S_w, S_w = s / w + R / (1 - w)
        ws = CI_WEIGHTS
        pos, rest = float(np.trace(self.P[:3, :3])), float(np.trace(self.P[3:, 3:]))
        pp_pos, pp_rest = float(ph[:3] @ ph[:3]), float(ph[3:] @ ph[3:])
        trace = (pos / ws + rest - (pp_pos / ws ** 2 + pp_rest / ws)
                 / (s / ws + Rr / (1.0 - ws)))
        best = int(np.argmin(trace))
        if trace[best] >= pos + rest:
            return
        w = float(ws[best])
        scale = np.ones(N_STATE)
        scale[:3] = 1.0 / math.sqrt(w)
        self._kalman(self.P * np.outer(scale, scale), ph * scale / math.sqrt(w),
                     s / w + Rr / (1.0 - w), innovation)

    def _kalman(self, prior: np.ndarray, ph: np.ndarray, S: float, innovation: float) -> None:
        """The update x += ph innovation / S, P = prior - ph ph' / S (ph = prior h')."""
        if S <= 0.0:
            return
        self.x += ph * (innovation / S)
        self.P = prior - np.outer(ph, ph / S)
