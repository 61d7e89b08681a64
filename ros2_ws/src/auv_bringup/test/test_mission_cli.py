"""auv-mission's arguments: bad values are one line naming the flag and the value, exit 2,
before anything starts."""

import pytest

from auv_bringup.mission import main, parse_args


@pytest.mark.parametrize('argv, expected', [
    (['--realtime', '0'], '--realtime RATE must be above 0 (got 0)'),
    (['--realtime', '-2'], '--realtime RATE must be above 0 (got -2)'),
    (['--dropout', '1.5'], '--dropout must be in [0, 1] (got 1.5)'),
    (['--vehicles-per-process', '0'], '--vehicles-per-process must be at least 1 (got 0)'),
])
def test_bad_arguments_exit_2_with_one_line_naming_them(argv, expected, capsys):
    assert main(['paper-rich-same-source', *argv]) == 2
    err = capsys.readouterr().err
    assert err == f'auv-mission: {expected}\n'


@pytest.mark.parametrize('argv, realtime', [([], None), (['--realtime'], 1.0),
                                            (['--realtime', '8'], 8.0)])
def test_realtime_takes_an_optional_rate(argv, realtime):
    assert parse_args(['paper-rich-same-source', *argv]).realtime == realtime
