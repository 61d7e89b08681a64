"""Mission files: a scenario's environment plus a fleet, its formation and its communication graph.

Schema (every key below; unknown keys are errors, like scenario files)::

    name: paper-rich-different-sources
    bounds: {min: [0, 0, 0], max: [500, 500, 500]}   # as in a scenario file
    safety_distance: 5.0
    obstacles:                       # spheres (metres, map_ned); each entry is one of:
      - {center: [x, y, z], radius: r}                # static, on the chart (planned around)
      - {center: [x, y, z], radius: r, known: false}  # static, missing from the chart
      - {center: [x, y, z], radius: r, appear_at: 200.0}   # absent before t = 200 s (pop-up)
      - {center: [x, y, z], radius: r, velocity: [1.0, -1.0, 0.0]}   # m/s from t = 0
      - {radius: r, track: [[0.0, [x, y, z]], [400.0, [x, y, z]]]}
                                     # piecewise-linear track of [t (s), position]: at the
                                     # first point before its time, at the last after; any
                                     # entry may add appear_at and known
    goal: [490, 490, 490]            # the leader's goal; follower k's goal slot is goal + offset_k
    vehicles:                        # the leader first; names are ROS namespaces
      - {name: auv0, start: [10, 10, 10]}                       # offset defaults to [0, 0, 0]
      - {name: auv1, start: [130, 260, 200], offset: [-20, 20, 0],
         plant: {mass: 1.2, added_mass: 0.8, damping: 1.3},     # optional: see plant below
         fixes: [ranging]}                                      # optional: its own fixes
                                                                # (navigation.fixes below)
    plant_mismatch: 10               # optional, percent: each vehicle without its own `plant`
                                     # draws mass, added-mass and damping factors uniformly in
                                     # [1 - p, 1 + p] from the run's seed (the controller keeps
                                     # the nominal model)
    faults:                          # optional, at simulated times (s)
      - {vehicle: auv1, at: 60.0, kind: thrust, scale: 0.25}  # actuators give 25 % from then on
      - {vehicle: auv0, at: 200.0, kind: hold, duration: 40.0}  # stop and hold 40 s, go on
      - {vehicle: auv2, at: 300.0, kind: lost}                # the vehicle ends at that step
      - {vehicle: auv1, at: 60.0, kind: comms, duration: 120.0, dropout: 1.0}
                                     # the links to and from auv1 (every link without
                                     # `vehicle`) lose frames with that probability from `at`
                                     # for `duration` s (to the end without one), on top of
                                     # the channel's own loss
    formation:                       # optional; every key has a default
      edges: [[auv0, auv1], ...]     # undirected communication graph; default: complete graph
      range: 250.0                   # H, communication range, metres
      speed: 1.5                     # nominal speed of the virtual leader, m/s
    comms:                           # optional (auv_common.comms: the models and the schedule)
      model: bernoulli               # bernoulli | gilbert-elliott (every step, fixed delay)
                                     # | acoustic (TDMA, propagation, range loss)
      dropout: 0.0                   # loss probability in [0, 1] (1: nothing arrives)
      period: 0.5                    # bernoulli/gilbert-elliott: a packet per vehicle every
                                     # period, s (whole steps)
      delay: 0.2                     # bernoulli/gilbert-elliott: one-way delay, s (whole steps)
      frame_bytes: 128               # bernoulli/gilbert-elliott: the largest frame, bytes (the
                                     # acoustic model's is what fits in a slot less its guard)
      burst_length: 5.0              # bursty loss: mean length of a loss burst, packets
      loss: bernoulli                # acoustic: the loss law on top of range loss, bernoulli
                                     # (independent) or gilbert-elliott (bursty)
      bitrate: 1200.0                # acoustic: modem bit rate, bit/s
      sound_speed: 1500.0            # acoustic: m/s
      slot: 1.0                      # acoustic: TDMA slot per vehicle, s (whole steps)
      critical_range: 500.0          # acoustic: no range loss within, m
      max_range: 1000.0              # acoustic: nothing arrives beyond, m
    timing:                          # optional
      dt: 0.1                        # control and integration step, seconds
      max_time: 1500.0               # simulated seconds before the mission is declared failed
    sonar:                           # optional: a forward-looking sonar on every vehicle
      range: 120.0                   # m (auv_common.sonarspec: every key, its default)
      fov: [130.0, 20.0]             # deg, horizontal and vertical
      rate: 2.0                      # pings per second (a whole number of steps apart)
      range_noise: 0.5               # m, 1 sigma
      bearing_noise: 0.5             # deg, 1 sigma
      detection_probability: 0.9
      false_alarm_rate: 0.05         # spurious detections per ping
    navigation:                      # optional: what each vehicle's odometry is
      model: ins-dvl                 # truth (default: odom is the true state) | ins-dvl (a
                                     # filter on an IMU, a DVL and a depth sensor)
      fixes: [usbl]                  # any of usbl, ranging ([] = dead reckoning); ranging
                                     # only with comms.model: acoustic
      usbl: {position: [250, 250, 0], period: 10.0, noise: 0.005, max_range: 1000.0}
                                     # m, s (whole steps), fraction of slant range, m;
                                     # position defaults to the centre of the bounds' top face
      sound_speed: 1500.0            # m/s the vehicles assume (comms.sound_speed: the water's)
      seabed: null                   # seabed depth, m (null: the bounds' deepest face)
      handover: 20.0                 # s over which a correction reaches what it steers by
      velocity_filter: 3.0           # s: the controller's low-pass of the estimate's velocity
      velocity_disturbance: 5.0      # s: that low-pass learns its model's error from the IMU
      boundary_layer: 0.3            # m/s: the controller's boundary layer (x, y, z) on it
      sensors:                       # every key optional (auv_common.navspec: every key, its
        imu: {rate: 10.0, heading_noise: 0.5}   # default, unit and source); rates in Hz,
        dvl: {rate: 5.0, bottom_range: 90.0}    # a whole number of steps apart
        depth: {rate: 5.0, noise: 0.05}
    replan:                          # optional, needs a sonar: re-plan around what it sees
      enabled: true                  # default: true with a sonar: block (false: fly the
                                     # first plan whatever the sonar sees)
      budget: 2.0                    # s from the decision to the new path being flown
    reactive:                        # optional, needs a sonar: the local avoidance layer
      enabled: true                  # default: true with a sonar: block
                                     # (auv_common.replanspec: every key, its default)
    current:                         # optional ocean current, map_ned, m/s (default: none)
      mean: [0.1, -0.05, 0.0]        # constant part
      sigma: [0.03, 0.03, 0.01]      # stationary std of the first-order Gauss-Markov part
      time_constant: 60.0            # of the Gauss-Markov part, seconds; each vehicle draws
                                     # its own realisation (seeded per vehicle)

Offsets are in ``map_ned`` (world) axes, so formation slots do not rotate with the leader's
heading; every start and every goal slot is checked like a scenario's start and goal. Every
vehicle must reach the leader through the communication graph.

Obstacles (:mod:`auv_common.world`): ``known`` defaults to true for a static obstacle without
``appear_at`` and to false otherwise; ``known: true`` on a moving or pop-up obstacle tells the
fleet its whole motion (or its appearance) before the start. Only the known static obstacles
present from the start are the planner's (``Mission.scenario.centers`` and ``radii``);
``Mission.world`` holds every obstacle, the truth. Besides a radius <= 0, ``center`` beside
``track``, neither, fewer than two track points and track times that do not increase, a
mission is refused when an obstacle that is not a static charted one moves faster than
:data:`MAX_OBSTACLE_SPEED`, has its centre outside the bounds while present up to
``timing.max_time``, comes within the safety distance of a vehicle's start at t = 0 or of a
goal slot at any time up to ``timing.max_time`` (exact: the centre moves on straight
segments), or appears only at or after ``timing.max_time``.

A fault hits the fleet when it is formed, or on a different-sources mission possibly before:
a thrust fault before a follower joins slows its approach leg, and the consensus on theta makes
the others wait for it just the same (theta is nominal time on every leg); a hold before joining
stops the vehicle on its approach leg.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path

import numpy as np

from auv_common import comms
from auv_common.comms import ChannelModel, LossModel, Schedule, airtime_s, schedule_for
from auv_common.errors import ParameterError
from auv_common.navspec import FIXES, NavigationSpec
from auv_common.replanspec import ReplanSpec
from auv_common.sonarspec import SonarSpec
from auv_common.world import Obstacle, World
from auv_planner.errors import ScenarioError
from auv_planner.scenario import Scenario, check_point, parse_environment
from auv_planner.validate import mapping, number, read_yaml, text, vector

MISSION_KEYS = {'name', 'bounds', 'safety_distance', 'obstacles', 'goal', 'vehicles',
                'formation', 'comms', 'timing', 'current', 'faults', 'plant_mismatch', 'sonar',
                'navigation', 'replan', 'reactive'}
COMMS_KEYS = {'model', 'dropout', 'delay', 'period', 'burst_length', 'loss', 'bitrate',
              'sound_speed', 'slot', 'critical_range', 'max_range', 'frame_bytes'}
FIXED_KEYS = {'delay', 'period', 'frame_bytes'}
ACOUSTIC_KEYS = {'loss', 'bitrate', 'sound_speed', 'slot', 'critical_range', 'max_range'}
#: The fastest an obstacle may move, m/s: above the vehicle's own top speed (2.38 m/s at full
#: surge thrust, auv_sim's vehicle.yaml), so nothing faster could be dodged or tracked.
MAX_OBSTACLE_SPEED = 3.0


class FaultKind(Enum):
    """What a planned fault does to its vehicle (``faults[].kind`` of a mission)."""
    THRUST = 'thrust'       # the simulator applies scale x the commanded force and moment
    HOLD = 'hold'           # the vehicle's formation node stops its progress for duration
    LOST = 'lost'           # the vehicle ends at that step (its nodes stop, processes end)
    COMMS = 'comms'         # the channel loses frames on the vehicle's links (or every link)


@dataclass(frozen=True)
class Plant:
    """Factors by which a vehicle's real dynamics differ from the model (1: as modelled)."""

    mass: float = 1.0           # rigid-body mass and inertia (weight and buoyancy alike)
    added_mass: float = 1.0     # added masses and the added-mass Coriolis term
    damping: float = 1.0        # every damping and lift-like derivative


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of the fleet as the mission file gives it.

    Attributes
    ----------
    name : str
        ROS namespace of the vehicle.
    start : tuple of 3 float
        Start position in map_ned [m].
    offset : tuple of 3 float
        Formation slot relative to the leader in map_ned axes [m]; (0, 0, 0) for the leader.
    plant : Plant or None
        Its own dynamics factors; None draws them from ``plant_mismatch``.
    fixes : tuple of str or None
        Its own position fixes (``usbl``, ``ranging``) instead of the mission's
        ``navigation.fixes``; None: the mission's.
    """
    name: str
    start: tuple[float, float, float]
    offset: tuple[float, float, float]
    plant: Plant | None = None  # None: drawn from plant_mismatch (nominal if that is 0)
    fixes: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Fault:
    """A planned fault: ``kind`` hits ``vehicle`` at simulated time ``at`` [s].

    ``scale`` (thrust faults) is the share of the commanded thrust delivered from then on, in
    (0, 1]; ``duration`` how long a hold lasts, or a comms fault (math.inf: to the end),
    seconds; ``dropout`` (comms faults) the loss probability on the vehicle's links, on top of
    the channel's own. A comms fault's ``vehicle`` is '' when it hits every link.
    """
    vehicle: str
    at: float                   # simulated time, s
    kind: FaultKind
    scale: float = 1.0          # thrust: the share of the commanded thrust delivered
    duration: float = 0.0       # hold, comms: s
    dropout: float = 0.0        # comms: loss probability in [0, 1]


@dataclass(frozen=True)
class FormationConfig:
    """The formation section of a mission.

    Attributes
    ----------
    edges : tuple of (str, str)
        Undirected links of the communication graph, by vehicle name.
    range : float
        H, the communication range, metres.
    speed : float
        Nominal speed of the virtual leader, m/s.
    """
    edges: tuple[tuple[str, str], ...]
    range: float = 250.0
    speed: float = 1.5


@dataclass(frozen=True)
class CommsConfig:
    """The communication section of a mission, its models in :mod:`auv_common.comms`.

    Durations in seconds, ranges in metres, ``bitrate`` in bit/s; ``dropout`` is a loss
    probability in [0, 1]. The fixed-delay settings (``delay``, ``period``) and the acoustic ones
    (``loss``, ``bitrate``, ``sound_speed``, ``slot``, ``critical_range``, ``max_range``) apply
    only to their models (module docstring).
    """
    model: ChannelModel = ChannelModel.BERNOULLI
    dropout: float = 0.0
    delay: float = 0.2              # fixed-delay models, s
    period: float = comms.PERIOD    # fixed-delay models, s
    burst_length: float = 5.0       # bursty loss, packets
    loss: LossModel = LossModel.BERNOULLI   # acoustic: the loss law on top of range loss
    bitrate: float = comms.BITRATE          # acoustic, bit/s
    sound_speed: float = comms.SOUND_SPEED  # acoustic, m/s
    slot: float = comms.SLOT                # acoustic, s
    critical_range: float = comms.CRITICAL_RANGE   # acoustic, m
    max_range: float = comms.MAX_RANGE      # acoustic, m
    frame_bytes: int = comms.FRAME_BYTES    # fixed-delay models, bytes

    @property
    def budget(self) -> int:
        """The largest frame in bytes (:func:`auv_common.comms.frame_budget`)."""
        return comms.budget_of(self)

    @property
    def loss_law(self) -> LossModel:
        """The loss law in force: the model's own, or ``loss`` for the acoustic model."""
        if self.model is ChannelModel.ACOUSTIC:
            return self.loss
        return LossModel(self.model.value)

    def schedule(self, n: int, dt: float) -> Schedule:
        """When each of ``n`` vehicles sends and when verdicts are due (auv_common.comms)."""
        return schedule_for(self.model, n, dt, delay=self.delay, bitrate=self.bitrate,
                            slot=self.slot, period=self.period)

    def cycle_s(self, n: int, dt: float) -> float:
        """Seconds between two packets of the same vehicle."""
        return self.schedule(n, dt).cycle_steps * dt


