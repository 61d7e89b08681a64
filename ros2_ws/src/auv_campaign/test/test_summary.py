"""The journal, the statistics, the cells and the reports, on rows made up here (no mission
flies)."""

from __future__ import annotations

import io
import json
import os
import subprocess

import numpy as np
import pytest
from matplotlib.image import imread

from auv_campaign import figure, summarise
from auv_campaign.journal import Journal, final_rows, next_attempt
from auv_campaign.progress import Progress
from auv_campaign.runner import SCRATCH_PREFIX, RunResult, parse_summary, sweep_scratch
from auv_campaign.stats import spread
from auv_campaign.summary import markdown
from auv_common.stats import bootstrap_median_ci


def row(mission='m', model='bernoulli', dropout=0.0, faults='none', seed=1, attempt=1, ok=True,
        err=0.5, spread_s=1.0, outcome='completed', reason='every vehicle reached its goal slot'):
    summary = {'outcome': outcome, 'formation_error_rms_m': err, 'arrival_spread_s': spread_s,
               'min_separation_m': 10.0 + seed, 'min_clearance_m': 5.0 + seed} if ok else None
    rid = f'{mission}_{model}_p{dropout:g}_{faults}_s{seed}'
    return {'id': rid, 'attempt': attempt, 'ok': ok, 'reason': reason, 'mission': mission,
            'model': model, 'dropout': dropout, 'faults': faults, 'seed': seed,
            'summary': summary}


def test_journal_rows_read_back_and_a_cut_last_line_is_dropped_and_repaired(tmp_path):
    j = Journal(tmp_path / 'runs.jsonl')
    rows = [row(seed=s) for s in (1, 2)]
    for r in rows:
        j.append(r)
    assert j.read() == rows
    with open(j.path, 'a') as f:
        f.write('{"id": "half')           # a kill in the middle of a write
    assert j.read() == rows
    j.read(repair=True)
    j.append(row(seed=3))
    assert [r['seed'] for r in j.read()] == [1, 2, 3]
    assert j.path.read_text().count('\n') == 3


def test_a_failed_run_is_retried_once_and_never_again():
    failed, ok = row(ok=False, reason='exit 1: timeout'), row()
    assert next_attempt([]) == 1
    assert next_attempt([failed]) == 2
    assert next_attempt([failed, {**failed, 'attempt': 2}]) is None
    assert next_attempt([ok]) is None
    assert next_attempt([failed, {**ok, 'attempt': 2}]) is None


def test_spread_matches_numpys_order_statistics_and_the_interval_holds_the_median():
    x = np.array([0.3, 1.2, 0.7, 2.5, 0.9, 1.1, 0.4])
    s = spread([*x, None, float('nan')], np.random.default_rng(1))
    assert s.n == len(x)
    assert (s.q25, s.median, s.q75) == pytest.approx(np.quantile(x, [0.25, 0.5, 0.75]))
    assert x.min() <= s.ci_low <= s.median <= s.ci_high <= x.max()
    assert spread(list(x), np.random.default_rng(1)) == s          # seeded: reproducible
    assert spread([None], np.random.default_rng(1)).median is None


def test_the_bootstrap_interval_narrows_as_the_sample_grows():
    rng = np.random.default_rng(5)
    widths = []
    for n in (8, 128):
        x = rng.normal(1.0, 0.2, n)
        lo, hi = bootstrap_median_ci(x, np.random.default_rng(0))
        widths.append(hi - lo)
    assert widths[1] < widths[0] / 2  # ~ 1/sqrt(n): 16x the values, a quarter the width


def test_cells_take_each_runs_last_row_and_count_completion():
    rows = [row(dropout=0.0, seed=1, err=0.1), row(dropout=0.0, seed=2, err=0.3),
            row(dropout=0.4, seed=1, ok=False, reason='exit 1: clock died'),
            row(dropout=0.4, seed=1, attempt=2, err=0.9),                 # the retry held
            row(dropout=0.4, seed=2, ok=False, reason='exit 1: timeout'),
            row(dropout=0.4, seed=2, ok=False, attempt=2, reason='exit 1: timeout'),
            row(dropout=0.4, seed=3, outcome='partial', err=0.5)]
    s = summarise(rows, seed=3)
    c0, c4 = s.cells
    assert (c0.dropout, c0.runs, c0.ok, c0.completed) == (0.0, 2, 2, 2)
    assert c0.metrics['formation_error_rms_m'].median == pytest.approx(0.2)
    assert (c4.dropout, c4.runs, c4.ok, c4.completed) == (0.4, 3, 2, 1)
    assert c4.completion_rate == pytest.approx(1 / 3)
    assert c4.metrics['formation_error_rms_m'].n == 2   # the failed run has no value
    assert c4.seeds == (1, 2, 3)
    assert c4.min_separation_m == 11.0
    assert (s.planned, s.settled, s.ok, s.retried) == (5, 5, 4, 2)
    assert [f['id'] for f in s.failed] == ['m_bernoulli_p0.4_none_s2']
    assert s.failed[0]['attempts'] == 2 and 'timeout' in s.failed[0]['reason']
    assert summarise(rows, seed=3) == s                # seeded bootstrap
    assert json.loads(json.dumps(s.as_dict(), allow_nan=False))['cells'][1]['runs'] == 3


