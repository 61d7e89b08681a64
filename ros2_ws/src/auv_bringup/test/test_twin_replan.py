"""The in-process twin with the re-planning and reactive layers: an uncharted sphere on the
leader's straight path is seen, a re-plan is decided, switched to after the budget and told to
the follower, and the fleet passes it clear on the truth; the blind control runs into it; the
same seed gives the same re-plans. Flights end at 70 s, after the sphere is passed. Each
vehicle's sonar sees the true world alone, as its simulator node does, even with the other
vehicle in its cone."""

import numpy as np
import pytest

from auv_bringup import twin
from auv_bringup.graph import GraphOptions
from auv_planner.mission import parse_mission
from auv_sim import sonar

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


#: The follower trails the leader by 20 m on its line: the leader is in the follower's cone.
TRAILING = {**MISSION, 'vehicles': [
    {'name': 'auv0', 'start': [30.0, 40.0, 20.0]},
    {'name': 'auv1', 'start': [10.0, 40.0, 20.0], 'offset': [-20.0, 0.0, 0.0]}]}


def test_the_sonar_sees_the_fleet_where_it_was_a_step_before_as_the_simulator_node_does():
    """The simulator node sees another vehicle from that vehicle's truth of the step before
    the ping (the truth of the ping's own step is published after it), and none at the first
    ping; the twin sees the fleet the same way."""
    mission = parse_mission(TRAILING)
    run = twin.fly(mission, GraphOptions(seed=1, until=10.0))
    assert run.end_step == 100
    P = run.positions
    pings = run.pings['auv1']
    assert len(pings) == 20
    # the leader is ahead of the follower, well inside its 130-degree cone and 120 m range,
    # at every ping after the first seconds (heading: the follower's own motion)
    ahead = 0
    for p in pings[10:]:
        k = round(p.t / mission.timing.dt)
        heading, to_leader = P[1, k + 1] - P[1, k - 1], P[0, k] - P[1, k]
        cos = heading @ to_leader / np.linalg.norm(heading) / np.linalg.norm(to_leader)
        ahead += bool(cos > np.cos(np.radians(30.0)) and np.linalg.norm(to_leader) < 60.0)
    assert ahead == 10
    assert -1 not in pings[0].source                     # step 0: no truth of the fleet yet
    seen = [p for p in pings[10:] if -1 in p.source]     # -1: fleet vehicle 0, the leader
    assert len(seen) >= 6                                 # detection probability 0.9
    for p in seen:
        k = round(p.t / mission.timing.dt)
        centre = p.centers[list(p.source).index(-1)]
        # the fitted hull is where the leader was at k - 1, to the sonar's noise
        assert abs(np.linalg.norm(centre) - np.linalg.norm(P[0, k - 1] - P[1, k])) < 2.0
    sources = {int(s) for ps in run.pings.values() for p in ps for s in p.source}
    assert sources <= {-1, -2, sonar.FALSE_ALARM} | set(range(len(mission.world)))
