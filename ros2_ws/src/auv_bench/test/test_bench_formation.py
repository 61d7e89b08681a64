"""auv-bench formation in small: the trio mission (three vehicles in an open field, formed from
the start, about 50 simulated seconds) with its faults at 10 s instead of 60 s. Bad arguments,
the JSON and files of a tiny sweep, the property the benchmark stands on (with no message a
slow follower breaks the formation, with messages the fleet waits for it, and without a fault
nothing needs messages), and the two ways of flying a run agreeing with each other.
The real sweep is a benchmark, not a test."""

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from auv_bench import formation

REPO = Path(__file__).resolve().parents[4]
TRIO = str(REPO / 'tests' / 'data' / 'trio-mission.yaml')
SMALL = ['--same-source', TRIO, '--fault-at', '10', '--quick', '--no-graph-check']
RUN_KEYS = {'case', 'model', 'loss', 'dropout', 'seed', 'completed', 'formation_error_rms_m',
            'formation_error_max_m', 'sync_error_rms_s', 'arrival_spread_s', 'min_separation_m',
            'min_clearance_m', 'follower_rms_m'}


@pytest.mark.parametrize('argv, names', [
    (['--dropouts', '0,1.5'], '--dropouts'),
    (['--dropouts', 'half'], '--dropouts'),
    (['--cases', 'slow-follower,sideways'], 'sideways'),
    (['--models', 'carrier-pigeon'], 'carrier-pigeon'),
    (['--seeds', '5-1'], '--seeds'),
    (['--seeds', 'x'], '--seeds'),
    (['--workers', '0'], '--workers'),
    (['--fault-at', '-3'], '--fault-at'),
    (['--same-source', '/nonexistent/mission.yaml'], '--same-source'),
    (['--bogus'], '--bogus'),
    (['--workers', 'two'], '--workers'),
])
def test_bad_arguments_exit_2_with_one_line_naming_them(argv, names, capsys):
    assert formation.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ''
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('auv-bench formation: ')
    assert names in lines[0]


