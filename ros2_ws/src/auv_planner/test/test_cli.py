"""auv-plan: exit codes, the JSON schema, and every bad scenario file case.

The JSON run is the real console script as a process (one JSON document on stdout, nothing
else); the others run its entry point in this process, as the console script runs it
(``entrypoints.run_here``; test_bad_options and test_cli_pipes run auv-plan's refusals and
output as processes too)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

AUV_PLAN = Path(sys.executable).parent / 'auv-plan'
GOOD = """\
name: t
bounds: {min: [0, 0, 0], max: [100, 100, 100]}
safety_distance: 2.0
obstacles:
  - {center: [50, 50, 50], radius: 10}
start: [10, 10, 10]
goal: [90, 90, 90]
"""


def run(*args, timeout=60):
    return subprocess.run([str(AUV_PLAN), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture
def run_in_process(monkeypatch, capfd):
    """``run_in_process(*args)``: ``auv-plan args`` in this process; exit status, stderr and
    stdout (``entrypoints.Outcome``)."""
    from entrypoints import run_here

    def call(*args):
        return run_here('auv-plan', [str(a) for a in args], monkeypatch=monkeypatch,
                        capfd=capfd)
    return call


def variant(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new)


# (case, file text, the key the message must name, a value it must show or None)
BAD = [
    ('missing key', variant('start: [10, 10, 10]\n', ''), 'start', None),
    ('unknown key', GOOD + 'speed: 3\n', 'speed', None),
    ('wrong type', variant('safety_distance: 2.0', 'safety_distance: two'), 'safety_distance',
     'two'),
    ('short vector', variant('goal: [90, 90, 90]', 'goal: [90, 90]'), 'goal', '[90, 90]'),
    ('non-finite', variant('radius: 10', 'radius: .nan'), 'obstacles[0].radius', 'nan'),
    ('infinite', variant('start: [10, 10, 10]', 'start: [10, .inf, 10]'), 'start[1]', 'inf'),
    ('inverted bounds', variant('max: [100, 100, 100]', 'max: [100, -5, 100]'), 'bounds.max[1]',
     '-5'),
    ('negative radius', variant('radius: 10', 'radius: -3'), 'obstacles[0].radius', '-3'),
    ('negative safety distance', variant('safety_distance: 2.0', 'safety_distance: -1'),
     'safety_distance', '-1'),
    ('start outside bounds', variant('start: [10, 10, 10]', 'start: [10, 10, 120]'), 'start',
     '120'),
    ('goal outside bounds', variant('goal: [90, 90, 90]', 'goal: [-1, 90, 90]'), 'goal', '-1'),
    ('start within safety distance', variant('start: [10, 10, 10]', 'start: [50, 50, 61]'),
     'start', '61'),
    ('goal inside obstacle', variant('goal: [90, 90, 90]', 'goal: [50, 50, 50]'), 'goal', '50'),
    ('not YAML', 'bounds: {min: [0, 0\n  - : ]]\n', 'file', None),
    ('not a mapping', '- 1\n- 2\n', 'file', None),
    ('empty', '', 'file', None),
    ('duplicate key', GOOD + 'start: [20, 20, 20]\n', 'start', None),
    ('obstacles not a list', variant('obstacles:\n  - {center: [50, 50, 50], radius: 10}\n',
                                     'obstacles: false\n'), 'obstacles', 'False'),
    ('alias bomb', 'a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a]\n'
     'c: &c [*b, *b, *b, *b, *b, *b, *b]\nd: [*c, *c, *c, *c, *c, *c, *c]\n', 'file', None),
]


@pytest.mark.parametrize(('case', 'text', 'key', 'value'), BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_exits_2_with_one_line_naming_the_key(tmp_path, run_in_process, case, text,
                                                           key, value):
    f = tmp_path / 'bad.yaml'
    f.write_text(text)
    r = run_in_process(f, '--json')
    assert r.returncode == 2, (case, r.stderr)
    assert r.stdout == ''
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert 'Traceback' not in r.stderr
    assert key in lines[0]
    if value is not None:
        assert value in lines[0]


def test_missing_file_exits_2(tmp_path, run_in_process):
    r = run_in_process(tmp_path / 'nope.yaml')
    assert (r.returncode, r.stdout) == (2, '')
    assert len(r.stderr.strip().splitlines()) == 1 and 'nope.yaml' in r.stderr


def test_bad_budget_exits_2_naming_the_setting(tmp_path, run_in_process):
    f = tmp_path / 'good.yaml'
    f.write_text(GOOD)
    r = run_in_process(f, '--population', '1')
    assert (r.returncode, r.stdout) == (2, '')
    assert 'population' in r.stderr and '1' in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_json_schema_and_plot(tmp_path):
    f = tmp_path / 'good.yaml'
    f.write_text(GOOD)
    png = tmp_path / 'p.png'
    r = run(f, '--json', '--seed', '3', '--algorithm', 'ga', '--plot', png)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)           # exactly one JSON document on stdout
    assert set(out) == {'algorithm', 'optimizer', 'seed', 'feasible', 'length', 'cost',
                        'clearance', 'time_s', 'evaluations', 'waypoints'}
    assert out['optimizer'] == 'ga (auv_planner 0.1.0)'
    assert out['algorithm'] == 'ga' and out['seed'] == 3 and out['feasible'] is True
    assert out['waypoints'][0] == [10, 10, 10] and out['waypoints'][-1] == [90, 90, 90]
    assert all(len(p) == 3 for p in out['waypoints'])
    assert out['clearance'] >= 2.0
    assert out['length'] >= 80 * 3 ** 0.5
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_no_feasible_path_exits_1(tmp_path, run_in_process):
    # a wall of spheres across the whole box between start and goal: no way through
    balls = ''.join(f'  - {{center: [{x}, {y}, 50], radius: 9}}\n'
                    for x in range(0, 101, 10) for y in range(0, 101, 10))
    f = tmp_path / 'wall.yaml'
    f.write_text('bounds: {min: [0, 0, 0], max: [100, 100, 100]}\nsafety_distance: 2\n'
                 f'obstacles:\n{balls}start: [50, 50, 10]\ngoal: [50, 50, 90]\n')
    r = run_in_process(f, '--json', '--iterations', '20')
    assert r.returncode == 1
    assert json.loads(r.stdout)['feasible'] is False
    assert 'no feasible path' in r.stderr
