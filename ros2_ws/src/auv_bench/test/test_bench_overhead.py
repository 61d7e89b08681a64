"""auv-bench overhead's pieces that need no graph: which profile each run gets, the paired
saving, failures kept with their reason, and bad options."""

import stat
import sys

import pytest

from auv_bench import overhead
from auv_common.dds import PROFILE_VARIABLES


def run(wall, flight, ok=True, reason='stopped', cpu=None):
    return {'ok': ok, 'reason': reason, 'wall_s': wall, 'cpu_s': 2 * wall if cpu is None else cpu,
            'flight_s': flight, 'rest_s': wall - flight, 'rtf': 30.0 / flight, 'steps': 301}


@pytest.fixture
def fake_mission(tmp_path, monkeypatch):
    """An auv-mission that says, as its summary's reason, which profiles file it was given."""
    exe = tmp_path / 'auv-mission'
    exe.write_text(f'#!{sys.executable}\n'
                   'import json, os\n'
                   f'names = {list(PROFILE_VARIABLES)!r}\n'
                   "given = [os.environ[v] for v in names if v in os.environ]\n"
                   "given += [f'AUV_ZYGOTE={os.environ[\"AUV_ZYGOTE\"]}'] "
                   "if 'AUV_ZYGOTE' in os.environ else []\n"
                   "print(json.dumps({'outcome': 'partial', 'reason': repr(given), "
                   "'sim_time_s': 30.0, 'real_time_factor': 20.0, 'steps': 301}))\n")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setattr(overhead, 'find_executable', lambda name: str(exe))
    for v in PROFILE_VARIABLES:
        monkeypatch.setenv(v, '/somewhere/else.xml')   # a shell's own must not leak in
    monkeypatch.delenv('AUV_ZYGOTE', raising=False)
    return exe


def test_ours_leaves_the_profile_to_the_run_and_the_control_names_its_own(fake_mission,
                                                                          tmp_path):
    ours = overhead.fly('m', 30.0, 1, tmp_path / 'b1', None)
    control_file = tmp_path / 'control.xml'
    control = overhead.fly('m', 30.0, 1, tmp_path / 'b2', control_file)
    assert ours['ok'] and ours['reason'] == '[]'
    assert control['ok'] and control['reason'] == repr([str(control_file)])
    assert ours['flight_s'] == pytest.approx(1.5)
    assert ours['rest_s'] == pytest.approx(ours['wall_s'] - 1.5)
    assert ours['cpu_s'] > 0                   # the stand-in's own interpreter, at least
    execd = overhead.fly('m', 30.0, 1, tmp_path / 'b3', None, overhead.ENV_CONTROLS['zygote'])
    assert execd['ok'] and execd['reason'] == repr(['AUV_ZYGOTE=0'])


@pytest.mark.parametrize('name', ['heartbeat', 'announcement'])
def test_each_control_profile_is_ours_but_for_one_element_at_fast_dds_s_default(name):
    import difflib
    import re
    import xml.dom.minidom

    from auv_common.dds import FASTDDS_PROFILE

    element, default = overhead.CONTROLS[name]
    ours, control = FASTDDS_PROFILE.read_text(), overhead.control_profile(name)
    assert default in control and default not in ours
    changed = [d for d in difflib.ndiff(ours.splitlines(), control.splitlines())
               if d[:1] in '+-']
    assert changed and all(re.search(rf'{element}|<sec>|<nanosec>', d) for d in changed)
    xml.dom.minidom.parseString(control)                 # still a profile Fast DDS can read
    # the other control's element is ours, untouched
    other = next(e for k, (e, _) in overhead.CONTROLS.items() if k != name)
    assert re.findall(rf'<{other}>.*?</{other}>', control, re.S) == \
        re.findall(rf'<{other}>.*?</{other}>', ours, re.S) != []


