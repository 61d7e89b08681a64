"""``auv-bench navigation`` in process: a short twin flight of each configuration reports every
figure and its controls hold (the truth has no navigation error, a fix moves the belief more
than a dead-reckoning step), an interrupt keeps what was flown, the graph's figures are set
beside the twin's, and bad options are one line with exit 2."""

from __future__ import annotations

import json
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from auv_bench import navigation
from auv_bringup.catalog import find_mission
from auv_common.navspec import NavModel
from auv_planner.mission import load_mission

MISSION = 'paper-rich-same-source-ins'


def test_each_configuration_flies_and_the_controls_hold(capsys, tmp_path):
    code = navigation.main(['--missions', MISSION, '--seeds', '1', '--until', '40',
                            '--dropouts', '0.3', '--out', str(tmp_path), '--generated', '2',
                            '--generated-seed', '5'])
    out = capsys.readouterr()
    r = json.loads((tmp_path / 'results.json').read_text())
    assert code == (0 if all(t['ok'] for t in r['targets']) else 1)
    assert not r['interrupted'] and r['planned_runs'] == 9 and r['until'] == 40.0
    rows = {row['config']: row for row in r['rows']}
    assert list(rows) == list(navigation.CONFIGS)
    for row in rows.values():
        assert row['end'] == 'max_time' and row['sim_time_s'] == pytest.approx(40.0)
        assert row['reference_check_m'] < 1e-9       # the rebuilt reference is the twin's
        assert len(row['vehicles']) == 3 and row['cpu_s'] > 0
        for v in row['vehicles']:
            assert 20.0 < v['distance_m'] < 60.0     # from rest, up to 1.5 m/s, for 40 s
            assert len(v['profile_m']) == int(v['distance_m'] // navigation.PROFILE_STEP_M) + 1
            assert v['water_track_share'] == 1.0      # 10 m down over a 500 m seabed
        assert row['drift_band_percent'][1] > navigation.DRIFT_BAND_PERCENT[1]
    for v in rows['truth']['vehicles']:
        assert v['error_rms_m'] == 0.0 and v['error_max_m'] == 0.0
        assert v['consistency'] is None               # no covariance: nothing to test
    for config in navigation.CONFIGS[1:]:
        for v in rows[config]['vehicles']:
            assert 0.0 < v['error_rms_m'] <= v['error_max_m'] < 20.0
            assert 0.0 <= v['consistency'] <= 1.0 and 0.0 < v['nees'] < 30.0
    # steered by at once, a fix moves the controller's error by its whole correction;
    # handed over (the default), by a fraction of it a step
    assert (min(v['control_step_max_m'] for v in rows['at-once']['vehicles'])
            > 4 * max(v['control_step_max_m'] for v in rows['usbl+ranging']['vehicles']))
    assert (max(v['control_step_rms_m'] for v in rows['truth']['vehicles'])
            < min(v['control_step_rms_m'] for v in rows['dead-reckoning']['vehicles']))
    for config in navigation.CONFIGS:
        assert all(v['thrust_step_rms_n'] > 0 for v in rows[config]['vehicles'])
    # the paper's law on the estimate (its velocity as published, the 0.02 m/s layer) steps
    # the thrust far more than the smoothed reading of the same estimate
    assert (min(v['thrust_step_rms_n'] for v in rows['paper-law']['vehicles'])
            > 3 * max(v['thrust_step_rms_n'] for v in rows['usbl+ranging']['vehicles']))
    # the same 3 s low-pass without the model's prediction lags the velocity and the loop
    # rings: the prediction is what keeps the thrust step down (about twice, here)
    assert (min(v['thrust_step_rms_n'] for v in rows['plain-filter']['vehicles'])
            > 1.5 * max(v['thrust_step_rms_n'] for v in rows['usbl+ranging']['vehicles']))
    assert [c['config'] for c in r['cells']] == list(navigation.CONFIGS)
    assert {t['name'].split(':')[0] for t in r['targets']} == {
        f'{MISSION} usbl+ranging dropout 0.3', f'{MISSION} dead-reckoning dropout 0.3',
        f'{MISSION} followers-ranging dropout 0.3'}
    thrust = [t for t in r['targets'] if 'thrust step' in t['name']]
    assert [t['name'].split('x ')[1].split(',')[0] for t in thrust] == [
        "the truth's", "dead reckoning's (no fixes)"]   # the ideal, and the fixes' own share
    cells = {c['config']: c for c in r['cells']}
    assert thrust[1]['value'] == pytest.approx(
        cells['usbl+ranging']['thrust_step_rms_n']['median']
        / cells['dead-reckoning']['thrust_step_rms_n']['median'])
    assert (tmp_path / 'navigation_error.png').read_bytes()[:4] == b'\x89PNG'
    assert '[bench navigation] 9/9 ' in out.err
    assert f'| {MISSION} | usbl | 0.3 |' in out.out
    # the hidden missions: written where a user can fly them again, each flown in the
    # shipped configuration beside its truth control, every target counted over them
    hidden = r['hidden']
    names = ['generated-nav-5-0', 'generated-nav-5-1']
    assert [Path(m).stem for m in hidden['missions']] == names and hidden['seed'] == 5
    for m in hidden['missions']:
        assert load_mission(m).navigation.usbl.position != (250.0, 250.0, 0.0)
    assert [(row['mission'], row['config']) for row in hidden['rows']] == [
        (n, c) for n in names for c in navigation.HIDDEN_CONFIGS]
    assert all(row['sim_time_s'] == pytest.approx(40.0) for row in hidden['rows'])
    assert {t['mission'] for t in hidden['targets']} == set(names)
    tallied = {e['what']: e for e in hidden['tally']}
    assert len(tallied) == 6 and all(e['missions'] == 2 for e in tallied.values())
    for e in tallied.values():
        judged = [t for t in hidden['targets'] if t['what'] == e['what']]
        assert e['held'] == sum(t['ok'] for t in judged)
        assert e['failed'] == [t['mission'] for t in judged if not t['ok']]
    assert 'hidden missions: 2 generated from seed 5' in out.out
    assert '| generated-nav-5-1 |' in out.out and 'held on ' in out.out
    assert '[bench navigation] hidden 6/6 generated-nav-5-1 usbl+ranging' in out.err


def test_an_interrupt_keeps_the_runs_flown(tmp_path):
    said = []

    def stop(msg):
        said.append(msg)
        if len(said) == 1:                           # Ctrl-C as the first run is reported
            raise KeyboardInterrupt

    report, status = navigation.run([MISSION], [0.0], 1, 5.0, tmp_path, log=stop)
    assert status == 130
    kept = json.loads((tmp_path / 'results.json').read_text())
    assert kept['interrupted'] and kept['planned_runs'] == 9
    assert [row['config'] for row in kept['rows']] == ['truth'] == [
        row['config'] for row in report['rows']]
    assert said[-1] == 'interrupted: 1/9 runs and 0/0 hidden ones kept'


def test_generated_missions_are_valid_reproducible_and_unlike_the_shipped_ones():
    from auv_bench.navigation_missions import CURRENT_MAX_MS, generated_document
    from auv_planner.mission import parse_mission

    docs = [generated_document(3, i) for i in range(6)]
    assert docs[0] == generated_document(3, 0) != generated_document(4, 0)
    stations, seabeds = [], []
    for doc in docs:
        m = parse_mission(doc)
        nav = m.navigation
        assert nav.active and nav.fixes == ('usbl', 'ranging') and not m.faults
        assert m.comms.model.value == 'acoustic'
        x, y, z = nav.usbl.position
        assert 50.0 <= x <= 450.0 and 50.0 <= y <= 450.0 and z == 0.0
        deepest = max(m.vehicles[0].start[2], m.goal[2])
        assert deepest + 30.0 <= nav.seabed <= 500.0
        assert float(np.linalg.norm(m.current.mean)) <= CURRENT_MAX_MS + 1e-3
        stations.append((x, y))
        seabeds.append(nav.seabed)
    assert len(set(stations)) == 6 and len(set(seabeds)) == 6   # drawn, not fixed


def test_the_tally_counts_each_target_over_the_missions():
    entries = [{'mission': m, 'what': w, 'ok': ok, 'value': v}
               for m, w, ok, v in (('a', 'rms', True, 1.0), ('b', 'rms', False, 4.0),
                                   ('a', 'final', True, float('nan')))]
    assert navigation.tally(entries) == [
        {'what': 'rms', 'held': 1, 'missions': 2, 'failed': ['b'], 'values': [1.0, 4.0]},
        {'what': 'final', 'held': 1, 'missions': 1, 'failed': [], 'values': []}]


def test_configure_sets_the_navigation_and_the_dropout():
    m = load_mission(find_mission(MISSION))
    truth = navigation.configure(m, 'truth', 0.3)
    dr = navigation.configure(m, 'dead-reckoning', 0.0)
    usbl = navigation.configure(m, 'usbl', 0.3)
    assert truth.navigation.model is NavModel.TRUTH and truth.comms.dropout == 0.3
    assert dr.navigation.model is NavModel.INS_DVL and dr.navigation.fixes == ()
    assert usbl.navigation.fixes == ('usbl',) and usbl.comms.dropout == 0.3
    assert usbl.navigation == replace(m.navigation, fixes=('usbl',))
    ranging = navigation.configure(m, 'followers-ranging', 0.3)
    assert [ranging.navigation_of(k).fixes for k in range(3)] == [('usbl',), ('ranging',),
                                                                   ('ranging',)]
    # the shipped twin flies both kinds of fix: the graph check's configuration is the
    # mission as it ships
    assert navigation.GRAPH_CONFIG == 'usbl+ranging'
    assert navigation.configure(m, navigation.GRAPH_CONFIG, 0.0).navigation == m.navigation
    alone = navigation.configure(m, 'model-only', 0.0).navigation
    assert alone == replace(m.navigation, velocity_disturbance=0.0)
    assert m.navigation.velocity_disturbance == 5.0
    paper = navigation.configure(m, 'paper-law', 0.0).navigation
    assert paper.fixes == ('usbl', 'ranging') and paper.velocity_filter == 0.0
    assert paper.boundary_layer == 0.02 and m.navigation.velocity_filter == 3.0
    with pytest.raises(ValueError, match='configuration'):
        navigation.configure(m, 'gps', 0.0)


def test_the_error_profile_samples_distance_not_time():
    # 1 m per step for 10 steps, then 10 steps standing still: the profile ends at 10 m
    x = np.concatenate([np.arange(11.0), np.full(10, 10.0)])
    truth = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    error = 0.1 * x
    assert navigation.error_profile(truth, error, step=2.0) == pytest.approx(
        [0.0, 0.2, 0.4, 0.6, 0.8, 1.0])


def test_the_drift_band_widens_by_the_unseen_current_out_of_bottom_lock():
    m = load_mission(find_mission(MISSION))             # seabed 500 m, bottom lock 90 m
    ratio = 100.0 * float(np.linalg.norm(m.current.mean)) / m.formation.speed
    assert navigation.drift_band(m, 0.0) == navigation.DRIFT_BAND_PERCENT
    assert navigation.drift_band(m, 0.5) == pytest.approx((1.0, 3.0 + 0.5 * ratio))
    dive = np.stack([np.zeros(11), np.zeros(11), np.linspace(300.0, 500.0, 11)], axis=1)
    assert navigation.water_track_share(m, dive) == pytest.approx(6 / 11)  # z < 410: 6 of 11
    assert navigation.grows([0.0, 1.0, 2.0, 3.0, 4.0, 5.0]) and not navigation.grows([2.0] * 6)
    assert not navigation.grows([1.0, 2.0])             # too short to say
    # the median of runs, one of which peaks and closes again, up to the shortest run
    runs = [[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 9.0], [0.0, 3.0, 6.0, 9.0, 1.0, 0.5],
            [0.0, 1.0, 1.5, 2.0, 2.5, 3.0]]
    assert navigation.median_profile(runs) == [0.0, 1.0, 2.0, 3.0, 2.5, 3.0]
    assert navigation.grows(navigation.median_profile(runs)) and not navigation.grows(runs[1])
    assert navigation.median_profile([]) == [] and not navigation.grows([])


def twin_row() -> dict:
    v = {'name': 'auv0', 'error_rms_m': 1.5, 'error_max_m': 3.0, 'drift_percent': 0.2,
         'consistency': 0.95, 'nees': 2.5, 'heading_error_max_deg': 0.8,
         'heading_consistency': 1.0}
    return {'mission': MISSION, 'dropout': 0.3, 'seed': 2, 'end_step': 100, 'vehicles': [v]}


def test_the_graph_row_sets_each_figure_beside_the_twins():
    nav = {'error_rms_m': 1.5, 'error_max_m': 3.0, 'drift_percent': 0.2, 'consistency': 0.95,
           'nees': 2.5, 'heading_error_max_deg': 0.8, 'heading_consistency': 1.0}
    same = navigation.graph_row(twin_row(), {'steps': 101, 'outcome': 'partial',
                                             'vehicles': [{'name': 'auv0', 'navigation': nav}]})
    assert same['max_difference'] == 0.0 and same['graph_end_step'] == 100
    off = navigation.graph_row(twin_row(), {'steps': 101, 'vehicles': [
        {'name': 'auv0', 'navigation': {**nav, 'error_rms_m': 1.75}}]})
    assert off['max_difference'] == pytest.approx(0.25)
    assert off['vehicles'][0]['error_rms_m'] == {'twin': 1.5, 'graph': 1.75}
    missing = navigation.graph_row(twin_row(), {'steps': 101, 'vehicles': []})
    assert missing['max_difference'] == float('inf')


def test_a_graph_run_is_auv_mission_on_loopback_in_its_own_domain(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '7')
    seen = {}

    def fake(args, **kw):
        seen['args'], seen['env'] = args, kw['env']
        return subprocess.CompletedProcess(args, 0, stdout='progress\n{"outcome": "partial", '
                                                         '"steps": 3}\n', stderr='')

    spec = navigation.RunSpec(MISSION, 'usbl', 0.3, 4)
    s = navigation.graph_summary(spec, 60.0, run=fake)
    assert s['outcome'] == 'partial' and s['wall_s'] >= 0
    a = seen['args']
    assert a[0].endswith('auv-mission') and a[1] == MISSION and '--json' in a
    assert a[a.index('--seed') + 1] == '4' and a[a.index('--dropout') + 1] == '0.3'
    assert a[a.index('--until') + 1] == '60'
    assert 'ROS_DOMAIN_ID' not in seen['env']
    assert seen['env']['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'

    def silent(args, **kw):
        return subprocess.CompletedProcess(args, 1, stdout='', stderr='boom\n')

    with pytest.raises(RuntimeError, match='without a summary: boom'):
        navigation.graph_summary(spec, None, run=silent)


def exit_code(argv: list[str]) -> int:
    """navigation.main's status, whether it returns it or argparse exits with it."""
    try:
        return navigation.main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


@pytest.mark.parametrize('argv, key', [(['--seeds', '0'], '--seeds'),
                                       (['--until', '-1'], '--until'),
                                       (['--dropouts', '0', '1.5'], '--dropouts'),
                                       (['--graph', '-1'], '--graph'),
                                       (['--generated', '-2'], '--generated'),
                                       (['--generated', '1', '--generated-seed', '-1'],
                                        '--generated-seed'),
                                       (['--missions', 'no-such-mission'], 'no-such-mission'),
                                       (['--missions', 'paper-rich-same-source-acoustic'],
                                        'paper-rich-same-source-acoustic'),
                                       (['--bogus'], '--bogus')])
def test_bad_options_are_one_line_and_exit_2(capsys, tmp_path, argv, key):
    assert exit_code([*argv, '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert key in err and len(err.strip().splitlines()) == 1 and 'Traceback' not in err
    assert not (tmp_path / 'out').exists()
