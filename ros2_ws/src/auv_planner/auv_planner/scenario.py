"""The scenario file contract (DESIGN.md, "Scenario files"): bounds, spheres, start, goal.

A scenario is read once, validated once and then held as a frozen :class:`Scenario` whose arrays
are read-only. Every violation raises :class:`ScenarioError` naming the key and the value.
All lengths are metres in the ``map_ned`` frame (x, y horizontal, z depth positive down).

Obstacle entries are parsed into an :class:`auv_common.world.World`; a scenario file's entries
are static spheres (``center``, ``radius``), a mission file's may also move, pop up or be
missing from the chart (:data:`WORLD_OBSTACLE_KEYS`, the mission module's docstring). A
:class:`Scenario`'s ``centers`` and ``radii`` are always the static charted obstacles
(:meth:`World.static_pair`), what the planner plans around.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auv_common.geometry import sphere_clearance
from auv_common.world import Obstacle, World
from auv_planner.errors import ScenarioError
from auv_planner.validate import mapping, number, read_yaml, text, vector

SCENARIO_KEYS = {'name', 'bounds', 'safety_distance', 'obstacles', 'start', 'goal'}
#: What a static obstacle entry holds (scenario files hold nothing else).
OBSTACLE_KEYS = {'center', 'radius'}
#: What a mission's obstacle entry may hold: a motion, an appearance time, whether it is charted.
WORLD_OBSTACLE_KEYS = OBSTACLE_KEYS | {'known', 'appear_at', 'velocity', 'track'}


def _frozen(a: np.typing.ArrayLike) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated planning environment.

    Attributes:
        name: scenario name.
        lower, upper: (3,) corners of the bounding box, metres (eq. 39).
        safety_distance: l_min of eq. 35, metres.
        centers: (K, 3) obstacle centres, metres; K may be 0.
        radii: (K,) obstacle radii, metres.
        start, goal: (3,) or None (mission files give per-vehicle starts instead).
    """

    name: str
    lower: np.ndarray
    upper: np.ndarray
    safety_distance: float
    centers: np.ndarray
    radii: np.ndarray
    start: np.ndarray | None = None
    goal: np.ndarray | None = None

    @property
    def n_obstacles(self) -> int:
        """K, the number of spherical obstacles."""
        return len(self.radii)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance from each of (..., 3) points to the nearest obstacle surface, metres.

        +inf where there are no obstacles; negative inside an obstacle.
        """
        return sphere_clearance(points, self.centers, self.radii)

    def with_endpoints(self, start, goal, name: str | None = None) -> Scenario:
        """The same environment with another start and goal, validated like a file would be."""
        s = vector(start, 'start', 3)
        g = vector(goal, 'goal', 3)
        sc = Scenario(name or self.name, self.lower, self.upper, self.safety_distance,
                      self.centers, self.radii, _frozen(s), _frozen(g))
        check_point(sc, s, 'start')
        check_point(sc, g, 'goal')
        return sc


def check_point(sc: Scenario, p: np.ndarray, key: str, *,
                index: Sequence[int] | None = None) -> None:
    """Refuse a point outside the bounds or within the safety distance of an obstacle.

    ``index`` maps each row of ``sc.centers`` to its entry in the file's ``obstacles`` list
    (None: the same order), so the message names the entry the user wrote.
    """
    if np.any(p < sc.lower) or np.any(p > sc.upper):
        raise ScenarioError(key, f'outside the bounds {sc.lower.tolist()}..{sc.upper.tolist()}',
                            p.tolist())
    if sc.n_obstacles:
        gaps = np.linalg.norm(sc.centers - p, axis=1) - sc.radii
        i = int(np.argmin(gaps))
        if gaps[i] < sc.safety_distance:
            j = i if index is None else index[i]
            raise ScenarioError(
                key, f'within the safety distance {sc.safety_distance:g} m of obstacles[{j}] '
                f'(clearance {gaps[i]:.2f} m)', p.tolist())


def parse_environment(data: object, *, allowed: set[str], required: set[str],
                      source: str = '', moving: bool = False
                      ) -> tuple[Scenario, Mapping, World]:
    """Validate the keys a scenario and a mission share.

    ``moving`` lets obstacle entries hold :data:`WORLD_OBSTACLE_KEYS` (missions); without it
    only :data:`OBSTACLE_KEYS`. Returns the scenario (its obstacles: the static chart), the
    mapping and the whole world in the file's order.
    """
    try:
        data = mapping(data, '', allowed, required)
        name = text(data.get('name', Path(source).stem or 'scenario'), 'name')
        b = mapping(data['bounds'], 'bounds', {'min', 'max'}, {'min', 'max'})
        lower, upper = vector(b['min'], 'bounds.min', 3), vector(b['max'], 'bounds.max', 3)
        for i in range(3):
            if not lower[i] < upper[i]:
                raise ScenarioError(f'bounds.max[{i}]',
                                    f'must exceed bounds.min[{i}]={lower[i]:g}', float(upper[i]))
        safety = number(data['safety_distance'], 'safety_distance', minimum=0.0)
        obstacles = data.get('obstacles')
        obstacles = [] if obstacles is None else obstacles  # `obstacles:` with nothing after it
        if not isinstance(obstacles, list):
            raise ScenarioError('obstacles', 'must be a list', obstacles)
        world = World(tuple(parse_obstacle(ob, f'obstacles[{i}]', moving=moving)
                            for i, ob in enumerate(obstacles)))
        centers, radii = world.static_pair()
        sc = Scenario(name, _frozen(lower), _frozen(upper), safety,
                      _frozen(centers), _frozen(radii))
    except ScenarioError as exc:
        exc.source = source
        raise ScenarioError(exc.key, exc.problem, exc.value, source=source) from None
    return sc, data, world


def parse_obstacle(raw: object, key: str, *, moving: bool = False) -> Obstacle:
    """Validate one ``obstacles`` entry under ``key`` (``obstacles[i]``) into an Obstacle.

    Without ``moving`` an entry is ``{center, radius}``; with it, it may add ``known``,
    ``appear_at``, ``velocity`` or replace ``center`` by ``track`` (mission module docstring).
    Every refusal is a :class:`ScenarioError` naming the dotted key and the value; what needs
    the fleet or the mission's time span (speed, bounds, starts and goal slots) is checked by
    the mission parser.
    """
    if not moving:
        ob = mapping(raw, key, OBSTACLE_KEYS, OBSTACLE_KEYS)
        center = vector(ob['center'], f'{key}.center', 3)
        return Obstacle(number(ob['radius'], f'{key}.radius', positive=True), center=center)
    ob = mapping(raw, key, WORLD_OBSTACLE_KEYS, {'radius'})
    if 'center' in ob and 'track' in ob:
        raise ScenarioError(f'{key}.track', 'does not go beside center (a static or '
                            'constant-velocity obstacle has a center, a tracked one a track)',
                            ob['track'])
    if 'center' not in ob and 'track' not in ob:
        raise ScenarioError(f'{key}.center', 'missing (an obstacle has a center or a track)')
    if 'velocity' in ob and 'track' in ob:
        raise ScenarioError(f'{key}.velocity', 'does not apply beside track (the track is '
                            'the motion)', ob['velocity'])
    # the static entry's order (center, then radius), so its messages come as before
    spot: np.ndarray | None = (vector(ob['center'], f'{key}.center', 3) if 'center' in ob
                               else None)
    radius = number(ob['radius'], f'{key}.radius', positive=True)
    known = ob.get('known')
    if 'known' in ob and not isinstance(known, bool):
        raise ScenarioError(f'{key}.known', 'must be true or false', known)
    appear_at = (number(ob['appear_at'], f'{key}.appear_at', minimum=0.0)
                 if 'appear_at' in ob else None)
    if 'track' in ob:
        return Obstacle(radius, track=_track(ob['track'], f'{key}.track'),
                        appear_at=appear_at, known=known)
    velocity = vector(ob['velocity'], f'{key}.velocity', 3) if 'velocity' in ob else None
    return Obstacle(radius, center=spot, velocity=velocity, appear_at=appear_at, known=known)


def _track(raw: object, key: str) -> list[tuple[float, np.ndarray]]:
    """A track's ``[[t, [x, y, z]], ...]``: at least two points, times >= 0 increasing."""
    if not isinstance(raw, list) or len(raw) < 2:
        raise ScenarioError(key, 'must be a list of at least 2 [t, [x, y, z]] points', raw)
    out: list[tuple[float, np.ndarray]] = []
    for j, pt in enumerate(raw):
        if not isinstance(pt, list) or len(pt) != 2:
            raise ScenarioError(f'{key}[{j}]', 'must be [t, [x, y, z]] (seconds, metres)', pt)
        t = number(pt[0], f'{key}[{j}][0]', minimum=0.0)
        if out and t <= out[-1][0]:
            raise ScenarioError(f'{key}[{j}][0]', f'track times must increase (the previous '
                                f'point is at t = {out[-1][0]:g} s)', t)
        out.append((t, vector(pt[1], f'{key}[{j}][1]', 3)))
    return out