@dataclass(frozen=True)
class TimingConfig:
    """Control and integration step ``dt`` [s]; ``max_time``: simulated seconds before failure."""
    dt: float = 0.1
    max_time: float = 1500.0


@dataclass(frozen=True)
class CurrentConfig:
    """The ocean current in map_ned: a constant ``mean`` [m/s] plus a first-order Gauss-Markov part
    with stationary standard deviation ``sigma`` [m/s] per axis and ``time_constant`` [s].
    """
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_constant: float = 60.0


@dataclass(frozen=True, eq=False)
class Mission:
    """A validated mission.

    ``scenario`` holds the environment as the planner sees it (its obstacles: the known static
    ones; start and goal are the leader's); ``world`` every obstacle of the file, in its order,
    as it truly is (:meth:`World.chart` is what the fleet is told); ``sonar`` the sonar every
    vehicle carries (None: none); ``navigation`` how every vehicle navigates (None: no block,
    on the truth), its seabed and USBL station resolved against the bounds; ``replan`` when
    the fleet re-plans and reacts to what it sees (both off without a sonar).
    """

    name: str
    scenario: Scenario
    goal: tuple[float, float, float]
    vehicles: tuple[Vehicle, ...]
    formation: FormationConfig
    comms: CommsConfig
    timing: TimingConfig
    current: CurrentConfig = CurrentConfig()
    faults: tuple[Fault, ...] = ()
    plant_mismatch: float = 0.0     # percent
    world: World = field(default_factory=World)
    sonar: SonarSpec | None = None
    navigation: NavigationSpec | None = None
    replan: ReplanSpec = ReplanSpec()

    def faults_of(self, name: str, kind: FaultKind | None = None) -> list[Fault]:
        """The faults of vehicle ``name``, only those of ``kind`` if given, in the file's order."""
        return [f for f in self.faults if f.vehicle == name and kind in (None, f.kind)]

    def lost_at(self, name: str) -> float | None:
        """When a planned loss ends the vehicle, s (None: never)."""
        lost = self.faults_of(name, FaultKind.LOST)
        return lost[0].at if lost else None

    @property
    def names(self) -> list[str]:
        """Vehicle names in fleet order, leader first."""
        return [v.name for v in self.vehicles]

    def navigation_of(self, k: int) -> NavigationSpec | None:
        """How vehicle k navigates: the mission's navigation with the vehicle's own fixes."""
        own = self.vehicles[k].fixes
        if self.navigation is None or own is None:
            return self.navigation
        return replace(self.navigation, fixes=own)

    def goal_of(self, k: int) -> np.ndarray:
        """Goal slot of vehicle k: the leader's goal plus its formation offset, metres."""
        return np.add(self.goal, self.vehicles[k].offset)

    def neighbours(self, name: str) -> list[str]:
        """Names linked to ``name`` in the undirected communication graph, in fleet order."""
        linked = {b for a, b in self.formation.edges if a == name}
        linked |= {a for a, b in self.formation.edges if b == name}
        return [n for n in self.names if n in linked]

    def with_comms(self, **changes) -> Mission:
        """The mission with comms settings replaced (validated like the file's); ``model`` and
        ``loss`` may be given by name."""
        if isinstance(changes.get('model'), str):
            changes['model'] = ChannelModel(changes['model'])
        if isinstance(changes.get('loss'), str):
            changes['loss'] = LossModel(changes['loss'])
        comms = replace(self.comms, **changes)
        _check_comms(comms, self.timing.dt, len(self.vehicles), self.formation.range)
        return replace(self, comms=comms)


