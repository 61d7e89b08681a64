"""``auv-bench league``: its statistics, its random problems and one small league end to end."""

import json

import numpy as np
import pytest

from auv_bench import league


def test_holm_adjusts_step_down_and_keeps_the_order():
    p = [0.01, 0.04, 0.03, 0.005]
    # sorted 0.005, 0.01, 0.03, 0.04 -> x4, x3, x2, x1, each at least the one before
    assert league.holm(p) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert league.holm([0.9, 0.8]) == [1.0, 1.0]


def test_wilcoxon_is_one_when_every_pair_ties_and_small_when_one_side_always_wins():
    a = np.arange(10.0)
    assert league.wilcoxon_p(a, a) == 1.0
    assert league.wilcoxon_p(a, a + np.linspace(1, 2, 10)) < 0.01


def test_friedman_ranks_the_lowest_cost_first_and_ties_share():
    costs = np.array([[1.0, 2.0, 3.0], [1.0, 3.0, 2.0], [2.0, 2.0, 5.0]])
    ranks, p = league.friedman(costs)
    assert ranks == pytest.approx([(1 + 1 + 1.5) / 3, (2 + 3 + 1.5) / 3, (3 + 2 + 3) / 3])
    assert 0 < p < 1


def test_random_scenario_i_is_the_same_for_seed_i_and_keeps_start_and_goal_clear():
    a, b = league.random_scenario(30, 4), league.random_scenario(30, 4)
    assert np.array_equal(a.centers, b.centers) and a.n_obstacles == 30
    assert not np.array_equal(a.centers, league.random_scenario(30, 5).centers)
    for p in (a.start, a.goal):
        assert np.all(np.linalg.norm(a.centers - p, axis=1) > a.radii + 15)


def test_a_small_league_rows_statistics_and_curves(tmp_path, capsys):
    rc = league.main(['--optimizers', 'gwo,pso-gwo,i-gwo', '--budgets', '200', '--modes',
                      'alone', '--problems', 'paper-moderate', '--seeds', '3', '--json',
                      '--out', str(tmp_path)])
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    rows = report['rows']
    assert len(rows) == 3 * 3                  # one per (optimiser, budget, mode, problem, seed)
    assert {(r['algorithm'], r['seed']) for r in rows} == {
        (o, s) for o in ('gwo', 'pso-gwo', 'i-gwo') for s in range(3)}
    assert all(r['evaluations'] <= 200 and r['optimizer'].endswith('(auv_planner 0.1.0)')
               for r in rows)
    s = report['summary']['200/alone']
    cell = s['cells']['gwo|paper-moderate']
    gwo_costs = sorted(r['cost'] for r in rows if r['algorithm'] == 'gwo')
    assert cell['cost']['median'] == pytest.approx(gwo_costs[1])
    assert cell['length_over_ompl'] == pytest.approx(cell['length'] / 367.22)
    assert s['blocks'] == 3 and sum(s['friedman']['mean_rank'].values()) == pytest.approx(6)
    assert {(t['optimizer'], t['problem']) for t in s['wilcoxon']} == {
        ('pso-gwo', 'paper-moderate'), ('i-gwo', 'paper-moderate')}
    assert all(t['p'] <= t['p_holm'] <= 1 for t in s['wilcoxon'])
    png = tmp_path / 'league-paper-moderate-200.png'
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert (tmp_path / 'league.md').read_text().startswith('## 200 evaluations, alone')


@pytest.mark.parametrize(('args', 'says'), [
    (['--optimizers', 'gwo,nope'], "--optimizers 'nope' is not a registered optimizer"),
    # the built-in optimisers only: Nevergrad's come with the optimizers extra (make bench)
    (['--optimizers', 'gwo', '--budgets', '230'],
     "--budgets '230': each must be a multiple of 50"),
    (['--optimizers', 'gwo', '--modes', 'solo'], "--modes 'solo': choose from alone, full"),
    (['--optimizers', 'gwo', '--problems', 'paper-x'], "--problems 'paper-x': choose from"),
    (['--optimizers', 'gwo', '--seeds', '1'], '--seeds must be in 2-10000 (got 1)'),
])
def test_bad_options_are_one_line_exit_2(capsys, args, says):
    assert league.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('auv-bench league: ' + says)
