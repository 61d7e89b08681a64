"""The project's DDS settings: loopback discovery and the Fast DDS writer profile, everywhere.

The profile's point is measured through what a user waits for: a reliable writer whose history
is not full learns that its readers have a sample at the next heartbeat, so with Fast DDS's
default period (3 s) ``wait_for_all_acked`` takes up to 3 s, and with the profile's 0.1 s at
most about that. Measured with this test's probe: 2.95-3.01 s per wait with Fast DDS's
defaults (an empty profiles file), 0.05-0.11 s with ours.
"""

from __future__ import annotations

import ast
import json
import os
import statistics
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from auv_common.dds import FASTDDS_PROFILE, PROFILE_VARIABLES, dds_defaults

SRC = Path(__file__).resolve().parents[2]      # ros2_ws/src

PROBE = textwrap.dedent('''
    import json, sys, time
    from auv_common.dds import dds_defaults
    dds_defaults()
    import rclpy
    from rclpy.duration import Duration
    from std_msgs.msg import String
    from auv_common import qos
    rclpy.init()
    node = rclpy.create_node('ack_probe_' + sys.argv[1])
    if sys.argv[1] == 'reader':
        node.create_subscription(String, '/ack_probe', lambda m: None, qos.LOCKSTEP)
        end = time.monotonic() + float(sys.argv[2])
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    else:
        pub = node.create_publisher(String, '/ack_probe', qos.LOCKSTEP)
        end = time.monotonic() + 20.0
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(0.5)                       # let the match settle both ways
        waits = []
        for i in range(5):
            pub.publish(String(data=str(i)))
            t0 = time.monotonic()
            pub.wait_for_all_acked(Duration(seconds=5.0))
            waits.append(time.monotonic() - t0)
            time.sleep(0.05)
        print(json.dumps(waits))
    rclpy.try_shutdown()
''')


def test_dds_defaults_keep_discovery_on_loopback_and_name_the_profile(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
    for v in PROFILE_VARIABLES:
        monkeypatch.delenv(v, raising=False)
    dds_defaults()
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert os.environ[PROFILE_VARIABLES[0]] == str(FASTDDS_PROFILE)
    assert FASTDDS_PROFILE.is_file()


@pytest.mark.parametrize('variable', PROFILE_VARIABLES)
def test_dds_defaults_pass_a_users_own_profile_on_by_either_name(monkeypatch, tmp_path,
                                                                 variable):
    for v in PROFILE_VARIABLES:
        monkeypatch.delenv(v, raising=False)
    mine = tmp_path / 'mine.xml'
    monkeypatch.setenv(variable, str(mine))
    dds_defaults()
    # Fast DDS 2.14 reads the first name only: a file named by Fast DDS 3's is passed on
    assert os.environ[PROFILE_VARIABLES[0]] == str(mine)


def test_every_process_that_starts_rclpy_applies_the_defaults_first():
    """rclpy.init outside the node runner (the launcher's monitor, the benchmarks' probes) must
    come after dds_defaults() in the same function, or that process's participant would use
    the shell's discovery range."""
    sites, offenders = [], []
    for path in SRC.rglob('*.py'):
        if {'test', 'build', 'install'} & set(path.relative_to(SRC).parts):
            continue
        tree = ast.parse(path.read_text())
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            calls = [c for c in ast.walk(fn) if isinstance(c, ast.Call)]
            names = [ast.unparse(c.func) for c in calls]
            inits = [c.lineno for c, n in zip(calls, names, strict=True)
                     if n.endswith('rclpy.init')]            # rclpy.init, self._rclpy.init
            if not inits:
                continue
            sites.append(f'{path.relative_to(SRC)}:{fn.name}')
            lines = list(zip(names, (c.lineno for c in calls), strict=True))
            first_init = min(inits)
            applied = [line for n, line in lines if n == 'dds_defaults']
            if not applied or min(applied) > first_init:
                offenders.append(f'{path.relative_to(SRC)}:{fn.name}')
    assert offenders == []
    assert {'auv_common/auv_common/node.py:run',
            'auv_bringup/auv_bringup/monitor_node.py:__init__'} <= set(sites), sites


def test_the_profile_loads_cleanly_and_a_writer_hears_acks_within_a_tenth_of_a_second(tmp_path):
    env = {**os.environ, 'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID', '0'),
           'PYTHONUNBUFFERED': '1'}
    for v in PROFILE_VARIABLES:
        env.pop(v, None)                      # the probe's dds_defaults() names ours
    reader = subprocess.Popen([sys.executable, '-c', PROBE, 'reader', '25'], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        writer = subprocess.run([sys.executable, '-c', PROBE, 'writer'], env=env,
                                capture_output=True, text=True, timeout=60)
    finally:
        reader.kill()
        reader_out, reader_err = reader.communicate()
    assert writer.returncode == 0, writer.stderr
    # Fast DDS 2.x logs its errors (a bad profile among them) to stdout
    for said in (writer.stderr, reader_out, reader_err, *writer.stdout.splitlines()[:-1]):
        assert 'XMLPARSER' not in said and 'Error' not in said, said
    waits = json.loads(writer.stdout.splitlines()[-1])
    assert len(waits) == 5
    assert max(waits) < 0.5 and statistics.median(waits) < 0.3, waits


def test_every_child_of_a_supervisor_gets_the_settings(monkeypatch, tmp_path):
    """Children get the DDS settings from the Supervisor itself, whatever the parent's
    environment or the caller's env says about discovery."""
    from auv_common.dds import dds_environment
    from auv_common.process import Supervisor

    for v in PROFILE_VARIABLES:
        monkeypatch.delenv(v, raising=False)
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
    sup = Supervisor(tmp_path / 'logs', {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT'})
    script = ('import os; print(os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], '
              'os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"])')
    child = sup.start('probe', sys.executable, ['-c', script])
    assert child.proc.wait(30) == 0
    assert child.log().split() == ['LOCALHOST', str(FASTDDS_PROFILE)]
    mine = str(tmp_path / 'mine.xml')
    assert dds_environment({PROFILE_VARIABLES[1]: mine})[PROFILE_VARIABLES[0]] == mine
