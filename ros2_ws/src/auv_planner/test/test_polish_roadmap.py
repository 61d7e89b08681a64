"""The seeding roadmap, the SLSQP polish, the chunked cost and the budget they share."""

import math

import numpy as np
import pytest

from auv_planner import cost as cost_module
from auv_planner.cost import PathCost, segment_sphere_distances
from auv_planner.encoding import perpendicular_frame
from auv_planner.planner import PlannerConfig, optimiser_iterations, plan
from auv_planner.polish import polish_path
from auv_planner.roadmap import resample, roadmap_path
from auv_planner.scenario import Scenario, load_scenario


def dense_clearance(sc, w, n=4001):
    t = np.linspace(0, 1, n)[:, None, None]
    pts = w[:-1] + t * np.diff(w, axis=0)
    return (np.linalg.norm(pts[..., None, :] - sc.centers, axis=-1) - sc.radii).min()


def one_sphere():
    return Scenario('one', np.zeros(3), np.full(3, 100.0), 2.0, np.array([[50.0, 50, 50]]),
                    np.array([10.0]), start=np.array([10.0, 50, 50]),
                    goal=np.array([90.0, 50, 50]))


@pytest.fixture(scope='module')
def rich():
    return load_scenario('paper-rich')


def test_polish_of_a_detour_round_one_sphere_is_shorter_feasible_and_near_optimal():
    sc = one_sphere()
    # a wide detour: up over the sphere by 40 m
    w = np.array([[10.0, 50, 50], [35, 50, 90], [65, 50, 90], [90, 50, 50]])
    p = polish_path(w, sc.centers, sc.radii, sc.safety_distance, sc.lower, sc.upper,
                    max_evaluations=200)
    assert p.improved and p.evaluations <= 200
    assert np.array_equal(p.waypoints[0], w[0]) and np.array_equal(p.waypoints[-1], w[-1])
    assert p.length < np.linalg.norm(np.diff(w, axis=0), axis=1).sum() - 10
    assert dense_clearance(sc, p.waypoints) >= sc.safety_distance - 1e-6
    # the shortest path round a ball of radius 12 (10 + l_min) from 40 m either side:
    # two tangents and an arc, so no 2-waypoint polyline beats it
    R, a = 12.0, 40.0
    tangent = math.sqrt(a * a - R * R)
    arc = R * (math.pi - 2 * math.acos(R / a))
    assert p.length >= 2 * tangent + arc - 1e-6


@pytest.mark.parametrize('cap', [1, 7, 30])
def test_polish_respects_its_cap_and_the_box_and_never_lengthens(rich, cap):
    # a feasible input: the best point seen is at worst the input itself
    w = plan(rich, PlannerConfig(seeding=False, polish=False), 3).waypoints
    p = polish_path(w, rich.centers, rich.radii, rich.safety_distance, rich.lower,
                    rich.upper, max_evaluations=cap)
    assert p.improved and p.evaluations <= cap
    assert np.all(p.waypoints >= rich.lower) and np.all(p.waypoints <= rich.upper)
    assert dense_clearance(rich, p.waypoints) >= rich.safety_distance - 1e-6
    assert p.length <= np.linalg.norm(np.diff(w, axis=0), axis=1).sum()


@pytest.fixture(scope='module')
def long_path(rich):
    """30 interior waypoints round the spheres (a roadmap path, resampled)."""
    frame = perpendicular_frame(rich.start, rich.goal)
    rm = roadmap_path(rich, frame, 0.5 * np.linalg.norm(rich.goal - rich.start),
                      np.random.default_rng(1))
    return resample(rm.path, 30)


