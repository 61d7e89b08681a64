"""Fault missions generated from a seed, for the formation sweep.

:func:`generated_document` draws one mission document in the schema of
:mod:`auv_planner.mission` from ``(seed, index)``: a 500 m cube; a heading (the azimuth from
start to goal) uniform in [0, 2 pi), the leader crossing the cube's centre along it from 200 m
before to 200 m after, start and goal depths uniform in [100, 400] m; two followers in their
slots from the start (same source), 10 m behind and 10 m to either side of the leader in the
heading's axes; six spheres of radius uniform in [20, 35] m near the straight line, each at a
fraction uniform in [0.2, 0.8] of it and displaced from it by a normal draw of 25 m per axis,
kept 30 m (plus its radius) from every start and goal slot; two faults at times uniform in
[60, 200] s on two vehicles drawn without replacement, each of a kind the schema validates
(thrust: scale uniform in [0.25, 0.6]; hold: duration uniform in [20, 60] s; lost: followers
only). The mission keeps the
paper missions' plant mismatch (10 %) and current.

The same ``(seed, index)`` gives the same document on every machine
(``numpy.random.default_rng([seed, index])``), so a sweep's worker builds the mission itself.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SIZE_M = 500.0
HALF_LENGTH_M = 200.0           # start and goal this far from the centre, horizontally
DEPTH_RANGE_M = (100.0, 400.0)
SLOT_BACK_M, SLOT_SIDE_M = 10.0, 10.0
OBSTACLES = 6
RADIUS_RANGE_M = (20.0, 35.0)
LATERAL_SIGMA_M = 25.0
KEEP_CLEAR_M = 30.0             # beyond an obstacle's radius, from every start and goal slot
FAULTS = 2
FAULT_WINDOW_S = (60.0, 200.0)
KINDS = ('thrust', 'hold', 'lost')
THRUST_SCALE = (0.25, 0.6)
HOLD_S = (20.0, 60.0)
MAX_TIME_S = 1500.0
#: Draws of an obstacle before it is left out (its place too close to a start or goal slot).
TRIES = 50


def generated_name(seed: int, index: int) -> str:
    """The generated mission's name (and sweep case), e.g. ``generated-7-3``."""
    return f'generated-{seed}-{index}'


def _r3(x: np.ndarray) -> list[float]:
    return [round(float(v), 1) for v in x]


def generated_document(seed: int, index: int) -> dict[str, Any]:
    """The mission document (a mapping for :func:`auv_planner.mission.parse_mission`) drawn
    from ``(seed, index)`` as the module docstring says; positions in metres (map_ned), times
    in seconds.

    Parameters
    ----------
    seed : int
        The generator's seed (>= 0).
    index : int
        Which mission of that seed (>= 0).

    Returns
    -------
    dict
        The mission document, faults included.
    """
    rng = np.random.default_rng([seed, index])
    heading = float(rng.uniform(0.0, 2.0 * math.pi))
    along = np.array([math.cos(heading), math.sin(heading), 0.0])
    side = np.array([-math.sin(heading), math.cos(heading), 0.0])
    centre = np.full(3, SIZE_M / 2.0)
    start = centre - HALF_LENGTH_M * along
    goal = centre + HALF_LENGTH_M * along
    start[2], goal[2] = rng.uniform(*DEPTH_RANGE_M, size=2)
    offsets = [np.zeros(3), -SLOT_BACK_M * along + SLOT_SIDE_M * side,
               -SLOT_BACK_M * along - SLOT_SIDE_M * side]
    # every place a vehicle starts or ends: obstacles keep clear of them all
    keep = np.array([p + o for p in (start, goal) for o in offsets])
    obstacles = []
    for _ in range(OBSTACLES):
        for _ in range(TRIES):
            r = float(rng.uniform(*RADIUS_RANGE_M))
            c = (start + rng.uniform(0.2, 0.8) * (goal - start)
                 + rng.normal(0.0, LATERAL_SIGMA_M, size=3))
            inside = np.all((c - r > 0.0) & (c + r < SIZE_M))
            if inside and np.min(np.linalg.norm(keep - c, axis=1)) > r + KEEP_CLEAR_M:
                obstacles.append({'center': _r3(c), 'radius': round(r, 1)})
                break
    names = ['auv0', 'auv1', 'auv2']
    vehicles: list[dict[str, Any]] = [{'name': 'auv0', 'start': _r3(start)}]
    vehicles += [{'name': n, 'start': _r3(start + o), 'offset': _r3(o)}
                 for n, o in zip(names[1:], offsets[1:], strict=True)]
    faults: list[dict[str, Any]] = []
    # each fault on a vehicle of its own: a vehicle lost has nothing left to fault, and the
    # simulator holds one thrust fault
    for vehicle in rng.choice(names, size=FAULTS, replace=False):
        vehicle = str(vehicle)
        kind = str(rng.choice(KINDS if vehicle != names[0] else KINDS[:2]))  # leader: not lost
        at = round(float(rng.uniform(*FAULT_WINDOW_S)), 1)
        if kind == 'thrust':
            faults.append({'vehicle': vehicle, 'at': at, 'kind': 'thrust',
                           'scale': round(float(rng.uniform(*THRUST_SCALE)), 2)})
        elif kind == 'hold':
            faults.append({'vehicle': vehicle, 'at': at, 'kind': 'hold',
                           'duration': round(float(rng.uniform(*HOLD_S)), 1)})
        else:
            faults.append({'vehicle': vehicle, 'at': at, 'kind': 'lost'})
    faults.sort(key=lambda f: f['at'])
    return {'name': generated_name(seed, index),
            'bounds': {'min': [0.0, 0.0, 0.0], 'max': [SIZE_M] * 3},
            'safety_distance': 5.0, 'obstacles': obstacles, 'goal': _r3(goal),
            'vehicles': vehicles, 'plant_mismatch': 10,
            'formation': {'range': 250.0, 'speed': 1.5},
            'comms': {'model': 'bernoulli', 'dropout': 0.0},
            'timing': {'dt': 0.1, 'max_time': MAX_TIME_S},
            'current': {'mean': [0.1, -0.05, 0.0], 'sigma': [0.03, 0.03, 0.01],
                        'time_constant': 60.0},
            'faults': faults}
