"""Campaigns that fly: a grid of real ``auv-mission`` subprocesses through the node graph on the
default LocalCluster (the tiny test mission at two dropouts, stopped at 5 simulated seconds);
then, where the subject is the orchestration (cells over several seeds and dropouts, retries,
resuming, an optimiser axis), a stand-in auv-mission (``stand_in_mission.py``, named by
``AUV_CAMPAIGN_MISSION`` as a user names a wrapper) on a scheduler and workers started as
separate processes, with runs that fail and are retried, killed and resumed."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml
from matplotlib.image import imread

from auv_campaign import load_campaign, run_campaign
from auv_campaign.cli import main as cli_main
from auv_campaign.journal import Journal, final_rows
from auv_common.process import Supervisor, descendants

pytestmark = pytest.mark.ros

DATA = Path(__file__).resolve().parents[4] / 'tests' / 'data'
TINY = DATA / 'tiny-mission.yaml'
CLI = str(Path(sys.executable).parent / 'auv-campaign')
#: Simulated seconds a real run flies: the grid's checks hold for any partial flight.
UNTIL = 5.0
#: Flown for real: a cell per dropout (the stand-in's grid below has several seeds a cell).
GRID = {'name': 'grid', 'missions': [str(TINY)], 'seeds': [1], 'dropout': [0.0, 0.4],
        'model': ['bernoulli'], 'until': UNTIL}


def wait_for(predicate, timeout: float, period: float = 0.1):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    return predicate()


def write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def rows_of(out: Path) -> list[dict]:
    return Journal(out / 'runs.jsonl').read()


def check_grid_outputs(out: Path, all_rows: list[dict], spec: dict) -> list[dict]:
    """One ok result per combination, with the parameters it was asked for (a run that failed
    once, e.g. a graph that did not come up, has its failed first attempt before it); summary
    files with one cell per dropout over every seed, whose figures are those of the results;
    a PNG. Returns the results."""
    expected = set(itertools.product(spec['seeds'], spec['dropout']))
    until = spec.get('until')
    rows = final_rows(all_rows)
    assert len(rows) == len(expected)
    assert {(r['seed'], r['dropout']) for r in rows} == expected
    retried = [r for r in all_rows if r not in rows]
    assert all(not r['ok'] and r['attempt'] == 1 for r in retried)
    assert all(r['attempt'] == 1 + any(x['id'] == r['id'] for x in retried) for r in rows)
    for r in rows:
        s = r['summary']
        assert r['ok'] and r['exit_code'] == 0
        assert (r['mission'], r['model'], r['faults']) == ('tiny', 'bernoulli', 'mission')
        assert (s['seed'], s['dropout']) == (r['seed'], r['dropout'])
        assert s['outcome'] == ('partial' if until else 'completed')
        assert s['reason'].startswith(f'stopped at t = {until:g} s as asked' if until
                                      else 'every vehicle reached its goal slot')
        flown = yaml.safe_load((out / r['mission_yaml']).read_text())
        assert (flown['comms']['dropout'], flown['comms']['model']) == (r['dropout'], 'bernoulli')
        assert (out / r['log']).read_text().strip()
    summary = json.loads((out / 'summary.json').read_text())
    cells = {c['dropout']: c for c in summary['cells']}
    assert sorted(cells) == sorted(spec['dropout'])
    for p, c in cells.items():
        mine = [r['summary'] for r in rows if r['dropout'] == p]
        assert (c['runs'], c['ok'], c['seeds']) == (len(mine), len(mine), spec['seeds'])
        assert c['completed'] == sum(s['outcome'] == 'completed' for s in mine)
        for metric in ('formation_error_rms_m', 'arrival_spread_s'):
            values = [s[metric] for s in mine if s[metric] is not None]
            assert c[metric]['n'] == len(values)
            assert c[metric]['median'] == (float(np.median(values)) if values else None)
    table = [line for line in (out / 'summary.md').read_text().splitlines()
             if line.startswith('| tiny |')]
    assert len(table) == len(cells)
    assert imread(out / 'formation-error.png').shape[0] > 100
    return rows


def test_a_grid_campaign_on_the_default_local_cluster(tmp_path, capsys):
    campaign = write(tmp_path / 'grid.yaml', GRID)
    out = tmp_path / 'out'
    p = subprocess.run([CLI, str(campaign), '--out', str(out)], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    rows = rows_of(out)
    check_grid_outputs(out, rows, GRID)
    progress = [line for line in p.stderr.splitlines() if line.startswith('[')]
    assert len(progress) == len(rows) and progress[-1].startswith('[2/2] 2 ok, 0 failed')
    assert '| tiny | bernoulli | mission |' in p.stdout      # the table, on stdout
    # never overwrites a journal (in process: the exit status and the line are main()'s)
    capsys.readouterr()
    assert cli_main([str(campaign), '--out', str(out)]) == 2
    assert '--resume' in capsys.readouterr().err


def stand_in_script(folder: Path, mp: pytest.MonkeyPatch, seconds: float) -> Path:
    """Name a stand-in auv-mission in ``folder`` by ``AUV_CAMPAIGN_MISSION`` (through ``mp``)
    for everything started after, each run lasting ``seconds`` of wall time."""
    script = folder / 'stand-in-auv-mission'
    script.write_text(f'#!/bin/sh\nexec {sys.executable} '
                      f'{Path(__file__).with_name("stand_in_mission.py")} "$@"\n')
    script.chmod(0o755)
    mp.setenv('AUV_CAMPAIGN_MISSION', str(script))
    mp.setenv('AUV_STAND_IN_SECONDS', str(seconds))
    return script


@pytest.fixture
def stand_in(tmp_path, monkeypatch) -> Path:
    """``AUV_CAMPAIGN_MISSION`` names a stand-in auv-mission for everything this test starts."""
    return stand_in_script(tmp_path, monkeypatch, 1.5)  # a kill lands mid-campaign; 1 s times out


@pytest.fixture
def dask_cluster(tmp_path, stand_in):
    """A scheduler and two one-thread workers as separate processes on 127.0.0.1, as a user
    of a cluster starts them (their runs: the stand-in); yields the scheduler's address."""
    sup = Supervisor(tmp_path / 'dask-logs')
    scheduler_file = tmp_path / 'scheduler.json'
    sup.start('scheduler', 'dask', ['scheduler', '--host', '127.0.0.1', '--port', '0',
                                    '--no-dashboard', '--dashboard-address', '127.0.0.1:0',
                                    '--scheduler-file', str(scheduler_file)])
    try:
        assert wait_for(lambda: scheduler_file.exists() and scheduler_file.stat().st_size, 60)
        address = json.loads(scheduler_file.read_text())['address']
        assert address.startswith('tcp://127.0.0.1:')
        for k in (1, 2):
            sup.start(f'worker{k}', 'dask', ['worker', address, '--host', '127.0.0.1',
                                             '--nthreads', '1', '--no-dashboard',
                                             '--name', f'w{k}'])
        from distributed import Client

        with Client(address, timeout=30) as client:
            assert wait_for(lambda: len(client.scheduler_info()['workers']) == 2, 60)
        yield address
    finally:
        sup.stop(grace=10.0)
    assert not [c.label for c in sup.dead()]  # nobody died before we stopped them