def parse_mission(data: object, *, source: str = '') -> Mission:
    """Validate a mission mapping (as read from YAML)."""
    sc, data, world = parse_environment(
        data, allowed=MISSION_KEYS, required={'bounds', 'safety_distance', 'goal', 'vehicles'},
        source=source, moving=True)
    try:
        return _parse_fleet(sc, data, world)
    except ScenarioError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value, source=source) from None


def _parse_fleet(sc: Scenario, data: Mapping, world: World) -> Mission:
    goal = vector(data['goal'], 'goal', 3)
    chart = [i for i, o in enumerate(world.obstacles) if o.charted_static]
    vehicles = _vehicles(sc, goal, data['vehicles'], chart)
    formation = _formation(vehicles, data.get('formation') or {})
    _check_connected(vehicles, formation.edges)
    timing = _timing(data.get('timing') or {})
    comms = _comms(data.get('comms') or {}, timing.dt, len(vehicles), formation.range)
    mismatch = number(data.get('plant_mismatch', 0.0), 'plant_mismatch', minimum=0.0)
    if mismatch > 50:
        raise ScenarioError('plant_mismatch', 'must be a percentage in [0, 50]', mismatch)
    leader = sc.with_endpoints(vehicles[0].start, goal)
    current = _current(data.get('current') or {})
    faults = _faults(data.get('faults') or [], vehicles, timing)
    _check_world(world, data.get('obstacles') or [], sc, vehicles, goal, timing)
    sonar = _sonar(data['sonar'], timing.dt) if 'sonar' in data else None
    navigation = (_navigation(data['navigation'], sc, timing.dt, comms)
                  if 'navigation' in data else None)
    _vehicle_fixes(vehicles, navigation, comms)
    replan = _replan(data.get('replan'), data.get('reactive'), timing.dt, sonar is not None)
    return Mission(leader.name, leader, tuple(goal.tolist()), vehicles, formation, comms,
                   timing, current, faults, mismatch, world, sonar, navigation, replan)


