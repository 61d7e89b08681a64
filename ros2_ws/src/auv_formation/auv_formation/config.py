"""Validated configuration of the two nodes, built from a flat mapping of parameter values.

The keys are the ROS parameter names (see the package README); the launcher writes them from
the mission (auv_bringup.graph). Every bad value raises
:class:`~auv_formation.errors.ConfigError` naming the parameter and the value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from auv_common import comms
from auv_common.checks import non_negative, positive
from auv_common.comms import ChannelModel, LossModel, Schedule, schedule_for
from auv_common.errors import ParameterError
from auv_common.paramspec import Param
from auv_common.replanspec import ReplanSpec
from auv_common.sonarspec import PREFIX, SonarSpec
from auv_formation.channel import ChannelConfig, CommsFault
from auv_formation.consensus import ConsensusParams
from auv_formation.errors import ConfigError
from auv_formation.graph import check_names, neighbours_of, parse_edges
from auv_formation.potential import PotentialParams
from auv_formation.world_model import TrackerParams

# The ROS parameters of the two nodes. The nodes declare them; the launcher writes them from the
# mission; an in-process twin of the graph reads the same.
#: The channel's settings a formation node needs for its schedule (the comms node's names).
SCHEDULE_PARAMETERS: dict[str, Param] = {
    'model': Param('bernoulli', 'comms model: bernoulli, gilbert-elliott or acoustic'),
    'delay': Param(0.2, 'fixed-delay models: one-way delay, s'),
    'period': Param(comms.PERIOD, 'fixed-delay models: a packet per vehicle every period, s'),
    'bitrate': Param(comms.BITRATE, 'acoustic: bit/s (the airtime sets the verdict latency)'),
    'slot': Param(comms.SLOT, 'acoustic: TDMA slot per vehicle, s'),
}
#: The formation node's parameters.
FORMATION_PARAMETERS: dict[str, Param] = {
    'vehicles': Param(['auv0'], 'fleet names (ROS namespaces), leader first'),
    'name': Param('', 'own vehicle name; empty: the last token of the node namespace'),
    'edges': Param([], "undirected communication graph as 'a-b' strings; empty: complete "
                   'graph'),
    'range': Param(250.0, 'communication range H, m (condition iii)'),
    'safety_distance': Param(5.0, 'l_min: clearance kept from obstacles by the smoothed '
                             'path, m'),
    'dt': Param(0.1, 'lockstep step, s (must equal the simulator step)'),
    'blend_time': Param(8.0, 'corner blend half-width (max; also start and end), s'),
    'min_blend': Param(0.01, 'smallest corner blend half-width, s'),
    'sync_weight': Param(1.0, 'w: weight of the synchronisation term of alpha_kl'),
    'collision_distance': Param(-1.0, 'rho_c: repulsion singularity, m (negative: 2 l_min)'),
    'separation_margin': Param(2.0, 'repulsion acts below rho_c + this, m'),
    'separation_gain': Param(1.0, 'k_s: repulsion gain'),
    'range_margin': Param(20.0, 'range term acts above H - this, m'),
    'range_gain': Param(1.0, 'k_H: range-keeping gain'),
    'beta': Param(1.0, 'beta of eq. 40: gain on the potential gradient, 1/s'),
    'delta_c': Param(0.05, 'delta_c of eq. 40: gain of the sgn term'),
    'epsilon': Param(0.5, 'boundary layer of the sgn term, s'),
    'theta_dot_max': Param(1.3, 'upper bound of d theta / dt'),
    'max_lead': Param(2.0, 'largest lead of theta over any neighbour estimate, s'),
    'age_limit': Param(5.0, 'a neighbour report older than this stops steering, s'),
    'tau': Param(0.5, 'time constant of the theta_dot lag, s (0: none)'),
    'lag_tolerance': Param(1.0, 'along-path lag behind the reference before theta slows, m'),
    'lag_stop': Param(4.0, 'along-path lag at which theta stops, m'),
    'accel_max': Param(0.05, 'largest acceleration along the path the reference asks, m/s^2'),
    'rate_gain': Param(0.8, "kappa: weight of the neighbours' mean rate in the pace (0: the "
                       "plan's pace 1 alone)"),
    'decel_max': Param(0.08, 'largest deceleration along the path the consensus asks, m/s^2'),
    'lag_decel': Param(0.3, 'largest deceleration along the path while the vehicle lags its '
                       'reference, m/s^2'),
    'frame_id': Param('map_ned', 'frame of paths, odometry and the reference'),
    'holds': Param([0.0], 'hold faults as [at, duration, at, duration, ...] s; [] or [0.0]: '
                   'none'),
    'lost_at': Param(-1.0, 'planned loss: the node stops at this sim time, s (< 0: never)'),
    **SCHEDULE_PARAMETERS,
    # the frame budget (auv_common.comms.frame_budget): the channel's names and defaults
    'frame_bytes': Param(comms.FRAME_BYTES, 'fixed-delay models: the largest frame, bytes'),
    'max_range': Param(comms.MAX_RANGE, 'acoustic: nothing arrives beyond, m (the guard '
                       'time of a slot)'),
    'sound_speed': Param(comms.SOUND_SPEED, 'acoustic: m/s (the guard time of a slot)'),
}
#: The world model's parameters (part of the formation node's): the sonar it reads and the
#: tracker's settings (auv_formation.world_model.TrackerParams).
WORLD_PARAMETERS: dict[str, Param] = {
    'sonar_range': Param(0.0, 'sonar range, m; 0: no sonar, no world model (the '
                         "simulator's sonar_* parameters, auv_common.sonarspec)"),
    'sonar_rate': Param(2.0, 'pings per second (a whole number of steps apart, from step 0)'),
    'sonar_fov': Param([130.0, 20.0], 'sonar field of view, horizontal and vertical, deg'),
    'sonar_range_noise': Param(0.5, 'range noise of a detection, 1 sigma, m'),
    'sonar_bearing_noise': Param(0.5, 'bearing noise of a detection, 1 sigma, deg'),
    'track_confirm_hits': Param(2, 'M: pings seen of the last N that confirm a track'),
    'track_confirm_window': Param(3, 'N: the window of the M-of-N confirmation, pings'),
    'track_delete_misses': Param(5, 'pings in a row unseen inside the cone that delete a '
                                 'track'),
    'track_delete_after': Param(8.0, 'time unseen that deletes a track anywhere, s'),
    'track_gate': Param(16.0, 'association gate on the Mahalanobis distance squared'),
    'track_accel_sigma': Param(0.05, 'white-noise acceleration of a track, m/s^2'),
    'track_neighbour_gate': Param(6.0, "a detection this close to a neighbour's reported "
                                  'position is that neighbour, m (plus 2.5 m/s of age)'),
    'track_heard_timeout': Param(10.0, 'a heard track is dropped this long after its last '
                                 'word, s'),
}
FORMATION_PARAMETERS.update(WORLD_PARAMETERS)
#: Re-planning and the reactive layer (part of the formation node's):
#: :meth:`auv_common.replanspec.ReplanSpec.to_parameters` names, with the spec's defaults
#: except both layers off, so a node given none of them changes nothing; the mission seed and
#: the bounds the onboard planner keeps to.
REPLAN_PARAMETERS: dict[str, Param] = {
    'replan_enabled': Param(False, 're-plan around the world model\'s tracks (needs a sonar)'),
    'replan_budget': Param(2.0, 'simulated time from the decision to the new path, s (whole '
                           'steps)'),
    'replan_horizon': Param(60.0, 'how far ahead the remaining path is checked, s'),
    'reactive_enabled': Param(False, 'steer clear of close encounters (needs a sonar)'),
    'reactive_manoeuvre_time': Param(8.0, 'time to leave a collision course, s'),
    'reactive_margin': Param(1.0, 'clearance kept beyond l_min and the radius, m'),
    'reactive_max_speed': Param(2.0, 'fastest velocity the avoidance commands, m/s'),
    'reactive_horizon': Param(30.0, 'a collision predicted later does not constrain, s'),
    'reactive_headings': Param(36, 'candidate headings per turn'),
    'reactive_speeds': Param(4, 'candidate speeds in (0, max_speed]'),
    'seed': Param(0, 'mission seed, >= 0: a re-plan draws from (seed, vehicle, step)'),
    'replan_report': Param('', 'file the node appends one JSON line per re-plan to (at_s, '
                           'vehicle, reason, version, cpu_s, wall_s: never a topic); '
                           "'': none"),
    'bounds': Param([0.0], 'the onboard planner\'s box [x, y, z lower, x, y, z upper], m; '
                    '[0.0]: the paths\' box grown by 200 m (z from 0)'),
}
FORMATION_PARAMETERS.update(REPLAN_PARAMETERS)
#: Acoustic ranges for the navigation filter (auv_formation.ranging): off by default, so a
#: node given none of them sends and publishes what it always did.
RANGING_PARAMETERS: dict[str, Param] = {
    'share_navigation': Param(False, 'append a navigation packet (the believed position\'s '
                              'sigma, from odom\'s covariance) to every frame: some vehicle '
                              'of the fleet ranges on this one'),
    'ranging': Param(False, 'turn the frames heard at each step into ranges on nav/ranges '
                     'for this vehicle\'s navigation filter'),
    'ranging_sound_speed': Param(1500.0, 'the speed of sound the vehicle assumes, m/s'),
    'handover': Param(0.0, "time constant over which a correction of odom's position reaches "
                      'the position the consensus steers by, s (0: at once; the launcher '
                      'sets the controller\'s on a navigation estimate)'),
}
FORMATION_PARAMETERS.update(RANGING_PARAMETERS)
#: The channel node's parameters (its seed and stats period are the node's own).
CHANNEL_PARAMETERS: dict[str, Param] = {
    'vehicles': Param(['auv0'], 'fleet names (ROS namespaces), leader first'),
    'edges': Param([], "undirected communication graph as 'a-b' strings; empty: complete "
                   'graph'),
    'range': Param(250.0, 'fixed-delay models: range beyond which nothing arrives (H), m'),
    'model': Param('bernoulli', 'bernoulli, gilbert-elliott (a packet every period, fixed '
                   'delay) or acoustic (TDMA)'),
    'dropout': Param(0.0, 'loss probability p in [0, 1] (stationary rate when bursty)'),
    'delay': Param(0.2, 'fixed-delay models: one-way delay, s (whole steps, at least one)'),
    'period': Param(comms.PERIOD, 'fixed-delay models: a packet per vehicle every period, s'),
    'burst_length': Param(5.0, 'bursty loss: mean loss burst length, packets'),
    'loss': Param('bernoulli', 'acoustic: loss law on top of range loss, bernoulli or '
                  'gilbert-elliott'),
    'bitrate': Param(comms.BITRATE, 'acoustic: modem bit rate, bit/s'),
    'sound_speed': Param(comms.SOUND_SPEED, 'acoustic: m/s'),
    'slot': Param(comms.SLOT, 'acoustic: TDMA slot per vehicle, s'),
    'critical_range': Param(comms.CRITICAL_RANGE, 'acoustic: no range loss within, m'),
    'max_range': Param(comms.MAX_RANGE, 'acoustic: nothing arrives beyond, m'),
    'initial_positions': Param([0.0], "every vehicle's start, [x, y, z, x, y, z, ...] m "
                               '(until its first truth says where it is)'),
    'lost_at': Param([-1.0], 'planned loss per vehicle, s (< 0: never)'),
    'dt': Param(0.1, 'lockstep step, s'),
    'frame_bytes': Param(comms.FRAME_BYTES, 'fixed-delay models: the largest frame, bytes'),
    'comms_faults': Param([-1.0], 'comms faults, 4 numbers each: at [s], duration [s] (< 0: '
                          'to the end), dropout, vehicle index (< 0: every link); [-1.0]: '
                          'none'),
}


@dataclass(frozen=True)
class FormationSettings:
    """The validated settings of one vehicle's formation node.

    Attributes
    ----------
    names : tuple of str
        Fleet names (ROS namespaces), leader first.
    index : int
        This vehicle's index in ``names``.
    edges : tuple of (int, int)
        Undirected communication graph as index pairs.
    safety_distance : float
        l_min, m.
    dt : float
        Lockstep step, s.
    blend_time, min_blend : float
        Largest and smallest corner blend half-width, s (``blend_time`` also at start and end).
    consensus : ConsensusParams
        Parameters of the theta consensus.
    frame_id : str
        Frame of paths, odometry and the reference.
    """
    names: tuple[str, ...]
    index: int
    edges: tuple[tuple[int, int], ...]
    safety_distance: float          # l_min, m
    dt: float                       # lockstep step, s
    blend_time: float               # corner blend half-width (max), s
    min_blend: float                # s
    consensus: ConsensusParams
    frame_id: str

    @cached_property
    def neighbours(self) -> tuple[int, ...]:
        """Worked out once: a complete fleet of 25 has 300 edges, and packets ask often."""
        return neighbours_of(self.edges, self.index)

    @property
    def theta_start(self) -> float:
        """Every vehicle's theta at the first step: the start blend begins there, s."""
        return -self.blend_time


