"""auv-bench soak in small: the growth arithmetic on synthetic samples, the monitor's budget,
the derived mission, and one short real run (the tiny mission, about 64 simulated seconds) for
the table, the JSON and the message check. The real soak is a benchmark, not a test."""

import json
from pathlib import Path

import numpy as np
import pytest

from auv_bench import soak
from auv_planner.mission import load_mission
from auv_planner.validate import read_yaml

REPO = Path(__file__).resolve().parents[4]
TINY = REPO / 'tests' / 'data' / 'tiny-mission.yaml'


def synthetic(total_s: float = 100.0, monitor=lambda t: t / 10 * (1 << 20)):
    """Samples of three processes over a flight from wall 10 s to 20 s (the clock's life),
    simulated time running at 10x; a start-up sample before and a summary sample after.
    ``monitor(t)``: what auv-mission holds above 100 MiB at simulated time t (default: 1 MiB
    more per 10 simulated seconds)."""
    rows, progress = [], []
    for w in np.arange(8.0, 22.01, 0.25):
        t = (w - 10.0) * 10.0
        flying = 10.0 <= w <= 20.0
        if flying:
            rows.append((w, 'auv-clock', 'auv-clock', 1, 50 << 20))
        rows.append((w, 'auv1/auv-sim', 'auv-sim', 2, 80 << 20))          # flat
        # during the flight, monitor(t) above 100 MiB; huge outside it
        rss = (100 << 20) + int(monitor(max(0.0, min(t, total_s)))) if flying else 900 << 20
        rows.append((w, 'auv-mission', 'auv-mission', 3, rss))
        if flying and int(w * 4) % 20 == 0:
            progress.append((w, t))
    return rows, progress


def test_growth_compares_the_first_and_last_tenth_of_the_flight():
    rows, progress = synthetic()
    g = soak.growth(rows, progress, 100.0)
    assert set(g) == {'auv-clock', 'auv1/auv-sim', 'auv-mission'}
    sim = g['auv1/auv-sim']
    assert sim['growth_pct'] == 0.0 and sim['entry_point'] == 'auv-sim'
    mon = g['auv-mission']
    # first tenth: t = 2.5, 5, 7.5, 10 (t = 0 is the clock's start, not in); last: t = 90,
    # 92.5, ..., 100; RSS = 100 MiB + t / 10 MiB: medians at t = 6.25 and 95
    assert (mon['samples_first'], mon['samples_last']) == (4, 5)
    assert mon['t_first'] == pytest.approx(6.25) and mon['t_last'] == pytest.approx(95.0)
    # the middle tenth, [45, 55]: t = 45, 47.5, ..., 55, median 50
    assert mon['samples_mid'] == 5 and mon['t_mid'] == pytest.approx(50.0)
    assert mon['rss_mid'] == pytest.approx((100 + 5.0) * 2**20, abs=1024)
    first, last = (100 + 0.625) * 2**20, (100 + 9.5) * 2**20
    assert mon['rss_first'] == pytest.approx(first, abs=1024)
    assert mon['rss_last'] == pytest.approx(last, abs=1024)
    # and the start-up and summary samples (900 MiB) were left out
    assert mon['growth_pct'] == pytest.approx(100 * (last - first) / first, rel=1e-3)


def test_a_flight_too_short_for_the_interval_is_named_with_the_fix():
    rows, progress = synthetic()
    # every 2 s of wall over a 10 s flight: some tenths of it hold no sample
    coarse = [r for r in rows if r[0] % 2.0 == 0.0]
    run = {'summary': {'sim_time_s': 100.0, 'outcome': 'completed'}, 'samples': coarse,
           'progress': progress, 'returncode': 0, 'wall_s': 14.0, 'interval_s': 2.0}
    report = soak.analyse(run, load_mission(TINY), None)
    assert report['flight_wall_s'] == pytest.approx(10.0)
    assert report['undersampled'] == ['auv-clock', 'auv-mission', 'auv1/auv-sim']
    hint = soak.sampling_hint(report)
    assert 'auv-clock, auv-mission, auv1/auv-sim' in hint and '1.000 s' in hint
    assert '--interval 0.2 ' in hint
    assert f'Too few samples: {hint}.' in soak.markdown(report)
    # the fine samples leave nothing to say
    fine = soak.analyse({**run, 'samples': rows, 'interval_s': 0.25}, load_mission(TINY), None)
    assert fine['undersampled'] == [] and soak.sampling_hint(fine) is None
    assert 'Too few samples' not in soak.markdown(fine)