def _replan(replan_raw: object, reactive_raw: object, dt: float, has_sonar: bool
            ) -> ReplanSpec:
    """The ``replan:`` and ``reactive:`` blocks (both on by default with a sonar, off
    without); either layer needs a sonar: what a vehicle re-plans around is what it saw."""
    try:
        spec = ReplanSpec.from_mission(replan_raw, reactive_raw, dt, has_sonar)
    except ParameterError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value) from None
    for key, on in (('replan.enabled', spec.replan_enabled),
                    ('reactive.enabled', spec.reactive_enabled)):
        if on and not has_sonar:
            raise ScenarioError(key, 'needs a sonar: block (a vehicle avoids what it sees)',
                                True)
    return spec


def _sonar(raw: object, dt: float) -> SonarSpec:
    """The ``sonar:`` block (an empty one: every default), its rate on the step grid."""
    try:
        spec = SonarSpec.from_mission({} if raw is None else raw)
        spec.steps_between(dt)
    except ParameterError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value) from None
    return spec


def _fixes(raw: object, key: str) -> tuple[str, ...]:
    """A vehicle's own ``fixes``: distinct names of :data:`auv_common.navspec.FIXES`."""
    if (not isinstance(raw, list) or any(not isinstance(f, str) or f not in FIXES for f in raw)
            or len(set(raw)) != len(raw)):
        raise ScenarioError(key, f'must be a list of distinct fixes of {list(FIXES)}', raw)
    return tuple(raw)


