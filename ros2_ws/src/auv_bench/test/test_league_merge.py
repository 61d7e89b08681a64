"""``auv-bench league``: rows of separate runs make one report, tested over shared seeds."""

import json

import pytest

from auv_bench import league

SMALL = ['--budgets', '200', '--modes', 'alone', '--problems', 'paper-free']


def test_runs_split_by_seed_merge_into_one_report(tmp_path, capsys):
    rows_a = tmp_path / 'a.jsonl'
    assert league.main(['--optimizers', 'gwo,pso-gwo', *SMALL, '--seeds', '2',
                        '--rows', str(rows_a), '--json']) == 0
    a = json.loads(capsys.readouterr().out)
    assert [json.loads(line) for line in rows_a.read_text().splitlines()] == a['rows']
    assert league.main(['--optimizers', 'gwo,i-gwo', *SMALL, '--seeds', '2', '--first-seed',
                        '1', '--out', str(tmp_path / 'b'), '--json']) == 0
    b = json.loads(capsys.readouterr().out)
    assert {r['seed'] for r in b['rows']} == {1, 2}
    gwo_1 = [r['cost'] for r in a['rows'] + b['rows'] if r['algorithm'] == 'gwo'
             and r['seed'] == 1]
    assert gwo_1[0] == gwo_1[1]                 # seed i is the same plan in any run

    assert league.main(['--merge', str(rows_a), str(tmp_path / 'b' / 'league.json'),
                        '--json']) == 0
    m = json.loads(capsys.readouterr().out)
    assert m['optimizers'] == ['gwo', 'pso-gwo', 'i-gwo']          # the default order
    assert len(m['rows']) == 3 + 2 + 2          # gwo's seed 1 once, not twice
    s = m['summary']['200/alone']
    assert s['seeds'] == {'gwo': 3, 'pso-gwo': 2, 'i-gwo': 2}
    assert {t['optimizer']: t['n'] for t in s['wilcoxon']} == {'pso-gwo': 2, 'i-gwo': 2}
    assert s['blocks'] == 1                     # only seed 1 has all three
    assert sum(s['friedman']['mean_rank'].values()) == pytest.approx(6)

    assert league.main(['--merge', str(rows_a), str(tmp_path / 'b' / 'league.json'),
                        '--optimizers', 'gwo,i-gwo']) == 0
    text = capsys.readouterr().out
    assert 'Seeds per optimiser: gwo 3, i-gwo 2.' in text and 'pso-gwo' not in text


@pytest.mark.parametrize(('make', 'says'), [
    (lambda p: p / 'none.json', '--merge {}: no such file'),
    (lambda p: (p / 'x.json').write_text('[1, 2]') and p / 'x.json',
     '--merge {}: not a league report or rows file'),
])
def test_a_bad_merge_file_is_one_line_exit_2(tmp_path, capsys, make, says):
    f = make(tmp_path)
    assert league.main(['--merge', str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('auv-bench league: ' + says.format(f))


def test_a_negative_first_seed_is_one_line_exit_2(capsys):
    assert league.main(['--optimizers', 'gwo', '--first-seed', '-1']) == 2
    assert capsys.readouterr().err.strip() == ('auv-bench league: --first-seed must be in '
                                               '0-1000000 (got -1)')


def _row(o, budget, seed, cost):
    return {'algorithm': o, 'budget': budget, 'mode': 'alone', 'problem': 'paper-free',
            'seed': seed, 'cost': cost, 'feasible': True, 'length': cost, 'time_s': 1.0,
            'evals_per_s': float(budget), 'evaluations': budget, 'history': [cost]}


def test_an_optimiser_without_rows_at_a_budget_is_neither_ranked_nor_listed_there():
    rows = [_row(o, b, s, c + s) for s in range(3)
            for o, b, c in (('gwo', 500, 2.0), ('a', 500, 1.0), ('b', 500, 3.0),
                            ('gwo', 1000, 2.0), ('a', 1000, 1.0))]
    rows.append(_row('b', 1000, 0, 9.0))        # b: one seed only at 1000
    s = league.summarise(rows, ['gwo', 'a', 'b'], ['paper-free'], {})
    assert s['500/alone']['friedman']['mean_rank'] == {'gwo': 2.0, 'a': 1.0, 'b': 3.0}
    big = s['1000/alone']
    assert big['seeds'] == {'gwo': 3, 'a': 3, 'b': 1} and big['blocks'] == 1
    assert [(t['optimizer'], t['n']) for t in big['wilcoxon']] == [('a', 3)]   # b: 1 pair
    del rows[-1]
    s = league.summarise(rows, ['gwo', 'a', 'b'], ['paper-free'], {})
    assert s['1000/alone']['friedman']['mean_rank'] == {'gwo': 2.0, 'a': 1.0}
    assert s['1000/alone']['blocks'] == 3
    text = league.format_report(s, ['gwo', 'a', 'b'], ['paper-free'])
    assert '| b |' not in text.split('## 500')[0] and '| b |' in text.split('## 500')[1]


def test_a_report_with_a_non_finite_figure_is_strict_json_and_merges_back(tmp_path, capsys):
    import math

    def strict(text):
        return json.loads(text, parse_constant=lambda c: pytest.fail(f'{c} in the JSON'))

    assert league.main(['--optimizers', 'gwo', *SMALL, '--seeds', '2',
                        '--out', str(tmp_path / 'a'), '--json']) == 0
    capsys.readouterr()
    report = strict((tmp_path / 'a' / 'league.json').read_text())
    report['rows'][0]['cost'] = report['rows'][0]['history'][0] = None   # as NaN is written
    (tmp_path / 'a' / 'league.json').write_text(json.dumps(report))
    assert league.main(['--merge', str(tmp_path / 'a' / 'league.json'), '--json']) == 0
    m = strict(capsys.readouterr().out)                      # NaN figures go out as null
    assert m['rows'][0]['cost'] is None and m['rows'][1]['cost'] == report['rows'][1]['cost']
    rows = league.read_rows([tmp_path / 'a' / 'league.json'])
    assert math.isnan(rows[0]['cost']) and math.isnan(rows[0]['history'][0])