def _pos(values, key, *, zero_ok=False) -> float:
    v = values[key]
    if not (isinstance(v, int | float) and math.isfinite(v) and (v >= 0 if zero_ok else v > 0)):
        raise ConfigError(key, 'must be a non-negative number' if zero_ok
                          else 'must be a positive number', v)
    return float(v)


def formation_settings(values: Mapping[str, Any], name: str) -> FormationSettings:
    """Settings of the formation node of vehicle ``name`` (one of ``values['vehicles']``)."""
    names = check_names(values['vehicles'])
    if name not in names:
        raise ConfigError('name', f'must be one of vehicles={list(names)} (defaults to the '
                          f'node namespace)', name)
    edges = parse_edges(names, values['edges'])
    safety = _pos(values, 'safety_distance', zero_ok=True)
    collision = float(values['collision_distance'])
    if collision < 0:
        collision = 2.0 * safety
    try:
        pot = PotentialParams(
            sync_weight=_pos(values, 'sync_weight'),
            collision_distance=collision,
            separation_margin=_pos(values, 'separation_margin'),
            separation_gain=_pos(values, 'separation_gain', zero_ok=True),
            comm_range=_pos(values, 'range'),
            range_margin=_pos(values, 'range_margin'),
            range_gain=_pos(values, 'range_gain', zero_ok=True))
    except ConfigError as exc:
        key = {'comm_range': 'range', 'collision_distance': 'collision_distance'}.get(exc.key,
                                                                                    exc.key)
        raise ConfigError(key, exc.problem, exc.value) from None
    cons = ConsensusParams(
        beta=values['beta'], delta_c=values['delta_c'], epsilon=values['epsilon'],
        theta_dot_max=values['theta_dot_max'], max_lead=values['max_lead'],
        age_limit=values['age_limit'], tau=values['tau'],
        lag_tolerance=values['lag_tolerance'], lag_stop=values['lag_stop'],
        accel_max=values['accel_max'], decel_max=values['decel_max'],
        rate_gain=values['rate_gain'], lag_decel=values['lag_decel'],
        potential=pot)
    dt = _pos(values, 'dt')
    if dt > 1.0:
        raise ConfigError('dt', 'must be at most 1 s', dt)
    blend, min_blend = _pos(values, 'blend_time'), _pos(values, 'min_blend')
    if min_blend > blend:
        raise ConfigError('min_blend', f'must not exceed blend_time={blend:g}', min_blend)
    frame = values['frame_id']
    if not frame:
        raise ConfigError('frame_id', 'must not be empty', frame)
    return FormationSettings(names, names.index(name), edges, safety, dt, blend, min_blend,
                             cons, frame)


