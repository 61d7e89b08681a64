"""Fleet planning: leader path, translated follower paths, rendezvous legs and their timing."""

from types import SimpleNamespace

import numpy as np
import pytest

from auv_planner.fleet import (
    FleetPlanError,
    arc_lengths,
    plan_fleet,
    polyline_clearance,
    timing,
)
from auv_planner.mission import parse_mission


def straight(sc, rng):
    """Stand-in planner: the straight line, feasible when it keeps the safety distance."""
    pts = np.array([sc.start, (sc.start + sc.goal) / 2, sc.goal])
    feasible = polyline_clearance(pts, sc) >= sc.safety_distance
    return SimpleNamespace(waypoints=pts, feasible=feasible)


def mission(vehicles, obstacles=()):
    return parse_mission({
        'name': 't', 'bounds': {'min': [0, 0, 0], 'max': [500, 500, 500]},
        'safety_distance': 5.0, 'obstacles': list(obstacles), 'goal': [400, 400, 400],
        'vehicles': vehicles, 'formation': {'speed': 2.0}})


def test_polyline_clearance_endpoint_and_interior():
    from auv_planner.scenario import Scenario
    sc = Scenario('s', np.zeros(3), np.full(3, 100.0), 1.0, np.array([[10.0, 0, 0]]),
                  np.array([2.0]))
    # closest point is the endpoint (0,0,0)->(5,0,0): 10 - 5 - 2
    assert polyline_clearance(np.array([[0, 0, 0], [5, 0, 0.0]]), sc) == pytest.approx(3.0)
    # interior closest point: segment passes 4 m from the centre
    assert polyline_clearance(np.array([[0, 4, 0], [20, 4, 0.0]]), sc) == pytest.approx(2.0)


def test_same_source_followers_fly_the_translated_leader_path():
    m = mission([{'name': 'a', 'start': [10, 10, 10]},
                 {'name': 'b', 'start': [20, 10, 10], 'offset': [10, 0, 0]}])
    plan = plan_fleet(m, straight, np.random.default_rng(0))
    a, b = plan.by_name('a'), plan.by_name('b')
    np.testing.assert_allclose(b.points, a.points + [10, 0, 0])
    np.testing.assert_allclose(b.times, a.times)
    np.testing.assert_allclose(a.times, timing(a.points, 2.0, 0.8))
    assert a.join_index == b.join_index == 0


def test_different_source_follower_joins_and_is_timed_to_meet_the_leader():
    m = mission([{'name': 'a', 'start': [10, 10, 10]},
                 {'name': 'b', 'start': [150, 60, 120], 'offset': [-10, 10, 0]}])
    plan = plan_fleet(m, straight, np.random.default_rng(0))
    a, b = plan.by_name('a'), plan.by_name('b')
    np.testing.assert_allclose(b.points[0], [150, 60, 120])
    np.testing.assert_allclose(b.points[-1], m.goal_of(1))
    assert 0 < b.join_index < len(b.points) - 1
    assert np.all(np.diff(b.times) >= 0) and b.times[0] == 0
    # from the join on, b is a's path translated, on a's clock
    j = b.join_index
    t_join = b.times[j]
    ta = a.times
    seg = np.searchsorted(ta, t_join) - 1
    f = (t_join - ta[seg]) / (ta[seg + 1] - ta[seg])
    leader_there = a.points[seg] + f * (a.points[seg + 1] - a.points[seg])
    np.testing.assert_allclose(b.points[j], leader_there + [-10, 10, 0], atol=1e-6)
    np.testing.assert_allclose(b.times[-1], a.times[-1])
    # the approach leg is flyable at no more than 1.2 x nominal speed
    sa = arc_lengths(b.points[: j + 1])
    assert sa[-1] / t_join <= 1.2 * 2.0 + 1e-9


def test_blocked_leader_is_an_error():
    m = mission([{'name': 'a', 'start': [10, 10, 10]}],
                obstacles=[{'center': [205, 205, 205], 'radius': 50}])
    with pytest.raises(FleetPlanError, match='a \\(leader\\)'):
        plan_fleet(m, straight, np.random.default_rng(0))


def test_leader_is_planned_wide_enough_for_every_translate():
    """With an obstacle beside the line, the leader's path is planned with l_min + margin + the
    largest offset, so each follower's translate still keeps l_min + margin."""
    seen = []

    def recording(sc, rng):
        seen.append(sc.safety_distance)
        return straight(sc, rng)

    m = mission([{'name': 'a', 'start': [10, 10, 10]},
                 {'name': 'b', 'start': [10, 25, 10], 'offset': [0, 15, 0]}],
                obstacles=[{'center': [200, 240, 200], 'radius': 10}])
    plan = plan_fleet(m, recording, np.random.default_rng(0), margin=3.0)
    assert seen[0] == pytest.approx(5.0 + 3.0 + 15.0)
    for p in plan.paths:
        assert polyline_clearance(p.points, m.scenario) >= 5.0 + 3.0
    assert plan.by_name('b').join_index == 0


def test_timing_law_respects_speed_and_dive_rate():
    pts = np.array([[0, 0, 0], [30, 40, 0], [30, 40, 40], [60, 80, 45.0]])
    t = timing(pts, 2.0, 0.8)
    np.testing.assert_allclose(t, [0, 25, 75, 75 + np.sqrt(50 ** 2 + 25) / 2.0])
    m = mission([{'name': 'a', 'start': [10, 10, 10]},
                 {'name': 'b', 'start': [150, 60, 120], 'offset': [-10, 10, 0]}])
    for p in plan_fleet(m, straight, np.random.default_rng(0)).paths:
        d, dt = np.diff(p.points, axis=0), np.diff(p.times)
        ok = dt > 0
        assert np.all(np.abs(d[ok, 2]) / dt[ok] <= 0.8 + 1e-9), p.name
        assert np.all(np.linalg.norm(d[ok], axis=1) / dt[ok] <= 1.2 * 2.0 + 1e-9), p.name
