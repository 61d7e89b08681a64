"""The reactive layer: closest approach and contact in closed form, reaction only for close
encounters, and velocity-obstacle avoidance that keeps l_min in a kinematic simulation."""

import numpy as np
import pytest

from auv_common.replanspec import ReplanSpec
from auv_formation.errors import ConfigError
from auv_formation.reactive import (
    AvoidParams,
    avoid,
    candidates,
    closest_approach,
    cone_violation,
    needs_reaction,
    time_to_contact,
)

L_MIN = 5.0
SPEC = ReplanSpec(replan_enabled=True, reactive_enabled=True)
THRESHOLD = SPEC.reaction_time(0.2)          # 2 s budget + 0.2 s latency + 8 s manoeuvre


def test_closest_approach_of_a_head_on_and_a_passing_track():
    t, d = closest_approach([0, 0, 0], [1.5, 0, 0], [[100, 0, 0], [100, 20, 0]],
                            [[-1.5, 0, 0], [-1.5, 0, 0]])
    np.testing.assert_allclose(t, [100 / 3, 100 / 3])
    np.testing.assert_allclose(d, [0.0, 20.0], atol=1e-12)


def test_a_diverging_or_still_track_has_its_closest_approach_now():
    t, d = closest_approach([0, 0, 0], [1.0, 0, 0], [[-30, 0, 0], [0, 40, 0]],
                            [[-1.0, 0, 0], [1.0, 0, 0]])
    assert t[0] == 0.0 and d[0] == pytest.approx(30.0)
    t, d = closest_approach([0, 0, 0], [1.0, 0, 0], [[0, 40, 0]], [[1.0, 0, 0]])
    assert t[0] == 0.0 and d[0] == pytest.approx(40.0)          # same velocity: never closer


def test_time_to_contact_is_when_the_distance_first_reaches_the_reach():
    # head-on, closing at 3 m/s from 100 m, reach 10 m: contact after 30 s
    tc = time_to_contact([0, 0, 0], [1.5, 0, 0], [[100, 0, 0], [100, 20, 0], [5, 0, 0]],
                         [[-1.5, 0, 0]] * 3, [10.0, 10.0, 10.0])
    assert tc[0] == pytest.approx(30.0) and tc[1] == np.inf and tc[2] == 0.0


def test_a_close_head_on_encounter_needs_a_reaction_and_a_far_one_not_yet():
    near = needs_reaction([0, 0, 0], [1.5, 0, 0], [[40, 0, 0]], [[-1.5, 0, 0]], [10.0],
                          L_MIN, THRESHOLD)
    far = needs_reaction([0, 0, 0], [1.5, 0, 0], [[400, 0, 0]], [[-1.5, 0, 0]], [10.0],
                         L_MIN, THRESHOLD)
    assert near.tolist() == [True] and far.tolist() == [False]


def test_no_reaction_to_a_diverging_track_or_one_that_passes_wide():
    r = needs_reaction([0, 0, 0], [1.5, 0, 0], [[-20, 0, 0], [30, 0, 0], [30, 16, 0]],
                       [[-2.0, 0, 0], [2.5, 0, 0], [-1.5, 0, 0]], [5.0, 5.0, 5.0], L_MIN,
                       THRESHOLD)
    assert r.tolist() == [False, False, False]


def test_a_slow_overtaking_track_triggers_on_contact_time_not_closest_approach():
    # 30 m behind, closing at 0.5 m/s: closest approach in 60 s, contact with 13 m in 34 s;
    # at 20 m behind contact is 14 s away; at 18 m, 10 s: the layer acts then
    for gap, expected in ((30.0, False), (20.0, False), (18.0, True)):
        t_ca, _ = closest_approach([0, 0, 0], [1.5, 0, 0], [[-gap, 0, 0]], [[2.0, 0, 0]])
        assert t_ca[0] > THRESHOLD
        hit = needs_reaction([0, 0, 0], [1.5, 0, 0], [[-gap, 0, 0]], [[2.0, 0, 0]], [8.0],
                             L_MIN, THRESHOLD)
        assert hit.tolist() == [expected], gap


def test_the_chosen_velocity_is_outside_every_cone_and_the_reference_when_clear():
    p = AvoidParams()
    a = avoid([0, 0, 0], [1.5, 0, 0], [[40, 0, 0]], [[-1.5, 0, 0]], [10.0], L_MIN, p)
    assert a.free and a.violation == 0.0 and a.candidate > 1
    reach = np.array([L_MIN + 10.0 + p.margin])
    assert cone_violation(np.zeros(3), a.velocity[None], [[40, 0, 0]], [[-1.5, 0, 0]], reach,
                          p.horizon)[0, 0] == 0.0
    assert np.linalg.norm(a.velocity) <= p.max_speed + 1e-12
    clear = avoid([0, 0, 0], [1.5, 0, 0], [[0, 200, 0]], [[0, 0, 0]], [10.0], L_MIN, p)
    assert clear.free and clear.candidate == 0
    np.testing.assert_array_equal(clear.velocity, [1.5, 0, 0])
    none = avoid([0, 0, 0], [1.5, 0, 0], np.empty((0, 3)), np.empty((0, 3)), [], L_MIN, p)
    assert none.free and none.candidate == 0


