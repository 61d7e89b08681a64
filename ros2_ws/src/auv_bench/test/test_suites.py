"""``auv-bench``'s dispatch: every listed suite is a module that answers ``--help`` with its own
usage, and a missing or unknown suite is one line and exit 2."""

import pytest

from auv_bench import SUITES, main


@pytest.mark.parametrize('suite', sorted(SUITES))
def test_every_listed_suite_answers_help_with_its_usage(capsys, suite):
    with pytest.raises(SystemExit) as exc:
        main([suite, '--help'])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith(f'usage: auv-bench {suite} ')


def test_the_list_names_every_suite(capsys):
    assert main(['--help']) == 0
    out = capsys.readouterr().out
    assert all(f'  {name} ' in out for name in SUITES)


@pytest.mark.parametrize('argv', [[], ['bogus']])
def test_no_suite_or_an_unknown_one_is_exit_2(capsys, argv):
    assert main(argv) == 2
    if argv:
        err = capsys.readouterr().err
        assert "unknown suite 'bogus'" in err and len(err.strip().splitlines()) == 1