def channel_settings(values: Mapping[str, Any]) -> tuple[tuple[str, ...], ChannelConfig]:
    """Fleet names and the channel configuration."""
    names = check_names(values['vehicles'])
    try:
        model = ChannelModel(values['model'])
    except ValueError:
        raise ConfigError('model', f'must be one of {ChannelModel.names()}',
                          values['model']) from None
    try:
        loss = LossModel(values['loss'])
    except ValueError:
        raise ConfigError('loss', f'must be one of {LossModel.names()}', values['loss']) from None
    cfg = ChannelConfig(len(names), parse_edges(names, values['edges']), dt=values['dt'],
                        model=model, loss=loss, dropout=values['dropout'],
                        delay=values['delay'], period=values['period'],
                        burst_length=values['burst_length'],
                        comm_range=values['range'], bitrate=values['bitrate'],
                        sound_speed=values['sound_speed'], slot=values['slot'],
                        critical_range=values['critical_range'],
                        max_range=values['max_range'], frame_bytes=values['frame_bytes'],
                        faults=comms_faults(values['comms_faults'], values['dt']))
    if cfg.dt > 1.0:
        raise ConfigError('dt', 'must be at most 1 s', cfg.dt)
    return names, cfg


def comms_faults(values: list[float], dt: float) -> tuple[CommsFault, ...]:
    """The ``comms_faults`` parameter (4 numbers per fault, [-1.0] for none) as faults on the
    step grid of ``dt``."""
    if list(values) in ([-1.0], []):
        return ()
    if len(values) % 4:
        raise ConfigError('comms_faults', 'must hold 4 numbers per fault (at, duration, '
                          'dropout, vehicle)', list(values))
    out = []
    for at, duration, dropout, vehicle in zip(*[iter(values)] * 4, strict=True):
        if not (math.isfinite(at) and at >= 0 and 0.0 <= dropout <= 1.0
                and vehicle == int(vehicle) and math.isfinite(duration)):
            raise ConfigError('comms_faults', 'a fault needs at >= 0, a finite duration, '
                              'dropout in [0, 1] and a whole vehicle index', list(values))
        start = round(at / dt)
        end = -1 if duration < 0 else start + round(duration / dt)
        out.append(CommsFault(start, end, dropout, int(vehicle) if vehicle >= 0 else -1))
    return tuple(out)


