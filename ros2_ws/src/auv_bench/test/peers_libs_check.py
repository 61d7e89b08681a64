"""The peer adapters against the real libraries, where they are installed (.venv-peers).

The project venv has none of them, so there each test here is skipped; the harness checks in
test_peers.py run everywhere. Run these with ``.venv-peers/bin/python -m pytest`` on this file.
"""

from __future__ import annotations

import numpy as np
import pytest

from auv_bench import peers_libs
from auv_planner.cost import clearance
from auv_planner.planner import PlannerConfig, make_objective
from auv_planner.scenario import load_scenario

CFG = PlannerConfig(population=10, iterations=8, n_waypoints=3)


@pytest.fixture(scope='module')
def moderate():
    return load_scenario('paper-moderate')


def test_mealpy_spends_our_budget_and_reports_our_cost(moderate):
    pytest.importorskip('mealpy')
    obj = make_objective(moderate, CFG)
    run = peers_libs.run_mealpy_gwo(obj, CFG.population, CFG.iterations, seed=1)
    assert CFG.budget <= run.nfev <= CFG.budget + 1          # MEALPY may probe once
    assert run.cost == pytest.approx(float(obj.fun(run.x)[0]))
    assert np.all(run.x >= obj.lower) and np.all(run.x <= obj.upper)
    again = peers_libs.run_mealpy_gwo(obj, CFG.population, CFG.iterations, seed=1)
    assert again.cost == run.cost                             # seeded


@pytest.mark.parametrize('batch', [True, False])
def test_pygad_stays_in_budget_and_reports_our_cost(moderate, batch):
    pytest.importorskip('pygad')
    obj = make_objective(moderate, CFG)
    run = peers_libs.run_pygad(obj, CFG.population, CFG.iterations, seed=2, batch=batch)
    assert 0 < run.nfev <= CFG.budget                         # elites are not re-evaluated
    assert run.cost == pytest.approx(float(obj.fun(run.x)[0]))
    assert np.all(run.x >= obj.lower - 1e-9) and np.all(run.x <= obj.upper + 1e-9)


def test_ompl_path_keeps_the_safety_distance(moderate):
    pytest.importorskip('ompl')
    run = peers_libs.ompl_reference(moderate, seconds=0.3, seed=0, resolution_m=0.5)
    assert run.solved
    np.testing.assert_allclose(run.waypoints[0], moderate.start)
    np.testing.assert_allclose(run.waypoints[-1], moderate.goal)
    straight = float(np.linalg.norm(moderate.goal - moderate.start))
    assert straight < run.length <= run.raw_length + 1e-9
    # checked every 0.5 m: the segments may dip below l_min by a hair between checks, no more
    r = float(clearance(run.waypoints[None], moderate.centers, moderate.radii)[0])
    assert r >= moderate.safety_distance - 0.01