@pytest.mark.parametrize('near', [3.0, 60.0])
def test_polish_of_many_waypoints_finds_a_shorter_path_clear_of_every_sphere(rich, long_path,
                                                                            near):
    # only the pairs within `near` are constrained up front; any other the result comes too
    # close to is found by the exact re-check, constrained, and SLSQP runs again
    w = long_path
    p = polish_path(w, rich.centers, rich.radii, rich.safety_distance, rich.lower, rich.upper,
                    max_evaluations=400, near=near)
    assert p.improved and p.evaluations <= 400
    assert p.length < np.linalg.norm(np.diff(w, axis=0), axis=1).sum()
    assert np.all(p.waypoints >= rich.lower) and np.all(p.waypoints <= rich.upper)
    assert dense_clearance(rich, p.waypoints) >= rich.safety_distance - 1e-6


def test_polish_with_nothing_constrained_up_front_never_returns_an_infeasible_path(
        rich, long_path):
    # near = 0: every pair must be found by the re-check; within 400 evaluations it is not
    # done, and the input comes back unchanged rather than a path that cuts a sphere
    p = polish_path(long_path, rich.centers, rich.radii, rich.safety_distance, rich.lower,
                    rich.upper, max_evaluations=400, near=0.0)
    assert not p.improved and p.evaluations == 400
    assert np.array_equal(p.waypoints, long_path)


def test_roadmap_path_joins_start_and_goal_clear_of_every_sphere_and_is_seeded(rich):
    frame = perpendicular_frame(rich.start, rich.goal)
    half = 0.5 * np.linalg.norm(rich.goal - rich.start)
    a = roadmap_path(rich, frame, half, np.random.default_rng(4))
    b = roadmap_path(rich, frame, half, np.random.default_rng(4))
    assert a.path is not None and np.array_equal(a.path, b.path)
    assert np.array_equal(a.path[0], rich.start) and np.array_equal(a.path[-1], rich.goal)
    assert dense_clearance(rich, a.path) >= rich.safety_distance - 1e-6
    assert 0 < a.segment_checks <= 1200 + 1 + 128
    w = resample(a.path, 4)
    assert w.shape == (6, 3) and np.allclose(w[[0, -1]], a.path[[0, -1]])
    # equally spaced along the arc: its chords are no longer than the roadmap path
    seg = np.linalg.norm(np.diff(w, axis=0), axis=1)
    assert seg.sum() <= np.linalg.norm(np.diff(a.path, axis=0), axis=1).sum() + 1e-9


@pytest.mark.parametrize('options', [dict(), dict(seeding=False), dict(polish=False)])
def test_every_option_keeps_the_evaluation_budget(rich, options):
    cfg = PlannerConfig(population=40, iterations=30, **options)
    r = plan(rich, cfg, 1)
    assert r.evaluations <= cfg.budget
    assert r.iterations == optimiser_iterations(cfg, rich.n_obstacles) < cfg.iterations
    assert r.feasible and dense_clearance(rich, r.waypoints) >= rich.safety_distance - 1e-6


def test_the_bare_optimiser_spends_exactly_the_budget(rich):
    cfg = PlannerConfig(population=40, iterations=30, seeding=False, polish=False)
    r = plan(rich, cfg, 1)
    assert r.evaluations == cfg.budget and r.iterations == cfg.iterations
    assert r.feasible and dense_clearance(rich, r.waypoints) >= rich.safety_distance - 1e-6


def test_chunked_cost_equals_one_pass(rich, monkeypatch):
    rng = np.random.default_rng(2)
    w = rng.uniform(rich.lower, rich.upper, (37, 7, 3))
    whole = PathCost(rich).terms(w)
    monkeypatch.setattr(cost_module, 'CHUNK_ELEMENTS', 5)       # one path per chunk
    parts = PathCost(rich).terms(w)
    for name in ('cost', 'r_min', 'violation', 'length'):
        assert np.allclose(getattr(parts, name), getattr(whole, name), rtol=1e-12, atol=1e-9)
    # and the violation is what its definition says, from the public distances
    r = segment_sphere_distances(w, rich.centers, rich.radii)
    assert np.allclose(whole.violation, np.maximum(rich.safety_distance - r, 0).sum(axis=(1, 2)))
    assert np.allclose(whole.r_min, r.min(axis=(1, 2)))
