"""The supervisor leaves no orphans: not on stop(), not when it is killed with SIGKILL."""

import os
import signal
import subprocess
import sys
import textwrap
import time

from auv_bringup.supervisor import Supervisor


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purposes
    with open(f'/proc/{pid}/stat') as f:
        return f.read().split()[2] != 'Z'


def wait_gone(pid: int, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not alive(pid):
            return True
        time.sleep(0.05)
    return False


def test_stop_ends_children_in_order_and_reports_unexpected_deaths(tmp_path):
    sup = Supervisor(tmp_path)
    a = sup.start('a', 'sleep', ['60'], stop_order=1)
    b = sup.start('b', 'sh', ['-c', 'echo hello; exit 3'])
    b.proc.wait(5)
    assert sup.dead() == [b] and b.returncode == 3 and 'hello' in b.tail()
    sup.stop(grace=2.0)
    assert a.returncode is not None and not alive(a.proc.pid)


def test_children_die_with_a_killed_supervisor(tmp_path):
    script = textwrap.dedent(f'''
        import sys, time
        from pathlib import Path
        from auv_bringup.supervisor import Supervisor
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
    assert wait_gone(child_pid), 'the child outlived its supervisor'
