"""Encoding, GWO, GA and plan(): properties of the paths and of the optimisers."""

import math

import numpy as np
import pytest

from auv_planner.cost import CostMode, PathCost
from auv_planner.encoding import Encoding, make_encoder
from auv_planner.ga import GAConfig, ga
from auv_planner.gwo import GWOConfig, gwo
from auv_planner.igwo import igwo_iterations
from auv_planner.planner import (
    Algorithm,
    PlannerConfig,
    PlannerConfigError,
    make_objective,
    optimiser_iterations,
    plan,
)
from auv_planner.scenario import load_scenario

STRAIGHT = math.dist([50, 100, 150], [300, 250, 350])      # 353.553 m


@pytest.fixture(scope='module')
def scenarios():
    return {n: load_scenario(n) for n in ('paper-free', 'paper-moderate', 'paper-rich')}


def dense_clearance(sc, w, n=2001):
    """Independent check: sample every segment densely, distance to every sphere surface."""
    t = np.linspace(0, 1, n)[:, None, None]
    pts = w[:-1] + t * np.diff(w, axis=0)                      # (n, M-1, 3)
    return (np.linalg.norm(pts[..., None, :] - sc.centers, axis=-1) - sc.radii).min()


# --------------------------------------------------------------------------- encoding


@pytest.mark.parametrize('kind', list(Encoding))
def test_decode_keeps_endpoints_and_the_box(scenarios, kind):
    sc = scenarios['paper-rich']
    enc = make_encoder(sc, 5, kind)
    rng = np.random.default_rng(0)
    # far outside the bounds too: decoded points must still be clipped into the box
    x = enc.lower + rng.uniform(-1, 2, (100, enc.dim)) * (enc.upper - enc.lower)
    w = enc.decode(x)
    assert w.shape == (100, 7, 3)
    assert np.all(w[:, 0] == sc.start) and np.all(w[:, -1] == sc.goal)
    assert np.all(w >= sc.lower) and np.all(w <= sc.upper)


def test_line_encoding_zero_is_the_straight_line_and_roundtrips(scenarios):
    sc = scenarios['paper-free']
    enc = make_encoder(sc, 4, Encoding.LINE)
    w0 = enc.decode(np.zeros(enc.dim))
    assert PathCost(sc).terms(w0[None]).length[0] == pytest.approx(STRAIGHT)
    assert np.allclose(np.diff(w0, axis=0), (sc.goal - sc.start) / 5)
    x = np.random.default_rng(1).uniform(enc.lower, enc.upper, (10, enc.dim)) * 0.3
    assert np.allclose(enc.encode(enc.decode(x)), x)
    free = make_encoder(sc, 4, Encoding.FREE)
    assert np.allclose(free.decode(free.encode(w0)), w0)


# --------------------------------------------------------------------------- optimisers


def sphere_problem(x):
    return ((x + 3.0) ** 2).sum(axis=1)                     # optimum at -3, below zero


@pytest.mark.parametrize('opt', ['gwo', 'ga'])
def test_optimisers_beat_random_search_and_keep_the_contract(opt):
    lower, upper = np.full(10, -5.0), np.full(10, 5.0)
    S, T = 20, 60
    if opt == 'gwo':
        res = gwo(sphere_problem, lower, upper, GWOConfig(S, T), rng=np.random.default_rng(0))
    else:
        res = ga(sphere_problem, lower, upper, GAConfig(S, T), rng=np.random.default_rng(0))
    rand = sphere_problem(np.random.default_rng(0).uniform(lower, upper, (S * T, 10))).min()
    assert res.fun < 0.1 * rand
    assert res.nfev == S * T and res.nit == T and res.history.shape == (T,)
    assert np.all(np.diff(res.history) <= 0)                 # best-so-far never worsens
    assert res.history[-1] == res.fun == pytest.approx(sphere_problem(res.x[None])[0])
    assert np.all(res.x >= lower) and np.all(res.x <= upper)


def test_gwo_has_no_absolute_value_it_reaches_negative_coordinates():
    # with eqs. 46-48's |.| every update would be >= 0 and the optimum at -3 unreachable
    res = gwo(sphere_problem, np.full(4, -5.0), np.full(4, 5.0), GWOConfig(20, 80),
              rng=np.random.default_rng(3))
    assert np.allclose(res.x, -3.0, atol=0.05)


def test_optimisers_count_every_evaluation():
    calls = []

    def fun(x):
        calls.append(len(x))
        return sphere_problem(x)
    gwo(fun, np.full(3, -5.0), np.full(3, 5.0), GWOConfig(8, 5, greedy=True),
        rng=np.random.default_rng(0))
    ga(fun, np.full(3, -5.0), np.full(3, 5.0), GAConfig(8, 5), rng=np.random.default_rng(0))
    assert calls == [8] * 10                                 # one call per iteration, S rows


# --------------------------------------------------------------------------- plan()


