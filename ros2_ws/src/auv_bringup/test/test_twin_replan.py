"""The in-process twin with the re-planning and reactive layers: an uncharted sphere on the
leader's straight path is seen, a re-plan is decided, switched to after the budget and told to
the follower, and the fleet passes it clear on the truth; the blind control runs into it; the
same seed gives the same re-plans. Flights end at 70 s, after the sphere is passed."""

import numpy as np
import pytest

from auv_bringup import twin
from auv_bringup.graph import GraphOptions
from auv_planner.mission import parse_mission

L_MIN = 5.0
MISSION = {
    'name': 'twin-replan', 'bounds': {'min': [0, 0, 0], 'max': [200, 120, 60]},
    'safety_distance': L_MIN,
    'obstacles': [{'center': [80.0, 40.0, 20.0], 'radius': 6.0, 'known': False}],
    'goal': [150.0, 40.0, 20.0],
    'vehicles': [{'name': 'auv0', 'start': [10.0, 40.0, 20.0]},
                 {'name': 'auv1', 'start': [10.0, 60.0, 20.0], 'offset': [0.0, 20.0, 0.0]}],
    'formation': {'range': 200.0, 'speed': 1.5},
    'comms': {'model': 'bernoulli', 'dropout': 0.0, 'delay': 0.2, 'period': 0.5},
    'timing': {'dt': 0.1, 'max_time': 70.0},
    'sonar': {'range': 120.0, 'fov': [130.0, 20.0], 'rate': 2.0},
    'replan': {'enabled': True, 'budget': 2.0},
    'reactive': {'enabled': True},
}
BLIND = {**MISSION, 'replan': {'enabled': False}, 'reactive': {'enabled': False}}


def _clearance(mission, run) -> np.ndarray:
    """(V,) smallest true clearance of each vehicle to the sphere's surface over the run [m]."""
    return np.nanmin(mission.world.clearance(run.positions, run.t)[..., 0], axis=1)


@pytest.fixture(scope='module')
def full():
    """The mission flown with both layers, seed 1."""
    mission = parse_mission(MISSION)
    return mission, twin.fly(mission, GraphOptions(seed=1))


def test_the_leader_decides_switches_after_the_budget_and_the_follower_applies(full):
    _, run = full
    leader = [e for n, e in run.events if n == 'auv0']
    decided = [e for e in leader if e.what == 'decided']
    switched = [e for e in leader if e.what == 'switched']
    assert decided and switched
    # the first switch comes budget / dt = 20 steps after the first decision, as version 1
    assert switched[0].step == decided[0].step + 20
    assert switched[0].version == 1 and switched[0].detour is not None
    assert 'track 0 blocks the path' in decided[0].reason
    applied = [e for n, e in run.events if n == 'auv1' and e.what == 'applied']
    assert applied and applied[0].version == 1
    assert switched[0].step < applied[0].step <= switched[0].step + 10   # a period or two
    assert [e.step for _, e in run.events] == sorted(e.step for _, e in run.events)


def test_the_fleet_passes_the_sphere_clear_on_the_truth(full):
    mission, run = full
    c = _clearance(mission, run)
    assert np.all(c >= L_MIN), c
    # it did pass it: the leader went beyond the far side of the sphere
    assert run.positions[0, -1, 0] > 80.0 + 6.0
    assert run.reacting is not None and run.reacting.shape == run.theta.shape


def test_blind_the_leader_flies_into_the_sphere():
    mission = parse_mission(BLIND)
    run = twin.fly(mission, GraphOptions(seed=1))
    assert run.events == () and run.reacting is None
    assert _clearance(mission, run)[0] < 0.0


def test_the_same_seed_gives_the_same_replans(full):
    mission, run = full
    again = twin.fly(mission, GraphOptions(seed=1))
    np.testing.assert_array_equal(run.positions, again.positions)

    def key(events):
        return [(n, e.step, e.what, e.reason, e.version) for n, e in events]

    assert key(run.events) == key(again.events) and run.events