def test_final_rows_follow_the_given_ids_and_skip_runs_without_a_row():
    rows = [row(seed=2), row(seed=1, ok=False), row(seed=1, attempt=2)]
    ids = [row(seed=s)['id'] for s in (1, 2, 3)]
    assert [(r['seed'], r['attempt']) for r in final_rows(rows, ids)] == [(1, 2), (2, 1)]


def test_markdown_has_a_row_per_cell_and_the_figure_a_line_per_combination(tmp_path):
    rows = [row(model=m, dropout=p, seed=s, err=p + s / 10)
            for m in ('bernoulli', 'gilbert-elliott') for p in (0.0, 0.3, 0.6) for s in (1, 2)]
    s = summarise(rows)
    md = markdown(s, figure='f.png')
    table = [line for line in md.splitlines() if line.startswith('| m |')]
    assert len(table) == len(s.cells) == 6
    drawn = figure.lines(s)
    assert sorted(drawn) == ['m / bernoulli / none', 'm / gilbert-elliott / none']
    assert all([c.dropout for c in cells] == [0.0, 0.3, 0.6] for cells in drawn.values())
    png = figure.plot(s, tmp_path / 'f.png')
    image = imread(png)                                   # read back as an image
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100


def test_the_summary_is_read_from_a_log_that_mixes_progress_and_json():
    obj = {'outcome': 'failed', 'reason': 'timeout', 'seed': 3}
    log = f'tiny: 2 vehicles\nt=  10.0 s  20x\n{{not json\n{json.dumps(obj)}\n'
    assert parse_summary(log) == obj
    result = RunResult(1, obj, log, 0.0, 1.0, 'h')
    assert not result.ok and result.reason() == 'exit 1: timeout'
    bare = RunResult(2, None, 'auv-mission: --bag x exists already\n', 0.0, 1.0, 'h')
    assert parse_summary(bare.log) is None
    assert bare.reason() == 'exit 2: auv-mission: --bag x exists already'


def test_progress_off_a_terminal_is_one_line_per_finished_attempt():
    out = io.StringIO()
    p = Progress(3, stream=out)
    p.update('a', True, settled=True, wall_s=1.0)
    p.update('b', False, settled=False, wall_s=2.0, retrying=1)
    p.update('b', False, settled=True, wall_s=2.0)
    lines = out.getvalue().splitlines()
    assert len(lines) == 3
    assert lines[1].startswith('[1/3] 1 ok, 0 failed, 1 retrying') and 'will retry' in lines[1]
    assert lines[2].startswith('[2/3] 1 ok, 1 failed') and 'ETA' in lines[2]


def test_scratch_folders_of_dead_workers_are_swept_and_live_ones_kept(tmp_path):
    dead = subprocess.Popen(['true'])
    dead.wait()
    gone = tmp_path / f'{SCRATCH_PREFIX}{dead.pid}-abc'
    mine = tmp_path / f'{SCRATCH_PREFIX}{os.getpid()}-def'
    for d in (gone, mine):
        (d / 'logs').mkdir(parents=True)
    sweep_scratch(tmp_path)
    assert not gone.exists() and mine.exists()


def test_cells_split_by_optimiser_and_rows_without_one_are_the_default_gwo(tmp_path):
    old = [row(seed=s, err=0.1 * s) for s in (1, 2, 3)]              # a journal of before
    gwo = [{**r, 'algorithm': 'gwo'} for r in old]
    ga = [{**row(seed=s, err=0.5 * s), 'id': f'm_ga_bernoulli_p0_none_s{s}', 'algorithm': 'ga'}
          for s in (1, 2, 3)]
    s = summarise(gwo + ga, seed=2)
    assert [(c.algorithm, c.runs) for c in s.cells] == [('gwo', 3), ('ga', 3)]
    assert s.cells[1].metrics['formation_error_rms_m'].median == pytest.approx(1.0)
    assert [c['algorithm'] for c in s.as_dict()['cells']] == ['gwo', 'ga']
    # the default's cell is the one a journal without the key gives, intervals and all
    assert summarise(old, seed=2).cells[0] == s.cells[0]
    md = markdown(s, optimizers={'gwo': 'gwo (auv_planner 0.1.0)', 'ga': 'ga (auv_planner 0.1.0)'})
    assert 'Optimizers: gwo (auv_planner 0.1.0), ga (auv_planner 0.1.0).' in md
    assert '| m | bernoulli | none | ga | 0 | 3 |' in md
    # two optimisers: a curve each in the figure, named
    assert sorted(figure.lines(s)) == ['m / bernoulli / none / ga', 'm / bernoulli / none / gwo']
    assert imread(figure.plot(s, tmp_path / 'f.png')).shape[0] > 100
