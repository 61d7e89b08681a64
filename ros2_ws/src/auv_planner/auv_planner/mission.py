"""Mission files: a scenario's environment plus a fleet, its formation and its communication graph.

Schema (every key below; unknown keys are errors, like scenario files)::

    name: paper-rich-different-sources
    bounds: {min: [0, 0, 0], max: [500, 500, 500]}   # as in a scenario file
    safety_distance: 5.0
    obstacles: [{center: [x, y, z], radius: r}, ...]
    goal: [490, 490, 490]            # the leader's goal; follower k's goal slot is goal + offset_k
    vehicles:                        # the leader first; names are ROS namespaces
      - {name: auv0, start: [10, 10, 10]}                       # offset defaults to [0, 0, 0]
      - {name: auv1, start: [130, 260, 200], offset: [-20, 20, 0]}
    formation:                       # optional; every key has a default
      edges: [[auv0, auv1], ...]     # undirected communication graph; default: complete graph
      range: 250.0                   # H, communication range, metres
      speed: 1.5                     # nominal speed of the virtual leader, m/s
    comms:                           # optional
      dropout: 0.0                   # probability a message is lost
      delay: 0.2                     # one-way delay, seconds (rounded up to whole steps)
      model: bernoulli               # or gilbert-elliott (bursty losses)
      burst_length: 5.0              # gilbert-elliott: mean length of a loss burst, messages
    timing:                          # optional
      dt: 0.1                        # control and integration step, seconds
      max_time: 1500.0               # simulated seconds before the mission is declared failed
    current:                         # optional ocean current, map_ned, m/s (default: none)
      mean: [0.1, -0.05, 0.0]        # constant part
      sigma: [0.03, 0.03, 0.01]      # stationary std of the first-order Gauss-Markov part
      time_constant: 60.0            # of the Gauss-Markov part, seconds; each vehicle draws
                                     # its own realisation (seeded per vehicle)

Offsets are in ``map_ned`` (world) axes, so formation slots do not rotate with the leader's
heading; every start and every goal slot is checked like a scenario's start and goal.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auv_common.loss import LossModel
from auv_planner.errors import ScenarioError
from auv_planner.scenario import Scenario, check_point, parse_environment
from auv_planner.validate import mapping, number, read_yaml, text, vector

MISSION_KEYS = {'name', 'bounds', 'safety_distance', 'obstacles', 'goal', 'vehicles',
                'formation', 'comms', 'timing', 'current'}


@dataclass(frozen=True)
class Vehicle:
    name: str
    start: tuple[float, float, float]
    offset: tuple[float, float, float]


@dataclass(frozen=True)
class FormationConfig:
    edges: tuple[tuple[str, str], ...]
    range: float = 250.0
    speed: float = 1.5


@dataclass(frozen=True)
class CommsConfig:
    dropout: float = 0.0
    delay: float = 0.2
    model: LossModel = LossModel.BERNOULLI
    burst_length: float = 5.0


@dataclass(frozen=True)
class TimingConfig:
    dt: float = 0.1
    max_time: float = 1500.0


@dataclass(frozen=True)
class CurrentConfig:
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_constant: float = 60.0


@dataclass(frozen=True, eq=False)
class Mission:
    """A validated mission. ``scenario`` holds the environment (start/goal are the leader's)."""

    name: str
    scenario: Scenario
    goal: tuple[float, float, float]
    vehicles: tuple[Vehicle, ...]
    formation: FormationConfig
    comms: CommsConfig
    timing: TimingConfig
    current: CurrentConfig = CurrentConfig()

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.vehicles]

    def goal_of(self, k: int) -> np.ndarray:
        """Goal slot of vehicle k: the leader's goal plus its formation offset, metres."""
        return np.add(self.goal, self.vehicles[k].offset)

    def neighbours(self, name: str) -> list[str]:
        """Names linked to ``name`` in the undirected communication graph, in fleet order."""
        linked = {b for a, b in self.formation.edges if a == name}
        linked |= {a for a, b in self.formation.edges if b == name}
        return [n for n in self.names if n in linked]

    def with_comms(self, **changes) -> Mission:
        from dataclasses import replace
        return replace(self, comms=replace(self.comms, **changes))


def parse_mission(data: object, *, source: str = '') -> Mission:
    """Validate a mission mapping (as read from YAML)."""
    sc, data = parse_environment(data, allowed=MISSION_KEYS,
                                 required={'bounds', 'safety_distance', 'goal', 'vehicles'},
                                 source=source)
    try:
        return _parse_fleet(sc, data)
    except ScenarioError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value, source=source) from None


def _parse_fleet(sc: Scenario, data: Mapping) -> Mission:
    goal = vector(data['goal'], 'goal', 3)
    vehicles = _vehicles(sc, goal, data['vehicles'])
    formation = _formation(vehicles, data.get('formation') or {})
    leader = sc.with_endpoints(vehicles[0].start, goal)
    return Mission(leader.name, leader, tuple(goal.tolist()), vehicles, formation,
                   _comms(data.get('comms') or {}), _timing(data.get('timing') or {}),
                   _current(data.get('current') or {}))


def _vehicles(sc: Scenario, goal: np.ndarray, raw: object) -> tuple[Vehicle, ...]:
    """The fleet, leader first: names, starts and goal slots checked like a scenario's."""
    if not isinstance(raw, list) or not raw:
        raise ScenarioError('vehicles', 'must be a non-empty list', raw)
    vehicles: list[Vehicle] = []
    for i, v in enumerate(raw):
        key = f'vehicles[{i}]'
        v = mapping(v, key, {'name', 'start', 'offset'}, {'name', 'start'})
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
        check_point(sc, start, f'{key}.start')
        check_point(sc, goal + offset, f'{key}.offset (goal slot {(goal + offset).tolist()})')
        vehicles.append(Vehicle(name, tuple(start.tolist()), tuple(offset.tolist())))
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


def _comms(raw: object) -> CommsConfig:
    c = mapping(raw, 'comms', {'dropout', 'delay', 'model', 'burst_length'}, set())
    dropout = number(c.get('dropout', 0.0), 'comms.dropout', minimum=0.0)
    if dropout >= 1.0:
        raise ScenarioError('comms.dropout', 'must be below 1', dropout)
    try:
        model = LossModel(c.get('model', 'bernoulli'))
    except ValueError:
        raise ScenarioError('comms.model', f'must be one of {LossModel.names()}',
                            c.get('model')) from None
    burst = number(c.get('burst_length', 5.0), 'comms.burst_length', minimum=1.0)
    return CommsConfig(dropout, number(c.get('delay', 0.2), 'comms.delay', minimum=0.0),
                       model, burst)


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


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission file (a path: shipped missions are the launcher's to find)."""
    return parse_mission(read_yaml(path), source=str(path))