def monitor_verdict(monitor) -> tuple[bool, dict]:
    rows, progress = synthetic(monitor=monitor)
    run = {'summary': {'sim_time_s': 100.0, 'outcome': 'completed'}, 'samples': rows,
           'progress': progress, 'returncode': 0, 'wall_s': 14.0, 'interval_s': 0.25}
    report = soak.analyse(run, load_mission(TINY), None)
    target, = (t for t in report['targets'] if t['what'].startswith('auv-mission (monitor)'))
    return target['ok'], report['monitor']


def test_the_monitor_is_held_to_its_budget_over_the_second_half_of_the_flight():
    # a warm-up of 2 MiB in the first half, then flat: within budget from the middle on,
    # though the first-to-last figure (reported beside it) is far over it
    ok, mon = monitor_verdict(lambda t: (2 << 20) * (t >= 20))
    assert ok and mon['rss_growth_bytes'] == 0
    assert mon['rss_growth_from_first_bytes'] == 2 << 20 > mon['allowance_bytes']
    # what the tables cost, 2 x 4 float64 per vehicle and step (2 vehicles, dt 0.1 s): within
    ok, mon = monitor_verdict(lambda t: 128 * t / 0.1)
    assert ok and mon['step_a'] == 500 and mon['step_b'] == 950, mon
    # a leak through the second half, 4 kB a step (more than the chunk of slack per table
    # over these 450 steps): over
    ok, mon = monitor_verdict(lambda t: 4096 * t / 0.1)
    assert not ok and mon['rss_bytes_per_step'] == pytest.approx(4096, rel=0.01)


def test_sim_time_is_nan_outside_the_flight_and_monotonic_inside():
    walls = np.array([5.0, 10.0, 12.5, 15.0, 20.0, 25.0])
    t = soak.sim_times(walls, (10.0, 20.0), [(12.0, 30.0), (16.0, 50.0), (18.0, 40.0)], 100.0)
    assert np.isnan(t[0]) and np.isnan(t[-1])
    assert t[1] == 0.0 and t[4] == 100.0
    assert np.all(np.diff(t[1:5]) >= 0)               # a stale progress line cannot go back


def test_monitor_budget_is_its_stated_storage_and_the_fill_agrees():
    # the stated cost is per step whatever the window: one vehicle's needs no long fill
    one = soak.monitor_budget(1, 100_000_000, 0, 1)
    three = soak.monitor_budget(3, 100_000_000, 100, 9000)
    assert one['bytes_per_step'] == 64 and three['bytes_per_step'] == 192
    # the fill allocates two 4096-step chunks per table in the window: the statement holds
    chunk = 4096 * 4 * 8
    assert three['python_bytes'] == pytest.approx(6 * 2 * chunk, rel=0.05)
    assert three['python_bytes'] <= three['allowance_bytes']
    assert three['fill_rss_bytes'] <= 1.1 * three['allowance_bytes']


def test_the_soak_mission_is_slower_longer_and_without_faults(tmp_path):
    base = read_yaml(TINY)
    base['faults'] = [{'vehicle': 'auv1', 'at': 20.0, 'kind': 'lost'}]
    src = tmp_path / 'with-faults.yaml'
    src.write_text(json.dumps(base))
    path = soak.soak_mission(src, tmp_path, slow=3.0)
    m, original = load_mission(path), load_mission(TINY)
    assert m.formation.speed == pytest.approx(original.formation.speed / 3)
    assert m.timing.max_time == pytest.approx(original.timing.max_time * 3)
    assert m.faults == () and m.names == original.names
    assert m.comms == original.comms and m.current == original.current


def test_labels_from_command_lines():
    py = '/venv/bin/python3'
    assert soak.label_of([py, '/venv/bin/auv-sim', '--ros-args', '--params-file', 'p.yaml',
                          '-r', '__ns:=/auv1', '-r', '__node:=sim']) == ('auv1/auv-sim',
                                                                          'auv-sim')
    assert soak.label_of([py, '/venv/bin/auv-record', '--output', 'bag']) == ('auv-record',
                                                                              'auv-record')