def schedule_settings(values: Mapping[str, Any], n: int) -> Schedule:
    """The transmit schedule of ``n`` vehicles from SCHEDULE_PARAMETERS values (and dt)."""
    try:
        model = ChannelModel(values['model'])
    except ValueError:
        raise ConfigError('model', f'must be one of {ChannelModel.names()}',
                          values['model']) from None
    for key in ('bitrate', 'slot', 'dt'):
        positive(key, values[key], ConfigError)
    non_negative('delay', values['delay'], ConfigError)
    positive('period', values['period'], ConfigError)
    return schedule_for(model, n, values['dt'], delay=values['delay'],
                        bitrate=values['bitrate'], slot=values['slot'], period=values['period'])


def hold_windows(name: str, values: list[float], dt: float) -> list[tuple[int, int]]:
    """[at, duration, ...] seconds -> [(first step, end step)) of each hold."""
    if values in ([], [0.0]):
        return []
    if len(values) % 2 or any(v < 0 for v in values):
        raise ConfigError(name, 'must be [at, duration, ...] with times >= 0', values)
    return [(round(values[i] / dt), round((values[i] + values[i + 1]) / dt))
            for i in range(0, len(values), 2)]


@dataclass(frozen=True)
class WorldSettings:
    """The world model of a formation node: how many steps apart the pings are, and the
    tracker's parameters.

    Attributes
    ----------
    ping_steps : int
        Steps between two pings; pings are at the steps k with k % ping_steps == 0.
    tracker : TrackerParams
        The world model's parameters.
    """

    ping_steps: int
    tracker: TrackerParams


