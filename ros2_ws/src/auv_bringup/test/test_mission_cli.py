"""auv-mission's arguments: bad values are one line naming the flag and the value, exit 2,
before anything starts."""

import pytest

from auv_bringup.mission import main, parse_args


@pytest.mark.parametrize('argv, expected', [
    (['--realtime', '0'], '--realtime RATE must be above 0 (got 0)'),
    (['--realtime', '-2'], '--realtime RATE must be above 0 (got -2)'),
    (['--dropout', '1.5'], '--dropout must be in [0, 1] (got 1.5)'),
    (['--vehicles-per-process', '0'], '--vehicles-per-process must be at least 1 (got 0)'),
    (['--realtime', 'inf'], '--realtime RATE must be finite (got inf)'),
    (['--seed', '-1'], '--seed must be in 0-4294967295 (got -1)'),
    (['--seed', '4294967296'], '--seed must be in 0-4294967295 (got 4294967296)'),
    (['--seed', 'abc'], "argument --seed: invalid int value: 'abc'"),
    (['--until', '-5'], '--until must be a finite number of seconds above 0 (got -5)'),
    (['--until', 'nan'], '--until must be a finite number of seconds above 0 (got nan)'),
    (['--until', 'inf'], '--until must be a finite number of seconds above 0 (got inf)'),
    (['--until', '0'], '--until must be a finite number of seconds above 0 (got 0)'),
    (['--timeout', '-1'], '--timeout must be a finite number of seconds above 0 (got -1)'),
    (['--timeout', '0'], '--timeout must be a finite number of seconds above 0 (got 0)'),
    (['--timeout', 'nan'], '--timeout must be a finite number of seconds above 0 (got nan)'),
    (['--dropout', 'nan'], '--dropout must be in [0, 1] (got nan)'),
    (['--dropout', '-0.1'], '--dropout must be in [0, 1] (got -0.1)'),
    (['--domain', '300'], '--domain must be in 0-101 or 215-232 (got 300)'),
    (['--foxglove', '70000'], '--foxglove port must be in 0-65535 (got 70000)'),
    (['--foxglove', '-1'], '--foxglove port must be in 0-65535 (got -1)'),
    (['--model', 'pigeon'], "argument --model: invalid choice: 'pigeon'"),
    (['--algorithm', 'pso'], "--algorithm 'pso' is not a registered optimizer (registered: "),
    (['--sched', 'fifo'], "argument --sched: invalid choice: 'fifo' (choose from 'batch', "
                          "'normal')"),
    (['--vehicles-per-process', 'x'], "argument --vehicles-per-process: invalid int value: "
                                      "'x'"),
    (['--no-such'], 'unrecognized arguments: --no-such'),
])
def test_bad_arguments_exit_2_with_one_line_naming_them(argv, expected, capsys):
    try:
        assert main(['paper-rich-same-source', *argv]) == 2
    except SystemExit as exc:                 # argparse's own refusals
        assert exc.code == 2
    err = capsys.readouterr().err
    if expected.startswith(('argument', 'unrecognized', '--algorithm')):
        assert err.startswith(f'auv-mission: {expected}') and err.count('\n') == 1, err
    else:
        assert err == f'auv-mission: {expected}\n'


@pytest.mark.parametrize('argv, realtime', [([], None), (['--realtime'], 1.0),
                                            (['--realtime', '8'], 8.0)])
def test_realtime_takes_an_optional_rate(argv, realtime):
    assert parse_args(['paper-rich-same-source', *argv]).realtime == realtime


def test_an_existing_bag_folder_is_refused(tmp_path, capsys):
    assert main(['paper-rich-same-source', '--bag', str(tmp_path)]) == 2
    assert capsys.readouterr().err == (f'auv-mission: --bag {tmp_path} exists already; '
                                       f'choose a new directory\n')


@pytest.mark.parametrize('value', ['abc', '300'])
def test_a_bad_ros_domain_id_is_refused_unless_domain_is_given(value, monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', value)
    assert main(['no-such-mission', '--domain', '5']) == 2
    assert 'ROS_DOMAIN_ID' not in capsys.readouterr().err   # --domain wins: env not read
    assert main(['paper-rich-same-source']) == 2
    assert capsys.readouterr().err == (f"auv-mission: ROS_DOMAIN_ID must be in 0-101 or "
                                       f"215-232 (got '{value}')\n")
