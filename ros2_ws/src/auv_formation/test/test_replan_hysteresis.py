"""Hysteresis between planning and validating a detour: a re-plan keeps l_min + margin from a
track, the next validations ask for l_min, so a still track whose estimate moves by less than
the margin less the corner blends' allowance does not make the vehicle re-plan again; one that
moves into the new path does."""

import numpy as np
import pytest

from auv_common.replanspec import ReplanSpec
from auv_formation.replanner import Replanner, ReplannerConfig, onboard_chart
from auv_formation.smoothing import smooth_fleet
from auv_planner.errors import PlannerConfigError
from auv_planner.replan import ReplanConfig, Tracks

L_MIN, DT, BLEND = 5.0, 0.1, 2.0
SPEC = ReplanSpec(replan_enabled=True, reactive_enabled=False)
B = SPEC.budget_steps(DT)
ROCK = np.array([60.0, 0.0, 10.0])
RADIUS = 6.0


def leader(search: ReplanConfig | None = None) -> Replanner:
    """The leader of a two-vehicle fleet on a straight line through the rock."""
    line = (np.array([[0, 0, 10.0], [300, 0, 10.0]]), np.array([0.0, 200.0]))
    follower = (line[0] + [0.0, 20.0, 0.0], line[1])
    curves, _ = smooth_fleet([line, follower], np.zeros((0, 3)), np.zeros(0),
                             safety_distance=L_MIN, blend_time=BLEND)
    chart = onboard_chart((-100, -200, 0), (600, 200, 100), L_MIN, np.zeros((0, 3)),
                          np.zeros(0))
    cfg = ReplannerConfig(0, (1,), SPEC, DT, 7, chart, 1.3, BLEND, 0.01,
                          search=search or ReplanConfig())
    return Replanner(cfg, {0: curves[0], 1: curves[1]})


def rock(t: float, center=ROCK) -> Tracks:
    """The rock as a still track at ``center`` [m], held at ``t`` [s]."""
    return Tracks(t, [center], [[0.0, 0.0, 0.0]], [RADIUS])


def detour_then_moved(r: Replanner, moved_by: float) -> list[str]:
    """Decide and switch around the rock, then validate once against the rock's estimate moved
    ``moved_by`` [m] towards the detour (the side it passes on); what that validation did."""
    k0, theta0 = 50, 3.0

    def theta(k):
        return theta0 + DT * (k - k0)

    for k in range(k0, k0 + B + 1):
        r.step(k, theta(k), rock(k * DT) if k == k0 else None)
    assert r.version == 1
    # the side the detour passes on: from the rock to the new path's nearest point
    pts = r.own.sample(np.linspace(theta(k0 + B), r.own.theta_end, 4000))[0]
    near = pts[np.argmin(np.linalg.norm(pts - ROCK, axis=1))]
    side = (near - ROCK) / np.linalg.norm(near - ROCK)
    k = k0 + B + 5                                  # the next world-model update
    decision = r.step(k, theta(k), rock(k * DT, ROCK + moved_by * side))
    return [e.what for e in decision.events]


def test_the_default_margin_leaves_room_for_the_estimate_to_move():
    search = ReplanConfig()
    room = search.margin - search.blend_margin / 2.0 - 0.1     # the detour packet's rounding
    assert room >= 2.0
    assert detour_then_moved(leader(), 1.5) == []


def test_an_estimate_that_moves_into_the_detour_is_re_planned_around():
    assert detour_then_moved(leader(), 6.0) == ['decided']


def test_without_the_room_the_same_move_is_re_planned_around():
    # the control: a margin that only covers the corner blends and the rounding
    tight = ReplanConfig(margin=1.0, blend_margin=1.0)
    assert detour_then_moved(leader(tight), 1.5) == ['decided']


@pytest.mark.parametrize('bad', [-1.0, float('nan')])
def test_a_bad_blend_margin_is_refused_naming_it(bad):
    with pytest.raises(PlannerConfigError, match='blend_margin'):
        ReplanConfig(blend_margin=bad)
