"""One simulated vehicle, stepped once per lockstep step: the plant, its current, its faults.

The simulator node (:mod:`auv_sim.sim_node`) and the in-process twin of the graph
(:mod:`auv_bringup.twin`) both fly a vehicle through :class:`Vehicle`, so what a step does to the
true state is written once: the commanded thrust saturated to the actuator limits, scaled by a
thrust fault once it strikes, held over the step with the ocean current (zero-order hold) and
integrated by RK4 (:func:`auv_sim.integrator.vehicle_step`); then the current advances.

The vehicle simulated may differ from the model the controller inverts (``plant``: mass,
added-mass and damping factors, :func:`auv_sim.params.scaled`). A planned loss ends the vehicle
at a step: its state at that step is its last.

The vehicle flies in the true world (:class:`auv_common.world.World`, moving and pop-up
obstacles included). With a sonar configured it pings every ``round(1 / (rate dt))`` steps,
from step 0 on, from its true pose (:meth:`Vehicle.ping`, :mod:`auv_sim.sonar`); the sonar's
draws come from a stream spawned off the vehicle's seed, made only when there is a sonar, so a
vehicle without one keeps every draw of its current.

With a navigation model other than the truth (``navigation``,
:class:`auv_common.navspec.NavigationSpec`), :meth:`Vehicle.sensors` returns the readings due
at the state held (:mod:`auv_sim.navsensors`): the IMU, DVL and depth sensor every
``round(1 / (rate dt))`` steps from step 0, and, with ``usbl`` among the fixes, the USBL fix
measured at each step m = j P (j >= 1, P the period in steps) delivered at step m + L (L the
latency in steps, the travel time of ``max_range`` at the water's sound speed); with
``ranging`` among them, the range to the station that the broadcast of each such step gives,
delivered at the same step m + L. Their draws come from three more streams spawned off the
seed, children 2 (the sensors, the biases' start and the DVL's scale-factor error first), 1
(the USBL's fixes and dropouts) and 3 (the station ranges' dropouts) of
``SeedSequence(seed).spawn(4)``, distinct from the sonar's child 0; they are made only then,
so a vehicle navigating on the truth draws exactly what it drew before.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from auv_common.comms import SOUND_SPEED
from auv_common.errors import ParameterError
from auv_common.navreadings import Readings, StationRange, UsblFix
from auv_common.navspec import NavigationSpec
from auv_common.sonarspec import SonarSpec
from auv_common.stamps import step_ns
from auv_common.world import World, world_from_parameters
from auv_sim import navsensors, sonar
from auv_sim.current import CurrentParams, OceanCurrent
from auv_sim.dynamics import saturate
from auv_sim.integrator import vehicle_step
from auv_sim.kinematics import wrap_angle
from auv_sim.params import VehicleParams, load_vehicle_params, scaled

Vector4 = tuple[float, float, float, float]


@dataclass(frozen=True)
class VehicleConfig:
    """Everything that fixes one simulated vehicle's run, as the simulator's parameters say it.

    dt [s]; initial pose [x, y, z, psi] in map_ned [m, m, m, rad] and body velocity [u, v, w,
    r] [m/s, m/s, m/s, rad/s]; the vehicle YAML (None: the shipped one); the current and the
    seed of its random part; the plant's [mass, added mass, damping] factors; a thrust fault
    (from ``thrust_fault_at`` s the actuators deliver ``thrust_fault_scale`` of the command;
    < 0: never) and a planned loss at ``lost_at`` s (< 0: never); the true ``world`` and the
    ``sonar`` (None: none).
    """

    dt: float
    initial_pose: Vector4
    initial_velocity: Vector4 = (0.0, 0.0, 0.0, 0.0)
    params_file: str | None = None
    current: CurrentParams = CurrentParams()
    seed: int = 0
    plant: tuple[float, float, float] = (1.0, 1.0, 1.0)
    thrust_fault_at: float = -1.0
    thrust_fault_scale: float = 1.0
    lost_at: float = -1.0
    world: World = World()
    sonar: SonarSpec | None = None
    navigation: NavigationSpec | None = None
    usbl_dropout: float = 0.0
    water_sound_speed: float = SOUND_SPEED

    def __post_init__(self) -> None:
        if not 0.0 < self.thrust_fault_scale <= 1.0:
            raise ParameterError('thrust_fault_scale', 'must be in (0, 1]',
                                 self.thrust_fault_scale)
        if self.sonar is not None:
            self.sonar.steps_between(self.dt, 'sonar_rate')   # a rate off the step grid
        navsensors.check_dropout(self.usbl_dropout)
        if self.navigation is not None and self.navigation.active:
            for which in ('imu', 'dvl', 'depth'):
                self.navigation.steps_between(self.dt, which, f'nav_{which}_rate')
            self.navigation.usbl_period_steps(self.dt, 'nav_usbl_period')
            self.navigation.usbl_latency_steps(self.dt, self.water_sound_speed)

    @classmethod
    def from_parameters(cls, v: Mapping[str, Any]) -> VehicleConfig:
        """The configuration from the simulator node's checked parameter values (its
        ``PARAMETERS`` table: the launcher writes the same dictionary for the twin)."""
        return cls(dt=float(v['dt']), initial_pose=_vector4(v['initial_pose']),
                   initial_velocity=_vector4(v.get('initial_velocity', (0.0,) * 4)),
                   params_file=v.get('params_file') or None,
                   current=CurrentParams(mean=tuple(v['current_mean']),
                                         sigma=tuple(v['current_sigma']),
                                         time_constant=v['current_time_constant']),
                   seed=int(v['seed']), plant=_vector3(v['plant']),
                   thrust_fault_at=float(v['thrust_fault_at']),
                   thrust_fault_scale=float(v['thrust_fault_scale']),
                   lost_at=float(v['lost_at']), world=_world(v.get('world', [0.0])),
                   sonar=SonarSpec.from_parameters(v),
                   navigation=(NavigationSpec.from_parameters(v) if 'nav_model' in v
                               else None),
                   usbl_dropout=v.get('nav_usbl_dropout', 0.0),
                   water_sound_speed=_water(v.get('nav_water_sound_speed', SOUND_SPEED)))


def _water(value: object) -> float:
    if (isinstance(value, bool) or not isinstance(value, int | float)
            or not 0 < value < float('inf')):
        raise ParameterError('nav_water_sound_speed', 'must be a positive number', value)
    return float(value)


def _world(values: Sequence[float]) -> World:
    try:
        return world_from_parameters(values)
    except ValueError as exc:
        raise ParameterError('world', str(exc), list(values)[:8]) from None


def _vector3(values: Sequence[float]) -> tuple[float, float, float]:
    a, b, c = (float(x) for x in values)
    return a, b, c


def _vector4(values: Sequence[float]) -> Vector4:
    a, b, c, d = (float(x) for x in values)
    return a, b, c, d


def step_of(t: float, dt: float) -> int | None:
    """The step of an event time [s] on the grid of ``dt`` (< 0: no event, None)."""
    return round(t / dt) if t >= 0 else None


class Vehicle:
    """A vehicle's true state and what acts on it; :meth:`step` advances it by one dt.

    ``k`` is the step of the state held (eta, nu at t_k = k dt); ``params`` the plant
    simulated (the model scaled by the plant factors); ``limits`` the actuator limits
    [N, N, N, N m], 0 where the vehicle has no actuator.
    """

    def __init__(self, config: VehicleConfig, model: VehicleParams | None = None):
        self.config = config
        mass, added, damping = config.plant
        base = model if model is not None else load_vehicle_params(config.params_file)
        self.params = scaled(base, mass=mass, added_mass=added, damping=damping)
        self.current = OceanCurrent(config.current, np.random.default_rng(config.seed))
        self.dt = config.dt
        self.k = 0
        self.eta = np.array(config.initial_pose, dtype=float)
        self.eta[3] = wrap_angle(float(self.eta[3]))
        self.nu = np.array(config.initial_velocity, dtype=float)
        self.fault_step = step_of(config.thrust_fault_at, config.dt)
        self.lost_step = step_of(config.lost_at, config.dt)
        self.limits = tuple(m if on else 0.0 for m, on in zip(self.params.max_thrust,
                                                               self.params.actuated,
                                                               strict=True))
        self.world = config.world
        self.sonar = config.sonar
        self.ping_every = 0 if config.sonar is None else config.sonar.steps_between(config.dt)
        # spawned only with a sonar: the current's generator above is left untouched
        self.sonar_rng = (None if config.sonar is None else np.random.default_rng(
            np.random.SeedSequence(config.seed).spawn(1)[0]))
        self.nu_prev: np.ndarray | None = None     # nu at k - 1 (None at step 0)
        nav = config.navigation
        self.navigation = nav if nav is not None and nav.active else None
        self._readings: tuple[int, Readings] | None = None
        self._pending: dict[int, UsblFix] = {}     # delivery step -> fix measured before
        self._heard: dict[int, StationRange] = {}  # delivery step -> station range sent before
        if self.navigation is not None:
            self._start_sensors(self.navigation)

    def _start_sensors(self, nav: NavigationSpec) -> None:
        # children 1-3 of spawn(4): the sonar keeps child 0 (spawn(1)[0] == spawn(4)[0])
        children = np.random.SeedSequence(self.config.seed).spawn(4)
        self.nav_rng = np.random.default_rng(children[2])
        self.usbl_rng = np.random.default_rng(children[1])
        self.station_rng = np.random.default_rng(children[3])
        self.speed_ratio = nav.sound_speed / self.config.water_sound_speed
        self.imu_every = nav.steps_between(self.dt, 'imu')
        self.dvl_every = nav.steps_between(self.dt, 'dvl')
        self.depth_every = nav.steps_between(self.dt, 'depth')
        self.usbl_every = nav.usbl_period_steps(self.dt)
        self.usbl_latency = nav.usbl_latency_steps(self.dt, self.config.water_sound_speed)
        self.gyro_bias, self.accel_bias, self.heading_bias = navsensors.initial_biases(
            nav.imu, self.nav_rng)
        self.dvl_scale = navsensors.scale_factor(nav.dvl, self.nav_rng)

    @property
    def lost(self) -> bool:
        """Whether the state held is the vehicle's last (its planned loss has come)."""
        return self.lost_step is not None and self.k >= self.lost_step

    def step(self, tau: Sequence[float] | np.ndarray) -> None:
        """Integrate one dt from step k under the commanded ``tau`` [N, N, N, N m] (saturated
        here, then scaled by a thrust fault in force at k) and the current; k becomes k + 1."""
        force = saturate(self.params, tau)
        if self.fault_step is not None and self.k >= self.fault_step:
            force = force * self.config.thrust_fault_scale
        state = vehicle_step(self.params, self.eta, self.nu, force, self.dt,
                             self.current.velocity)
        self.current.step(self.dt)
        self.nu_prev = self.nu
        self.eta, self.nu = state.eta, state.nu
        self.k += 1

    @property
    def pings_now(self) -> bool:
        """Whether the sonar pings at the state held (a sonar, k a multiple of its period)."""
        return self.sonar is not None and self.k % self.ping_every == 0

    def ping(self, others: np.ndarray | None = None) -> sonar.Ping | None:
        """The sonar's ping at step k from the true pose, or None when it does not ping now.

        ``others``: (M, 3) true positions of the other vehicles [m, map_ned] (None: unseen).
        """
        if not self.pings_now:
            return None
        assert self.sonar is not None and self.sonar_rng is not None
        return sonar.ping(self.sonar, self.world, self.k * self.dt, self.eta[:3],
                          sonar.rotation_from_yaw(float(self.eta[3])), self.sonar_rng,
                          others=others)

    def sensors(self) -> Readings:
        """The navigation readings due at the state held (module docstring).

        Returns
        -------
        Readings
            The IMU, DVL and depth readings of step k when due, and the USBL fix and the
            station range delivered at k (measured L steps before); every field None when the
            vehicle navigates on the truth. Drawn once per step: a second call at the same k
            returns the same readings.
        """
        nav = self.navigation
        if nav is None:
            return Readings()
        if self._readings is not None and self._readings[0] == self.k:
            return self._readings[1]
        k, rng = self.k, self.nav_rng
        t_ns = k * step_ns(self.dt)
        psi, z = float(self.eta[3]), float(self.eta[2])
        imu = dvl = depth = None
        if k % self.imu_every == 0:
            imu = navsensors.imu_reading(
                nav.imu, t_ns, psi, float(self.nu[3]),
                navsensors.body_acceleration(self.nu, self.nu_prev, self.dt),
                self.gyro_bias, self.accel_bias, rng, self.heading_bias)
            period = self.imu_every * self.dt
            self.gyro_bias = float(navsensors.gauss_markov(
                self.gyro_bias, nav.imu.gyro_bias, nav.imu.gyro_bias_tau, period, rng))
            self.accel_bias = navsensors.gauss_markov(
                self.accel_bias, nav.imu.accel_bias, nav.imu.accel_bias_tau, period, rng)
        if k % self.dvl_every == 0:
            dvl = navsensors.dvl_reading(nav.dvl, t_ns, self.nu, psi, self.current.velocity, z,
                                         nav.seabed, self.dvl_scale, rng)
        if k % self.depth_every == 0:
            depth = navsensors.depth_reading(nav.depth, t_ns, z, rng)
        if k >= self.usbl_every and k % self.usbl_every == 0:
            if 'usbl' in nav.fixes:
                self._pending[k + self.usbl_latency] = navsensors.usbl_fix(
                    nav.usbl, t_ns, self.eta[:3], self.config.usbl_dropout, self.usbl_rng)
            if 'ranging' in nav.fixes:
                self._heard[k + self.usbl_latency] = navsensors.station_range(
                    nav.usbl, t_ns, self.eta[:3], self.speed_ratio, self.config.usbl_dropout,
                    self.station_rng)
        readings = Readings(imu, dvl, depth, self._pending.pop(k, None),
                            self._heard.pop(k, None))
        self._readings = (k, readings)
        return readings