def _vehicle_fixes(vehicles: tuple[Vehicle, ...], navigation: NavigationSpec | None,
                   c: CommsConfig) -> None:
    """A vehicle's own fixes need the navigation block; its ranging, the acoustic channel."""
    for k, v in enumerate(vehicles):
        if v.fixes is None:
            continue
        key = f'vehicles[{k}].fixes'
        if navigation is None or not navigation.active:
            raise ScenarioError(key, 'needs a navigation: block with model: ins-dvl',
                                list(v.fixes))
        if 'ranging' in v.fixes and c.model is not ChannelModel.ACOUSTIC:
            raise ScenarioError(key, f'ranging needs comms.model: acoustic (the model is '
                                f'{c.model.value})', list(v.fixes))


def _navigation(raw: object, sc: Scenario, dt: float, c: CommsConfig) -> NavigationSpec:
    """The ``navigation:`` block (an empty one: every default), on the step grid, its seabed
    and station from the bounds; ranging only over the acoustic channel."""
    try:
        spec = NavigationSpec.from_mission(raw, dt, bounds=(sc.lower.tolist(),
                                                            sc.upper.tolist()))
    except ParameterError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value) from None
    if 'ranging' in spec.fixes and c.model is not ChannelModel.ACOUSTIC:
        raise ScenarioError('navigation.fixes', f'ranging needs comms.model: acoustic (the '
                            f'model is {c.model.value})', list(spec.fixes))
    return spec


def _check_world(world: World, raw: list, sc: Scenario, vehicles: tuple[Vehicle, ...],
                 goal: np.ndarray, timing: TimingConfig) -> None:
    """What an obstacle that moves, pops up or is uncharted may not do (module docstring).

    The static charted obstacles were checked against starts and slots with the scenario's
    rules; the others are checked here over [0, max_time], vectorised over vehicles.
    """
    idx = [i for i, o in enumerate(world.obstacles) if not o.charted_static]
    if not idx:
        return
    sub = World(tuple(world.obstacles[i] for i in idx))
    l_min, t_end = sc.safety_distance, timing.max_time
    starts = np.array([v.start for v in vehicles])                              # (V, 3)
    slots = goal + np.array([v.offset for v in vehicles])                       # (V, 3)
    at_start = sub.clearance(starts[:, None, :], [0.0])[:, 0, :]                # (V, M')
    at_slot, when = sub.closest_approach(slots, 0.0, t_end)                     # (V, M')
    for m, i in enumerate(idx):
        o, entry, key = world.obstacles[i], raw[i], f'obstacles[{i}]'
        motion = next(k for k in ('track', 'velocity', 'center') if k in entry)
        mkey, value = f'{key}.{motion}', entry[motion]
        if o.appear_at is not None and o.appear_at >= t_end:
            raise ScenarioError(f'{key}.appear_at', f'must be before timing.max_time='
                                f'{t_end:g} s (it would never appear)', o.appear_at)
        if o.max_speed > MAX_OBSTACLE_SPEED:
            raise ScenarioError(mkey, f'faster than {MAX_OBSTACLE_SPEED:g} m/s (its top speed '
                                f'is {o.max_speed:.2f} m/s)', value)
        left = _leaves(o, sc, t_end)
        if left is not None:
            verb = 'is outside' if left <= (o.appear_at or 0.0) else 'leaves'
            raise ScenarioError(mkey, f'{verb} the bounds {sc.lower.tolist()}..'
                                f'{sc.upper.tolist()} at t = {left:.1f} s (its centre, while '
                                f'present up to timing.max_time={t_end:g} s)', value)
        k = int(np.argmin(at_start[:, m]))
        if at_start[k, m] < l_min:
            where = 'center' if 'center' in entry else 'track'   # where it is at t = 0
            raise ScenarioError(f'{key}.{where}', f'within the safety distance {l_min:g} m of '
                                f'vehicles[{k}].start at t = 0 s (clearance '
                                f'{at_start[k, m]:.2f} m)', entry[where])
        k = int(np.argmin(at_slot[:, m]))
        if at_slot[k, m] < l_min:
            raise ScenarioError(mkey, f'comes within the safety distance {l_min:g} m of '
                                f'vehicles[{k}]\'s goal slot {slots[k].tolist()} at t = '
                                f'{when[k, m]:.1f} s (clearance {at_slot[k, m]:.2f} m)', value)


