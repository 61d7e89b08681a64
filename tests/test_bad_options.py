"""Every entry point refuses a bad option value before anything starts: exit status 2, exactly
one line on stderr, no traceback (README "Bad input").

The table covers every console script of ``ros2_ws/src/*/setup.py``; node entry points get a bad
``-p`` value, an unknown ``-p`` name and a missing ``--params-file`` (auv_common.node.run).
Every case runs in this process, the way the console script runs it (``sys.argv`` set, the
entry point's ``main()`` called, its return or ``SystemExit`` taken as the exit status, both
stderr file descriptors read); one case per entry point also runs as a real process, which
proves the same end to end (interpreter start-up and exit included). Each case must end within
seconds: a value refused only after a graph started would time out.
Cases another change still has to fix are ``xfail(strict=True)``, naming what is missing.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest
from entrypoints import BIN, Outcome, run_here

DATA = Path(__file__).parent / 'data'
TINY = str(DATA / 'tiny-mission.yaml')
NOPE = 'no-such-params.yaml'
#: Seconds a refusal may take (Python start-up and imports on a loaded 2-core machine).
LIMIT_S = 30


def xfail(reason: str):
    """A case that does not pass yet: it must start passing once ``reason`` is fixed."""
    return pytest.mark.xfail(strict=True, reason=reason)


def node_cases(tool: str, bad_value: tuple[str, ...] | None, *pre: str, marks=()) -> list:
    """The three ``--ros-args`` cases of a node entry point (``pre``: its own arguments;
    ``marks``: for the missing params file)."""
    cases = [pytest.param(tool, (*pre, '--ros-args', '-p', 'no_such_parameter:=1'),
                          id=f'{tool}-unknown-p'),
             pytest.param(tool, (*pre, '--ros-args', '--params-file', NOPE),
                          id=f'{tool}-missing-params-file', marks=marks)]
    if bad_value:
        cases.append(pytest.param(tool, (*pre, '--ros-args', *bad_value),
                                  id=f'{tool}-bad-p-value'))
    return cases


CASES = [
    # auv-mission (every option in-process: auv_bringup/test/test_mission_cli.py) and
    # ROS_DOMAIN_ID (below)
    *[pytest.param('auv-mission', (TINY, *a), id=f'mission{"".join(a)}') for a in [
        ('--seed', '-1'), ('--seed', 'abc'), ('--until', '-5'), ('--until', 'nan'),
        ('--timeout', '-1'), ('--timeout', '0'), ('--realtime', 'inf'),
        ('--model', 'carrier-pigeon'), ('--domain', '300'), ('--bag', str(DATA))]],
    pytest.param('auv-mission', ('no-such-mission',), id='mission-missing-file'),
    # auv-plan: every option
    *[pytest.param('auv-plan', ('paper-rich', *a), id=f'plan{"".join(a)}') for a in [
        ('--seed', '-1'), ('--seed', 'x'), ('--algorithm', 'pso'), ('--population', '3'),
        ('--iterations', '1'), ('--waypoints', '0'), ('--cost-mode', 'cheap'),
        ('--encoding', 'polar'), ('--plot', '/no/such/folder/p.png')]],
    pytest.param('auv-plan', ('no-such-scenario',), id='plan-missing-file'),
    # node entry points
    *node_cases('auv-planner', ('-p', 'algorithm:=pso')),
    *node_cases('auv-sim', ('-p', 'dt:=-1')),
    *node_cases('auv-clock', ('-p', 'dt:=0.0')),
    *node_cases('auv-controller', ('-p', 'switching:=maybe')),
    pytest.param('auv-controller', ('--ros-args', '-p', 'velocity_filter:=-1.0'),
                 id='auv-controller-bad-velocity-filter'),
    pytest.param('auv-controller', ('--ros-args', '-p', 'imu_steps:=0'),
                 id='auv-controller-bad-imu-steps'),
    *node_cases('auv-formation', ('-p', 'range:=-1.0')),
    *node_cases('auv-comms', ('-p', 'dropout:=2.0')),
    *node_cases('auv-vehicle', ('-r', '__ns:=/auv0', '-p', 'dt:=-1.0')),
    *node_cases('auv-nav', ('-p', 'nav_imu_rate:=3.0')),
    *node_cases('auv-scene', ('-p', 'period:=-1.0')),
    *node_cases('auv-foxglove', ('-p', 'max_rate:=-1.0')),
    pytest.param('auv-foxglove', ('--port', '70000'), id='foxglove-port'),
    # the bag tools
    *node_cases('auv-record', ('-p', 'flush_period:=-1.0')),
    pytest.param('auv-record', ('--max-bag-size', '-1'), id='record-max-bag-size'),
    pytest.param('auv-record', ('--compression', 'rar'), id='record-compression'),
    pytest.param('auv-replay', ('no-such-bag',), id='replay-missing-bag'),
    pytest.param('auv-replay', ('no-such-bag', '--rate', '-1'), id='replay-rate'),
    pytest.param('auv-replay', ('no-such-bag', '--ros-args', '--params-file', NOPE),
                 id='replay-missing-params-file'),
    pytest.param('auv-bag', ('info', 'no-such-bag'), id='bag-info-missing'),
    pytest.param('auv-bag', ('frobnicate',), id='bag-unknown-command'),
    pytest.param('auv-plot', ('no-such-bag',), id='plot-missing-bag'),
    pytest.param('auv-plot', ('no-such-bag', '--dpi', '-5'), id='plot-dpi'),
    # the rest
    pytest.param('auv-campaign', ('no-such-campaign.yaml', '--dry-run'),
                 id='campaign-missing-file'),
    pytest.param('auv-campaign', ('no-such-campaign.yaml', '--workers', '0'),
                 id='campaign-workers'),
    pytest.param('auv-bench', ('no-such-suite',), id='bench-unknown-suite'),
    pytest.param('auv-bench', ('planners', '--seeds', '-1'), id='bench-planners-seeds'),
]

#: The case of each entry point that also runs as a real process: for a node, the bad value,
#: which fails while its nodes are being built, the furthest a refusal gets.
END_TO_END = {
    'auv-mission': 'mission--seed-1', 'auv-plan': 'plan--waypoints0',
    **{tool: f'{tool}-bad-p-value' for tool in (
        'auv-planner', 'auv-sim', 'auv-clock', 'auv-controller', 'auv-formation', 'auv-comms',
        'auv-vehicle', 'auv-nav', 'auv-scene', 'auv-foxglove', 'auv-record')},
    'auv-replay': 'replay-missing-params-file', 'auv-bag': 'bag-info-missing',
    'auv-plot': 'plot-dpi', 'auv-campaign': 'campaign-missing-file',
    'auv-bench': 'bench-planners-seeds'}


def refuse(tool: str, args, env: dict | None = None) -> Outcome:
    """``tool args`` as a real process (``env`` on top of ours)."""
    r = subprocess.run([str(BIN / tool), *args], capture_output=True, text=True,
                       timeout=LIMIT_S, stdin=subprocess.DEVNULL,
                       env={**os.environ, **(env or {})})
    return Outcome(r.returncode, r.stderr, r.stdout)


@pytest.fixture
def refuse_here(monkeypatch, capfd):
    """``refuse_here(tool, args, env=None)``: ``tool args`` in this process, as its console
    script runs it (:func:`entrypoints.run_here`)."""
    def call(tool: str, args, env: dict | None = None) -> Outcome:
        return run_here(tool, args, monkeypatch=monkeypatch, capfd=capfd, env=env)
    return call


def assert_refused(r: Outcome) -> str:
    lines = r.stderr.splitlines()
    assert 'Traceback' not in r.stderr, r.stderr[-2000:]
    assert (r.returncode, len(lines)) == (2, 1), (r.returncode, r.stderr[-2000:])
    return lines[0]


def test_every_console_script_has_a_case_and_an_end_to_end_one():
    scripts = {p.name for p in entry_points(group='console_scripts')
               if p.value.startswith('auv_')}
    tools = {case.values[0] for case in CASES}
    ids = {case.id for case in CASES}
    assert scripts == tools == set(END_TO_END), (scripts ^ tools, tools ^ set(END_TO_END))
    assert set(END_TO_END.values()) <= ids, set(END_TO_END.values()) - ids


@pytest.mark.timeout(LIMIT_S)
@pytest.mark.parametrize(('tool', 'args'), CASES)
def test_a_bad_option_is_one_line_and_exit_2(tool, args, refuse_here):
    line = assert_refused(refuse_here(tool, args))
    assert line.startswith(tool), line


@pytest.mark.parametrize(('tool', 'args'), [case for case in CASES
                                            if END_TO_END[case.values[0]] == case.id])
def test_a_bad_option_is_one_line_and_exit_2_end_to_end(tool, args):
    line = assert_refused(refuse(tool, args))
    assert line.startswith(tool), line


@pytest.mark.timeout(LIMIT_S)
@pytest.mark.parametrize(('tool', 'args', 'named'), [
    ('auv-mission', (TINY, '--seed', '-1'), '--seed'),
    ('auv-mission', (TINY, '--until', 'nan'), '--until'),
    ('auv-plan', ('paper-rich', '--waypoints', '0'), '--waypoints'),
    ('auv-sim', ('--ros-args', '-p', 'no_such_parameter:=1'), 'no_such_parameter:=1'),
    ('auv-sim', ('--ros-args', '--params-file', NOPE), NOPE),
])
def test_the_line_names_the_option_as_typed_and_the_value(tool, args, named, refuse_here):
    line = assert_refused(refuse_here(tool, args))
    assert named in line and re.search(re.escape(args[-1]), line), line


@pytest.mark.timeout(LIMIT_S)
@pytest.mark.parametrize('value', ['abc', '300', '-1'])
def test_mission_refuses_a_bad_ros_domain_id(value, refuse_here):
    line = assert_refused(refuse_here('auv-mission', (TINY,), env={'ROS_DOMAIN_ID': value}))
    assert 'ROS_DOMAIN_ID' in line and value in line


def test_mission_refuses_a_bad_ros_domain_id_end_to_end():
    line = assert_refused(refuse('auv-mission', (TINY,), env={'ROS_DOMAIN_ID': 'abc'}))
    assert 'ROS_DOMAIN_ID' in line and 'abc' in line


@pytest.mark.timeout(LIMIT_S)
def test_mission_refuses_a_ros_domain_id_another_run_holds(refuse_here):
    """A sibling process (neither this one nor its parent) holds the domain's lock: one line,
    exit 2."""
    from auv_common.domain import VALID_IDS, allocate

    with allocate(start=VALID_IDS.index(101)) as free:      # a free id, then let it go
        domain_id = free.id
    holder = subprocess.Popen(
        [sys.executable, '-c', 'import sys, time\nfrom auv_common.domain import claim\n'
         f'd = claim({domain_id}); print("held", flush=True); time.sleep(60)'],
        stdout=subprocess.PIPE, text=True, env={**os.environ, 'ROS_DOMAIN_ID': ''})
    try:
        assert holder.stdout.readline().strip() == 'held'
        line = assert_refused(refuse_here('auv-mission', (TINY,),
                                          env={'ROS_DOMAIN_ID': str(domain_id)}))
        assert f'ROS_DOMAIN_ID={domain_id}' in line and 'in use' in line
    finally:
        holder.kill()
        holder.wait()
