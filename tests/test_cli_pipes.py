"""Every console script that writes to stdout, with stdout a pipe whose reader is already gone
(``auv-mission --json | head -c 0``): it ends with its usual exit status, and stderr holds only
its own lines (no traceback, no "Exception ignored ... BrokenPipeError"). With stdout buffered,
as in a shell, the failing write is the exit-time flush (argparse's --help) or a spilling
buffer; with PYTHONUNBUFFERED it is the first print, in the middle of the work."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from test_bag_damage import write_odom_bag

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TINY = ROOT / 'tests' / 'data' / 'tiny-mission.yaml'


@pytest.fixture(scope='module')
def files(tmp_path_factory) -> dict[str, Path]:
    """A small recording auv-plot draws, and a campaign of 50 runs (listed, not flown)."""
    tmp = tmp_path_factory.mktemp('pipes')
    write_odom_bag(tmp / 'bag')
    campaign = tmp / 'campaign.yaml'
    campaign.write_text(yaml.safe_dump({'missions': [str(TINY)], 'seeds': {'count': 50}}))
    return {'bag': tmp / 'bag', 'campaign': campaign, 'figures': tmp / 'figures'}


# name -> (argv, with {bag}, {campaign}, {figures} filled in; the usual exit status)
CASES = {
    'plan-help': (['auv-plan', '--help'], 0),
    'plan': (['auv-plan', 'paper-free'], 0),
    'plan-json': (['auv-plan', 'paper-free', '--json'], 0),
    'bag-help': (['auv-bag', '--help'], 0),
    'bag-info': (['auv-bag', 'info', '{bag}'], 0),
    'bag-info-json': (['auv-bag', 'info', '{bag}', '--json'], 0),
    'plot-help': (['auv-plot', '--help'], 0),
    'plot': (['auv-plot', '{bag}', '--out', '{figures}', '--dpi', '20'], 0),
    'replay-help': (['auv-replay', '--help'], 0),
    'record-help': (['auv-record', '--help'], 0),
    'foxglove-help': (['auv-foxglove', '--help'], 0),
    'campaign-help': (['auv-campaign', '--help'], 0),
    'campaign-dry-run': (['auv-campaign', '{campaign}', '--dry-run'], 0),
    'bench-usage': (['auv-bench'], 2),
    'bench-help': (['auv-bench', '--help'], 0),
    'bench-suite-help': (['auv-bench', 'planners', '--help'], 0),
    'mission-help': (['auv-mission', '--help'], 0),
}


def into_closed_pipe(argv: list[str], *, buffered: bool, timeout: float = 60):
    """Run ``argv`` with stdout a pipe nobody reads; (exit status, stderr)."""
    env = dict(os.environ)
    env.pop('PYTHONUNBUFFERED', None)
    if not buffered:
        env['PYTHONUNBUFFERED'] = '1'
    proc = subprocess.Popen([str(BIN / argv[0]), *argv[1:]], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    proc.stdout.close()  # before the child's first write: it starts Python first
    proc.stdout = None
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise
    return proc.returncode, err


def cases():
    for case in CASES:
        # unbuffered, a --help proves nothing: argparse drops its own write error
        for buffered in (True,) if case.endswith('help') else (True, False):
            yield pytest.param(case, buffered,
                               id=f'{case}-{"buffered" if buffered else "unbuffered"}')


@pytest.mark.parametrize('case, buffered', list(cases()))
def test_a_closed_stdout_ends_quietly_with_the_usual_status(files, case, buffered):
    argv, status = CASES[case]
    code, err = into_closed_pipe([a.format(**files) for a in argv], buffered=buffered)
    assert code == status, err
    # what a tool says on stderr anyway (auv-plot's skipped figures) is its own lines only
    assert all(line.startswith(f'{argv[0]}: ') for line in err.splitlines()), err


def test_a_mission_into_a_closed_pipe_ends_quietly_with_its_status():
    code, err = into_closed_pipe(['auv-mission', str(TINY), '--until', '2', '--json'],
                                 buffered=True, timeout=120)
    assert code == 0, err[-2000:]
    assert 'Traceback' not in err and 'BrokenPipeError' not in err, err[-2000:]