def _leaves(o: Obstacle, sc: Scenario, t_end: float) -> float | None:
    """When the obstacle's centre first leaves the bounds while present in [0, t_end], s.

    None if it never does. Exact: the centre moves on straight segments between the vertices
    of its motion, so the exit is where the first segment ending outside crosses the box.
    """
    ts, ps = o.motion(0.0, t_end)
    out = np.nonzero(np.any((ps < sc.lower) | (ps > sc.upper), axis=1))[0]
    if not out.size:
        return None
    j = int(out[0])
    if j == 0:
        return float(ts[0])                  # outside from the moment it is present
    a, b = ps[j - 1], ps[j]
    with np.errstate(divide='ignore', invalid='ignore'):
        u = np.where(b > sc.upper, (sc.upper - a) / (b - a),
                     np.where(b < sc.lower, (sc.lower - a) / (b - a), np.inf))
    return float(ts[j - 1] + np.min(u) * (ts[j] - ts[j - 1]))


def _vehicles(sc: Scenario, goal: np.ndarray, raw: object,
              chart: list[int] | None = None) -> tuple[Vehicle, ...]:
    """The fleet, leader first: names, starts and goal slots checked like a scenario's.

    ``chart`` maps each of ``sc``'s obstacles to its entry in the file (None: the same order).
    """
    if not isinstance(raw, list) or not raw:
        raise ScenarioError('vehicles', 'must be a non-empty list', raw)
    vehicles: list[Vehicle] = []
    for i, v in enumerate(raw):
        key = f'vehicles[{i}]'
        v = mapping(v, key, {'name', 'start', 'offset', 'plant', 'fixes'}, {'name', 'start'})
        name = text(v['name'], f'{key}.name')
        if not name.isidentifier():
            raise ScenarioError(f'{key}.name', 'must be a valid ROS name (letters, digits, _)',
                                name)
        if name in {x.name for x in vehicles}:
            raise ScenarioError(f'{key}.name', 'duplicate vehicle name', name)
        start = vector(v['start'], f'{key}.start', 3)
        offset = vector(v.get('offset', [0, 0, 0]), f'{key}.offset', 3)
        if i == 0 and np.any(offset != 0):
            raise ScenarioError(f'{key}.offset', 'the leader (first vehicle) has offset [0, 0, 0]',
                                offset.tolist())
        check_point(sc, start, f'{key}.start', index=chart)
        check_point(sc, goal + offset, f'{key}.offset (goal slot {(goal + offset).tolist()})',
                    index=chart)
        plant = _plant(v['plant'], f'{key}.plant') if 'plant' in v else None
        fixes = _fixes(v['fixes'], f'{key}.fixes') if 'fixes' in v else None
        vehicles.append(Vehicle(name, _v3(start), _v3(offset), plant, fixes))
    _check_spacing(vehicles, sc.safety_distance)
    return tuple(vehicles)


def _check_spacing(vehicles: list[Vehicle], l_min: float) -> None:
    """Starts and goal slots at least 2 l_min apart (two safety shells)."""
    for i in range(len(vehicles)):
        for j in range(i):
            a, b = np.array(vehicles[i].start), np.array(vehicles[j].start)
            if np.linalg.norm(a - b) < 2 * l_min:
                raise ScenarioError(f'vehicles[{i}].start', f'closer than 2 x safety_distance to '
                                    f'{vehicles[j].name}', a.tolist())
            oi, oj = np.array(vehicles[i].offset), np.array(vehicles[j].offset)
            if np.linalg.norm(oi - oj) < 2 * l_min:
                raise ScenarioError(f'vehicles[{i}].offset', f'slot closer than 2 x '
                                    f'safety_distance to {vehicles[j].name}\'s', oi.tolist())


def _formation(vehicles: tuple[Vehicle, ...], raw: object) -> FormationConfig:
    names = [v.name for v in vehicles]
    f = mapping(raw, 'formation', {'edges', 'range', 'speed'}, set())
    if 'edges' in f:
        edges = f['edges']
        if not isinstance(edges, list):
            raise ScenarioError('formation.edges', 'must be a list of [name, name] pairs', edges)
        pairs = []
        for i, e in enumerate(edges):
            if (not isinstance(e, list) or len(e) != 2 or e[0] == e[1]
                    or any(x not in names for x in e)):
                raise ScenarioError(f'formation.edges[{i}]',
                                    f'must be two different names of {names}', e)
            pairs.append((e[0], e[1]))
    else:
        pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
    formation = FormationConfig(
        tuple(pairs),
        range=number(f.get('range', FormationConfig.range), 'formation.range', positive=True),
        speed=number(f.get('speed', FormationConfig.speed), 'formation.speed', positive=True),
    )
    spread = max((np.linalg.norm(np.subtract(a.offset, b.offset))
                  for a in vehicles for b in vehicles), default=0.0)
    if formation.range <= spread:
        raise ScenarioError('formation.range', f'must exceed the largest slot spacing '
                            f'{spread:.1f} m (condition iii: H > max d_kl)', formation.range)
    return formation