def world_settings(values: Mapping[str, Any], dt: float) -> WorldSettings | None:
    """The world model from WORLD_PARAMETERS values; None when ``sonar_range`` is 0 (no
    sonar).

    Raises
    ------
    ConfigError
        Naming the parameter and its value: a negative range, a rate that is not positive or
        not a whole number of steps of ``dt`` [s] apart, a field of view that is not two
        numbers, any tracker value :class:`~auv_formation.world_model.TrackerParams` refuses.
    """
    non_negative('sonar_range', values['sonar_range'], ConfigError)
    sonar_keys = {k: v for k, v in values.items() if k.startswith(PREFIX)}
    try:
        # the simulator's own reading of these parameters, so both agree on the ping steps
        spec = SonarSpec.from_parameters(sonar_keys)
        if spec is None:
            return None
        ping_steps = spec.steps_between(dt, key='sonar_rate')
    except ParameterError as exc:
        raise ConfigError(exc.key, exc.problem, exc.value) from None
    keys = {'confirm_hits': 'track_confirm_hits', 'confirm_window': 'track_confirm_window',
            'delete_misses': 'track_delete_misses', 'delete_after': 'track_delete_after',
            'gate': 'track_gate', 'accel_sigma': 'track_accel_sigma',
            'neighbour_gate': 'track_neighbour_gate', 'heard_timeout': 'track_heard_timeout'}
    try:
        tracker = TrackerParams(sonar=spec, **{field: values[key] for field, key in keys.items()})
    except ConfigError as exc:
        raise ConfigError(keys.get(exc.key, exc.key), exc.problem, exc.value) from None
    return WorldSettings(ping_steps, tracker)


