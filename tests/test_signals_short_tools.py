"""The short-lived tools end on a signal while at work with the shell's status, 130 for SIGINT
and 143 for SIGTERM, and no traceback (README "Exit codes"): ``auv-plan`` planning,
``auv-plot`` reading a recording, and ``auv-bench formation`` sweeping on its Dask cluster
(SIGINT, as Ctrl-C sends it; no Dask warning either).

Each child starts with SIGINT at its default disposition (a background job of a
non-interactive shell inherits it ignored, and Python then installs no KeyboardInterrupt
handler), and is signalled once at work: ``auv-plot`` once it prints progress,
``auv-plan`` (silent until it prints its path) once it has spent more CPU time than its
imports take, so the signal lands in the search, and the sweep once a Dask worker has (it is
flying a run).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rostools import start_until, stop_by_signal
from test_bag_damage import write_odom_bag

from auv_common.process import descendants

BIN = Path(sys.executable).parent
#: CPU seconds after which auv-plan is in its search (its imports take about 0.7 s here).
PLANNING_CPU_S = 2.5
#: CPU seconds after which a sweep's Dask worker is flying (its start-up takes about 2 s here).
WORKER_CPU_S = 5.0
#: Odometry messages of the recording auv-plot reads (a few seconds of reading: it says so).
PLOT_MESSAGES = 40_000


def default_sigint() -> None:
    """In the child before exec: SIGINT at its default (see the module docstring)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (0 once it is gone)."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_auv_plan_ends_on_a_signal_while_planning(sig):
    proc = subprocess.Popen([str(BIN / 'auv-plan'), 'paper-rich', '--iterations', '1000000'],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    try:
        while proc.poll() is None and cpu_seconds(proc.pid) < PLANNING_CPU_S:
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read()[-2000:]   # still planning
    except BaseException:
        proc.kill()
        raise
    err = stop_by_signal(proc, sig, [])
    assert len(err.strip().splitlines()) <= 1, err


@pytest.fixture(scope='module')
def long_recording(tmp_path_factory) -> Path:
    """A recording of one vehicle's odometry that auv-plot takes seconds to read."""
    bag = tmp_path_factory.mktemp('plot') / 'bag'
    write_odom_bag(bag, n=PLOT_MESSAGES, chunk=PLOT_MESSAGES, step_m=0.01)
    return bag


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT], ids=['SIGTERM', 'SIGINT'])
def test_auv_plot_ends_on_a_signal_while_reading(long_recording, tmp_path, sig):
    proc, seen = start_until([str(BIN / 'auv-plot'), str(long_recording), '--out',
                              str(tmp_path / 'figures')], 'auv-plot: ', 120,
                             stdout=subprocess.DEVNULL, preexec_fn=default_sigint)
    err = stop_by_signal(proc, sig, seen)
    assert err.strip().splitlines()[-1].startswith('auv-plot: ')


@pytest.mark.ros
def test_the_formation_sweep_ends_on_sigint_without_dask_warnings(tmp_path):
    argv = [str(BIN / 'auv-bench'), 'formation', '--quick', '--cases', 'slow-follower',
            '--models', 'bernoulli', '--dropouts', '0,0.5,1', '--laws', '',
            '--no-graph-check', '--workers', '2', '--out', str(tmp_path / 'out')]
    proc, seen = start_until(argv, 'runs to fly', 120, stdout=subprocess.DEVNULL,
                             preexec_fn=default_sigint)
    try:   # at work: a Dask worker has spent more CPU time than its start-up takes
        while proc.poll() is None and max(
                (cpu_seconds(p) for p in descendants(proc.pid)), default=0.0) < WORKER_CPU_S:
            time.sleep(0.2)
        assert proc.poll() is None, proc.stderr.read()[-2000:]
    except BaseException:
        proc.kill()
        raise
    err = stop_by_signal(proc, signal.SIGINT, seen)
    lines = err.strip().splitlines()
    assert lines[-1] == 'auv-bench formation: interrupted', err[-2000:]
    # what the sweep printed: its plan and a line per finished run, nothing from Dask
    assert all(line.startswith(('auv-bench formation: ', '[')) for line in lines), err[-2000:]