def _comms(raw: object, dt: float, n: int, comm_range: float) -> CommsConfig:
    c = mapping(raw, 'comms', COMMS_KEYS, set())
    try:
        model = ChannelModel(c.get('model', 'bernoulli'))
    except ValueError:
        raise ScenarioError('comms.model', f'must be one of {ChannelModel.names()}',
                            c.get('model')) from None
    if model is not ChannelModel.ACOUSTIC and ACOUSTIC_KEYS & set(c):
        key = sorted(ACOUSTIC_KEYS & set(c))[0]
        raise ScenarioError(f'comms.{key}', f'only applies to comms.model: acoustic (the model '
                            f'is {model.value})')
    if model is ChannelModel.ACOUSTIC and FIXED_KEYS & set(c):
        key = sorted(FIXED_KEYS & set(c))[0]
        raise ScenarioError(f'comms.{key}', 'does not apply to comms.model: acoustic (its '
                            'schedule is the TDMA slot, its delay the propagation)')
    try:
        loss = LossModel(c.get('loss', 'bernoulli'))
    except ValueError:
        raise ScenarioError('comms.loss', f'must be one of {LossModel.names()}',
                            c.get('loss')) from None
    d = CommsConfig()
    comms = CommsConfig(
        model=model, loss=loss,
        dropout=number(c.get('dropout', d.dropout), 'comms.dropout', minimum=0.0),
        delay=number(c.get('delay', d.delay), 'comms.delay', minimum=0.0),
        period=number(c.get('period', d.period), 'comms.period', positive=True),
        burst_length=number(c.get('burst_length', d.burst_length), 'comms.burst_length',
                            minimum=1.0),
        bitrate=number(c.get('bitrate', d.bitrate), 'comms.bitrate', positive=True),
        sound_speed=number(c.get('sound_speed', d.sound_speed), 'comms.sound_speed',
                           positive=True),
        slot=number(c.get('slot', d.slot), 'comms.slot', positive=True),
        critical_range=number(c.get('critical_range', d.critical_range),
                              'comms.critical_range', minimum=0.0),
        max_range=number(c.get('max_range', d.max_range), 'comms.max_range', positive=True),
        frame_bytes=_frame_bytes(c.get('frame_bytes', d.frame_bytes)))
    _check_comms(comms, dt, n, comm_range)
    return comms