@pytest.mark.parametrize('name', ['paper-moderate', 'paper-rich'])
@pytest.mark.parametrize('alg', ['gwo', 'ga', 'pso-gwo', 'i-gwo'])
def test_plans_start_end_stay_in_bounds_and_clear(scenarios, name, alg):
    sc = scenarios[name]
    cfg = PlannerConfig(algorithm=alg, population=30, iterations=60)
    for seed in range(2):
        r = plan(sc, cfg, seed)
        w = r.waypoints
        assert w.shape == (cfg.n_waypoints + 2, 3)
        assert np.array_equal(w[0], sc.start) and np.array_equal(w[-1], sc.goal)
        assert np.all(w >= sc.lower) and np.all(w <= sc.upper)
        assert r.feasible
        assert r.clearance >= sc.safety_distance
        assert dense_clearance(sc, w) >= sc.safety_distance - 1e-6
        assert r.length == pytest.approx(np.linalg.norm(np.diff(w, axis=0), axis=1).sum())
        assert r.length >= STRAIGHT
        # seeding and polishing are paid out of the budget: the optimiser runs fewer iterations
        its = optimiser_iterations(cfg, sc.n_obstacles)
        if alg == 'i-gwo':      # two evaluations per wolf and iteration (auv_planner.igwo)
            its = igwo_iterations(its * cfg.population, cfg.population)
            assert r.evaluations <= cfg.budget
        else:
            assert its * cfg.population <= r.evaluations <= cfg.budget
        assert r.iterations == its and r.history.shape == (its,)
        assert r.cost <= r.history[-1] + 1e-9            # the polish never makes it worse
        assert r.algorithm == alg and r.seed == seed


def test_obstacle_free_default_plan_is_the_straight_line(scenarios):
    for seed in range(3):
        r = plan(scenarios['paper-free'], PlannerConfig(), seed)
        assert r.length == pytest.approx(STRAIGHT, rel=2e-4)
        assert math.isinf(r.clearance) and r.to_json()['clearance'] is None


@pytest.mark.parametrize('alg', ['gwo', 'ga', 'pso-gwo', 'i-gwo'])
def test_a_seed_reproduces_the_path(scenarios, alg):
    cfg = PlannerConfig(algorithm=alg, population=20, iterations=30)
    sc = scenarios['paper-rich']
    a, b = plan(sc, cfg, 11), plan(sc, cfg, np.random.default_rng(11), seed=11)
    c = plan(sc, cfg, 12)
    assert np.array_equal(a.waypoints, b.waypoints) and a.cost == b.cost
    assert np.array_equal(a.history, b.history)
    assert not np.array_equal(a.waypoints, c.waypoints)


def test_make_objective_is_the_cost_plan_optimises(scenarios):
    sc = scenarios['paper-moderate']
    # without seeding and polish the plan is the optimiser's own decision vector
    cfg = PlannerConfig(population=20, iterations=20, seeding=False, polish=False)
    fun, lower, upper, decode = make_objective(sc, cfg)
    r = plan(sc, cfg, 5)
    enc = make_encoder(sc, cfg.n_waypoints, cfg.encoding, spread=cfg.spread)
    x = enc.encode(r.waypoints)
    assert np.allclose(decode(x), r.waypoints)
    assert fun(x[None])[0] == pytest.approx(r.cost)
    X = np.random.default_rng(0).uniform(lower, upper, (9, len(lower)))
    assert fun(X).shape == (9,)


def test_paper_mode_prefers_grazing_paths(scenarios):
    # the README's point, measured: eq. 38 as printed rewards a path that touches an obstacle
    sc = scenarios['paper-moderate']
    r = plan(sc, PlannerConfig(cost_mode=CostMode.PAPER, population=20, iterations=40), 0)
    assert not r.feasible
    assert r.cost < STRAIGHT                                 # below any feasible L + G


@pytest.mark.parametrize(('key', 'value'), [
    ('population', 2), ('iterations', 1), ('n_waypoints', 0), ('algorithm', 'pso'),
    ('cost_mode', 'fancy'), ('encoding', 'polar'), ('spread', 0.0), ('rho', -1.0),
    ('dive_weight', float('inf')), ('population', 2.5), ('gwo_greedy', 'yes'),
    ('seeding', 1), ('polish', 'no'), ('polish_evaluations', 0), ('seed_polish_evaluations', -5)])
def test_config_refuses_bad_values_naming_them(key, value):
    with pytest.raises(PlannerConfigError, match=key) as info:
        PlannerConfig(**{key: value})
    assert info.value.key == key


def test_config_coerces_names_and_rejects_unknown_keys():
    cfg = PlannerConfig.from_mapping({'algorithm': 'ga', 'encoding': 'free', 'population': 10})
    assert cfg.algorithm == Algorithm.GA and cfg.encoding is Encoding.FREE
    assert cfg.budget == 10 * cfg.iterations
    with pytest.raises(PlannerConfigError, match='popsize'):
        PlannerConfig.from_mapping({'popsize': 3})
    with pytest.raises(PlannerConfigError, match='even'):
        PlannerConfig(algorithm=Algorithm.GA, population=31)
