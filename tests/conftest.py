"""Fixtures for topic-level tests: real processes from the entry points, and an rclpy context.

Processes inherit the root conftest's environment (LOCALHOST discovery, a test ROS domain).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from rostools import ros_session

from auv_common.process import Supervisor
from auv_common.zygote import Zygote

#: The node entry points the topic-level tests start: one zygote a test session (each xdist
#: worker) imports their modules once and forks each of them, as the launcher's does for a
#: mission. A test of a process's own start-up (its imports, its first plan's CPU) asks for
#: an exec'd one (``env={'AUV_ZYGOTE': '0'}``).
NODES = ('auv-clock', 'auv-comms', 'auv-controller', 'auv-formation', 'auv-foxglove',
         'auv-nav', 'auv-planner', 'auv-record', 'auv-replay', 'auv-scene', 'auv-sim',
         'auv-vehicle')


class Processes:
    """Entry points as child processes, through the workspace's one launcher
    (:class:`auv_common.process.Supervisor`: a process group each, logs per label, SIGTERM if
    the test dies); stops them all at teardown."""

    def __init__(self, logdir: Path, zygote: Zygote | None = None):
        self.supervisor = Supervisor(logdir, shared_zygote=zygote)

    def start(self, name: str, *args: str, label: str | None = None,
              env: dict | None = None) -> subprocess.Popen:
        return self.supervisor.start(label or name, name, args, env=env).proc

    def log(self, label: str) -> str:
        return self.supervisor.child(label).log()

    def stop_all(self, timeout: float = 5.0) -> None:
        self.supervisor.stop(grace=timeout)


@pytest.fixture(scope='session')
def node_zygote(tmp_path_factory):
    """The session's zygote for :data:`NODES` (its log in the session's temporary folder)."""
    logs = tmp_path_factory.mktemp('zygote')
    environ = Supervisor(logs).environment()
    warm = Zygote(NODES, environ, logs / 'zygote.log')
    yield warm
    warm.close()


@pytest.fixture
def processes(tmp_path, node_zygote):
    procs = Processes(tmp_path, node_zygote)
    yield procs
    procs.stop_all()


@pytest.fixture
def ros_context():
    """An isolated rclpy context on the test domain; yields (rclpy, context)."""
    with ros_session() as ros:
        yield ros