def test_a_bad_mission_file_is_one_line_before_anything_flies(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(Path(TRIO).read_text().replace('safety_distance: 5.0',
                                                  'safety_distance: -5.0'))
    assert formation.main(['--same-source', str(bad), '--no-graph-check']) == 2
    out, err = capsys.readouterr()
    assert out == '' and len(err.strip().splitlines()) == 1 and 'safety_distance' in err


@pytest.fixture(scope='module')
def tiny_sweep(tmp_path_factory):
    """Nominal and slow follower at dropout 1 and 0 on the twin, flown once into a folder:
    exit code, stdout, stderr and the folder. One Dask worker: a second adds its start-up
    CPU and saves only wall time."""
    out = tmp_path_factory.mktemp('tiny')
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = formation.main([*SMALL, '--cases', 'nominal,slow-follower', '--models',
                               'bernoulli', '--dropouts', '1,0', '--json', '--workers', '1',
                               '--laws', '', '--out', str(out)])
    return code, stdout.getvalue(), stderr.getvalue(), out


@pytest.fixture(scope='module')
def cut_off_twin(tiny_sweep) -> tuple[formation.Spec, formation.Run]:
    """The slow follower cut off from every message, fault at 10 s, on the twin: the tiny
    sweep's flight, read back from its runs.jsonl as the sweep itself reads it (conftest.py
    keeps the tests of this fixture on one worker)."""
    spec = formation.Spec('slow-follower', formation.Channel('bernoulli', 1.0), 1, TRIO,
                          fault_at=10.0)
    journal = (tiny_sweep[3] / 'runs.jsonl').read_text().splitlines()
    [row] = [r for r in map(json.loads, journal) if r['id'] == spec.key()]
    return spec, formation.run_of(spec, row)


def test_tiny_sweep_json_files_and_the_ablation(tiny_sweep, cut_off_twin):
    code, out, err, tmp_path = tiny_sweep
    result = json.loads(out)
    assert result['safety_distance'] == 5.0       # trio's l_min
    runs = result['runs']
    assert [(r['case'], r['dropout']) for r in runs] == [
        ('nominal', 0.0), ('nominal', 1.0), ('slow-follower', 0.0), ('slow-follower', 1.0)]
    for r in runs:
        assert set(r) == RUN_KEYS
        assert r['model'] == 'bernoulli' and r['seed'] == 1 and r['completed'] is True
        assert r['min_separation_m'] > 2 * 5.0 and r['min_clearance_m'] > 0
        assert r['formation_error_max_m'] >= r['formation_error_rms_m'] >= 0
    # the run the graph checks below compare with is this table's
    twin = cut_off_twin[1]
    assert (twin.completed, twin.formation_error_rms_m) == (
        runs[3]['completed'], runs[3]['formation_error_rms_m'])
    rms = {(r['case'], r['dropout']): r['formation_error_rms_m'] for r in runs}
    # the mechanism: with no message the slow follower falls out of its slot; with every
    # message the fleet waits for it
    assert rms['slow-follower', 1.0] > 5 * rms['slow-follower', 0.0]
    assert rms['slow-follower', 1.0] > 5.0 and rms['slow-follower', 0.0] < 1.0
    # the control: no fault, no need of messages
    assert rms['nominal', 1.0] == pytest.approx(rms['nominal', 0.0], abs=0.05)
    assert rms['nominal', 1.0] < 0.2 * rms['slow-follower', 1.0]
    sync = {(r['case'], r['dropout']): r['sync_error_rms_s'] for r in runs}
    assert sync['slow-follower', 1.0] > 5 * sync['slow-follower', 0.0]
    # one progress line per run on stderr, and a verdict per target in the JSON
    assert sum(line.startswith('[') and '/4] ' in line for line in err.splitlines()) == 4
    texts = [t['text'] for t in result['targets']]
    assert any('ablation' in t for t in texts) and any(t.startswith('control: nominal')
                                                       for t in texts)
    assert code == (0 if all(t['ok'] for t in result['targets']) else 1)
    assert code == 0
    assert json.loads((tmp_path / 'formation.json').read_text())['runs'] == runs
    md = (tmp_path / 'formation.md').read_text()
    assert '| slow-follower | bernoulli | 1 | 1/1 |' in md and 'PASS' in md
    assert (tmp_path / 'formation.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_follower_has_joined_when_its_theta_reaches_its_join():
    """Joining is read on theta, the reference's nominal time, not on the clock: a fleet 12 s
    behind its nominal times joins 12 s after the nominal join."""
    t = np.arange(0.0, 300.0, 0.1)
    theta = np.stack([t - 12.0, t - 12.0, t - 12.5])
    assert formation.joined_at(t, theta, np.array([0.0, 100.0, 150.0])) == pytest.approx(162.5)
    assert formation.joined_at(t, theta, np.array([0.0, 0.0, 0.0])) == 0.0  # formed at start
    assert formation.joined_at(t, theta, np.array([0.0, 100.0, 295.0])) == math.inf


def test_different_sources_fault_strikes_after_the_join(tmp_path):
    """On a trio whose auv1 starts away from its slot: the error counts from the moment auv1's
    reference enters its slot (after the nominal join, as theta runs behind), the fault 30 s
    later, and the run is flown with the fault there."""
    doc = yaml.safe_load(Path(TRIO).read_text())
    doc['vehicles'][1]['start'] = [40, 10, 25]
    apart = tmp_path / 'trio-apart.yaml'
    apart.write_text(yaml.safe_dump(doc))
    spec = formation.Spec('slow-follower-different-sources',
                          formation.Channel('bernoulli', 0.0), 1, str(apart))
    mission, flown, start, joined = formation.mission_of(spec)
    nominal = formation.joins(mission, formation.planned_paths(mission, 1))
    assert nominal[0] == nominal[2] == 0.0 and nominal[1] > 0.0
    assert joined > nominal[1]
    assert start == round(joined + formation.JOIN_LAG_S, 1)
    assert flown['faults'] == [{'vehicle': 'auv1', 'kind': 'thrust', 'scale': 0.25,
                                'at': start}]
    assert [(f.vehicle, f.at) for f in mission.faults] == [('auv1', start)]
    run = formation.fly_twin(spec)       # raises if this flight joined elsewhere than the probe
    assert run.counted_from_s == start and run.completed
    # from the fault on, auv1 is in its slot and slowed: the fleet waits for it
    assert run.formation_error_max_m < 2.0
    assert run.max_from_join_m >= run.formation_error_max_m


def test_targets_fail_when_the_figure_misses():
    """The verdicts read the numbers: the same cell with a worse figure fails."""
    spec = formation.Spec('leader-hold', formation.Channel('bernoulli', 0.0), 1, TRIO)

    def run(rms: float, completed: bool = True) -> formation.Run:
        return formation.Run(spec, completed, rms, 2 * rms, 0.1, 0.0, 12.0, 8.0, 5.0,
                             10.0, 50.0, 500, 1.0)

    ok = formation.targets(formation.cells([run(0.5)]), None)
    bad = formation.targets(formation.cells([run(2.5), run(2.6, completed=False)]), None)
    assert [t.ok for t in ok] == [True] * 4
    assert [t.ok for t in bad] == [False, False, True, False]


def test_the_graph_check_fails_when_the_graph_differs(cut_off_twin):
    """The control can fail: a graph ending one step later, or measuring another formation
    error, or counting it from elsewhere, disagrees with the twin (auv-mission's summary
    stood in by the twin's own figures, then spoilt)."""
    spec, twin = cut_off_twin
    same = {'steps': twin.end_step + 1, 'formation_error_rms_m': twin.formation_error_rms_m,
            'completed': twin.completed, 'reason': 'stub', 'counted_from_s': 10.0}
    verdicts = [formation.graph_row(spec, twin, {**same, **change})['agrees']
                for change in ({}, {'steps': twin.end_step + 2},
                               {'formation_error_rms_m': twin.formation_error_rms_m + 0.01},
                               {'counted_from_s': 0.0}, {'completed': False})]
    assert verdicts == [True, False, False, False, False]


@pytest.mark.ros
def test_the_graph_flies_what_the_twin_flies(cut_off_twin):
    """--graph (positions read back from the recording, sync from auv-mission's summary) gives
    the twin's end step and figures, on the slow follower cut off from every message."""
    spec, twin = cut_off_twin
    graph = formation.fly_graph(spec)
    assert graph.how == 'graph' and graph.completed and graph.end_step == twin.end_step
    assert twin.formation_error_rms_m > 5.0          # the ablation did break the formation
    for name in formation.METRICS:
        if name != 'sync_error_rms_s':
            assert getattr(graph, name) == pytest.approx(getattr(twin, name), abs=1e-6), name
    # the graph's theta has the end step's reference too, the twin's stops one step before:
    # one sample of about 900
    assert graph.sync_error_rms_s == pytest.approx(twin.sync_error_rms_s, rel=2e-3)
