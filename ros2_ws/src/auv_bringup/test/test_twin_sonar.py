"""The in-process twin with a sonar: each vehicle pings at its sonar's steps from its true pose
and sees an uncharted obstacle (the world alone, as the simulator node does); the sonar core
sees another vehicle when it is handed one; a mission without a sonar flies as before (no
pings, the same positions)."""

import numpy as np
import pytest

from auv_bringup import twin
from auv_bringup.graph import GraphOptions
from auv_planner.mission import parse_mission
from auv_sim import sonar

MISSION = {
    'name': 'twin-sonar', 'bounds': {'min': [0, 0, 0], 'max': [300, 300, 100]},
    'safety_distance': 5.0,
    'obstacles': [{'center': [150.0, 60.0, 50.0], 'radius': 8.0, 'known': False}],
    'goal': [250.0, 50.0, 50.0],
    'vehicles': [{'name': 'auv0', 'start': [20.0, 50.0, 50.0]},
                 {'name': 'auv1', 'start': [20.0, 30.0, 50.0], 'offset': [0.0, -20.0, 0.0]}],
    'sonar': {'false_alarm_rate': 0.0},
    'timing': {'max_time': 20.0},
}


@pytest.fixture(scope='module')
def flights():
    """The mission flown without its sonar block, and with it (the launcher's parameters
    give the simulators the sonar and the true world)."""
    opts = GraphOptions(seed=3)
    plain = twin.fly(parse_mission({k: v for k, v in MISSION.items() if k != 'sonar'}), opts)
    seen = twin.fly(parse_mission(MISSION), opts)
    return plain, seen


def test_a_sonar_pings_on_its_grid_and_changes_no_flight(flights):
    plain, seen = flights
    assert plain.pings == {}
    np.testing.assert_array_equal(plain.positions, seen.positions)
    for k, name in enumerate(('auv0', 'auv1')):
        pings = seen.pings[name]
        assert [p.t for p in pings] == pytest.approx([0.5 * i for i in range(len(pings))])
        # every step the twin computes (0 .. end_step - 1) that is a multiple of 5
        assert len(pings) == (seen.end_step - 1) // 5 + 1
        # the obstacle ahead, 130 m off at the start, comes within range as the fleet closes
        # in; the other vehicle, 20 m abeam, stays outside the cone
        sources = {int(s) for p in pings for s in p.source}
        assert 0 in sources, name
        assert -1 - k not in sources                 # never itself


def test_the_other_vehicle_is_a_sphere_where_it_truly_is():
    mission = parse_mission({**MISSION, 'vehicles': [
        {'name': 'auv0', 'start': [20.0, 50.0, 50.0]},
        {'name': 'auv1', 'start': [60.0, 50.0, 50.0], 'offset': [40.0, 0.0, 0.0]}]})
    spec = mission.sonar
    fleet = np.array([[np.nan] * 3, [60.0, 50.0, 50.0]])
    r = sonar.ping(spec, mission.world, 0.0, [20.0, 50.0, 50.0], np.eye(3),
                   np.random.default_rng(0), others=fleet)
    assert -2 in r.source.tolist() and -1 not in r.source.tolist()
    got = r.centers[r.source.tolist().index(-2)]
    assert np.linalg.norm(got - [40.0, 0.0, 0.0]) < 3.0
