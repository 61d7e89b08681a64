"""The formation sweep on the sweep engine: resume, the consensus-law controls, the generated
fault missions and the wide-area case (on the twin; the trio mission keeps each flight short)."""

import contextlib
import io
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from auv_bench import formation
from auv_bench.formation_missions import generated_document
from auv_bringup.catalog import find_mission
from auv_planner.mission import FaultKind, load_mission, parse_mission

REPO = Path(__file__).resolve().parents[4]
TRIO = str(REPO / 'tests' / 'data' / 'trio-mission.yaml')
CONTROLS = ['--same-source', TRIO, '--fault-at', '10', '--quick', '--no-graph-check',
            '--cases', 'slow-follower', '--models', 'bernoulli', '--dropouts', '0,1',
            '--workers', '1', '--json']   # a second Dask worker adds its start-up CPU


@pytest.fixture(scope='module')
def controls_sweep(tmp_path_factory):
    """The slow follower at dropout 0 and 1 with both law controls at 0, flown once into a
    folder (conftest.py keeps this module on one worker): the JSON, stderr and the folder."""
    out = tmp_path_factory.mktemp('controls')
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = formation.main([*CONTROLS, '--out', str(out)])
    return code, json.loads(stdout.getvalue()), stderr.getvalue(), out


def test_the_controls_fly_beside_the_law_and_a_rerun_flies_nothing_again(controls_sweep, capsys):
    code, result, err, tmp_path = controls_sweep
    assert code in (0, 1)
    # the shipped law at dropout 0 and 1, each control at dropout 0 only
    assert [(r['case'], r['dropout']) for r in result['runs']] == [
        ('slow-follower', 0.0), ('slow-follower', 1.0)]
    assert sorted((r['law'], r['dropout']) for r in result['control_runs']) == [
        ('eq40-only', 0.0), ('no-eq40', 0.0)]
    [row] = result['law_controls']
    assert row['case'] == 'slow-follower' and row['model'] == 'bernoulli'
    rms = {k: row[k]['formation_error_rms_m'] for k in ('full', 'no-eq40', 'eq40-only',
                                                        'no-messages')}
    # each control flies another flight than the shipped law, and none is the ablation's
    assert len(set(rms.values())) == 4, rms
    assert row['holds'] in ('eq40', 'pace+brake', 'neither')
    rows = (tmp_path / 'runs.jsonl').read_text().splitlines()
    assert len(rows) == 4 and all(json.loads(r)['ok'] for r in rows)
    assert err.count('runs to fly') == 1
    md = (tmp_path / 'formation.md').read_text()
    assert 'Which part of the law holds the fleet' in md and '| slow-follower |' in md

    # the same command into the same folder: every run is in runs.jsonl, none flies again
    assert formation.main([*CONTROLS, '--out', str(tmp_path)]) in (0, 1)
    again_out, again_err = capsys.readouterr()
    again = json.loads(again_out)
    assert (tmp_path / 'runs.jsonl').read_text().splitlines() == rows
    assert 'runs to fly' not in again_err
    assert again['runs'] == result['runs'] and again['control_runs'] == result['control_runs']

    # another fault time is another run: the journal's rows do not stand in for it
    # one run: one worker (a second would only start and idle)
    assert formation.main([*CONTROLS, '--out', str(tmp_path), '--fault-at', '12',
                           '--laws', '', '--dropouts', '0', '--workers', '1']) in (0, 1)
    _, third_err = capsys.readouterr()
    assert '1 of 1 runs to fly' in third_err
    assert len((tmp_path / 'runs.jsonl').read_text().splitlines()) == 5


def test_a_law_override_reaches_the_consensus_and_the_shipped_law_is_the_default(controls_sweep):
    spec = formation.Spec('slow-follower', formation.Channel('bernoulli', 0.0), 1, TRIO,
                          fault_at=10.0)
    assert spec.consensus is None and spec.id == 'slow-follower_bernoulli_p0_s1'
    off = replace(spec, law='no-eq40')
    assert off.consensus == {'beta': 0.0, 'delta_c': 0.0} and off.id.endswith('_no-eq40')
    assert off.key() != spec.key()
    # both flown on the twin by the sweep (fly_one: these very specs) in the fixture
    _, result, _, _ = controls_sweep
    full = next(r for r in result['runs'] if r['dropout'] == 0.0)
    cut = next(r for r in result['control_runs'] if r['law'] == 'no-eq40')
    assert cut['formation_error_rms_m'] != full['formation_error_rms_m']


def test_generated_missions_are_seeded_valid_and_faulted():
    docs = [generated_document(1, i) for i in range(1, 6)]
    assert generated_document(1, 3) == docs[2]                   # the seed fixes the mission
    assert generated_document(2, 3) != docs[2]
    headings = set()
    for doc in docs:
        m = parse_mission(doc, source=doc['name'])             # the schema takes it
        assert len(m.faults) == 2 and len({f.vehicle for f in m.faults}) == 2
        assert all(f.kind in set(FaultKind) for f in m.faults)
        assert all(60.0 <= f.at <= 200.0 for f in m.faults)
        assert all(f.vehicle != 'auv0' for f in m.faults if f.kind is FaultKind.LOST)
        assert len(m.scenario.radii) >= 1
        slots = np.array([m.goal_of(k) for k in range(3)] + [v.start for v in m.vehicles])
        gaps = np.linalg.norm(slots[:, None] - m.scenario.centers[None], axis=-1)
        assert np.all(gaps > m.scenario.radii[None])          # no start or slot inside one
        d = np.subtract(m.goal, m.vehicles[0].start)
        headings.add(round(float(np.degrees(np.arctan2(d[1], d[0]))) % 360))
    assert len(headings) == 5                                  # each its own heading


def test_a_generated_mission_flies_on_the_twin_and_counts_from_its_first_fault():
    case = formation.generated_case(1, 2)
    spec = formation.Spec(case.name, formation.Channel('bernoulli', 0.0), 1, '')
    mission, doc, start, _ = formation.mission_of(spec)
    assert start == min(f['at'] for f in doc['faults'])
    assert formation.case_of(case.name).generated
    run = formation.fly_twin(spec)
    assert run.counted_from_s == start and np.isfinite(run.formation_error_rms_m)


def test_the_wide_area_case_flies_its_acoustic_channels_only():
    case = formation.CASES['wide-area']
    chans = formation.channels(formation.MODELS, [0.0, 1.0])
    assert {c.model for c in formation.case_channels(case, chans)} == {'acoustic'}
    m = load_mission(find_mission(case.mission))
    starts = np.array([v.start for v in m.vehicles])
    gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1)
    assert gaps[np.triu_indices(3, 1)].min() > m.comms.critical_range


@pytest.mark.parametrize('argv, names', [
    (['--laws', 'no-pace'], 'no-pace'),
    (['--generated', '0'], '--generated'),
    (['--generated-seed', '-1'], '--generated-seed'),
])
def test_bad_control_options_exit_2_with_one_line(argv, names, capsys):
    assert formation.main(argv) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == '' and len(lines) == 1 and names in lines[0]
