"""Fixtures for topic-level tests: real processes from the entry points, and an rclpy context.

Processes inherit the root conftest's environment (LOCALHOST discovery, a test ROS domain).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from rostools import ros_session

from auv_common.process import Supervisor


class Processes:
    """Entry points as child processes, through the workspace's one launcher
    (:class:`auv_common.process.Supervisor`: a process group each, logs per label, SIGTERM if
    the test dies); stops them all at teardown."""

    def __init__(self, logdir: Path):
        self.supervisor = Supervisor(logdir)

    def start(self, name: str, *args: str, label: str | None = None,
              env: dict | None = None) -> subprocess.Popen:
        return self.supervisor.start(label or name, name, args, env=env).proc

    def log(self, label: str) -> str:
        return self.supervisor.child(label).log()

    def stop_all(self, timeout: float = 5.0) -> None:
        self.supervisor.stop(grace=timeout)


@pytest.fixture
def processes(tmp_path):
    procs = Processes(tmp_path)
    yield procs
    procs.stop_all()


@pytest.fixture
def ros_context():
    """An isolated rclpy context on the test domain; yields (rclpy, context)."""
    with ros_session() as ros:
        yield ros
