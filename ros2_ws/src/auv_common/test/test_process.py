"""The supervisor stops children tier by tier and leaves no orphans, not even when killed."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from auv_common.process import Supervisor, SupervisorError, cpus_of, policy_of, set_policy


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purposes
    with open(f'/proc/{pid}/stat') as f:
        return f.read().split()[2] != 'Z'


def wait_for(predicate, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def test_a_child_that_exits_unasked_is_reported_with_its_output(tmp_path):
    sup = Supervisor(tmp_path)
    a = sup.start('a', 'sleep', ['60'])
    b = sup.start('b', 'sh', ['-c', 'echo hello; exit 3'])
    b.proc.wait(5)
    assert sup.dead() == [b] and b.returncode == 3 and 'hello' in b.tail()
    sup.stop(grace=2.0)
    assert a.returncode is not None and not alive(a.proc.pid)
    assert sup.dead() == [b]          # a was asked to stop: not a death


def test_stop_signals_each_tier_only_after_the_previous_one_has_exited(tmp_path):
    """Each child appends its label to one file when SIGINT reaches it, lingers 0.3 s, exits:
    with tiers stopped in order, the file lists the labels by tier."""
    log = tmp_path / 'order.txt'
    script = (f'trap \'echo $0 >> {log}; sleep 0.3; exit 0\' INT; touch {tmp_path}/$0.ready; '
              'while :; do sleep 0.05; done')
    sup = Supervisor(tmp_path)
    labels = (('late', 2), ('first', 0), ('middle', 1))
    for label, tier in labels:
        sup.start(label, 'sh', ['-c', script, label], stop_order=tier)
    assert wait_for(lambda: all((tmp_path / f'{n}.ready').exists() for n, _ in labels))
    sup.stop(grace=5.0)
    assert log.read_text().split() == ['first', 'middle', 'late']
    assert all(c.returncode == 0 for c in sup.children)


def test_children_die_with_a_killed_supervisor(tmp_path):
    script = textwrap.dedent(f'''
        import sys, time
        from pathlib import Path
        from auv_common.process import Supervisor
        sup = Supervisor(Path({str(tmp_path)!r}))
        c = sup.start('sleeper', 'sleep', ['300'])
        print(c.proc.pid, flush=True)
        time.sleep(300)
    ''')
    parent = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE, text=True)
    child_pid = int(parent.stdout.readline())
    assert alive(child_pid)
    parent.send_signal(signal.SIGKILL)
    parent.wait(5)
    assert wait_for(lambda: not alive(child_pid)), 'the child outlived its supervisor'


def test_children_run_under_the_policy_asked_for(tmp_path):
    """Batch by default (module docstring), normal when asked, whatever the parent's own."""
    own = os.sched_getscheduler(0), os.sched_getparam(0)
    assert set_policy('batch')                 # the parent's policy must not leak into them
    try:
        normal = Supervisor(tmp_path / 'n', sched='normal').start('n', 'sleep', ['30'])
    finally:
        os.sched_setscheduler(0, *own)
    assert set_policy('normal')
    try:
        batch = Supervisor(tmp_path / 'b').start('b', 'sleep', ['30'])
    finally:
        os.sched_setscheduler(0, *own)
    try:
        assert policy_of(batch.pid) == 'batch' and policy_of(normal.pid) == 'normal'
    finally:
        for c in (batch, normal):
            c.proc.kill()
            c.proc.wait()


def test_an_unknown_policy_is_refused_with_its_name(tmp_path):
    with pytest.raises(SupervisorError, match="sched: 'fifo' is not one of batch, normal"):
        Supervisor(tmp_path, sched='fifo')


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='one CPU: nothing to pin')
def test_a_child_is_pinned_to_the_cpu_asked_for_and_floats_when_it_is_not_ours(tmp_path):
    ours = sorted(os.sched_getaffinity(0))
    sup = Supervisor(tmp_path)
    pinned = sup.start('pinned', 'sleep', ['30'], cpu=ours[-1])
    stranger = sup.start('stranger', 'sleep', ['30'], cpu=max(ours) + 4096)
    loose = sup.start('loose', 'sleep', ['30'])
    try:
        assert cpus_of(pinned.pid) == {ours[-1]}
        assert cpus_of(stranger.pid) == cpus_of(loose.pid) == set(ours)
    finally:
        sup.stop(grace=2.0)
