"""The supervisor stops children tier by tier and leaves no orphans, not even when killed; its
zygote forks children that look and end as exec'd ones would."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from auv_common import zygote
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


# --------------------------------------------------------------------------- the zygote


def script(bin_dir: Path, name: str, body: str) -> str:
    """A console script of this interpreter named ``name`` in ``bin_dir``; its path."""
    path = bin_dir / name
    path.write_text(f'#!{sys.executable}\n' + textwrap.dedent(body))
    path.chmod(0o755)
    return str(path)


@pytest.fixture
def bin_dir(tmp_path):
    d = tmp_path / 'bin'
    d.mkdir()
    return d


@pytest.fixture
def sup(tmp_path):
    s = Supervisor(tmp_path / 'logs')
    s.warm([])
    assert s.zygote_pid is not None
    yield s
    s.stop(grace=2.0)


REPORT = '''
import os, sys, time
print('argv', sys.argv[1:], flush=True)
print('cwd', os.getcwd(), flush=True)
print('ours', os.environ.get('ZYGOTE_TEST'), flush=True)
print('stdin', repr(sys.stdin.read()), flush=True)
print('warn', file=sys.stderr, flush=True)
sys.exit(int(sys.argv[1]))
'''


def test_a_forked_child_gets_its_arguments_environment_folder_and_log_and_its_exit_code(
        sup, bin_dir, tmp_path, monkeypatch):
    exe = script(bin_dir, 'report', REPORT)
    monkeypatch.chdir(tmp_path)
    child = sup.start('r', exe, ['3', 'x y'], env={'ZYGOTE_TEST': 'yes'})
    assert isinstance(child.proc, zygote.ForkedProcess)
    assert child.proc.wait(20) == 3 and child.returncode == 3
    log = child.log()
    assert "argv ['3', 'x y']" in log and f'cwd {tmp_path}' in log
    assert 'ours yes' in log and "stdin ''" in log and 'warn' in log
    assert sup.dead() == [child]


def test_a_child_shows_its_own_command_line_and_name(sup, bin_dir):
    exe = script(bin_dir, 'sleeper', 'import time\ntime.sleep(60)\n')
    child = sup.start('s', exe, ['--ros-args', '-r', '__ns:=/auv0'])
    cmdline = Path(f'/proc/{child.pid}/cmdline').read_bytes().rstrip(b'\0').split(b'\0')
    assert cmdline == [os.fsencode(a) for a in (sys.executable, exe, '--ros-args', '-r',
                                                 '__ns:=/auv0')]
    assert Path(f'/proc/{child.pid}/comm').read_text().strip() == 'sleeper'
    found = subprocess.run(['pgrep', '-f', f'{exe} --ros-args.*__ns:=/auv0'],
                           capture_output=True, text=True).stdout.split()
    assert found == [str(child.pid)]


def test_signals_reach_a_forked_child_and_its_death_is_reported_as_popen_would(
        sup, bin_dir):
    exe = script(bin_dir, 'sleeper', 'import time\ntime.sleep(60)\n')
    a, b = sup.start('a', exe), sup.start('b', exe)
    assert a.proc.poll() is None and a.returncode is None
    with pytest.raises(subprocess.TimeoutExpired):
        a.proc.wait(0.1)
    os.kill(b.pid, signal.SIGKILL)
    assert b.proc.wait(10) == -signal.SIGKILL
    sup.stop(grace=5.0)                     # SIGINT: KeyboardInterrupt, as in any interpreter
    assert a.returncode == -signal.SIGINT and not alive(a.pid)
    assert sup.dead() == [b]


def test_a_forked_childs_cpu_time_is_known_once_it_has_exited(sup, bin_dir):
    # a busy loop of 0.4 s of CPU, then an idle second: the figure is CPU, not wall time
    busy = script(bin_dir, 'busy', 'import time\nt = time.process_time()\n'
                  'while time.process_time() - t < 0.4:\n    pass\ntime.sleep(1.0)\n')
    child = sup.start('busy', busy)
    assert isinstance(child.proc, zygote.ForkedProcess) and child.cpu_s is None
    assert child.proc.wait(20) == 0
    assert 0.4 <= child.cpu_s < 1.2
    other = sup.start('sh', 'sh', ['-c', 'exit 0'])           # exec'd: not measured
    assert other.proc.wait(10) == 0 and other.cpu_s is None


def test_a_child_runs_under_the_policy_and_cpu_asked_for(tmp_path, bin_dir):
    exe = script(bin_dir, 'sleeper', 'import time\ntime.sleep(60)\n')
    ours = sorted(os.sched_getaffinity(0))
    sup = Supervisor(tmp_path / 'n', sched='normal')
    sup.warm([])
    try:
        loose = sup.start('loose', exe)
        pinned = sup.start('pinned', exe, cpu=ours[-1])
        assert isinstance(pinned.proc, zygote.ForkedProcess)
        assert policy_of(loose.pid) == 'normal' and cpus_of(loose.pid) == set(ours)
        assert cpus_of(pinned.pid) == {ours[-1]}
    finally:
        sup.stop(grace=2.0)


def test_what_the_zygote_cannot_stand_for_is_execd(sup, bin_dir):
    other = sup.start('sh', 'sh', ['-c', 'exit 4'])           # not a script of ours
    own = script(bin_dir, 'own', 'import sys\nsys.exit(5)\n')
    changed = sup.start('own', own, env={'PYTHONHASHSEED': '7'})   # another interpreter env
    assert isinstance(other.proc, subprocess.Popen) and other.proc.wait(10) == 4
    assert isinstance(changed.proc, subprocess.Popen) and changed.proc.wait(20) == 5


def test_the_switch_turns_the_zygote_off(tmp_path, monkeypatch, bin_dir):
    monkeypatch.setenv(zygote.SWITCH, '0')
    sup = Supervisor(tmp_path / 'off')
    sup.warm(['auv-clock'])
    assert sup.zygote_pid is None
    own = script(bin_dir, 'own', 'import sys\nsys.exit(6)\n')
    child = sup.start('own', own)
    assert isinstance(child.proc, subprocess.Popen) and child.proc.wait(20) == 6


HEAP = '''
import gc, os
print('frozen', gc.get_freeze_count(), 'blas', os.environ.get('OPENBLAS_NUM_THREADS'),
      'parent', os.getppid(), flush=True)
'''


def test_a_shared_zygote_serves_several_supervisors_and_outlives_their_stop(tmp_path, bin_dir):
    """A zygote the caller keeps (a test session's): each supervisor forks from it, leaves it
    running at stop; a child whose own environment says AUV_ZYGOTE=0 is exec'd. A forked child
    starts with the zygote's objects frozen and BLAS on one thread."""
    exe = script(bin_dir, 'heap', HEAP)
    environ = Supervisor(tmp_path / 'z').environment()
    shared = zygote.Zygote([], environ, tmp_path / 'zygote.log')
    try:
        for k in range(2):
            sup = Supervisor(tmp_path / f'logs{k}', shared_zygote=shared)
            forked = sup.start('forked', exe)
            execd = sup.start('execd', exe, env={zygote.SWITCH: '0'})
            assert isinstance(forked.proc, zygote.ForkedProcess) and forked.proc.wait(20) == 0
            assert isinstance(execd.proc, subprocess.Popen) and execd.proc.wait(20) == 0
            sup.stop(grace=2.0)
            assert shared.alive and sup.zygote_pid is None
            frozen, blas, parent = forked.log().split()[1::2]
            assert int(frozen) > 1000 and blas == '1' and int(parent) == shared.proc.pid
            frozen, blas, parent = execd.log().split()[1::2]
            assert int(frozen) == 0 and blas == '1' and int(parent) == os.getpid()
    finally:
        shared.close()
    assert not shared.alive


def test_a_callers_blas_setting_is_kept(tmp_path, monkeypatch):
    monkeypatch.setenv('OPENBLAS_NUM_THREADS', '3')
    assert Supervisor(tmp_path).environment()['OPENBLAS_NUM_THREADS'] == '3'
    assert Supervisor(tmp_path, {'OPENBLAS_NUM_THREADS': '2'}).environment()[
        'OPENBLAS_NUM_THREADS'] == '2'


def test_the_zygote_imports_the_entry_points_modules_and_warms_rclpy_before_any_fork(
        tmp_path, bin_dir):
    sup = Supervisor(tmp_path / 'logs')
    sup.warm(['auv-clock'])
    exe = script(bin_dir, 'modules', '''
        import sys
        print(sorted(m for m in ('auv_sim.clock_node', 'rosidl_parser.parser',
                                 'rclpy.parameter_service') if m in sys.modules))
        import rclpy
        print('ok' if not rclpy.ok() else 'a context was copied')
    ''')
    child = sup.start('m', exe)
    try:
        assert child.proc.wait(20) == 0, child.log()
    finally:
        sup.stop(grace=2.0)
    assert "['auv_sim.clock_node', 'rclpy.parameter_service', 'rosidl_parser.parser']" \
        in child.log()
    assert 'ok' in child.log().splitlines()[-1]


def test_children_die_with_a_killed_supervisor_through_the_zygote(tmp_path, bin_dir):
    exe = script(bin_dir, 'sleeper', 'import time\ntime.sleep(300)\n')
    code = textwrap.dedent(f'''
        import sys, time
        from pathlib import Path
        from auv_common.process import Supervisor
        sup = Supervisor(Path({str(tmp_path / 'logs')!r}))
        sup.warm([])
        c = sup.start('sleeper', {exe!r})
        print(c.pid, sup.zygote_pid, type(c.proc).__name__, flush=True)
        time.sleep(300)
    ''')
    parent = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)
    child_pid, zygote_pid, kind = parent.stdout.readline().split()
    assert kind == 'ForkedProcess' and alive(int(child_pid))
    parent.send_signal(signal.SIGKILL)
    parent.wait(5)
    assert wait_for(lambda: not alive(int(zygote_pid)), 10.0), 'the zygote outlived its supervisor'
    assert wait_for(lambda: not alive(int(child_pid)), 10.0), 'the child outlived its supervisor'


def test_the_interpreter_environment_is_what_an_interpreter_reads_as_it_starts():
    env = {'PYTHONPATH': 'a', 'LD_LIBRARY_PATH': 'b', 'COVERAGE_PROCESS_START': 'c',
           'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '2', 'ROS_DOMAIN_ID': '3',
           'HOME': '/root'}
    assert zygote.interpreter_environment(env) == {
        'PYTHONPATH': 'a', 'LD_LIBRARY_PATH': 'b', 'COVERAGE_PROCESS_START': 'c',
        'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '2'}
    assert zygote.enabled({}) and not zygote.enabled({zygote.SWITCH: '0'})
    assert zygote.entry_modules(['auv-clock', 'no-such-tool', 'auv-clock']) == [
        'auv_sim.clock_node']