def test_the_candidates_start_at_the_reference_keep_its_depth_rate_and_cap_the_speed():
    p = AvoidParams(max_speed=2.0, headings=8, speeds=2)
    c = candidates([0.0, 1.5, 0.3], p)
    assert c.shape == (2 + 16, 3)
    np.testing.assert_array_equal(c[0], [0.0, 1.5, 0.3])
    np.testing.assert_array_equal(c[1], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(c[2:, 2], 0.3)
    np.testing.assert_allclose(np.hypot(c[2:, 0], c[2:, 1]), np.repeat([1.0, 2.0], 8))
    np.testing.assert_allclose(c[2], [0.0, 1.0, 0.3], atol=1e-12)  # the reference's heading


def test_the_same_inputs_give_the_same_velocity_bytes():
    args = ([3.0, -2.0, 50.0], [1.5, 0.1, 0.0], [[35, 4, 50], [30, -20, 52]],
            [[-1.0, 0.2, 0.0], [0.0, 1.8, 0.0]], [9.0, 6.0], L_MIN)
    a, b = avoid(*args, AvoidParams()), avoid(*args, AvoidParams())
    assert a.velocity.tobytes() == b.velocity.tobytes() and a.candidate == b.candidate


def fly(x0, goal, c0, vo, radius, *, react=True, accel=None, vmax=2.0, speed=1.5, dt=0.2,
        t_max=250.0):
    """A point mass with a speed limit (and optionally an acceleration limit) that follows a
    reference velocity toward ``goal``, reacting to one track; its clearance over the run."""
    params = AvoidParams.from_spec(SPEC)
    x, v = np.array(x0, float), np.zeros(3)
    c, vo = np.array(c0, float), np.array(vo, float)
    clearance, reactions = np.inf, 0
    for _ in range(int(t_max / dt)):
        to = np.asarray(goal, float) - x
        if np.linalg.norm(to) < 1.0:
            break
        ref = to / np.linalg.norm(to) * min(speed, np.linalg.norm(to) / dt)
        cmd = ref
        if react and needs_reaction(x, ref, c[None], vo[None], [radius], L_MIN,
                                    THRESHOLD).any():
            cmd = avoid(x, ref, c[None], vo[None], [radius], L_MIN, params).velocity
            reactions += 1
        step = cmd - v
        if accel is not None and np.linalg.norm(step) > accel * dt:
            step *= accel * dt / np.linalg.norm(step)
        v = v + step
        if np.linalg.norm(v) > vmax:
            v *= vmax / np.linalg.norm(v)
        x, c = x + v * dt, c + vo * dt
        clearance = min(clearance, float(np.linalg.norm(x - c)) - radius)
    return clearance, reactions, float(np.linalg.norm(np.asarray(goal, float) - x))


ENCOUNTERS = {
    'head-on': ([0, 0, 50], [250, 0, 50], [200, 0, 50], [-1.5, 0, 0], 10.0),
    'head-on, still': ([0, 0, 50], [250, 0, 50], [120, 0, 50], [0, 0, 0], 10.0),
    'crossing': ([0, 0, 50], [250, 0, 50], [100, -100, 50], [0, 1.5, 0], 10.0),
    'crossing fast': ([0, 0, 50], [250, 0, 50], [100, -200, 50], [0, 3.0, 0], 8.0),
    'overtaken': ([50, 0, 50], [250, 0, 50], [0, 0, 50], [3.0, 0, 0], 8.0),
}


@pytest.mark.parametrize('accel', [None, 0.2], ids=['speed limit', 'and 0.2 m/s^2'])
@pytest.mark.parametrize('name', list(ENCOUNTERS))
def test_an_encounter_is_resolved_with_l_min_and_the_goal_is_reached(name, accel):
    x0, goal, c0, vo, radius = ENCOUNTERS[name]
    unreacted, _, _ = fly(x0, goal, c0, vo, radius, react=False, accel=accel)
    assert unreacted < L_MIN                      # the encounter is a real one
    clearance, reactions, left = fly(x0, goal, c0, vo, radius, accel=accel)
    assert reactions > 0 and clearance >= L_MIN, (clearance, reactions)
    assert left < 1.0


def test_no_reaction_when_the_track_is_far_or_diverging():
    for c0, vo in (([120, 60, 50], [0, 0, 0]), ([60, 0, 50], [2.5, 0, 0]),
                   ([-30, 0, 50], [-1.0, 0, 0])):
        clearance, reactions, left = fly([0, 0, 50], [250, 0, 50], c0, vo, 10.0)
        assert reactions == 0 and clearance >= L_MIN and left < 1.0, (c0, vo)


def test_the_flight_is_the_same_twice():
    x0, goal, c0, vo, radius = ENCOUNTERS['crossing']
    assert fly(x0, goal, c0, vo, radius) == fly(x0, goal, c0, vo, radius)


def test_the_tuning_comes_from_the_mission_and_is_checked():
    p = AvoidParams.from_spec(ReplanSpec(margin_m=2.5, max_speed=1.7, reactive_horizon_s=12.0,
                                         headings=12, speeds=2))
    assert p == AvoidParams(2.5, 1.7, 12.0, 12, 2)
    for bad in ({'max_speed': 0.0}, {'margin': -1.0}, {'headings': 2}, {'speeds': 1.5}):
        with pytest.raises(ConfigError) as err:
            AvoidParams(**bad)
        assert next(iter(bad)) in str(err.value)