def test_a_campaign_on_a_separate_scheduler_and_failing_runs_retried_once(tmp_path,
                                                                          dask_cluster):
    # whole missions, to the goal: two seeds in each dropout's cell
    full = {**{k: v for k, v in GRID.items() if k != 'until'}, 'seeds': [1, 2]}
    out = tmp_path / 'grid'
    rows = run_campaign(load_campaign(full), out, scheduler=dask_cluster, progress=False)
    check_grid_outputs(out, rows, full)
    assert rows == rows_of(out)
    cells = json.loads((out / 'summary.json').read_text())['cells']
    assert [c['completion_rate'] for c in cells] == [1.0] * len(cells)
    assert all(c['formation_error_rms_m']['n'] == c['arrival_spread_s']['n'] == c['runs']
               and c['formation_error_rms_m']['ci95'][0] <= c['formation_error_rms_m']['median']
               <= c['formation_error_rms_m']['ci95'][1] for c in cells)

    # one wall second per run, less than the stand-in's 1.5 s: auv-mission gives up (exit 1,
    # its summary says why)
    failing = {'name': 'failing', 'missions': [str(TINY)], 'seeds': [1], 'timeout': 1}
    out = tmp_path / 'failing'
    rows = run_campaign(load_campaign(failing), out, scheduler=dask_cluster, progress=False)
    assert [(r['attempt'], r['ok'], r['exit_code']) for r in rows] == [(1, False, 1),
                                                                        (2, False, 1)]
    assert len({r['id'] for r in rows}) == 1
    assert all('timeout: 1 s of wall time passed' in r['reason'] for r in rows)
    summary = json.loads((out / 'summary.json').read_text())
    assert (summary['runs'], summary['ok'], summary['failed']) == (1, 0, 1)
    assert summary['failed_runs'][0]['attempts'] == 2
    assert summary['cells'][0]['completion_rate'] == 0.0
    assert 'timeout' in (out / 'summary.md').read_text()
    # settled after its retry: resuming flies it no more
    again = run_campaign(load_campaign(failing), out, scheduler=dask_cluster, resume=True,
                         progress=False)
    assert again == rows == rows_of(out)


def alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


#: Killed after its first run and resumed: two seeds of each of two optimisers.
RESUMED = {'name': 'optimisers', 'missions': [str(TINY)], 'seeds': [1, 2],
           'algorithm': ['gwo', 'i-gwo'], 'until': UNTIL}


@dataclass
class Resumed:
    """A campaign killed (SIGKILL) after its first row, then resumed to its end: the journal
    before and after, what the kill left alive, and the resumed ``auv-campaign``'s output."""

    out: Path
    before: list[dict]
    below_alive: list[str]
    resumed_at: float
    resume: subprocess.CompletedProcess
    rows: list[dict] = field(default_factory=list)


@pytest.fixture(scope='module')
def resumed(tmp_path_factory) -> Resumed:
    """:data:`RESUMED` on a one-worker LocalCluster of stand-in runs (1.5 s each, so that the
    kill lands mid-campaign), killed once a row is in the journal and resumed."""
    tmp = tmp_path_factory.mktemp('resumed')
    with pytest.MonkeyPatch.context() as mp:
        stand_in_script(tmp, mp, 1.5)
        campaign = write(tmp / 'optimisers.yaml', RESUMED)
        out = tmp / 'out'
        proc = subprocess.Popen([CLI, str(campaign), '--out', str(out), '--workers', '1',
                                 '--no-progress'], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            assert wait_for(lambda: rows_of(out), 120, period=0.05)
            below = descendants(proc.pid)  # the worker and the next run's auv-mission
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10)
        finally:
            if proc.poll() is None:
                proc.kill()
        # nothing the campaign started outlives it (workers watch their parent, runs their
        # worker)
        wait_for(lambda: not [p for p in below if alive(p)], 60)
        left = [Path(f'/proc/{p}/cmdline').read_text().replace('\0', ' ')
                for p in below if alive(p)]
        before = rows_of(out)
        resumed_at = time.time()
        p = subprocess.run([CLI, str(campaign), '--out', str(out), '--resume', '--no-progress'],
                           capture_output=True, text=True, timeout=300)
    return Resumed(out, before, left, resumed_at, p, rows_of(out))


def test_a_killed_campaign_resumes_with_only_the_missing_runs(resumed):
    assert not resumed.below_alive, resumed.below_alive
    before, rows, p = resumed.before, resumed.rows, resumed.resume
    runs = len(RESUMED['seeds']) * len(RESUMED['algorithm'])
    done_before = {r['id'] for r in before if r['ok']}
    assert len(before) >= 1 and len(done_before) < runs
    assert p.returncode == 0, p.stderr[-2000:]
    new = rows[len(before):]
    assert rows[:len(before)] == before
    assert sorted((r['algorithm'], r['seed']) for r in final_rows(rows) if r['ok']) == sorted(
        itertools.product(RESUMED['algorithm'], RESUMED['seeds']))
    assert new and not {r['id'] for r in new} & done_before   # nothing flown twice
    assert all(r['started_at'] >= resumed.resumed_at for r in new)
    # one auv-mission invocation per row: a log each, none for the run the kill cut short
    assert len(list((resumed.out / 'logs').iterdir())) == len(rows)
    assert f'{runs - len(done_before)} of {runs} runs to fly' in p.stderr


def test_an_optimiser_axis_reaches_every_run_and_the_reports(resumed):
    out, p, spec = resumed.out, resumed.resume, RESUMED
    assert p.returncode == 0, p.stderr[-2000:]
    rows = final_rows(resumed.rows)
    assert sorted((r['algorithm'], r['seed']) for r in rows) == [
        ('gwo', 1), ('gwo', 2), ('i-gwo', 1), ('i-gwo', 2)]
    # each run's auv-mission was asked for its row's optimiser (the stand-in names what it got)
    assert all(r['summary']['optimizer'] == f'{r["algorithm"]} (stand-in)' for r in rows)
    summary = json.loads((out / 'summary.json').read_text())
    assert [(c['algorithm'], c['runs']) for c in summary['cells']] == [('gwo', 2), ('i-gwo', 2)]
    assert summary['campaign']['algorithm'] == spec['algorithm']
    assert set(summary['campaign']['optimizers']) == set(spec['algorithm'])
    assert all(v.startswith(f'{k} (auv_planner ')
               for k, v in summary['campaign']['optimizers'].items())
    # the resumed run's table holds every run, those flown before the kill included
    table = [line for line in p.stdout.splitlines() if line.startswith('| tiny |')]
    assert [line.split(' | ')[3] for line in table] == spec['algorithm']
    assert 'Optimizers: gwo (auv_planner ' in p.stdout
