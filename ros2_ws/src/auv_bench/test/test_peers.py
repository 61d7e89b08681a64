"""The harness of ``auv-bench peers``, without MEALPY, PyGAD or OMPL installed.

The peers themselves are replaced by stand-ins where the orchestration is tested, so these
checks run in the project venv; peers_libs_check.py (make test-peers) runs the real libraries.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from auv_bench import peers, peers_libs
from auv_bench.peers_harness import (
    PAPER_GOAL,
    PAPER_SAFETY,
    PAPER_START,
    AgentCost,
    BatchFitness,
    compare,
    geomean,
    length_gap,
    loglog_slope,
    random_scenario,
)
from auv_planner.cost import clearance, path_length
from auv_planner.planner import PlannerConfig, make_objective
from auv_planner.scenario import load_scenario

SMALL = PlannerConfig(population=8, iterations=6, n_waypoints=3)


@pytest.fixture(scope='module')
def paper():
    return {n: load_scenario(n) for n in peers.PAPER_SCENARIOS}


# --------------------------------------------------------------------------- adapters


@pytest.mark.parametrize('name', peers.PAPER_SCENARIOS)
def test_agent_cost_equals_vectorised_cost(paper, name):
    obj = make_objective(paper[name], SMALL)
    rng = np.random.default_rng(3)
    X = obj.lower + rng.random((25, len(obj.lower))) * (obj.upper - obj.lower)
    cost = AgentCost(obj.fun)
    one_by_one = np.array([cost(x) for x in X])
    assert cost.nfev == 25
    np.testing.assert_allclose(one_by_one, obj.fun(X), rtol=0, atol=1e-9)
    assert all(isinstance(v, float) for v in map(cost, X[:2]))   # MEALPY wants plain floats


def test_batch_fitness_is_negated_cost_single_and_batch(paper):
    obj = make_objective(paper['paper-rich'], SMALL)
    rng = np.random.default_rng(4)
    X = obj.lower + rng.random((10, len(obj.lower))) * (obj.upper - obj.lower)
    fit = BatchFitness(obj.fun)
    batch = fit(None, X, None)
    single = [fit(None, x, i) for i, x in enumerate(X)]
    assert fit.nfev == 20
    np.testing.assert_allclose(batch, -obj.fun(X), atol=1e-9)
    np.testing.assert_allclose(single, -obj.fun(X), atol=1e-9)
    assert isinstance(single[0], float) and batch.shape == (10,)


# --------------------------------------------------------------------------- arithmetic


def test_compare_takes_medians_then_ratios():
    c = compare([1.0, 3.0, 2.0], [10.0, 12.0, 11.0], [20.0, 40.0, 30.0], [11.0, 13.0, 12.0])
    assert (c.our_time, c.peer_time, c.our_cost, c.peer_cost) == (2.0, 30.0, 11.0, 12.0)
    assert c.speedup == pytest.approx(15.0)
    assert c.cost_ratio == pytest.approx(11.0 / 12.0)
    assert c.runs == 3
    assert json.loads(json.dumps(c.to_json()))['speedup'] == pytest.approx(15.0)
    with pytest.raises(ValueError, match='same number'):
        compare([1.0], [1.0, 2.0], [1.0], [1.0])
    with pytest.raises(ValueError):
        compare([], [], [], [])


def test_geomean():
    assert geomean([2.0, 8.0]) == pytest.approx(4.0)
    assert geomean([5.0]) == pytest.approx(5.0)
    assert math.isnan(geomean([]))
    assert math.isnan(geomean([1.0, 0.0]))
    assert math.isnan(geomean([1.0, math.inf]))


def test_length_gap_uses_feasible_paths_and_the_best_reference():
    g = length_gap([400.0, 360.0, 380.0, 300.0], [True, True, True, False],
                   [370.0, math.nan, 365.0])
    assert g['our_median'] == 380.0                  # the infeasible 300 m path is left out
    assert g['reference_best'] == 365.0              # the unsolved run (NaN) is left out
    assert g['gap'] == pytest.approx(380.0 / 365.0)
    assert g['feasible_fraction'] == 0.75
    none = length_gap([300.0], [False], [365.0])
    assert none['gap'] is None and none['our_median'] is None
    assert length_gap([380.0], [True], [math.nan])['gap'] is None
    with pytest.raises(ValueError):
        length_gap([1.0, 2.0], [True], [1.0])


@pytest.mark.parametrize('p', [0.5, 1.0, 2.0])
def test_loglog_slope_recovers_a_known_exponent(p):
    rng = np.random.default_rng(5)
    x = np.array([0.0, 3, 5, 10, 20, 50, 100, 200])      # x = 0 has no logarithm: left out
    y = 0.7 * np.where(x > 0, x, 1.0) ** p * np.exp(rng.normal(0, 0.01, x.size))
    assert loglog_slope(x, y) == pytest.approx(p, abs=0.02)
    assert math.isnan(loglog_slope([0.0, 5.0], [1.0, 2.0]))


# --------------------------------------------------------------------------- random scenarios


@pytest.mark.parametrize('k', [0, 5, 15, 40, 200])
def test_random_scenario_is_seeded_valid_and_keeps_endpoints_clear(k):
    a, b = random_scenario(k, 7), random_scenario(k, np.random.default_rng(7))
    assert a.n_obstacles == k
    np.testing.assert_array_equal(a.centers, b.centers)
    np.testing.assert_array_equal(a.radii, b.radii)
    np.testing.assert_array_equal(a.start, PAPER_START)
    np.testing.assert_array_equal(a.goal, PAPER_GOAL)
    assert a.safety_distance == PAPER_SAFETY
    if k == 0:
        return
    assert not np.array_equal(a.centers, random_scenario(k, 8).centers)
    assert np.all(a.centers - a.radii[:, None] >= a.lower)
    assert np.all(a.centers + a.radii[:, None] <= a.upper)
    assert np.all((a.radii >= 15) & (a.radii <= 35))
    assert a.clearance(a.start) >= PAPER_SAFETY + 10 - 1e-9
    assert a.clearance(a.goal) >= PAPER_SAFETY + 10 - 1e-9
    straight = np.stack([a.start, a.goal])[None]
    assert clearance(straight, a.centers, a.radii)[0] < 0      # the line goes through a sphere


def test_random_scenario_refuses_bad_arguments():
    with pytest.raises(ValueError, match='n_obstacles'):
        random_scenario(-1, 0)
    with pytest.raises(ValueError, match='radius'):
        random_scenario(3, 0, radius=(10.0, 5.0))


# --------------------------------------------------------------------------- orchestration


def _fake_peer_run(time_s, cost_offset):
    def run(objective, population, iterations, seed, **_):
        counted = AgentCost(objective.fun)
        x = np.zeros(len(objective.lower))                      # the straight line
        cost = counted(x) + cost_offset
        return peers_libs.PeerRun(time_s, cost, counted.nfev, x)
    return run


def test_bench_optimiser_wires_times_and_costs(paper, monkeypatch):
    monkeypatch.setattr(peers_libs, 'run_mealpy_gwo', _fake_peer_run(5.0, 1000.0))
    scen = {'paper-free': paper['paper-free']}
    r = peers.bench_optimiser(peers.Peer.MEALPY, scen, SMALL, [0, 1, 2])
    e = r['by_scenario']['paper-free']
    ours = r['runs']['paper-free']
    assert e['peer_time'] == 5.0
    assert e['our_time'] == pytest.approx(np.median(ours['our_time']))
    assert e['speedup'] == pytest.approx(5.0 / e['our_time'])
    line_cost = float(make_objective(scen['paper-free'], SMALL).fun(np.zeros(9))[0])
    assert e['peer_cost'] == pytest.approx(line_cost + 1000.0)
    assert e['cost_ratio'] == pytest.approx(np.median(ours['our_cost']) / e['peer_cost'])
    assert r['speedup'] == pytest.approx(e['speedup'])         # geomean of one scenario
    assert e['our_nfev'] == SMALL.budget and r['algorithm'] == 'gwo'


def test_bench_ompl_gap_against_a_stand_in_reference(paper, monkeypatch):
    def fake(scenario, **_):
        w = np.stack([scenario.start, scenario.goal])
        return peers_libs.OmplRun(True, float(path_length(w[None])[0]), 400.0, w, 0.01)

    monkeypatch.setattr(peers_libs, 'ompl_reference', fake)
    r = peers.bench_ompl({'paper-free': paper['paper-free']}, SMALL, [0, 1], ompl_seeds=2,
                         seconds=0.1, planner='bitstar', resolution_m=0.5)
    e = r['paper-free']
    straight = math.dist(paper['paper-free'].start, paper['paper-free'].goal)
    assert e['reference_best'] == pytest.approx(straight)
    assert e['gap'] == pytest.approx(e['our_median'] / e['reference_best'])
    assert e['gap'] >= 1.0 - 1e-12            # nothing beats the straight line
    assert e['ompl_lengths'] == [pytest.approx(straight)] * 2


def test_targets_flags():
    t = peers.targets({'mealpy_speedup': 12.0, 'mealpy_cost_ratio': 1.01,
                       'ompl_gap': {'a': 1.0, 'b': None}, 'obstacle_growth': math.nan})
    assert t['mealpy_speedup']['met'] is True
    assert t['mealpy_cost_ratio']['met'] is False
    assert t['ompl_gap']['met'] is False               # a scenario without a gap fails
    assert t['obstacle_growth']['met'] is None
    assert 'pygad_speedup' not in t


def test_main_scaling_only_json_and_plot(tmp_path, capsys):
    rc = peers.main(['--quick', '--only', 'scaling', '--json', '--seeds', '1', '--out',
                     str(tmp_path), '--population', '8', '--iterations', '4'])
    assert rc == 0
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert report['scaling']['obstacles']['n'] == list(peers.QUICK_OBSTACLES)
    assert report['scaling']['waypoints']['n'] == list(peers.QUICK_WAYPOINTS)
    assert all(t > 0 for t in report['scaling']['obstacles']['time_s'])
    assert isinstance(report['obstacle_growth'], float)
    assert report['config']['budget'] == 32
    assert set(report['targets']) == {'obstacle_growth', 'waypoint_growth'}
    png = tmp_path / 'scaling.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert '[peers] scaling' in out.err


def test_main_markdown_table(tmp_path, capsys):
    assert peers.main(['--quick', '--only', 'scaling', '--seeds', '1', '--out', str(tmp_path),
                       '--population', '8', '--iterations', '3']) == 0
    text = capsys.readouterr().out
    assert '| obstacles | 0 | 10 | 50 | 200 |' in text
    assert '| target | value | wanted | met |' in text


def test_main_refuses_a_missing_peer_in_one_line(monkeypatch, capsys):
    monkeypatch.setattr(peers_libs, 'available',
                        lambda: {'mealpy': None, 'pygad': '3.9.2', 'ompl': None})
    assert peers.main(['--only', 'mealpy,pygad']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'mealpy not installed' in err[0] and 'bench' in err[0]


def test_main_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        peers.main(['--only', 'nothing'])
    assert exc.value.code == 2
    assert 'choose from' in capsys.readouterr().err


def test_odd_population_for_the_ga_is_a_clean_error(monkeypatch, capsys):
    monkeypatch.setattr(peers_libs, 'available',
                        lambda: {'mealpy': '3.0.3', 'pygad': '3.9.2', 'ompl': '2.0.1'})
    assert peers.main(['--only', 'pygad', '--population', '7', '--seeds', '1']) == 2
    assert 'population' in capsys.readouterr().err


def test_importing_the_suite_loads_no_ros_and_no_peer():
    code = ('import sys, auv_bench.peers; '
            'print(sorted(m for m in ("rclpy", "mealpy", "pygad", "ompl") if m in sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, timeout=60)
    assert out.stdout.strip() == '[]'


def test_main_with_every_suite_on_stand_in_peers(tmp_path, monkeypatch, capsys):
    """The whole report, end to end, with the three libraries replaced by stand-ins."""
    def fake_ompl(scenario, **_):
        w = np.stack([scenario.start, scenario.goal])
        return peers_libs.OmplRun(True, float(path_length(w[None])[0]), 400.0, w, 0.01)

    monkeypatch.setattr(peers_libs, 'available',
                        lambda: {'mealpy': 'fake', 'pygad': 'fake', 'ompl': 'fake'})
    monkeypatch.setattr(peers_libs, 'run_mealpy_gwo', _fake_peer_run(2.0, 0.0))
    monkeypatch.setattr(peers_libs, 'run_pygad', _fake_peer_run(3.0, 1.0))
    monkeypatch.setattr(peers_libs, 'ompl_reference', fake_ompl)
    argv = ['--quick', '--seeds', '2', '--out', str(tmp_path), '--population', '8',
            '--iterations', '4']
    reports = []
    real_run = peers.run
    monkeypatch.setattr(peers, 'run', lambda args: reports.append(real_run(args)) or reports[-1])
    assert peers.main(argv + ['--json']) == 0
    report = json.loads(capsys.readouterr().out)
    for key in ('mealpy_speedup', 'mealpy_cost_ratio', 'pygad_speedup', 'pygad_cost_ratio',
                'mealpy_speedup_greedy', 'mealpy_cost_ratio_greedy', 'obstacle_growth',
                'waypoint_growth'):
        assert isinstance(report[key], float), key
    assert set(report['ompl_gap']) == {*peers.PAPER_SCENARIOS, 'random-5', 'random-15',
                                       'random-40'}
    # the stand-in OMPL returns the straight line, which no path can beat (None: our tiny
    # budget found no feasible path there)
    assert all(g is None or g >= 1.0 - 1e-12 for g in report['ompl_gap'].values())
    assert report['ompl_gap']['paper-free'] is not None
    e = report['mealpy']['paper-rich']
    assert e['speedup'] == pytest.approx(2.0 / e['our_time'])
    assert e['greedy_speedup'] == pytest.approx(2.0 / e['greedy_time'])
    assert report['pygad']['paper-free']['peer_time_one_per_call'] == 3.0
    assert set(report['targets']) == set(peers.TARGETS)
    # the table of that same report through main's text path (the suites are not run again)
    monkeypatch.setattr(peers, 'run', lambda args: reports[0])
    assert peers.main(argv) == 0
    text = capsys.readouterr().out
    assert 'Like for like' in text and '| random-40 | 40 |' in text