def parse_scenario(data: object, *, source: str = '') -> Scenario:
    """Validate a scenario mapping (as read from YAML) against the contract."""
    sc, data, _ = parse_environment(data, allowed=SCENARIO_KEYS,
                                    required={'bounds', 'safety_distance', 'start', 'goal'},
                                    source=source)
    try:
        return sc.with_endpoints(data['start'], data['goal'])
    except ScenarioError as exc:
        raise ScenarioError(exc.key, exc.problem, exc.value, source=source) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; a bare name finds a scenario shipped with the package."""
    path = find_data_file(path, 'scenarios', package='auv_planner')
    return parse_scenario(read_yaml(path), source=str(path))


# --------------------------------------------------------------------------- shipped files


def find_data_file(name: str | Path, folder: str, *, package: str) -> Path:
    """Resolve a file name: an existing path first, then ``share/<package>/<folder>/`` of the
    install prefix, then the package's source tree (editable installs). ``.yaml`` is optional.
    """
    p = Path(name)
    if p.exists():
        return p
    if p.parent != Path('.'):
        return p  # an explicit path that does not exist: let the reader say so
    candidates = [Path(sys.prefix) / 'share' / package / folder]
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin:
        candidates.append(Path(spec.origin).parent.parent / folder)
    for base in candidates:
        for fname in (p.name, p.name + '.yaml'):
            if (base / fname).is_file():
                return base / fname
    return p


def shipped_files(folder: str, *, package: str) -> list[Path]:
    """Every YAML file shipped in ``<package>/<folder>``, sorted by name."""
    bases = [Path(sys.prefix) / 'share' / package / folder]
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.origin:
        bases.append(Path(spec.origin).parent.parent / folder)
    for base in bases:
        files = sorted(base.glob('*.yaml'))
        if files:
            return files
    return []


#: Random fields (:func:`random_field`): the cube, the start and the goal, metres.
FIELD_SIDE = 500.0
FIELD_START = (20.0, 20.0, 20.0)
FIELD_GOAL = (480.0, 480.0, 480.0)


def random_field(n: int, rng: np.random.Generator, name: str) -> dict:
    """A scenario document: ``n`` spheres (radius 10-35 m) in a 500 m cube, a third centred on
    the start-goal line, none within 15 m of the start or goal; start (20, 20, 20) m, goal
    (480, 480, 480) m, safety distance 5 m. ``rng`` draws every sphere, in order."""
    start, goal = np.array(FIELD_START), np.array(FIELD_GOAL)
    spheres: list[dict] = []
    while len(spheres) < n:
        r = float(rng.uniform(10, 35))
        c = (start + rng.uniform(0.1, 0.9) * (goal - start) if len(spheres) < n // 3
             else rng.uniform(0, FIELD_SIDE, 3))
        if min(np.linalg.norm(c - start), np.linalg.norm(c - goal)) > r + 15:
            spheres.append({'center': c.round(2).tolist(), 'radius': round(r, 2)})
    return {'name': name, 'bounds': {'min': [0, 0, 0], 'max': [FIELD_SIDE] * 3},
            'safety_distance': 5.0, 'obstacles': spheres, 'start': start.tolist(),
            'goal': goal.tolist()}