def budget_settings(values: Mapping[str, Any]) -> int:
    """The largest frame a formation node sends, bytes (:func:`auv_common.comms.frame_budget`
    of its schedule's model, ``frame_bytes``, ``bitrate``, ``slot``, ``max_range`` and
    ``sound_speed``); ConfigError if it cannot hold a state packet."""
    model = ChannelModel(values['model'])
    for key in ('max_range', 'sound_speed', 'frame_bytes'):
        positive(key, values[key], ConfigError)
    budget = comms.frame_budget(model, frame_bytes=int(values['frame_bytes']),
                                bitrate=values['bitrate'], slot=values['slot'],
                                max_range=values['max_range'],
                                sound_speed=values['sound_speed'])
    return max(budget, comms.PACKET_BYTES)


@dataclass(frozen=True)
class ReplanSettings:
    """Re-planning and reactive settings of a formation node.

    Attributes
    ----------
    spec : ReplanSpec
        The layers, their budget and tuning.
    seed : int
        The mission seed, >= 0.
    bounds : tuple of float or None
        The onboard planner's box, lower then upper corner [m]; None: from the paths.
    """

    spec: ReplanSpec
    seed: int
    bounds: tuple[float, ...] | None

    @property
    def active(self) -> bool:
        """Whether either layer runs."""
        return self.spec.replan_enabled or self.spec.reactive_enabled


def replan_settings(values: Mapping[str, Any], dt: float) -> ReplanSettings:
    """The re-planning settings from REPLAN_PARAMETERS values.

    Raises
    ------
    ConfigError
        Naming the parameter and its value: any value
        :meth:`~auv_common.replanspec.ReplanSpec.from_parameters` refuses, a budget that is
        not a whole number of steps of ``dt`` [s], a negative seed, bounds that are not six
        finite numbers with each lower below its upper.
    """
    try:
        spec = ReplanSpec.from_parameters({k: v for k, v in values.items()
                                           if k.startswith(('replan_', 'reactive_'))})
        if spec.replan_enabled:
            spec.budget_steps(dt, key='replan_budget')
    except ParameterError as exc:
        raise ConfigError(exc.key, exc.problem, exc.value) from None
    seed = values['seed']
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError('seed', 'must be an integer >= 0', seed)
    raw = list(values['bounds'])
    bounds = None
    if raw not in ([0.0], []):
        if not (len(raw) == 6 and all(isinstance(v, int | float) and math.isfinite(v)
                                      for v in raw)
                and all(raw[i] < raw[i + 3] for i in range(3))):
            raise ConfigError('bounds', 'must be six finite numbers, [x, y, z] lower then '
                              'upper, each lower below its upper', raw)
        bounds = tuple(float(v) for v in raw)
    return ReplanSettings(spec, seed, bounds)
