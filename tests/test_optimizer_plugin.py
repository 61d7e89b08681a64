"""An outside package registers optimisers in ``auv_planner.optimizers`` and is planned and
flown with, with no change to this project's code.

The package is written into a temporary folder (a module and a ``.dist-info`` with its
``entry_points.txt``), which is put on ``PYTHONPATH`` of the processes started here only.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

DATA = Path(__file__).parent / 'data'
BIN = Path(sys.executable).parent

MODULE = '''
import numpy as np
from auv_planner.search import SearchResult


def random_search(fun, lower, upper, *, budget, population, rng, x0=None):
    """Uniform random search in batches of `population` rows, x0 evaluated first."""
    X = np.asarray(x0, dtype=float) if x0 is not None else np.empty((0, len(lower)))
    best_x, best_f, history, left = lower.copy(), np.inf, [], budget
    while left > 0:
        if not len(X):
            X = lower + rng.random((min(population, left), len(lower))) * (upper - lower)
        X = X[:left]
        f = fun(X)
        left -= len(X)
        i = int(np.argmin(f))
        if f[i] < best_f:
            best_x, best_f = X[i].copy(), float(f[i])
        history.append(best_f)
        X = X[:0]
    return SearchResult(x=best_x, fun=best_f, nfev=budget - left, nit=len(history),
                        history=np.asarray(history))


def raises(fun, lower, upper, **kw):
    raise RuntimeError('out of\\ncoffee')


def non_finite(fun, lower, upper, *, budget, population, rng, x0=None):
    fun(lower[None, :])
    return SearchResult(x=np.full(len(lower), np.nan), fun=0.0, nfev=1, nit=1,
                        history=np.zeros(1))


def greedy(fun, lower, upper, *, budget, population, rng, x0=None):
    X = lower + rng.random((budget + 1, len(lower))) * (upper - lower)
    f = fun(X)
    return SearchResult(x=X[int(np.argmin(f))], fun=float(f.min()), nfev=budget, nit=1,
                        history=np.asarray([f.min()]))
'''

ENTRY_POINTS = '''[auv_planner.optimizers]
theirs = theirs_opt:random_search
theirs-raises = theirs_opt:raises
theirs-nan = theirs_opt:non_finite
theirs-greedy = theirs_opt:greedy
'''


@pytest.fixture(scope='module')
def env(tmp_path_factory):
    """The environment of a process that sees the throw-away package ``auv-theirs 0.3``."""
    site = tmp_path_factory.mktemp('site')
    (site / 'theirs_opt.py').write_text(MODULE)
    info = site / 'auv_theirs-0.3.dist-info'
    info.mkdir()
    (info / 'METADATA').write_text('Metadata-Version: 2.1\nName: auv-theirs\nVersion: 0.3\n')
    (info / 'entry_points.txt').write_text(ENTRY_POINTS)
    (info / 'top_level.txt').write_text('theirs_opt\n')
    return {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(site), *filter(None, [os.environ.get('PYTHONPATH')])]),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def plan(env, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / 'auv-plan'), 'paper-moderate', '--json', *args],
                          capture_output=True, text=True, timeout=300, env=env, check=False)


def test_a_plugin_plans_a_path_and_is_named_with_its_distribution(env):
    out = plan(env, '--algorithm', 'theirs', '--seed', '4')
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout)
    assert result['algorithm'] == 'theirs'
    assert result['optimizer'] == 'theirs (auv-theirs 0.3)'
    assert result['feasible'] and result['evaluations'] <= 5000
    again = json.loads(plan(env, '--algorithm', 'theirs', '--seed', '4').stdout)
    assert again['waypoints'] == result['waypoints']        # the injected rng is its only one


@pytest.mark.parametrize(('name', 'says'), [
    ('theirs-raises', "optimizer 'theirs-raises' raised RuntimeError: out of coffee"),
    ('theirs-nan', "optimizer 'theirs-nan' returned x that is not a finite vector"),
    ('theirs-greedy', "optimizer 'theirs-greedy' evaluated 4501 rows, over its budget of 4500"),
])
def test_a_plugin_that_breaks_the_contract_is_one_line_naming_it_exit_1(env, name, says):
    out = plan(env, '--algorithm', name)
    assert out.returncode == 1
    assert out.stdout == ''
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('auv-plan: ' + says), out.stderr
    assert 'Traceback' not in out.stderr


def test_an_unknown_name_lists_the_registered_ones_plugins_included_exit_2(env):
    out = plan(env, '--algorithm', 'nope')
    assert out.returncode == 2
    line, = out.stderr.strip().splitlines()
    assert "'nope'" in line and 'theirs' in line and 'gwo' in line and 'pso-gwo' in line


def test_auv_mission_refuses_an_unknown_name_before_any_process_starts(env, tmp_path):
    out = subprocess.run([str(BIN / 'auv-mission'), str(DATA / 'tiny-mission.yaml'),
                          '--algorithm', 'nope', '--bag', str(tmp_path / 'b'), '--domain',
                          os.environ['ROS_DOMAIN_ID']],
                         capture_output=True, text=True, timeout=60, env=env, check=False)
    assert out.returncode == 2
    line, = out.stderr.strip().splitlines()
    assert line.startswith("auv-mission: --algorithm 'nope' is not a registered optimizer")
    assert 'theirs' in line
    assert not (tmp_path / 'b').exists() and not (tmp_path / '.b.logs').exists()


def test_a_whole_mission_flies_with_the_plugin(env, tmp_path):
    out = subprocess.run([str(BIN / 'auv-mission'), str(DATA / 'tiny-mission.yaml'),
                          '--algorithm', 'theirs', '--until', '5', '--json', '--domain',
                          os.environ['ROS_DOMAIN_ID']],
                         capture_output=True, text=True, timeout=300, env=env, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    summary = json.loads(out.stdout)
    assert summary['outcome'] == 'partial'
    assert summary['optimizer'] == 'theirs (auv-theirs 0.3)'
    assert summary['steps'] > 1
    assert all(v['path_length_planned_m'] > 0 for v in summary['vehicles'])
