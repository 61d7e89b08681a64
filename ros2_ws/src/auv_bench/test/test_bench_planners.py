"""auv-bench planners on a tiny budget: the table, the JSON and the figures it promises."""

import json
import math

import pytest

from auv_planner.scenario import load_scenario

planners = pytest.importorskip('auv_bench.planners')


def test_bench_writes_table_json_and_figures(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(planners, 'REF_POLISHED', 0)   # SLSQP polishing takes seconds: skip
    out = tmp_path / 'bench'
    rc = planners.main(['--seeds', '2', '--reference-runs', '1', '--reference-iterations', '10',
                        '--no-paper-formulation', '--json', '--out', str(out)])
    assert rc == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)                 # --json: one object on stdout
    sc = load_scenario('paper-free')
    straight = math.dist(sc.start, sc.goal)           # the same endpoints in all three
    assert '[bench planners]' in captured.err         # progress goes to stderr
    for name in ('paper-free', 'paper-moderate', 'paper-rich'):
        env = report['environments'][name]
        for alg in ('gwo', 'ga'):
            assert env[alg]['runs'] == 2
            assert 4000 < env[alg]['evaluations'] <= 5000     # the budget is a cap, all in
            s = env[alg]['length']
            assert s['min'] <= s['q1'] <= s['median'] <= s['q3'] <= s['max']
            assert s['min'] >= straight - 1e-9
        ref = env['best_known']
        assert ref['length'] >= straight - 1e-9 and ref['method']
        assert ref['length'] <= ref['best_long_run_length'] + 1e-6   # polishing never hurts
    table = (out / 'table.md').read_text()
    assert table.count('| GWO |') == 3 and table.count('| GA |') == 3
    paper_length = planners.PAPER_TABLE1[('paper-moderate', 'gwo')][1]
    assert f'{paper_length:.1f}' in table              # the paper's numbers sit beside ours
    pngs = sorted(p.name for p in out.glob('*.png'))
    assert len(pngs) == 6 and all(p.startswith('fig') for p in pngs)
    assert all((out / p).read_bytes()[:4] == b'\x89PNG' for p in pngs)