def _frame_bytes(value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < comms.PACKET_BYTES:
        raise ScenarioError('comms.frame_bytes', f'must be a whole number of bytes >= '
                            f'{comms.PACKET_BYTES} (the state packet)', value)
    return value


def _check_comms(c: CommsConfig, dt: float, n: int, comm_range: float) -> None:
    """What no single key can say: probabilities, the slot grid, the guard time, H vs range."""
    if not 0.0 <= c.dropout <= 1.0:
        raise ScenarioError('comms.dropout', 'must be in [0, 1] (1: nothing arrives)', c.dropout)
    if c.model is not ChannelModel.ACOUSTIC:
        period_steps = c.period / dt
        if not math.isfinite(period_steps) or abs(period_steps - round(period_steps)) > 1e-9:
            raise ScenarioError('comms.period', f'must be a whole number of steps of {dt:g} s',
                                c.period)
        return
    slot_steps = c.slot / dt
    if not math.isfinite(slot_steps) or abs(slot_steps - round(slot_steps)) > 1e-9:
        raise ScenarioError('comms.slot', f'must be a whole number of steps of {dt:g} s',
                            c.slot)
    airtime = airtime_s(c.bitrate)
    guard = c.max_range / c.sound_speed
    if airtime + guard > c.slot + 1e-9:
        raise ScenarioError('comms.slot', f'too short: a packet takes {airtime:.3f} s on the '
                            f'air plus up to {guard:.3f} s to travel max_range; slots of less '
                            f'than {airtime + guard:.3f} s would collide', c.slot)
    if c.critical_range > c.max_range:
        raise ScenarioError('comms.critical_range', f'must not exceed max_range={c.max_range:g}',
                            c.critical_range)
    if comm_range > c.max_range:
        raise ScenarioError('formation.range', f'H must not exceed the channel\'s max_range='
                            f'{c.max_range:g} m (condition iii would keep vehicles at ranges '
                            f'where nothing arrives)', comm_range)


def _timing(raw: object) -> TimingConfig:
    t = mapping(raw, 'timing', {'dt', 'max_time'}, set())
    dt = number(t.get('dt', 0.1), 'timing.dt', positive=True)
    if dt > 1.0:
        raise ScenarioError('timing.dt', 'must be at most 1 s', dt)
    return TimingConfig(dt, number(t.get('max_time', 1500.0), 'timing.max_time', positive=True))


def _current(raw: object) -> CurrentConfig:
    w = mapping(raw, 'current', {'mean', 'sigma', 'time_constant'}, set())
    sigma = vector(w.get('sigma', [0, 0, 0]), 'current.sigma', 3)
    if np.any(sigma < 0):
        raise ScenarioError('current.sigma', 'must not be negative', sigma.tolist())
    return CurrentConfig(tuple(vector(w.get('mean', [0, 0, 0]), 'current.mean', 3).tolist()),
                         tuple(sigma.tolist()),
                         number(w.get('time_constant', 60.0), 'current.time_constant',
                                positive=True))


def _v3(a: np.ndarray) -> tuple[float, float, float]:
    return float(a[0]), float(a[1]), float(a[2])


def _plant(raw: object, key: str) -> Plant:
    p = mapping(raw, key, {'mass', 'added_mass', 'damping'}, set())
    factors = {}
    for name in ('mass', 'added_mass', 'damping'):
        f = number(p.get(name, 1.0), f'{key}.{name}', positive=True)
        if not 0.25 <= f <= 4.0:
            raise ScenarioError(f'{key}.{name}', 'must be a factor in [0.25, 4]', f)
        factors[name] = f
    return Plant(**factors)


def _check_connected(vehicles: tuple[Vehicle, ...], edges) -> None:
    """Every vehicle reaches the leader over the communication graph."""
    names = [v.name for v in vehicles]
    reached, frontier = {names[0]}, [names[0]]
    while frontier:
        n = frontier.pop()
        for a, b in edges:
            for x, y in ((a, b), (b, a)):
                if x == n and y not in reached:
                    reached.add(y)
                    frontier.append(y)
    for i, n in enumerate(names):
        if n not in reached:
            raise ScenarioError('formation.edges', f'vehicles[{i}] {n} has no path to the leader '
                                f'{names[0]} in the communication graph', [list(e) for e in edges])


def _faults(raw: object, vehicles: tuple[Vehicle, ...], timing: TimingConfig
            ) -> tuple[Fault, ...]:
    if not isinstance(raw, list):
        raise ScenarioError('faults', 'must be a list of {vehicle, at, kind, ...}', raw)
    names = [v.name for v in vehicles]
    out: list[Fault] = []
    for i, f in enumerate(raw):
        key = f'faults[{i}]'
        f = mapping(f, key, {'vehicle', 'at', 'kind', 'scale', 'duration', 'dropout'},
                    {'at', 'kind'})
        if 'vehicle' not in f and f.get('kind') != FaultKind.COMMS.value:
            raise ScenarioError(f'{key}.vehicle', 'is required (only a comms fault may hit '
                                'every link)')
        if 'vehicle' in f and f['vehicle'] not in names:
            raise ScenarioError(f'{key}.vehicle', f'must be one of {names}', f['vehicle'])
        at = number(f['at'], f'{key}.at', minimum=0.0)
        if at >= timing.max_time:
            raise ScenarioError(f'{key}.at', f'must be before timing.max_time='
                                f'{timing.max_time:g} s', at)
        try:
            kind = FaultKind(f['kind'])
        except ValueError:
            raise ScenarioError(f'{key}.kind', f'must be one of {[k.value for k in FaultKind]}',
                                f['kind']) from None
        extra = {'thrust': {'scale'}, 'hold': {'duration'}, 'lost': set(),
                 'comms': {'duration', 'dropout'}}[kind.value]
        for k in sorted(set(f) - {'vehicle', 'at', 'kind'} - extra):
            raise ScenarioError(f'{key}.{k}', f'does not apply to a {kind.value} fault')
        fault = Fault(f.get('vehicle', ''), at, kind)
        if kind is FaultKind.THRUST:
            scale = number(f.get('scale'), f'{key}.scale')
            if not 0.0 < scale <= 1.0:
                raise ScenarioError(f'{key}.scale', 'must be in (0, 1]', scale)
            fault = replace(fault, scale=scale)
        elif kind is FaultKind.HOLD:
            fault = replace(fault, duration=number(f.get('duration'), f'{key}.duration',
                                                   positive=True))
        elif kind is FaultKind.COMMS:
            if 'dropout' not in f:
                raise ScenarioError(f'{key}.dropout', 'is required for a comms fault (the loss '
                                    'probability on its links, in [0, 1])')
            dropout = number(f['dropout'], f'{key}.dropout', minimum=0.0)
            if dropout > 1.0:
                raise ScenarioError(f'{key}.dropout', 'must be in [0, 1]', dropout)
            duration = (number(f['duration'], f'{key}.duration', positive=True)
                        if 'duration' in f else math.inf)
            fault = replace(fault, duration=duration, dropout=dropout)
        _check_fault(fault, out, key)
        out.append(fault)
    if all(any(f.vehicle == n and f.kind is FaultKind.LOST for f in out) for n in names):
        raise ScenarioError('faults', 'every vehicle is lost: nothing would be left to fly')
    return tuple(out)


def _check_fault(fault: Fault, earlier: list[Fault], key: str) -> None:
    """One thrust fault and one loss per vehicle, holds apart, nothing after the loss; comms
    faults may overlap (their losses add up)."""
    if fault.kind is FaultKind.COMMS:
        return
    mine = [f for f in earlier if f.vehicle == fault.vehicle]
    if any(f.kind is fault.kind for f in mine) and fault.kind is not FaultKind.HOLD:
        raise ScenarioError(f'{key}.kind', f'a second {fault.kind.value} fault for '
                            f'{fault.vehicle}', fault.kind.value)
    lost = [f.at for f in mine if f.kind is FaultKind.LOST]
    if fault.kind is FaultKind.LOST:
        if any(f.at >= fault.at for f in mine):
            raise ScenarioError(f'{key}.at', f'{fault.vehicle} has faults after this loss',
                                fault.at)
    elif lost and fault.at >= lost[0]:
        raise ScenarioError(f'{key}.at', f'{fault.vehicle} is lost at t = {lost[0]:g} s',
                            fault.at)
    for h in mine:
        if fault.kind is h.kind is FaultKind.HOLD and (
                h.at < fault.at + fault.duration and fault.at < h.at + h.duration):
            raise ScenarioError(f'{key}.at', f'overlaps the hold of {fault.vehicle} at '
                                f't = {h.at:g} s', fault.at)


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file (a path: shipped missions are the launcher's to find)."""
    return parse_mission(read_yaml(path), source=str(path))
