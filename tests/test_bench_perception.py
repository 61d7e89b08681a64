"""``auv-bench perception`` in process: a short run reports every figure, the control holds, and
bad options are one line with exit 2."""

from __future__ import annotations

import json

import pytest

from auv_bench import perception


def test_two_seeds_report_every_figure_and_the_control(capsys, tmp_path):
    code = perception.main(['--seeds', '2', '--duration', '120', '--json',
                            '--out', str(tmp_path)])
    out = capsys.readouterr()
    r = json.loads(out.out)
    assert code in (0, 1)
    assert code == (0 if all(t['ok'] for t in r['targets']) else 1)
    assert r['seeds'] == 2 and r['vehicle_hours'] == pytest.approx(2 * 2 * 120 / 3600)
    assert r['visible'] > 0 and 0 <= r['confirmed_in_3'] <= r['visible']
    assert sum(v for v, _ in r['by_kind'].values()) == r['visible']
    assert r['position_samples_60'] > 0 and r['position_rms_60_m'] < 5.0
    assert r['velocity_samples'] > 0 and r['velocity_rms_m_s'] < 1.0
    assert r['control_obstacle_tracks'] == 0            # detection probability 0
    assert [t['name'] for t in r['targets']][-1].startswith('control')
    assert len(r['commit']) >= 7 and r['date'][:2] == '20'
    assert '[bench perception] seed 2/2' in out.err
    assert json.loads((tmp_path / 'perception.json').read_text())['visible'] == r['visible']
    assert '| visible obstacles confirmed within 3 pings |' in (
        tmp_path / 'perception.md').read_text()


def test_the_same_seed_gives_the_same_figures():
    a = perception.run(1, 90.0)
    b = perception.run(1, 90.0)
    assert a == b


def exit_code(argv: list[str]) -> int:
    """perception.main's status, whether it returns it or argparse exits with it."""
    try:
        return perception.main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


@pytest.mark.parametrize('argv, key', [(['--seeds', '0'], '--seeds'),
                                       (['--seeds', 'x'], '--seeds'),
                                       (['--duration', '10'], '--duration'),
                                       (['--bogus'], '--bogus')])
def test_bad_options_are_one_line_and_exit_2(capsys, argv, key):
    assert exit_code(argv) == 2
    err = capsys.readouterr().err
    assert key in err and len(err.strip().splitlines()) == 1 and 'Traceback' not in err