def test_lost_messages_counts_every_kind_of_loss():
    ok = {'expected': 10, 'recorded': 10, 'stamps': 10, 'missing': 0, 'extra': 0,
          'duplicates': 0}
    assert soak.lost_messages({'/a': ok}) == 0
    assert soak.lost_messages({'/a': {**ok, 'recorded': 9, 'stamps': 9, 'missing': 1}}) == 2
    assert soak.lost_messages({'/a': {**ok, 'duplicates': 1}}) == 1
    assert soak.lost_messages({'/rx': {**ok, 'recorded': 3, 'unit': 'verdicts'}}) == 0


def test_fly_reads_every_progress_line_and_the_summary(tmp_path, monkeypatch):
    """A stand-in auv-mission writing 2000 progress lines to stderr and its summary to stdout:
    the progress reader sees every line (communicate() once read stderr too and took some)."""
    fake = tmp_path / 'auv-mission'
    fake.write_text('#!/usr/bin/env python3\nimport sys\n'
                    'for k in range(2000):\n    print(f"t= {k}.5 s", file=sys.stderr)\n'
                    'print(\'{"sim_time_s": 7.0}\')\n')
    fake.chmod(0o755)
    monkeypatch.setattr(soak, 'find_executable', lambda name: str(fake))
    run = soak.fly(tmp_path / 'm.yaml', tmp_path / 'bag', interval=0.01, timeout=30)
    assert run['returncode'] == 0 and run['summary'] == {'sim_time_s': 7.0}
    assert [t for _, t in run['progress']] == [k + 0.5 for k in range(2000)]
    assert run['stderr_tail'].splitlines()[-1] == 't= 1999.5 s'


@pytest.mark.ros
def test_a_short_soak_prints_the_table_and_json(tmp_path, capsys):
    out = tmp_path / 'soak'
    # the whole tiny mission, flown at half its speed for twice its time (about 130 simulated
    # s): a run cut short with --until can end before the launcher has seen the clock's node,
    # which it takes for a death. It flies in about two wall seconds, so it is sampled every
    # 20 ms for several samples in each tenth of the flight (0.25 s left windows empty).
    rc = soak.main(['--mission', str(TINY), '--slow', '2', '--interval', '0.02', '--json',
                    '--out', str(out)])
    report = json.loads(capsys.readouterr().out)
    end = report['end_step']
    assert report['outcome'] == 'completed' and report['last_step'] == end
    assert end == round(report['sim_time_s'] / load_mission(TINY).timing.dt)
    labels = set(report['processes'])
    assert {'auv-mission', 'auv-comms', 'auv-record', 'auv-clock'} <= labels
    # each vehicle's three nodes in one process (the default), measured as one
    assert {f'{n}/auv-vehicle' for n in ('auv0', 'auv1')} <= labels
    assert report['foreign_children'] == 0
    msgs = report['messages']
    for n in ('auv0', 'auv1'):
        for t in soak.PER_STEP:
            assert msgs[f'/{n}/{t}']['expected'] == msgs[f'/{n}/{t}']['recorded'] == end + 1
    assert msgs['/clock']['expected'] == msgs['/clock']['recorded'] == end
    assert report['messages_lost'] == 0
    # every process has both windows sampled, so every growth figure is a measurement
    assert report['undersampled'] == [] and report['flight_wall_s'] > 0
    for label in labels - {'auv-mission'}:
        p = report['processes'][label]
        assert p['samples_first'] >= 1 and p['samples_last'] >= 1, label
        assert p['rss_first'] > 0 and p['rss_last'] > 0 and 'growth_pct' in p, label
    assert 'monitor' in report and report['monitor']['bytes_per_step'] > 0
    what = {t['what'] for t in report['targets']}
    assert 'messages lost by the recorder' in what
    assert any(w.startswith('auv0/auv-vehicle: RSS growth') for w in what)
    assert rc == (0 if all(t['ok'] for t in report['targets']) else 1)
    table = (out / 'soak.md').read_text()
    assert '| auv0/auv-vehicle |' in table and 'Messages lost by the recorder: 0.' in table
    assert json.loads((out / 'soak.json').read_text())['last_step'] == end