def test_a_run_that_never_ticked_twice_is_a_failure_not_a_crash(tmp_path, monkeypatch):
    exe = tmp_path / 'auv-mission'
    exe.write_text(f'#!{sys.executable}\nimport json, sys\n'
                   "print(json.dumps({'outcome': 'failed', 'reason': 'clock died', "
                   "'sim_time_s': 0.0, 'real_time_factor': None, 'steps': 1}))\nsys.exit(1)\n")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setattr(overhead, 'find_executable', lambda name: str(exe))
    r = overhead.fly('m', 30.0, 1, tmp_path / 'b', None)
    assert not r['ok'] and r['reason'] == 'clock died'


def test_the_saving_is_the_median_of_paired_rounds_and_failures_keep_their_reason():
    rounds = [{'ours': run(10.0, 1.0), 'heartbeat': run(13.0, 1.1),
               'announcement': run(11.0, 1.0), 'zygote': run(10.0, 1.0, cpu=24.0)},
              {'ours': run(11.0, 1.2), 'heartbeat': run(12.0, 1.0),
               'announcement': run(13.0, 1.0), 'zygote': run(11.0, 1.2, cpu=25.0)},
              {'ours': run(10.5, 1.0), 'heartbeat': run(99.0, 1.0, ok=False, reason='exit 1: x'),
               'announcement': run(10.0, 1.0), 'zygote': run(10.5, 1.0, cpu=21.0)},
              {'ours': run(9.0, 0.9), 'heartbeat': run(14.0, 1.0),
               'announcement': run(12.0, 1.0), 'zygote': run(9.0, 0.9, cpu=22.0)}]
    result = overhead.combine(rounds)
    assert result['saving_s']['heartbeat'] == {'median': 3.0, 'min': 1.0, 'max': 5.0, 'pairs': 3}
    assert result['saving_s']['announcement'] == {'median': 1.5, 'min': -0.5, 'max': 3.0,
                                                  'pairs': 4}
    assert result['heartbeat']['failed'] == 1 and result['heartbeat']['reasons'] == ['exit 1: x']
    assert result['heartbeat']['wall_s']['max'] == 14.0         # the failed run is left out
    assert result['ours']['wall_s']['n'] == 4
    text = overhead.markdown(result, 'm', 30.0)
    assert ('our heartbeatPeriod saves 3.00 s per run (median of 3 paired rounds, 1.00 to '
            '5.00 s)') in text
    assert ('our leaseAnnouncement saves 1.50 s per run (median of 4 paired rounds, -0.50 to '
            '3.00 s)') in text
    # the zygote's saving is CPU: 24 - 20, 25 - 22, 21 - 21, 22 - 18
    assert result['saving_cpu_s']['zygote'] == {'median': 3.5, 'min': 0.0, 'max': 4.0,
                                                'pairs': 4}
    assert ('our zygote saves 0.00 s per run (median of 4 paired rounds, 0.00 to 0.00 s); '
            'CPU 3.50 s (0.00 to 4.00 s)') in text
    assert "| control: every child exec'd (AUV_ZYGOTE=0) |" in text
    assert 'heartbeat failed: exit 1: x' in text
    # the rows name the periods each profile sets
    assert '| ours (heartbeatPeriod 0.1 s, leaseAnnouncement 0.5 s, zygote) |' in text
    assert "| control: leaseAnnouncement at Fast DDS's 3 s |" in text


def test_a_run_without_a_summary_is_a_failure_with_its_last_words(tmp_path, monkeypatch):
    exe = tmp_path / 'auv-mission'
    exe.write_text(f'#!{sys.executable}\nimport sys\nprint("mission: bad key", '
                   'file=sys.stderr)\nsys.exit(2)\n')
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setattr(overhead, 'find_executable', lambda name: str(exe))
    r = overhead.fly('m', 30.0, 1, tmp_path / 'b', None)
    assert not r['ok'] and r['reason'] == 'exit 2: mission: bad key'


@pytest.mark.parametrize('argv, says', [(['--repeat', '0'], '--repeat must be at least 1 (got 0)'),
                                        (['--fleet', '-2'], '--fleet must be 0 or more'),
                                        (['--until', '0'], '--until must be positive')])
def test_bad_options_get_the_usage_and_one_line(capsys, argv, says):
    with pytest.raises(SystemExit) as exc:
        overhead.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert says in err and 'Traceback' not in err
