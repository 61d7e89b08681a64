"""Navigation missions generated from a seed: hidden missions for ``auv-bench navigation``.

The shipped ``*-ins`` missions are the ones the navigation was tuned on; a mission drawn here
is one it never saw. :func:`generated_document` takes the geometry of
:func:`auv_bench.formation_missions.generated_document` (a 500 m cube, the leader crossing its
centre on a random heading between random depths, two followers in their slots, six spheres
near the straight line) without its faults, and draws what navigation depends on:

- the USBL station anywhere on the surface, x and y uniform in [50, 450] m (the shipped
  missions keep it at the centre), its ``max_range`` 1000 m (every point of the cube is within
  870 m of it);
- the seabed uniform between 30 m below the deeper of start and goal and the cube's floor, so
  a vehicle's DVL is in bottom lock (within 90 m of the seabed) for part of the way, all of it,
  or none;
- the current's steady set uniform in [0, 0.15] m/s horizontally, on a random bearing (the
  shipped missions: 0.11 m/s), with the shipped Gauss-Markov wander.

The channel, the fleet's formation speed and range, and every sensor are those of
``paper-rich-same-source-ins``: an acoustic modem in TDMA slots, USBL fixes every 10 s and a
range in every packet heard (``fixes: [usbl, ranging]``). The same ``(seed, index)`` gives the
same document on every machine (``numpy.random.default_rng([SALT, seed, index])``: the salt
keeps these draws apart from the formation sweep's).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from auv_bench import formation_missions

SIZE_M = formation_missions.SIZE_M
STATION_MARGIN_M = 50.0          # the station at least this far inside the surface's edges
SEABED_CLEARANCE_M = 30.0        # below the deeper of start and goal, at least
CURRENT_MAX_MS = 0.15            # steady set, horizontal, at most
#: Mixed into the seed so these draws are not the formation sweep's.
SALT = 24


def generated_name(seed: int, index: int) -> str:
    """The generated mission's name, e.g. ``generated-nav-7-3``."""
    return f'generated-nav-{seed}-{index}'


def generated_document(seed: int, index: int) -> dict[str, Any]:
    """The navigation mission drawn from ``(seed, index)`` (module docstring), a mapping for
    :func:`auv_planner.mission.parse_mission`; metres in map_ned, seconds, m/s."""
    doc = formation_missions.generated_document(seed, index)
    doc.pop('faults', None)
    rng = np.random.default_rng([SALT, seed, index])
    station = rng.uniform(STATION_MARGIN_M, SIZE_M - STATION_MARGIN_M, size=2)
    deepest = max(doc['vehicles'][0]['start'][2], doc['goal'][2])
    seabed = float(rng.uniform(min(deepest + SEABED_CLEARANCE_M, SIZE_M), SIZE_M))
    speed = float(rng.uniform(0.0, CURRENT_MAX_MS))
    bearing = float(rng.uniform(0.0, 2.0 * math.pi))
    doc.update({
        'name': generated_name(seed, index),
        'formation': {'edges': [['auv0', 'auv1'], ['auv0', 'auv2'], ['auv1', 'auv2']],
                      'range': 600.0, 'speed': 1.5},
        'comms': {'model': 'acoustic', 'dropout': 0.0, 'loss': 'bernoulli',
                  'bitrate': 1200.0, 'slot': 1.0, 'sound_speed': 1500.0,
                  'critical_range': 500.0, 'max_range': 1000.0},
        'current': {'mean': [round(speed * math.cos(bearing), 3),
                             round(speed * math.sin(bearing), 3), 0.0],
                    'sigma': [0.03, 0.03, 0.01], 'time_constant': 60.0},
        'navigation': {'model': 'ins-dvl', 'fixes': ['usbl', 'ranging'],
                       'seabed': round(seabed, 1),
                       'usbl': {'position': [round(float(v), 1) for v in station] + [0.0],
                                'period': 10.0, 'noise': 0.005, 'max_range': 1000.0}}})
    return doc
